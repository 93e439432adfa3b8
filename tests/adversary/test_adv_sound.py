"""Adversarial cases against the soundness claims (reviewer's reproducers; they fail on purpose
where a claim breaks).  Scenario files live next to this module."""

from __future__ import annotations

import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import pytest

from gfc_verify import dmpc
from gfc_verify.intersample import intersample_state, obstacle_clearance
from gfc_verify.problems import compile_cache
from gfc_verify.scenario import loads_scenario
from gfc_verify.scenario.load import load_scenario
from gfc_verify.scenario.resources import estimate_resources

HERE = Path(__file__).parent


def _dense_obstacle_minimum(z, u, tau_v, Ts, obstacle, k, M=20001):
    """min over [k Ts, (k+1) Ts] of the UAV-to-segment distance, on M points (independent truth)."""
    s = np.linspace(0.0, Ts, M)
    p = intersample_state(np.broadcast_to(z, (M, 6)), np.broadcast_to(u, (M, 3)), tau_v, s)
    c = obstacle.centre(k * Ts + s)
    dxy = np.linalg.norm(p[:, :2] - c, axis=-1)
    dh = np.maximum(np.maximum(obstacle.h_min - p[:, 2], p[:, 2] - obstacle.h_max), 0.0)
    return float(np.nanmin(np.hypot(dxy, dh)))


def test_a_pole_between_samples_gives_a_nan_lower_bound_not_a_clearance():
    """x = 5 + 0.01/(t - 1.1): finite at every sample, swept through the UAVs at t in (1.0, 1.1).

    A UAV held still at (3, 0.8, 0) over [1.0, 1.2]: the dense minimum is 0.5 m, below
    R + r_s = 1.5 m, yet the certified lower bound is nan, which no comparison flags.
    """
    sc = load_scenario(HERE / "adv_pole_obs.toml")
    ob = sc.obstacles[0]
    Ts, tau_v, k = sc.model.Ts, sc.model.tau_v, 5
    z = np.zeros((k + 2, 1, 6))
    z[:, 0, :3] = [3.0, 0.8, 0.0]
    u = np.zeros((k + 1, 1, 3))
    b = obstacle_clearance(z, u, tau_v, Ts, sc.obstacles, np.array([0]), np.array([1.5]))
    truth = _dense_obstacle_minimum(z[k, 0], u[k, 0], tau_v, Ts, ob, k)
    assert truth < 1.5
    # sound would be: lower <= truth (a nan lower bound is no bound)
    assert b.lower[k, 0] <= truth, (b.lower[k, 0], truth)


MEMORY_FACTOR = 2.0


def _leaders(n, N, W, n_obs, steps):
    import sys
    sys.path.insert(0, str(HERE.parent))
    from test_scenario_resources import leaders
    return leaders(n, N, W, n_obs=n_obs, steps=steps)


@pytest.mark.slow
@pytest.mark.parametrize("whole_run", [False, True])
@pytest.mark.parametrize("n, N, W, n_obs, steps", [
    # many obstacles, one UAV, a long run: simulate peaked at 2.47x and the whole run at
    # 4.75x the estimate that had no compile transient and no checking stage
    (1, 5, 5, 50, 300),
])
def test_the_memory_estimate_is_within_2x_on_many_obstacles(n, N, W, n_obs, steps, whole_run):
    text = _leaders(n, N, W, n_obs, steps)
    sc = loads_scenario(text, "probe.toml")
    e = estimate_resources(sc, steps)
    if whole_run:  # in a fresh interpreter, as a `gfc-verify run` (its imports included)
        from tests.test_scenario_resources import whole_run_peak

        peak, est = whole_run_peak(text, steps), e.memory_bytes
    else:
        est = e.simulate_bytes
        compile_cache.clear()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            tracemalloc.start()
            try:
                dmpc.simulate(sc, steps=steps)
                peak = tracemalloc.get_traced_memory()[1]
            finally:
                tracemalloc.stop()
    assert 1 / MEMORY_FACTOR <= peak / est <= MEMORY_FACTOR, (peak / est, peak, est)


def test_an_ensemble_over_the_work_limit_is_refused_before_work(tmp_path, monkeypatch):
    """One run at 0.32x the work limit, 64 replicas: 20.7x the limit in all, accepted today."""
    from gfc_verify.cli import main

    path = tmp_path / "wide.toml"
    path.write_text(_leaders(4, 5, 2000, 1, 10000))

    def started(*a, **k):
        raise AssertionError("work started: the ensemble was not refused")

    monkeypatch.setattr(dmpc, "make_law", started)
    code = main(["run", str(path), "--replicas", "64", "--no-plots", "--out",
                 str(tmp_path / "out"), "--quiet"])
    assert code == 2


@pytest.mark.slow
def test_a_persistent_limit_cycle_is_not_reported_as_convergent(tmp_path):
    """An obstacle orbiting through the slot (radius 2 m, 1 rad/s): the tracking error cycles
    0.002-1.51 m with period 31-32 steps over the whole second half of 300 steps.

    Not ``violated``: the orbit covers the slot every 31 steps, and while it does no
    admissible state tracks the slot (the objectives of (4) contradict each other): outside
    the theorem, so the premise says so and the claim is ``not_checked`` at every
    checkpoint, never ``holds``.  A cycle inside the premise is ``violated``
    (tests/test_claims_convergence.py, the fast crafted cases).
    """
    from gfc_verify.pipeline import run_scenario

    sc = load_scenario(HERE / "adv_fast_orbit.toml")
    out = run_scenario(sc, plots=False)
    conv = [c for c in out.claims if c.claim == "convergence"][0]
    assert conv.verdict == "not_checked" and conv.n_premise_unmet == 1, conv.reason
    assert "covered again" in conv.reason and "keep-out region" in conv.premise
    assert all(p["verdict"] == "not_checked" for p in conv.extra["checkpoints"].values())


@pytest.mark.slow
def test_a_uav_pushed_off_its_slot_by_a_passing_obstacle_is_not_diverging():
    """A 4 m obstacle crossing the slot at 0.6 m/s pushes the UAV 8 m back (to x = 1.9 m at
    k = 80), then the UAV slides round it and settles (at the slot from k = 110).  At 75 steps
    the claim said diverging (margin -6.5 m; allowance 1 m band + 4.5 m cover); at 150, settled.

    The obstacle covers the slot for k = 13..87: outside the premise up to the end at 75
    steps (``not_checked``), judged from k = 88 at 150 steps (``holds``).
    """
    from gfc_verify.pipeline import run_scenario

    sc = load_scenario(HERE / "adv_bulldozer.toml")
    out = run_scenario(sc, steps=75, plots=False)
    conv = [c for c in out.claims if c.claim == "convergence"][0]
    assert conv.verdict == "not_checked" and conv.n_premise_unmet == 1, conv.reason
    out = run_scenario(sc, plots=False)
    conv = [c for c in out.claims if c.claim == "convergence"][0]
    assert conv.verdict == "holds" and conv.extra["evaluated_from_k"] == 88, conv.note
