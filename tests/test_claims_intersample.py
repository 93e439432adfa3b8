"""Safety between samples: the claims on crafted crossings and on the laws' own runs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg

from gfc_verify.claims import check_all
from gfc_verify.claims.intersample import (
    closed_form_residual,
    intersample_collision_safety,
    intersample_obstacle_safety,
)
from gfc_verify.claims.theorem1 import collision_safety, obstacle_safety
from gfc_verify.dmpc import simulate
from gfc_verify.model import continuous_matrices
from gfc_verify.scenario import load_preset
from tests.helpers import run, scenario


def _claims(name: str, *overrides: str) -> dict[tuple[str, str], object]:
    results = check_all(run(name, *overrides), scenario(name, *overrides), refine=True)
    return {(r.scope, r.claim): r for r in results}


def test_a_fast_crossing_at_a_large_Ts_is_unsafe_between_samples_while_the_samples_hold():
    # Ts = 0.8 s at 15 m/s: both samples 3 m clear of R + r_s, the path 1 m inside
    claims = _claims("fast_crossing")
    sampled = claims[("leaders", "obstacle_safety")]
    between = claims[("leaders", "intersample_obstacle_safety")]
    assert sampled.verdict == "holds" and sampled.worst_margin > 2.9
    assert between.verdict == "violated"
    assert abs(between.worst_margin - (-1.0)) < 1e-5
    assert abs(between.where["s"] - 0.4) < 1e-5 and between.where["obstacle"] == "o1"
    assert between.certified is True and "exact" in between.certified_by


def test_the_same_crossing_clear_of_a_smaller_obstacle_holds_between_samples():
    # radius 1.5: R + r_s = 2 m, the path passes 2.5 m from the axis
    between = _claims("fast_crossing", "obstacles[0].radius=1.5")[
        ("leaders", "intersample_obstacle_safety")]
    assert between.verdict == "holds"
    # holds means the certified lower bound clears the threshold
    assert between.worst_margin - between.error_bound >= 0
    assert between.extra["certified_lower_min"] >= 0
    assert abs(between.worst_margin - 0.5) < 1e-9


def test_two_uavs_passing_through_each_other_between_samples_collide():
    claims = _claims("fast_crossing_pair")
    assert claims[("leaders", "collision_safety")].verdict == "holds"
    between = claims[("leaders", "intersample_collision_safety")]
    assert between.verdict == "violated" and between.certified is True
    assert abs(between.worst_margin - (0.6 - 1.0)) < 1e-5
    assert {between.where["agent"], between.where["other"]} == {1, 2}


def test_the_intersample_margin_is_never_above_the_sampled_one():
    # the interval [k Ts, (k+1) Ts] contains both samples: its minimum is at most theirs
    trace, sc = run("small_group"), scenario("small_group")
    ids = trace.agent_ids
    sampled = collision_safety(trace, sc.controller.R, agent_ids=ids, scope="s", against=ids)
    between = intersample_collision_safety(trace, sc, agent_ids=ids, scope="s", against=ids)
    assert between.n_checked > 0
    assert between.worst_margin <= sampled.worst_margin + 1e-12
    obs_s = obstacle_safety(trace, sc, agent_ids=ids, scope="s")
    obs_b = intersample_obstacle_safety(trace, sc, agent_ids=ids, scope="s")
    assert obs_b.worst_margin <= obs_s.worst_margin + 1e-12


def test_every_follower_scope_reports_both_intersample_claims():
    results = check_all(run("small_group"), scenario("small_group"))
    scopes = {r.scope for r in results if r.claim.startswith("intersample_")}
    assert scopes == {r.scope for r in results if r.claim == "collision_safety"}
    for r in results:
        if r.claim.startswith("intersample_") and r.verdict != "not_checked":
            assert np.isfinite(r.error_bound) and r.premise


def test_a_trace_whose_inputs_do_not_explain_its_states_is_flagged():
    trace, sc = run("fast_crossing"), scenario("fast_crossing")
    assert closed_form_residual(trace, sc) < 1e-9
    bent = dataclasses.replace(trace, u=trace.u + 1.0)
    assert closed_form_residual(bent, sc) > 0.1
    r = intersample_obstacle_safety(bent, sc)
    assert "do not reproduce the recorded states" in r.note


def test_the_leader_laws_active_obstacle_row_is_cut_between_samples():
    # paper-4.1-leader: (13) active at the samples (obstacle_safety within precision),
    # while UAV 4's flown path passes 0.079 m inside the moving o2's keep-out region
    sc = load_preset("paper-4.1-leader")
    trace = simulate(sc, steps=16)
    claims = {r.claim: r for r in check_all(trace, sc, refine=True)}
    assert claims["obstacle_safety"].verdict != "violated"
    r = claims["intersample_obstacle_safety"]
    assert r.verdict == "violated" and r.certified is True
    assert r.where["agent"] == 4 and r.where["obstacle"] == "o2" and r.where["k"] == 14
    assert r.extra["violations_after_fallback"] == 0
    # independent truth: the matrix exponential of (2) from the recorded sample
    k, s, a = r.where["k"], r.where["s"], trace.index(4)
    A, B = continuous_matrices(sc.model.tau_v)
    M = scipy.linalg.expm(np.block([[A, B], [np.zeros((3, 9))]]) * s)
    p = (M[:6, :6] @ trace.z[k, a] + M[:6, 6:] @ trace.u[k, a])[0:3]
    o2 = next(o for o in sc.obstacles if o.name == "o2")
    d = np.linalg.norm(p[0:2] - o2.centre(trace.t[k] + s))
    assert d - (sc.controller.R + o2.radius) == pytest.approx(r.worst_margin, abs=1e-9)
    assert r.worst_margin < -0.07
