"""Checking a recorded run (certification included) and hunt throughput, as asv benchmarks."""

from __future__ import annotations

import dataclasses
import warnings


class Checking:
    """check_all with refinement and certification on a recorded run (the simulation untimed)."""

    params = ("paper-4.1-leader", "paper-4.2-member")
    param_names = ("preset",)
    timeout = 900

    def setup(self, preset):
        from gfc_verify.dmpc import simulate
        from gfc_verify.scenario import load_preset

        self.scenario = load_preset(preset)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.trace = simulate(self.scenario, steps=8)

    def time_check_all(self, preset):
        from gfc_verify.claims import check_all

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            check_all(self.trace, self.scenario, refine=True)


class HuntThroughput:
    """A few hunt examples without shrinking (each a whole pipeline run)."""

    timeout = 900

    def time_hunt_examples(self):
        from gfc_verify.hunt import hunt
        from gfc_verify.strategies import DEFAULT_SPACE

        space = dataclasses.replace(DEFAULT_SPACE, obstacles=(0, 0))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            hunt("eta_nonpositive", space, max_examples=3, seed=0, shrink_seconds=0.0,
                 progress=False)


class SwarmCheckRatio:
    """Swarm-100's checking CPU over its simulation's, 30 steps, refinement and certification on.

    A ratio of two CPU times of one process (``gfc-verify bench`` measures the
    same at 100 steps): it means something on a loaded machine, where the
    seconds do not.
    """

    timeout = 1200
    unit = "check CPU / simulate CPU"

    def track_check_over_simulate(self):
        import time

        from gfc_verify.blas import one_blas_thread
        from gfc_verify.claims import check_all
        from gfc_verify.dmpc import simulate
        from gfc_verify.scenario import load_preset

        scenario = load_preset("swarm-100")
        with warnings.catch_warnings(), one_blas_thread():
            warnings.simplefilter("ignore")
            start = time.process_time()
            trace = simulate(scenario, steps=30)
            simulated = time.process_time()
            check_all(trace, scenario, refine=True)
            checked = time.process_time()
        return (checked - simulated) / (simulated - start)
