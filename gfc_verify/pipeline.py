"""One run of a scenario as ``gfc-verify run`` does it: simulate, check, measure, report.

The command line, ``compare`` and ``hunt`` all produce their reports here, so a
counterexample file replayed with ``gfc-verify run`` gives the same report.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from gfc_verify.claims import check_all
from gfc_verify.claims.verdict import ClaimResult
from gfc_verify.dmpc import build_model, simulate
from gfc_verify.metrics import metrics_for
from gfc_verify.plots import save_figures
from gfc_verify.report import build_report, terminal_report
from gfc_verify.scenario.schema import Scenario
from gfc_verify.tolerances import tight_solves
from gfc_verify.trace import Trace

__all__ = ["RunOutput", "run_scenario"]


@dataclass(frozen=True)
class RunOutput:
    """A finished run: its trace, every claim's result, and the (unwritten) JSON report."""

    trace: Trace
    claims: tuple[ClaimResult, ...]
    report: dict
    figures: tuple[Path, ...]


def run_scenario(
    scenario: Scenario,
    steps: int | None = None,
    progress: Callable[[int], None] | None = None,
    out: Path | None = None,
    plots: bool = True,
    refine: bool = True,
    tight: bool = False,
) -> RunOutput:
    """Simulate ``scenario``, check every claim, and build its report.

    With ``out``, the trace (``trace.npz``) and, if ``plots``, the figures are
    written there and listed under the report's ``files``; the report itself
    is left to the caller to extend and write.  ``refine`` (default) re-solves
    deciding and within-precision rows tightly and certifies violations
    (:func:`gfc_verify.claims.check_all`); ``tight`` runs every solve of the
    simulation at ``TIGHT_SOLVER_SETTINGS`` (a fully tight run).
    """
    timings: dict[str, float] = {}
    start = time.perf_counter()
    with warnings.catch_warnings():
        # Solver chatter is recorded in the trace's statuses.
        warnings.simplefilter("ignore")
        with tight_solves(tight):
            trace = simulate(scenario, steps=steps, progress=progress)
        timings["simulate_s"] = time.perf_counter() - start
        start = time.perf_counter()
        claims = tuple(check_all(trace, scenario, refine=refine))
        metrics = metrics_for(trace, scenario)
        terminal = terminal_report(scenario, build_model(scenario))
    timings["check_s"] = time.perf_counter() - start

    start = time.perf_counter()
    figures: list[Path] = []
    if out is not None and plots:
        figures = save_figures(trace, scenario, out, modified=bool(scenario.overrides))
    timings["plot_s"] = time.perf_counter() - start

    report = build_report(scenario, trace, claims, metrics, terminal, timings)
    report["solver"]["settings"] = "tight" if tight else "default"
    report["solver"]["refine"] = bool(refine)
    if out is not None:
        report["files"] = {
            "trace": str(trace.save(out / "trace.npz")),
            "figures": [str(f) for f in figures],
        }
    return RunOutput(trace, claims, report, tuple(figures))
