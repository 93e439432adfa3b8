"""Theorem 1 checkers: each holds on one run and is reported violated on a crafted one.

Crafted violations are either scenarios built to break the claim
(``tests/data/*.toml``) or a real trace with one recorded quantity altered,
which is how a checker that cannot fail would be caught.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gfc_verify.claims import CLAIMS, check_theorem1
from gfc_verify.claims.theorem1 import (
    collision_safety,
    eta_nonpositive,
    lyapunov_bound,
    lyapunov_decrease,
    obstacle_safety,
    position_compatibility,
    recursive_feasibility,
    shifted_candidates,
)
from gfc_verify.claims.verdict import VERDICTS, classify, summarise
from tests.helpers import run, scenario

# eta < 0 strictly at every k: one leader, 10 m out, solving from k = 0.
ETA_HOLDS = ("one_leader", 'controller.initial_plan="solve"', "agents[0].z0=[0,0,0,0,0,0]",
             "simulation.steps=15")


@pytest.fixture(scope="module")
def two():
    return run("two_leaders"), scenario("two_leaders")


def _with(trace, **arrays):
    return dataclasses.replace(trace, **arrays)


# --------------------------------------------------------------- verdicts
def test_classify_is_three_level():
    assert classify(1.0, 0.1) == "holds"
    assert classify(0.05, 0.1) == "within_precision"
    assert classify(-0.05, 0.1) == "within_precision"
    assert classify(-0.2, 0.1) == "violated"


def test_summarise_reports_worst_row_count_and_tolerance():
    r = summarise("c", "leaders", np.array([3.0, -2.0, 0.0, -5.0]), 0.5,
                  [{"k": i} for i in range(4)])
    assert (r.verdict, r.worst_margin, r.where, r.violations, r.within_precision) == (
        "violated", -5.0, {"k": 3}, 2, 1)
    assert r.tolerance == 0.5 and r.n_checked == 4 and not r.holds
    assert summarise("c", "leaders", np.empty(0), 0.5).verdict == "not_checked"
    assert summarise("c", "leaders", np.array([1.0, np.nan]), 0.5).verdict == "violated"


def test_check_theorem1_returns_every_claim_in_order(two):
    trace, s = two
    results = check_theorem1(trace, s)
    assert tuple(r.claim for r in results) == CLAIMS
    assert all(r.verdict in VERDICTS and r.scope == "leaders" for r in results)


# ----------------------------------------------- the algebra behind (26)
def test_shifted_candidate_cost_is_J_plus_eta(two):
    """J(candidate at k+1) = J*(k) + eta(k): (26) holds with equality for the candidate.

    Problem 1 is degenerate, so eta(k) is the exact one-step change of the
    candidate's cost; optimality at k+1 then gives the bound (26).
    """
    trace, s = two
    cand = shifted_candidates(trace, s)
    np.testing.assert_allclose(cand.cost, trace.cost[:-1] + trace.eta[:-1], rtol=1e-9, atol=1e-8)
    assert (trace.cost[1:] <= cand.cost * (1 + 1e-7) + 1e-8).all()


# ------------------------------------------------- recursive feasibility
def test_recursive_feasibility_holds_with_margin(two):
    r = recursive_feasibility(*two)
    assert r.verdict == "holds" and r.worst_margin > 1e-4
    assert r.extra["solver_status"] == {"initial_plan": 2, "optimal": 58}


def test_recursive_feasibility_fails_when_an_obstacle_outruns_the_vo_ray():
    r = recursive_feasibility(run("rammed_leader"), scenario("rammed_leader"))
    assert r.verdict == "violated" and not r.holds
    assert r.where["label"] in ("(14.c)", "(15.c)", "(22.g)")
    assert r.worst_margin < -0.1


def test_recursive_feasibility_fails_when_commands_outrun_the_velocity_box():
    """(22.c) binds only for l < N, so v*(k+N|k) may leave Z_i when u_max > v_max.

    The candidate's state at l = N-1 of the k+1 problem is z*(k+N|k): its
    velocity, (1 - e) u + e v, is not bounded by v_max.  The solver still
    finds solutions; the proof's candidate is what fails.
    """
    trace = run("fast_commands")
    r = recursive_feasibility(trace, scenario("fast_commands"))
    assert r.verdict == "violated" and r.where["label"] == "(22.c)"
    assert r.worst_margin < -1.0
    assert (trace.status[1:] == "optimal").all()


def test_recursive_feasibility_fails_on_a_corrupted_plan(two):
    trace, s = two
    z_plan = trace.z_plan.copy()
    z_plan[6, 0, 3, 0:3] += [0.0, 3.0, 0.0]  # shove l = 3 sideways, off the dynamics
    r = recursive_feasibility(_with(trace, z_plan=z_plan), s)
    assert r.verdict == "violated" and r.where["k"] == 7 and r.where["agent"] == 1


# ------------------------------------------------------------------ eta
def test_eta_nonpositive_holds_for_a_lone_leader_closing_in():
    r = eta_nonpositive(run(*ETA_HOLDS))
    assert r.verdict == "holds" and r.worst_margin > 0.5


def test_eta_nonpositive_is_violated_for_two_leaders(two):
    r = eta_nonpositive(two[0])
    assert r.verdict == "violated" and r.violations > 10
    # the smallest margin is -max eta; the reported (deciding) row is the one furthest
    # beyond its own bound, which is that row or one with a smaller bound
    smallest = r.extra.get("smallest_margin", r.worst_margin)
    assert smallest == pytest.approx(-two[0].eta.max())
    assert smallest <= r.worst_margin < -r.error_bound


# ------------------------------------------------------------- Lyapunov
def test_lyapunov_bound_and_decrease_hold(two):
    trace, _ = two
    assert lyapunov_bound(trace).verdict == "holds"
    assert lyapunov_decrease(trace).verdict == "holds"


def test_lyapunov_bound_is_violated_when_J_rises_above_the_bound(two):
    trace, _ = two
    cost = trace.cost.copy()
    cost[9, 1] += 50.0 + trace.eta[8].sum() + trace.cost[8].sum()  # J(9) well above J(8)+eta(8)
    r = lyapunov_bound(_with(trace, cost=cost))
    assert r.verdict == "violated" and r.where["k"] == 8


def test_lyapunov_decrease_is_violated_when_J_rises(two):
    trace, _ = two
    cost = trace.cost.copy()
    cost[12] = trace.cost[11] + 1.0
    r = lyapunov_decrease(_with(trace, cost=cost))
    assert r.verdict == "violated" and r.where["k"] == 11 and r.violations == 1


def test_failed_solves_are_outside_the_lyapunov_premise():
    """A transition into or out of a failed solve (or the unsolved k = 0) is not evaluated."""
    trace = run("rammed_leader")
    failed = trace.fallback | (trace.status == "initial_plan")
    outside = failed[:-1].any(axis=1) | failed[1:].any(axis=1)
    for check in (lyapunov_decrease, lyapunov_bound):
        r = check(trace)
        assert "outside the premise" in r.note and r.premise
        assert r.n_premise_unmet == int(outside.sum()) > 0
        assert r.n_checked == trace.n_steps - 1 - r.n_premise_unmet


# ------------------------------------------------ position compatibility
def test_position_compatibility_holds_far_apart():
    s = scenario("far_leaders")
    r = position_compatibility(run("far_leaders"), s.controller.R)
    assert r.verdict == "holds" and r.worst_margin > 1.0


def test_position_compatibility_is_violated_by_a_plan_leaving_its_tube(two):
    trace, s = two
    z_plan = trace.z_plan.copy()
    z_plan[10, 1, 2, 0:3] = trace.z_assumed[10, 1, 2, 0:3] + trace.mu[10, 1, 2] + 0.5
    r = position_compatibility(_with(trace, z_plan=z_plan), s.controller.R)
    assert r.verdict == "violated"
    assert (r.where["k"], r.where["agent"], r.where["l"], r.where["label"]) == (10, 2, 2, "(11)")


def test_position_compatibility_checks_the_chain_12(two):
    trace, s = two
    z_plan = trace.z_plan.copy()
    z_plan[4, 1, 3, 0:3] = z_plan[4, 0, 3, 0:3]  # both agents planned at one point
    r = position_compatibility(_with(trace, z_plan=z_plan), s.controller.R)
    assert r.verdict == "violated" and r.extra["worst_12"] == pytest.approx(-2 * s.controller.R)


# ---------------------------------------------------------------- safety
def test_collision_safety_holds(two):
    trace, s = two
    assert collision_safety(trace, s.controller.R).verdict == "holds"


def test_collision_safety_fails_without_communication():
    s = scenario("deaf_leaders")
    r = collision_safety(run("deaf_leaders"), s.controller.R)
    assert r.verdict == "violated" and {r.where["agent"], r.where["other"]} == {1, 2}


def test_obstacle_safety_holds(two):
    assert obstacle_safety(*two).verdict == "holds"


def test_obstacle_safety_fails_when_rammed():
    r = obstacle_safety(run("rammed_leader"), scenario("rammed_leader"))
    assert r.verdict == "violated" and r.where["obstacle"] == "ram"
