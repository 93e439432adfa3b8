"""The ``convergence`` claim: the theorems' conclusion, as far as a finite run shows it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from gfc_verify import load_preset, simulate
from gfc_verify.claims import check_all
from gfc_verify.claims.accuracy import Laws
from gfc_verify.claims.convergence import (
    OUTCOMES,
    _peak_fall,
    _speed_towards,
    convergence,
    cost_band,
    covered_samples,
    decide,
    keep_out_radii,
    law_time_constant,
    speed_box,
    still_from,
    target_states,
)
from gfc_verify.laws.common import group_safety_radius
from gfc_verify.scenario import loads_scenario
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
    moved = _moved(trace, [0.0, 1.5, 0.0])
    # positions alone: J_Sigma* (the run's, falling) says the loop is at work
    r = convergence(moved, s)
    assert r.verdict == "within_precision" and not r.extra["J_rising"]
    # with J_Sigma* growing along with the error it is divergence
    rising = trace.cost * np.linspace(1.0, 50.0, trace.n_steps)[:, None]
    r = convergence(_with(moved, cost=rising), s)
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
    """After the last fallback every problem is solved again: the theorem applies afresh."""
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


# ------------------------------------------------ sound by construction: the classes of
# run that a finite run used to misjudge, and the two it judged right


def _first(trace, K):
    """The trace of the run's first K steps (the loop is causal: a shorter run is its prefix)."""
    return _with(trace, t=trace.t[:K + 1], z=trace.z[:K + 1], z_r=trace.z_r[:K + 1],
                 u=trace.u[:K], fallback=trace.fallback[:K], status=trace.status[:K],
                 cost=trace.cost[:K], eta=trace.eta[:K],
                 obstacle_centres=trace.obstacle_centres[:K + 1])


def _verdicts(name, lengths, *overrides):
    trace, s = run(name, *overrides), scenario(name, *overrides)
    return {K: convergence(_first(trace, K), s) for K in lengths}


def _stable_or_says_so(r):
    """The claim's verdict does not change between K/2 and K, or it says it may."""
    seen = {p["verdict"] for p in r.extra["checkpoints"].values()} - {"not_checked"}
    assert r.extra["verdict_changes"] == (len(seen) > 1)
    assert (len(seen) <= 1) or "changes with the run length" in r.note


def test_law_time_constant_is_the_unconstrained_loops_and_matches_the_observed_decay():
    s = scenario("slow_approach")
    tau = law_time_constant(s, 1)
    assert tau == pytest.approx(5.0, abs=0.05)
    r = convergence(run("slow_approach"), s)
    assert r.extra["time_constant"]["law_s"] == tau
    assert r.extra["time_constant"]["observed_s"] == pytest.approx(tau, rel=0.02)
    assert law_time_constant(scenario("tiny_weights"), 1) > 1000


def test_an_exponential_approach_is_never_a_deadlock_at_any_run_length():
    results = _verdicts("slow_approach", range(20, 101, 10))
    assert all(r.verdict != "violated" for r in results.values())
    for K, r in results.items():
        _stable_or_says_so(r)
        if K >= 50:  # K/2 spans the 5 s time constant: settled at every checkpoint
            assert r.verdict == "holds" and not r.extra["verdict_changes"], K


def test_progress_at_the_speed_limit_is_not_a_deadlock():
    results = _verdicts("slow_box", range(20, 101, 20))
    for r in results.values():
        assert r.verdict == "within_precision" and r.extra["outcome"] == "still_converging"
        assert r.extra["time_constant"]["travel_s"] > 100  # 0.42 m at 4 mm/s
        assert not r.extra["verdict_changes"]


def test_a_loop_slower_than_the_run_is_undecided_not_deadlocked():
    results = _verdicts("tiny_weights", range(20, 61, 20))
    for r in results.values():
        assert r.verdict == "within_precision" and "shorter than the slowest" in r.note
        assert not r.extra["verdict_changes"]


def test_a_reference_outrunning_the_speed_limit_is_not_divergence():
    results = _verdicts("outrun_reference", (15, 20, 30, 80))
    assert all(r.verdict != "violated" for r in results.values())
    assert results[15].extra["allowances"]["reference_outruns"] > 5.0  # 3 s at 3 - 1 m/s
    assert results[80].verdict == "holds" or results[80].extra["verdict_changes"]
    for r in results.values():
        _stable_or_says_so(r)


def test_an_obstacle_orbiting_through_the_slot_never_makes_a_violation():
    """The orbit covers the slot every 12.6 s: outside the premise once it has come back."""
    results = _verdicts("orbiting_obstacle", range(20, 201, 10))
    assert all(r.verdict != "violated" for r in results.values())
    for r in results.values():
        _stable_or_says_so(r)
    for K, r in results.items():
        covered = r.extra.get("target_covered")
        if covered and covered["longest_clear_between_coverings"]:  # it came back
            assert r.verdict == "not_checked" and r.n_premise_unmet == 1, K
            assert "covered" in r.reason or "keep-out region" in r.reason, K
    # after one pass the run cannot yet tell it will come back: judged after the pass
    assert results[60].verdict == "holds" and results[60].extra["evaluated_from_k"] > 30
    assert "keep-out region" in results[60].note


def test_the_real_deadlock_offset_by_2_cm_is_violated_at_every_run_length():
    off = ("agents[0].z0=[-0.5,0.01,0,0,0,0]", "agents[1].z0=[0.5,-0.01,0,0,0,0]",
           "simulation.steps=100")
    for K, r in _verdicts("deadlock_leaders", (20, 40, 100), *off).items():
        assert r.verdict == "violated" and r.extra["outcome"] == "deadlock", K
        assert not r.extra["verdict_changes"]


def test_the_pinned_member_drift_is_violated():
    from gfc_verify.scenario import load_scenario
    from tests.test_hunt import COUNTEREXAMPLES

    s = load_scenario(COUNTEREXAMPLES / "convergence-member.toml")
    trace = simulate(s)
    r = convergence(trace, s, agent_ids=[2], scope="group 1")
    assert r.verdict == "violated" and r.extra["outcome"] == "diverging"
    assert not r.extra["verdict_changes"]


# ------------------------------------------------ crafted series (fast)


def _crafted(errors, s=None, cost=None):
    """one_leader's trace with agent 1 placed ``errors[k]`` metres along x from its slot."""
    trace, s = run("one_leader"), s or scenario("one_leader")
    K = trace.n_steps
    z = trace.z.copy()
    z[:, 0, 0:3] = trace.z_r[:, 0:3]
    z[:, 0, 0] += np.asarray(errors, dtype=float)[:K + 1]
    z[:, 0, 3:] = 0.0
    J = np.full_like(trace.cost, 100.0) if cost is None else cost
    return _with(trace, z=z, cost=J), s


def test_diverging_needs_the_error_still_rising():
    """It grew far past its start and its allowances, but is falling again: not divergence."""
    K = run("one_leader").n_steps
    k = np.arange(K + 1)
    rising = 0.02 * k**2
    trace, s = _crafted(rising)
    assert convergence(trace, s).extra["outcome"] == "diverging"
    peak = int(0.7 * K)
    falling = np.where(k <= peak, 0.02 * k**2, 0.02 * peak**2 - 0.5 * (k - peak))
    trace, s = _crafted(falling)
    r = convergence(trace, s)
    assert falling[-1] > falling[0] + r.extra["growth_allowance"]  # grown: only "rising" fails
    assert r.verdict == "within_precision" and r.extra["outcome"] != "diverging"


def test_a_standstill_shorter_than_the_slowest_time_constant_is_no_deadlock():
    K = run("one_leader").n_steps
    still = np.full(K + 1, 2.0)
    trace, s = _crafted(still)
    assert convergence(trace, s).extra["outcome"] == "deadlock"
    # the same standstill judged with a 1 mm/s box: the slot is 2000 s away at that speed
    slow = scenario("one_leader", "model.v_max=[0.001,0.001,0.001]")
    r = convergence(_crafted(still, slow)[0], slow)
    assert r.verdict == "within_precision" and r.extra["time_constant"]["travel_s"] > 1000


def test_a_standstill_with_J_still_falling_is_no_deadlock():
    K = run("one_leader").n_steps
    trace, s = _crafted(np.full(K + 1, 2.0), cost=np.linspace(100.0, 90.0, K)[:, None])
    assert convergence(trace, s).verdict == "within_precision"


def test_a_holds_after_a_violated_checkpoint_is_reported_within_precision():
    K = run("one_leader").n_steps
    k = np.arange(K + 1)
    # stuck 2 m off past K/2, then on the slot for the last STALL_STEPS + 1 samples
    stuck = K - STALL_STEPS - 1
    e = np.where(k < stuck, 2.0, 0.0)
    trace, s = _crafted(e, cost=np.where(np.arange(K) < stuck, 100.0, 0.0)[:, None])
    r = convergence(trace, s)
    points = r.extra["checkpoints"]
    assert points["K/2"]["verdict"] == "violated" and points["K"]["verdict"] == "holds"
    assert r.verdict == "within_precision" and r.extra["verdict_changes"]


# ------------------------------------------------ group-level followers: target and window


def _group_run():
    o = ("controller.strategy=group", "simulation.steps=24")
    return run("small_group", *o), scenario("small_group", *o)


def test_the_group_level_target_is_the_leaders_record_N_f_steps_back():
    trace, s = _group_run()
    N_f = s.controller.follower_horizon
    leader = trace.index(1)
    for i in (2, 3):
        target = target_states(trace, s, i)
        offset = np.concatenate([s.agent(i).offset, np.zeros(3)])
        assert np.array_equal(target[N_f:], trace.z[:-N_f, leader] + offset)
        assert np.array_equal(target[:N_f], np.broadcast_to(trace.z[0, leader] + offset,
                                                             (N_f, 6)))


def test_a_follower_tracking_the_delayed_leader_exactly_settles():
    """The leader flies at 2 m/s; followers sit exactly on its record N_f steps back."""
    trace, s = _group_run()
    N_f = s.controller.follower_horizon
    z = trace.z.copy()
    leader = trace.index(1)
    z[:, leader] = 0.0
    z[:, leader, 0] = 2.0 * trace.t
    z[:, leader, 1] = -5.0  # clear of the pillar (6, 2.5): no target ever covered
    z[:, leader, 3] = 2.0
    back = np.maximum(np.arange(z.shape[0]) - N_f, 0)
    for i in (2, 3):
        z[:, trace.index(i)] = z[back, leader] + np.concatenate([s.agent(i).offset, np.zeros(3)])
    crafted = _with(trace, z=z, cost=np.zeros_like(trace.cost))
    r = convergence(crafted, s, agent_ids=[2, 3], scope="group 1")
    assert r.verdict == "holds" and r.extra["outcome"] == "settled"
    assert r.extra["startup"] == N_f and r.extra["evaluated_from_k"] >= N_f
    # without the delay the followers would sit 2 m/s x N_f Ts behind for ever
    d = decide(crafted, s, [2, 3], crafted.n_steps)
    assert d.extra["largest_distance_from_slot"] < 1e-12


def test_a_constrained_followers_slow_transient_is_not_divergence_once_J_turns_down():
    """Found by a hunt against this claim: the error doubles, then the follower settles.

    At 10 steps (3 s) the run still reads as divergence: error and J both rising,
    no checkpoint long enough to test; from 15 steps on, J has turned down.
    """
    trace, s = run("slow_follower_transient"), scenario("slow_follower_transient")
    for K in range(15, 41, 5):
        r = convergence(_first(trace, K), s, agent_ids=[2], scope="group 1")
        assert r.verdict != "violated", (K, r.extra["outcome"])
        assert r.extra["outcome"] == "still_converging" or not r.extra["J_rising"], K
    final = convergence(trace, s, agent_ids=[2], scope="group 1")
    assert final.extra["series"]["tracking"]["final"] < 1.0  # back on its slot


# ------------------------------------------------ cycles, forcing and covered targets (fast)


def _placed(name, errors, *overrides, cost=None, centres=None):
    """``name``'s trace with agent 1 placed ``errors[k]`` metres along x from its slot, at rest.

    ``cost``: J per step (default 100 throughout); ``centres``: obstacle centres
    (K+1, n_obs, 2) replacing the recorded ones.
    """
    trace, s = run(name, *overrides), scenario(name, *overrides)
    K = trace.n_steps
    z = trace.z.copy()
    z[:, 0, 0:3] = trace.z_r[:, 0:3] + s.absolute_offset(1)
    z[:, 0, 0] += np.asarray(errors, dtype=float)[:K + 1]
    z[:, 0, 3:] = 0.0
    J = np.full_like(trace.cost, 100.0) if cost is None else cost
    fields = {"z": z, "cost": J}
    if centres is not None:
        fields["obstacle_centres"] = centres
    return _with(trace, **fields), s


_LONG = ("simulation.steps=60",)


def _cycle(K, period=8, amplitude=1.5, decay=None, Ts=0.2):
    k = np.arange(K + 1)
    e = amplitude * (1 - np.cos(2 * np.pi * k / period)) / 2
    return e * np.exp(-k * Ts / decay) if decay else e


def test_a_persistent_cycle_is_violated_and_a_decaying_one_or_one_with_J_falling_is_not():
    K = run("one_leader", *_LONG).n_steps
    trace, s = _placed("one_leader", _cycle(K), *_LONG)
    r = convergence(trace, s)
    assert r.verdict == "violated" and r.extra["outcome"] == "cycling", r.note
    assert r.extra["cycle"]["returns"] >= 2 and r.worst_margin == pytest.approx(-1.5, rel=0.01)
    assert r.extra["checkpoints"]["3K/4"]["verdict"] == "violated"
    # the rule can fail: the same oscillation decaying at the law's own rate, J with it
    tau = law_time_constant(s, 1)
    k = np.arange(K)
    decaying, s = _placed("one_leader", _cycle(K, decay=tau), *_LONG,
                          cost=(100.0 * np.exp(-2 * k * 0.2 / tau))[:, None])
    assert convergence(decaying, s).verdict != "violated"
    # ... and the same cycle with J_Sigma* still falling: a Lyapunov function at work
    falling, s = _placed("one_leader", _cycle(K), *_LONG,
                         cost=np.linspace(100.0, 50.0, K)[:, None])
    r = convergence(falling, s)
    assert r.verdict == "within_precision" and not r.extra["cycle"]["J_no_decrease"]


def test_a_cycle_inside_the_band_is_settled_and_a_single_overshoot_is_no_cycle():
    K = run("one_leader", *_LONG).n_steps
    trace, s = _placed("one_leader", _cycle(K, amplitude=0.5), *_LONG)
    assert convergence(trace, s).extra["outcome"] == "settled"
    k = np.arange(K + 1)
    once = np.where(k < K - 12, 0.0, 1.5 * np.sin(np.pi * np.clip(k - K + 12, 0, 12) / 12))
    trace, s = _placed("one_leader", once, *_LONG)
    r = convergence(trace, s)
    assert r.extra["cycle"]["returns"] == 1 and r.verdict != "violated"


def _pushed_centres(trace, speed):
    """The plough moved to x = 45 + speed t on the slot's axis: it never covers the slot."""
    c = np.zeros_like(trace.obstacle_centres)
    c[:, 0, 0] = 45.0 + speed * trace.t
    return c


def test_a_cycle_an_approaching_obstacle_explains_is_forced_not_violated():
    """The same cycle beside an obstacle closing in (forced) and one moving away (violated)."""
    base = run("pushed_leader")
    K = base.n_steps
    trace, s = _placed("pushed_leader", _cycle(K), centres=_pushed_centres(base, -0.5))
    assert not covered_samples(trace, s, [1], K).any()
    r = convergence(trace, s)
    assert r.verdict == "within_precision" and r.extra["outcome"] == "forced", r.note
    assert r.extra["forcing"]["obstacle"] == "plough"
    trace, s = _placed("pushed_leader", _cycle(K), centres=_pushed_centres(base, +0.5))
    r = convergence(trace, s)
    assert r.verdict == "violated" and r.extra["outcome"] == "cycling", r.note


def test_a_leader_pushed_back_by_an_obstacle_is_not_diverging():
    """pushed_leader: a wide obstacle in uniform motion pushes the leader 4.5 m back."""
    trace, s = run("pushed_leader"), scenario("pushed_leader")
    for K in (30, 40):
        r = convergence(_first(trace, K), s)
        assert r.verdict == "within_precision" and r.extra["outcome"] == "forced", (K, r.note)
        _stable_or_says_so(r)
    # the rule can fail: the same run with the obstacle's record 1 km away is divergence
    far = trace.obstacle_centres.copy()
    far[..., 1] += 1000.0
    r = convergence(_with(_first(trace, 40), obstacle_centres=far[:41]), s)
    assert r.verdict == "violated" and r.extra["outcome"] == "diverging", r.note
    # ... and a static obstacle in reach explains no growth
    still = np.broadcast_to(trace.obstacle_centres[:1], far.shape).copy()
    r = convergence(_with(_first(trace, 40), obstacle_centres=still[:41]), s)
    assert r.verdict == "violated" and r.extra["outcome"] == "diverging", r.note


def test_a_covered_target_moves_the_window_and_a_covering_that_comes_back_is_not_checked():
    base = run("pushed_leader")
    K = base.n_steps
    on_slot = np.zeros((K + 1, 1, 2))
    on_slot[:, 0, 0] = 30.0  # the plough's centre on the slot
    away = on_slot.copy()
    away[..., 1] = 500.0
    once = np.where(np.arange(K + 1)[:, None, None] < 8, on_slot, away)
    e = np.where(np.arange(K + 1) < 8, 9.0, 0.0)  # pushed off while covered, then on the slot
    trace, s = _placed("pushed_leader", e, centres=once)
    r = convergence(trace, s)
    assert r.verdict == "holds" and r.extra["evaluated_from_k"] == 8 and r.n_premise_unmet == 1
    assert r.extra["target_covered"] == {"samples": 8, "first_k": 0, "last_k": 7,
                                         "longest_clear_between_coverings": 0}
    # the obstacle comes back for k = 24..27: 13 clear samples since, 16 between: no evidence
    back = once.copy()
    back[24:28] = on_slot[24:28]
    trace, s = _placed("pushed_leader", e, centres=back)
    r = convergence(trace, s)
    assert r.verdict == "not_checked" and r.n_premise_unmet == 1
    assert "does not show the targets admissible" in r.reason
    assert r.extra["target_covered"]["longest_clear_between_coverings"] == 16


# ------------------------------------------------ the speed a UAV can hold, along a direction


_box = st.floats(0.1, 10.0)


@settings(settings.get_profile("ci"), max_examples=25)
@given(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3), st.tuples(_box, _box, _box))
def test_the_speed_along_a_direction_is_the_box_s_radial_extent(d, v_max):
    """Against an independent truth: the largest s with s d/|d| in the box, by bisection."""
    d, v_max = np.array(d), np.array(v_max)
    assume(np.linalg.norm(d) > 1e-3)
    u = d / np.linalg.norm(d)
    lo, hi = 0.0, float(np.linalg.norm(v_max)) + 1.0
    for _ in range(80):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if np.all(np.abs(mid * u) <= v_max) else (lo, mid)
    s = float(_speed_towards(u, v_max))
    assert s == pytest.approx(lo, rel=1e-9, abs=1e-12)
    assert s <= float(np.abs(u) @ v_max) + 1e-12  # never more than a corner's projection
    assert float(_speed_towards(d, v_max)) == pytest.approx(s, rel=1e-12)  # any length of d


def test_the_speed_along_an_axis_and_a_diagonal():
    v = np.array([5.0, 5.0, 5.0])
    assert float(_speed_towards(np.array([0.0, -1.0, 0.0]), v)) == 5.0
    assert float(_speed_towards(np.array([1.0, 0.5, 0.0]), v)) == pytest.approx(5 * 1.25**0.5)
    assert float(_speed_towards(np.array([1.0, 1.0, 0.0]) / np.sqrt(2), v)) == pytest.approx(
        5.0 * np.sqrt(2))
    assert float(_speed_towards(np.zeros(3), v)) == 0.0


_ONE = """
version = 1
name = "held-speed"
[model]
tau_v = 3.0
Ts = 0.2
v_max = [5.0, 5.0, 5.0]
u_max = [3.0, 3.0, 3.0]
[controller]
N = 5
alpha = 1.0
rho = 0.1
P = [100, 100, 100, 20, 20, 20]
R = 0.5
vo_steps = 5
[simulation]
steps = 100
[topology]
communication = "complete"
[reference]
kind = "input"
z = [0, 0, 0, 0, 0, 0]
[[reference.segments]]
u = [4, 0, 0]
[[agents]]
id = 1
role = "leader"
z0 = [0, 0, 0, 0, 0, 0]
offset = [0, 0, 0]
"""


def test_a_reference_beyond_the_input_box_is_explained_but_a_slower_uav_is_diverging():
    """u_max = 3 < v_max = 5, u_r = 4 m/s: the box the UAV can hold is 3 m/s
    (:func:`speed_box`), the loop's 1 m/s lag is the reference outrunning it; a UAV
    flying at 2 m/s instead (J rising) lags by twice that: diverging."""
    sc = loads_scenario(_ONE)
    assert speed_box(sc).tolist() == [3.0, 3.0, 3.0]
    trace = simulate(sc)
    r = convergence(trace, sc)
    assert r.verdict == "within_precision", r.note
    assert r.extra["allowances"]["reference_outruns"] == pytest.approx(1.0 * 99 * 0.2, rel=0.1)
    z = trace.z.copy()
    z[:, 0, 0], z[:, 0, 3] = 2.0 * trace.t, 2.0
    slow = _with(trace, z=z, cost=np.linspace(100.0, 400.0, trace.n_steps)[:, None])
    r = convergence(slow, sc)
    assert r.verdict == "violated" and r.extra["outcome"] == "diverging", r.note


def test_a_diagonal_reference_outrunning_the_box_is_explained_but_a_slower_uav_is_diverging():
    """u_r = (5.5, 2.75, 0) against v_max = u_max = 5: along it the box allows 5.590 m/s, the
    reference's 6.149 outruns it (allowance ~ 0.56 m/s x 19.8 s); a UAV at (4, 2, 0) m/s
    (4.47 m/s, J rising) lags by 1.68 m/s: diverging."""
    sc = loads_scenario(_ONE.replace("u_max = [3.0, 3.0, 3.0]", "u_max = [5.0, 5.0, 5.0]")
                        .replace("u = [4, 0, 0]", "u = [5.5, 2.75, 0]"))
    trace = simulate(sc)
    r = convergence(trace, sc)
    assert r.verdict == "within_precision", r.note
    assert r.extra["allowances"]["reference_outruns"] == pytest.approx(
        (5.5 - 5.0) * 1.25**0.5 * 99 * 0.2, rel=0.1)  # less the reference's spin-up
    z = trace.z.copy()
    z[:, 0, 0:2], z[:, 0, 3:5] = np.outer(trace.t, [4.0, 2.0]), [4.0, 2.0]
    slow = _with(trace, z=z, cost=np.linspace(100.0, 400.0, trace.n_steps)[:, None])
    r = convergence(slow, sc)
    assert r.verdict == "violated" and r.extra["outcome"] == "diverging", r.note


# ------------------------------------------------ the keep-out radius the agent's law applies


def test_the_group_level_leader_s_keep_out_covers_its_group_and_decides_the_premise():
    """small_group, pillar (r_s = 1) 3 m from the leader's slot: inside the group-level
    leader's radius R + max ||d_im|| + r_s = 4.33 m (not_checked, premise unmet), outside
    the member-level leader's R + r_s = 1.5 m (evaluated), and 4.5 m off outside both."""
    def result(strategy, y):
        sc = scenario("small_group", f"controller.strategy={strategy}", "simulation.steps=80",
                      "obstacles[0].x=12", f"obstacles[0].y={y}")
        trace = simulate(sc)
        return convergence(trace, sc), keep_out_radii(sc, [1], Laws(trace, sc)), sc

    r, radii, sc = result("group", 3.0)
    assert float(radii[0, 0]) == pytest.approx(group_safety_radius(sc, 1) + 1.0)
    assert float(radii[0, 0]) == pytest.approx(4.328, abs=1e-3)
    assert r.verdict == "not_checked" and r.n_premise_unmet == 1, r.note
    r, radii, sc = result("member", 3.0)
    assert float(radii[0, 0]) == pytest.approx(sc.controller.R + 1.0)
    assert r.verdict != "not_checked" and "target_covered" not in r.extra, r.reason
    r, _, _ = result("group", 4.5)
    assert r.verdict == "holds" and "target_covered" not in r.extra, r.note


# ------------------------------------------------ a cycle sampled at any phase


def _phased(K, period, phase, decay=None):
    k = np.arange(K + 1)
    e = 1.5 * (1 - np.cos(2 * np.pi * k / period + phase)) / 2
    return e * np.exp(-k * 0.2 / decay) if decay else e


def test_the_peak_fall_of_a_sampled_cycle_is_within_its_jitter_and_a_decay_beyond_it():
    k = np.arange(60)
    J = 100 + 100 * np.cos(2 * np.pi * k / 7.3) ** 2
    fall, jitter = _peak_fall(J)
    assert 0 < fall <= jitter  # the sampled peaks differ, by less than sampling explains
    J = 100 + 100 * np.exp(-k * 0.2 / 2.0) * np.cos(2 * np.pi * k / 7.3) ** 2
    fall, jitter = _peak_fall(J)
    assert fall > 5 * jitter
    fall, jitter = _peak_fall(np.linspace(10.0, 1.0, 20))  # monotone: no peak, no jitter
    assert fall == pytest.approx(4.5 * 10 / 19 * 9 / 4.5, rel=1e-9) and jitter == 0.0
    assert np.isnan(_peak_fall(np.array([1.0]))[0])


@settings(settings.get_profile("ci"), max_examples=12)
@given(st.floats(3.0, 10.0), st.floats(0.0, 2 * np.pi), st.sampled_from(["square", "linear"]),
       st.floats(1.0, 4.0))
def test_an_undamped_cycle_is_always_cycling_and_a_decaying_one_never(period, phase, shape,
                                                                      slower):
    """one_leader, 60 steps, agent 1 e(k) off its slot, J a function of e(k): undamped, at
    any period (3-10 steps) and phase, J's cycle test fires and the claim is violated
    (cycling, or diverging when the window ends on a rising flank); decaying at 1-4 times
    the law's time constant, never cycling."""
    K = run("one_leader", *_LONG).n_steps
    J_of = {"square": lambda e: 100.0 + 100.0 * e**2, "linear": lambda e: 100.0 + 100.0 * e}
    e = _phased(K, period, phase)
    trace, s = _placed("one_leader", e, *_LONG, cost=J_of[shape](e[:K])[:, None])
    r = convergence(trace, s)
    assert r.extra["cycle"]["J_no_decrease"], r.extra["cycle"]
    assert r.verdict == "violated" and r.extra["outcome"] in ("cycling", "diverging"), r.note
    e = _phased(K, period, phase, decay=slower * law_time_constant(s, 1))
    trace, s = _placed("one_leader", e, *_LONG, cost=J_of[shape](e[:K])[:, None])
    r = convergence(trace, s)
    assert r.extra["outcome"] != "cycling" and r.verdict != "violated", r.note
