"""Theorem 2/3 checkers (per follower group): each holds on one run and fails on a crafted one."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gfc_verify.claims import (
    CLAIMS,
    FOLLOWER_CLAIMS,
    SWARM_CLAIMS,
    check_all,
    check_followers,
    check_theorem3,
)
from gfc_verify.claims.theorem1 import (
    collision_safety,
    eta_nonpositive,
    lyapunov_bound,
    lyapunov_decrease,
    obstacle_safety,
    recursive_feasibility,
)
from gfc_verify.claims.theorem2 import (
    formation_bound,
    formation_results,
    nu_root_identity,
    state_compatibility,
)
from tests.helpers import run, scenario

GROUP = 'controller.strategy="group"'
FOLLOWERS = np.array([2, 3])
# Obstacle out of the way: the member-level run keeps every candidate feasible.
CLEAR = ("obstacles[0].y=20",)
# No formation weight, small gamma, far reference: eta_{i-f} < 0 throughout.
ETA_HOLDS = ("controller.beta=0", "controller.gamma=0.01", 'controller.initial_plan="solve"',
             "reference.z=[30,0,0,0,0,0]", "simulation.steps=8")
# Follower 2 starts on its slot of the leader's record (gamma alpha ||dz||^2 = 0),
# follower 3 far off it: (40) fails for follower 2 alone at k = 1 while the
# group's sum keeps room from follower 3's right-hand side.
SPLIT = ("agents[2].z0=[10,-2,0,0,0,0]", GROUP)


def _case(*overrides):
    return run("small_group", *overrides), scenario("small_group", *overrides)


def _with(trace, **arrays):
    return dataclasses.replace(trace, **arrays)


def test_every_group_gets_every_claim_in_order():
    trace, s = _case()
    results = check_followers(trace, s)
    assert tuple(r.claim for r in results) == FOLLOWER_CLAIMS
    assert {r.scope for r in results} == {"group 1"}
    assert len(check_all(trace, s)) == len(CLAIMS) + len(FOLLOWER_CLAIMS) + len(SWARM_CLAIMS)
    with pytest.raises(ValueError):
        check_theorem3(trace, s)  # member-level run
    assert len(check_theorem3(*_case(GROUP))) == len(FOLLOWER_CLAIMS)


# ------------------------------------------------- recursive feasibility
def test_follower_recursive_feasibility_holds_with_the_obstacle_clear():
    trace, s = _case(*CLEAR)
    r = recursive_feasibility(trace, s, agent_ids=FOLLOWERS, scope="group 1")
    assert r.holds and r.worst_margin > -1e-5


def test_follower_recursive_feasibility_fails_at_the_vo_rows_near_the_pillar():
    trace, s = _case()
    r = recursive_feasibility(trace, s, agent_ids=FOLLOWERS, scope="group 1")
    assert r.verdict == "violated" and r.where["label"] == "(15.c)"


# ------------------------------------------------------------------ eta
def test_follower_eta_holds_without_formation_weight():
    trace, _ = _case(*ETA_HOLDS)
    assert eta_nonpositive(trace, agent_ids=FOLLOWERS, scope="group 1").verdict == "holds"


def test_follower_eta_is_violated_on_the_fixture():
    trace, _ = _case()
    r = eta_nonpositive(trace, agent_ids=FOLLOWERS, scope="group 1")
    assert r.verdict == "violated" and r.where["agent"] in (2, 3)


# ------------------------------------------------------------ (41), J
def test_bound_41_and_decrease_hold_member_level():
    trace, _ = _case()
    assert lyapunov_bound(trace, agent_ids=FOLLOWERS, scope="g").verdict == "holds"
    assert lyapunov_decrease(trace, agent_ids=FOLLOWERS, scope="g").verdict == "holds"


def test_41_after_start_up_decrease_fails_group():
    """Under Problem 5 (41) failed only at k = 1, where the toolkit supplies the reference (E15).

    Those transitions are outside the premise (counted as ``startup``); from
    k = N_f on (41) holds here, and J still rises: the decrease fails there.
    """
    trace, s = _case(GROUP)
    N_f = s.controller.follower_horizon
    bound = lyapunov_bound(trace, agent_ids=FOLLOWERS, scope="g", equation="(41)")
    assert bound.verdict == "holds" and bound.where["k"] >= N_f and "(41)" in bound.note
    assert bound.extra["startup"] == N_f - 1
    decrease = lyapunov_decrease(trace, agent_ids=FOLLOWERS, scope="g")
    assert decrease.verdict == "violated" and decrease.where["k"] >= N_f


# ----------------------------------------------------- (30)-(32) on plans
def test_state_compatibility_holds_where_nu_is_unbounded():
    trace, s = _case(*ETA_HOLDS)
    assert state_compatibility(trace, s, FOLLOWERS, "g").verdict == "holds"


def test_state_compatibility_is_violated_by_a_plan_leaving_its_tube():
    trace, s = _case()
    z_plan = trace.z_plan.copy()
    a = trace.index(2)
    z_plan[5, a, 2] = trace.z_assumed[5, a, 2] + trace.compat["nu"][5, a, 0] + 1.0
    r = state_compatibility(_with(trace, z_plan=z_plan), s, FOLLOWERS, "g")
    assert r.verdict == "violated" and (r.where["k"], r.where["agent"], r.where["label"]) == (
        5, 2, "(30)")


# --------------------------------------------------------------- (40)
def test_formation_bound_holds_member_level():
    summed, per_agent = formation_bound(*_case(), FOLLOWERS, "g")
    assert summed.verdict == per_agent.verdict == "holds"


def test_formation_bound_fails_group_level_both_ways():
    summed, per_agent = formation_bound(*_case(GROUP), FOLLOWERS, "g")
    assert summed.verdict == per_agent.verdict == "violated"


def test_formation_bound_splits_its_left_side_by_the_neighbours_role():
    """The parts add up to the left side, and the leader (no (30)) carries the violation."""
    trace, s = _case(GROUP)
    summed, _ = formation_bound(trace, s, FOLLOWERS, "g")
    parts = summed.extra["lhs_by_role"]
    k = summed.where["k"]
    rhs = trace.compat["S"][k, [trace.index(int(i)) for i in FOLLOWERS]].sum()
    assert parts["leader"] + parts["follower"] == pytest.approx(rhs - summed.worst_margin)
    assert parts["leader"] > rhs >= 0 and abs(parts["follower"]) < parts["leader"]


def test_formation_bound_can_fail_per_agent_while_the_group_sum_holds():
    """(40) is written agent by agent, but (41) only needs its sum over the group.

    Crafted sides: agent 2's formation change exceeds its bound by 1, agent 3's
    bound has 5 to spare.  (In the SPLIT fixture this happened at k = 1 only,
    inside the start-up window k < N_f, now outside the premise.)
    """
    K = 4
    lhs = {2: np.full(K, 3.0), 3: np.full(K, 1.0)}
    rhs = {2: np.full(K, 2.0), 3: np.full(K, 6.0)}
    prem = {2: np.ones(K, dtype=bool), 3: np.ones(K, dtype=bool)}
    summed, per_agent = formation_results("g", lhs, rhs, prem, ("sum", "per agent"),
                                          ("p", "p"))
    assert per_agent.verdict == "violated" and per_agent.where["agent"] == 2
    assert summed.verdict == "holds" and summed.worst_margin == pytest.approx(4.0)
    start = {2: np.array([True, False, False, False]), 3: np.zeros(K, dtype=bool)}
    prem[2] = ~start[2]
    summed, per_agent = formation_results("g", lhs, rhs, prem, ("sum", "per agent"),
                                          ("p", "p"), start)
    assert per_agent.extra["startup"] == 1 and summed.extra["startup"] == 1
    trace, s = _case(*SPLIT)
    summed, per_agent = formation_bound(trace, s, FOLLOWERS, "g")
    assert per_agent.verdict != "violated"
    assert per_agent.extra["startup"] == len(FOLLOWERS) * (s.controller.follower_horizon - 1)


# --------------------------------------------------------- nu identity
def test_nu_root_identity_holds_on_every_recorded_row():
    r = nu_root_identity(*_case(), FOLLOWERS, "g")
    assert r.verdict == "holds" and r.n_checked > 0


def test_nu_root_identity_catches_a_wrong_root():
    trace, s = _case()
    compat = {key: v.copy() for key, v in trace.compat.items()}
    compat["nu"][4, trace.index(3), 0] *= 1.01
    r = nu_root_identity(_with(trace, compat=compat), s, FOLLOWERS, "g")
    assert r.verdict == "violated" and (r.where["k"], r.where["agent"]) == (4, 3)


# -------------------------------------------------------------- safety
def test_follower_collision_safety_holds():
    trace, s = _case()
    assert collision_safety(trace, 0.5, agent_ids=FOLLOWERS, scope="g",
                            against=trace.agent_ids).verdict == "holds"


def test_follower_collides_with_its_leader_which_no_paper_constraint_separates():
    """collision_set "paper": followers avoid followers only, so nothing keeps 2R to the leader."""
    trace, _ = _case("controller.beta=0", "agents[1].offset=[0,0,0]")
    r = collision_safety(trace, 0.5, agent_ids=FOLLOWERS, scope="g", against=trace.agent_ids)
    assert r.verdict == "violated" and {r.where["agent"], r.where["other"]} == {1, 2}


def test_group_level_followers_have_no_obstacle_guarantee():
    trace, s = _case(GROUP, 'obstacles[0].x="-12 + 10*t"', "obstacles[0].y=-2.5")
    r = obstacle_safety(trace, s, agent_ids=FOLLOWERS, scope="g")
    assert r.verdict == "violated" and r.where["agent"] == 3
    note = next(c for c in check_followers(trace, s) if c.claim == "obstacle_safety").note
    assert "not a guarantee" in note


def test_member_level_followers_avoid_the_obstacle():
    trace, s = _case()
    assert obstacle_safety(trace, s, agent_ids=FOLLOWERS, scope="g").verdict == "holds"


def test_state_compatibility_skips_a_dropped_family():
    """--drop "(32)" removes the rows from the problem; checking them would be a false alarm."""
    s = scenario("small_group", 'controller.drop=["(32)"]')
    trace = run("small_group", 'controller.drop=["(32)"]')
    ids = np.array(s.follower_ids)
    r = state_compatibility(trace, s, ids, "group 1")
    assert r.n_checked > 0 and r.verdict != "violated"
    nu_ray = trace.compat["nu_ray"].copy()
    nu_ray[:] = -1.0  # every (32) row would fail if it were checked
    assert state_compatibility(dataclasses.replace(trace, compat={**trace.compat,
                               "nu_ray": nu_ray}), s, ids, "group 1").verdict != "violated"
