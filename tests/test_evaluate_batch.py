"""``evaluate_batch`` (Problems 2, 4, 5) equals ``set_data`` then ``evaluate``, entry by entry.

The batched evaluation derives the keep-out rows of every step at once
(:meth:`~gfc_verify.problems.p2_leader.LeaderProblem._keep_out_values`
with leading batch axes) and never writes the Parameters.  It must give the
very floats of the per-step path (bitwise: ``recursive_feasibility``'s
"as solved" margins and the candidate costs are reported), and the CVXPY
model stays the source of truth: every entry is also compared with
:meth:`~gfc_verify.problems.p2_leader.LeaderProblem.evaluate_cvxpy` after
``set_data`` of that entry's data.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gfc_verify.claims.accuracy import Laws
from gfc_verify.dmpc import make_law, simulate, step_candidate
from gfc_verify.laws.common import build_model
from gfc_verify.problems.p2_leader import LeaderData, LeaderProblem
from gfc_verify.scenario import load_preset
from gfc_verify.variants import get_variant


def _entry(data, b: int):
    return type(data)(**{f.name: getattr(data, f.name)[b] for f in dataclasses.fields(data)})


def _assert_batch_equals_per_step(prob, data, u, z):
    """Bitwise equal to set_data + evaluate; close to the CVXPY expressions; Parameters kept."""
    before = {name: None if p.value is None else p.value.copy() for name, p in prob.par.items()}
    got = prob.evaluate_batch(data, u, z)
    assert got is not None
    cost, margins = got
    after = {name: p.value for name, p in prob.par.items()}
    for name, value in before.items():
        assert (value is None and after[name] is None) or np.array_equal(value, after[name]), name
    for b in range(len(u)):
        prob.set_data(_entry(data, b))
        ref_cost, ref = prob.evaluate(u[b], z[b])
        assert list(ref) == list(margins)
        assert cost[b] == ref_cost
        for label, m in ref.items():
            np.testing.assert_array_equal(margins[label][b], m, err_msg=f"{label}, entry {b}")
        cvx_cost, cvx = prob.evaluate_cvxpy(u[b], z[b])
        assert cost[b] == pytest.approx(cvx_cost, rel=1e-12, abs=1e-12)
        for label, m in cvx.items():
            np.testing.assert_allclose(margins[label][b], m, rtol=1e-11, atol=1e-11,
                                       err_msg=f"{label}, entry {b} against CVXPY")


@pytest.mark.parametrize("preset", ["paper-4.1-leader", "paper-4.2-member", "paper-4.2-group",
                                    "paper-4.1"])
def test_evaluate_batch_equals_per_step_on_the_shifted_candidates_of_presets(preset):
    scenario = load_preset(preset)
    model = build_model(scenario)
    variant = get_variant(scenario.controller.variant)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trace = simulate(scenario, steps=5)
    K = trace.n_steps
    laws = Laws(trace, scenario)  # u_r(k+N) as the checks pass it
    for i in trace.agent_ids.tolist():
        law = make_law(scenario, model, int(i))
        cands = [step_candidate(variant, law, *trace.plan(k, i), trace.problem_data(k, i),
                                laws.u_r_N(k, i)) for k in range(K - 1)]
        _assert_batch_equals_per_step(law.problem, trace.problem_data(slice(1, K), i),
                                      np.stack([c[0] for c in cands]),
                                      np.stack([c[1] for c in cands]))


def _problem(n_nb, n_obs, W, drop, rule, heights):
    G = np.eye(6)
    G[0:3, 3:6] = 0.1 * np.eye(3)
    H = np.vstack([0.005 * np.eye(3), 0.1 * np.eye(3)])
    return LeaderProblem(G, H, 4, 1.0, 0.5, np.eye(6), 0.5, [2.0] * 3, [1.0] * 3, W, 0.1,
                         n_nb, [0.7] * n_obs, drop=drop, normal_rule=rule,
                         obstacle_heights=[heights] * n_obs if heights else None)


_PROBLEMS: dict = {}


@settings(deadline=None, max_examples=25)
@given(
    n_nb=st.integers(0, 2), n_obs=st.integers(0, 2), W=st.integers(0, 2),
    drop=st.sampled_from([(), ("(22.f)",), ("(14.b)", "(15.b)")]),
    rule=st.sampled_from(["reference", "assumed"]),
    heights=st.sampled_from([None, (-0.3, 0.3)]),
    B=st.integers(1, 4), seed=st.integers(0, 2**32 - 1), spread=st.sampled_from([0.3, 1.0, 5.0]),
)
def test_evaluate_batch_equals_per_step_on_random_data(n_nb, n_obs, W, drop, rule, heights, B,
                                                       seed, spread):
    # small spreads put assumed points inside the keep-out regions (the tangent rule's other
    # branches); a height span puts points above and below the obstacles' segments
    key = (n_nb, n_obs, W, drop, rule, heights)
    if key not in _PROBLEMS:
        _PROBLEMS[key] = _problem(*key)
    prob = _PROBLEMS[key]
    rng = np.random.default_rng(seed)
    N = prob.N
    data = LeaderData(
        z0=spread * rng.standard_normal((B, 6)), z_ref=rng.standard_normal((B, N + 1, 6)),
        u_ref=rng.standard_normal((B, N, 3)), z_hat=spread * rng.standard_normal((B, N + 1, 6)),
        z_hat_nb=spread * rng.standard_normal((B, n_nb, N + 1, 6)),
        obs_centre=spread * rng.standard_normal((B, n_obs, N + 1, 2)),
        obs_velocity=rng.standard_normal((B, n_obs, 2)),
    )
    # plans off the dynamics, so the equality margins are nonzero too
    _assert_batch_equals_per_step(prob, data, rng.standard_normal((B, N, 3)),
                                  rng.standard_normal((B, N + 1, 6)))


def test_a_subclass_with_its_own_set_data_or_formulation_has_no_batch():
    import cvxpy as cp

    class OwnData(LeaderProblem):
        def set_data(self, data):
            super().set_data(data)

    class Tighter(LeaderProblem):
        def _constraints(self, slack):
            cons = super()._constraints(slack)
            cons["(22.d)"] = [cp.abs(self.u) <= 0.5 * np.tile(self.u_max, (self.N, 1))]
            return cons

    G = np.eye(6)
    H = np.vstack([0.005 * np.eye(3), 0.1 * np.eye(3)])
    data = LeaderData(np.zeros((1, 6)), np.zeros((1, 5, 6)), np.zeros((1, 4, 3)),
                      np.zeros((1, 5, 6)), np.zeros((1, 0, 5, 6)), np.zeros((1, 0, 5, 2)),
                      np.zeros((1, 0, 2)))
    for cls in (OwnData, Tighter):
        prob = cls(G, H, 4, 1.0, 0.5, np.eye(6), 0.5, [2.0] * 3, [1.0] * 3, 0, 0.1, 0, [])
        assert prob.evaluate_batch(data, np.zeros((1, 4, 3)), np.zeros((1, 5, 6))) is None
