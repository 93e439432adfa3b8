"""The ``convergence`` claim: the theorems' conclusion, as far as a finite run shows it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gfc_verify import load_preset, simulate
from gfc_verify.claims import check_all
from gfc_verify.claims.convergence import (
    OUTCOMES,
    convergence,
    cost_band,
    decide,
    law_time_constant,
    still_from,
    target_states,
)
from gfc_verify.tolerances import PROGRESS_TOLERANCE, STALL_STEPS
from tests.helpers import run, scenario


def _with(trace, **arrays):
    return dataclasses.replace(trace, **arrays)


def test_two_leaders_2R_apart_with_swapped_slots_deadlock():
    """Every step-wise claim passes, J* stays constant, nobody moves: only convergence fails."""
    trace, s = run("deadlock_leaders"), scenario("deadlock_leaders")
    results = {r.claim: r for r in check_all(trace, s)}
    assert all(r.verdict != "violated" for c, r in results.items() if c != "convergence")
    r = results["convergence"]
    assert r.verdict == "violated" and r.extra["outcome"] == "deadlock"
    assert r.where["k"] == 0 and r.extra["stalled_from_k"] == 0
    assert r.worst_margin < -1.0  # the formation error stays 4 m above its 1 m band
    J = trace.cost.sum(axis=1)[1:]
    assert np.ptp(J) < 1e-3 * J.max()  # J* stays constant


def test_the_paper_leader_scenario_settles():
    s = load_preset("paper-4.1-leader")
    r = convergence(simulate(s), s)
    assert r.verdict == "holds" and r.extra["outcome"] == "settled"
    assert r.extra["J_in_band"] and r.worst_margin > 1.0


def _moved(trace, offset_per_step):
    """The trace with agent 1's realised positions shifted by k * offset_per_step."""
    z = trace.z.copy()
    k = np.arange(z.shape[0])[:, None]
    z[:, 0, 0:3] += k * np.asarray(offset_per_step)
    return _with(trace, z=z)


def test_an_error_that_grows_past_its_start_is_diverging():
    trace, s = run("two_leaders"), scenario("two_leaders")
    assert convergence(trace, s).extra["outcome"] == "still_converging"
    r = convergence(_moved(trace, [0.0, 1.5, 0.0]), s)
    assert r.verdict == "violated" and r.extra["outcome"] == "diverging"


def test_a_transient_rise_below_the_starting_error_is_not_divergence():
    trace, s = run("two_leaders"), scenario("two_leaders")
    z = trace.z.copy()
    z[-3:, 0, 1] += np.array([0.5, 1.0, 1.5])  # a late swerve of 1.5 m
    r = convergence(_with(trace, z=z), s)
    assert r.verdict == "within_precision" and r.extra["outcome"] == "not_settled"


def test_an_error_still_falling_at_the_end_is_undecided():
    s = scenario("two_leaders")
    r = convergence(run("two_leaders", "simulation.steps=12"), s)
    assert r.extra["outcome"] == "still_converging" and r.verdict == "within_precision"


def test_runs_shorter_than_the_stall_window_are_not_checked():
    s = scenario("two_leaders")
    r = convergence(simulate(s, steps=STALL_STEPS - 1), s)
    assert r.verdict == "not_checked" and "needs 10 fallback-free steps" in r.reason


def test_still_from_is_the_first_sample_of_the_final_stillness_relative_to_the_distance_left():
    ev = np.zeros((20, 2, 3))
    ev[:, :, 0] = 2.0
    ev[:8, 0, 0] += np.arange(8)[::-1] * 1.0  # moves for 8 samples, then still
    assert still_from(ev).tolist() == [7, 0]
    ev[-1, 1, 0] += 10 * PROGRESS_TOLERANCE * 2.0  # moved at the last sample
    assert still_from(ev)[1] == 19
    # the same absolute motion is no motion 100 m from the slot, and a large one 1 cm from it
    far = np.zeros((20, 1, 3))
    far[:, 0, 0] = 100.0 + 1e-3 * np.arange(20)
    assert still_from(far)[0] == 0
    near = far.copy()
    near[:, 0, 0] -= 100.0 - 1e-2
    assert still_from(near)[0] == 19


def test_cost_band_of_a_leader_is_alpha_N_plus_lambda_max_P():
    s = scenario("two_leaders")
    c = s.controller
    lam = float(np.linalg.eigvalsh(c.P_matrix).max())
    assert cost_band(s, [1, 2]) == pytest.approx(2 * (c.alpha * c.N + lam))


def test_every_outcome_maps_to_a_verdict():
    assert set(OUTCOMES.values()) <= {"holds", "violated", "within_precision"}


def test_the_window_starts_after_the_last_fallback():
    """The loop is time-invariant: after the last fallback the theorem applies afresh."""
    trace, s = run("rammed_leader"), scenario("rammed_leader")
    last = int(np.flatnonzero(trace.fallback[:, 0])[-1])
    r = convergence(trace, s)
    assert r.extra["evaluated_from_k"] == last + 1 and r.extra["first_fallback"]["k"] == 5
    assert r.verdict != "not_checked" and r.n_premise_unmet == 1
    assert f"from k = {last + 1}" in r.note


def test_a_fallback_near_the_end_leaves_too_short_a_window():
    trace, s = run("two_leaders"), scenario("two_leaders")
    fallback = trace.fallback.copy()
    fallback[trace.n_steps - 3, 1] = True
    r = convergence(_with(trace, fallback=fallback), s)
    assert r.verdict == "not_checked" and "after the last fallback" in r.reason


def test_a_deadlock_inside_the_band_is_still_a_deadlock():
    """Bands are absolute (1 m per UAV): standing 0.4 m off the slots for ever is not settled."""
    small = ("controller.R=0.2", "agents[0].z0=[-0.2,0,0,0,0,0]", "agents[1].z0=[0.2,0,0,0,0,0]",
             "agents[0].offset=[0.2,0,0]", "agents[1].offset=[-0.2,0,0]")
    r = convergence(run("deadlock_leaders", *small), scenario("deadlock_leaders", *small))
    assert r.verdict == "violated" and r.extra["outcome"] == "deadlock"
    assert r.worst_margin == pytest.approx(-0.4, abs=0.05)


def test_a_deadlock_that_moves_with_the_reference_is_a_deadlock():
    r = convergence(run("moving_deadlock"), scenario("moving_deadlock"))
    assert r.verdict == "violated" and r.extra["outcome"] == "deadlock"


def test_initial_momentum_is_not_divergence():
    """A UAV starting on its slot at 5 m/s with a slow velocity loop drifts, then returns."""
    s = ("model.tau_v=0.2", "agents[0].z0=[10,0,0,-5,0,0]", "simulation.steps=12",
         "controller.vo_steps=0")
    r = convergence(run("one_leader", *s), scenario("one_leader", *s))
    assert r.verdict != "violated", r.extra
    assert r.extra["growth_allowance"] > 20
