"""Variant terminal-lqr: Lambda(P, K) = 0, an invariant X_f inside the boxes, what now holds."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gfc_verify.certify import eta_function
from gfc_verify.claims import check_all
from gfc_verify.claims.accuracy import Laws
from gfc_verify.claims.terminal_invariance import (
    _CONE_SLOPE,
    _references,
    row_margins,
    terminal_invariance,
)
from gfc_verify.dmpc import make_law, simulate, step_candidate
from gfc_verify.laws.common import build_model
from gfc_verify.model import zoh_closed_form
from gfc_verify.problems.terminal_lqr import (
    AXIS_STATES,
    LqrTerminal,
    TerminalFollowerProblem,
    TerminalGroupFollowerProblem,
    TerminalLeaderProblem,
    design_terminal,
)
from gfc_verify.terminal import dare_terminal, lambda_matrix
from gfc_verify.variants import get_variant
from tests.helpers import scenario

G, H = zoh_closed_form(3.0, 0.2)
FAR = np.array([[-90.0, 30.0, -3.0, 0.0, 0.0, 0.0]])  # paper-4.1's largest initial error
DESIGN = design_terminal(G, H, 1.0, 0.1, [15.0] * 3, [15.0] * 3, FAR)


def _run(name: str, *overrides: str):
    sc = scenario(name, "controller.variant=terminal-lqr", *overrides)
    trace = simulate(sc)
    return sc, trace, {(r.scope, r.claim): r for r in check_all(trace, sc)}


@pytest.mark.parametrize("q", [1.0, 13.0])
def test_the_terminal_weight_makes_lambda_zero(q):
    """Lambda(P, K) = 0 for the leader's (q = alpha) and a follower's (alpha + kappa) weight."""
    P = DESIGN.weight(q, 0.1)
    lam = lambda_matrix(G, H, DESIGN.K, P, 1.0, 0.1, extra_diagonal=q - 1.0)
    assert np.abs(lam).max() <= 1e-9 * np.abs(P).max()
    assert np.linalg.eigvalsh(P)[0] > 0
    assert np.max(np.abs(np.linalg.eigvals(DESIGN.A_cl))) < 1  # K stabilises


def test_with_the_stage_weights_as_design_weights_P_is_the_dare_solution():
    d = design_terminal(G, H, 1.0, 0.1, [15.0] * 3, [15.0] * 3)  # nothing to contain
    assert d.rho_d == pytest.approx(0.1)
    dare = dare_terminal(G, H, 1.0, 0.1)
    np.testing.assert_allclose(d.weight(1.0, 0.1), dare.P, rtol=1e-8)
    np.testing.assert_allclose(d.K, dare.K, rtol=1e-8)


def test_the_set_contains_what_it_was_asked_to_with_a_gentler_gain():
    assert DESIGN.contained and DESIGN.status == "ok"
    assert DESIGN.levels(FAR).max() <= 0.9
    assert DESIGN.rho_d > 0.1  # the DARE gain's set (about 9 m) is too small


@settings(max_examples=60, deadline=None)
@given(theta=st.floats(0, 2 * np.pi), r=st.floats(0, 1), axis=st.integers(0, 2))
def test_x_f_is_invariant_and_inside_the_tightened_boxes(theta, r, axis):
    """Any point of an axis' ellipse stays in it under A_cl, with |v| and |K x| in the slacks."""
    L = np.linalg.cholesky(DESIGN.E[axis])
    x = r * L @ np.array([np.cos(theta), np.sin(theta)])
    dz = np.zeros(6)
    dz[list(AXIS_STATES[axis])] = x
    for _ in range(30):
        assert DESIGN.levels(dz)[axis] <= 1 + 1e-9
        assert abs(dz[3 + axis]) <= DESIGN.v_slack[axis] * (1 + 1e-9)
        assert abs(DESIGN.K[axis] @ dz) <= DESIGN.u_slack[axis] * (1 + 1e-9)
        dz = DESIGN.A_cl @ dz


def test_no_slack_makes_the_terminal_set_a_terminal_equality():
    d = design_terminal(G, H, 1.0, 0.1, [15.0, 15.0, 0.0], [15.0] * 3)
    assert d.status == "equality" and d.equality_axes == (False, False, True)


@pytest.mark.parametrize("cls", [TerminalLeaderProblem, TerminalFollowerProblem,
                                 TerminalGroupFollowerProblem])
def test_the_problems_are_dpp(cls):
    args = (G, H, 4, 1.0, 0.1, DESIGN.weight(1.0, 0.1), 0.5, [15.0] * 3, [15.0] * 3, 3, 0.2, 1)
    kwargs = {"design": DESIGN}
    if cls is not TerminalLeaderProblem:
        kwargs |= {"beta": 1.0, "gamma": 0.9, "n_formation": 1}
    if cls is not TerminalGroupFollowerProblem:
        kwargs["obstacle_radii"] = [1.0]
    p = cls(*args, **kwargs)
    assert p.problem.is_dcp(dpp=True)
    assert "(Xf)" in p.constraints


def test_the_certification_reads_the_same_eta_as_the_law():
    """LqrTerminal in the paper's closed form evaluates ||dz||^2_Lambda under the LQR law."""
    sc, trace, _ = _run("one_leader")
    laws = Laws(trace, sc)
    law = laws.law(1)
    assert isinstance(law.terminal, LqrTerminal)
    for k in (1, 5, 20):
        data = trace.problem_data(k, 1)
        eta = eta_function(law, data, laws.u_r_N(k, 1))(trace.plan(k, 1)[0])
        assert eta == pytest.approx(trace.eta[k, 0], rel=1e-9, abs=1e-9)


def test_the_candidate_appends_the_lqr_input():
    sc, trace, _ = _run("one_leader")
    laws = Laws(trace, sc)
    law = laws.law(1)
    k = 3
    data = trace.problem_data(k, 1)
    u, z = step_candidate(get_variant("terminal-lqr"), law, *trace.plan(k, 1), data,
                          laws.u_r_N(k, 1))
    dz_N = trace.plan(k, 1)[1][-1] - data.z_ref[-1]
    z_ref_next = G @ data.z_ref[-1] + H @ laws.u_r_N(k, 1)
    np.testing.assert_allclose(z[-1] - z_ref_next, law.design.A_cl @ dz_N, atol=1e-9)
    assert trace.z_assumed[k + 1, 0, : law.horizon + 1] == pytest.approx(z)
    with pytest.raises(TypeError):
        get_variant("terminal-lqr").candidate(law, *trace.plan(k, 1))


def test_eta_is_nonpositive_where_the_paper_fails_and_the_lyapunov_claims_hold():
    """tests/counterexamples/eta_nonpositive.toml violates (21); under the variant S1-S5 hold."""
    sc, trace, res = _run("two_leaders")
    for claim in ("eta_nonpositive", "lyapunov_bound", "lyapunov_decrease",
                  "terminal_invariance"):
        assert res[("leaders", claim)].verdict in ("holds", "within_precision"), claim
    assert (trace.p1_status[1:] == "lqr_closed_form").all()


def test_the_paper_counterexample_of_eta_holds_under_the_variant():
    from gfc_verify.scenario import load_scenario
    from tests.helpers import DATA

    sc = load_scenario(DATA.parent / "counterexamples" / "eta_nonpositive.toml",
                       overrides=("controller.variant=terminal-lqr",))
    trace = simulate(sc)
    res = {(r.scope, r.claim): r for r in check_all(trace, sc)}
    assert res[("leaders", "eta_nonpositive")].verdict in ("holds", "within_precision")
    assert res[("leaders", "terminal_invariance")].verdict in ("holds", "within_precision")


def test_terminal_invariance_fails_for_a_terminal_state_outside_x_f():
    sc, trace, _ = _run("one_leader")
    laws = Laws(trace, sc)
    bad = dataclasses.replace(trace, z_plan=trace.z_plan.copy())
    N = int(trace.horizon[0])
    bad.z_plan[5, 0, N, 0] += 10 * np.sqrt(laws.law(1).design.E[0][0, 0])
    r = terminal_invariance(bad, sc, [1], "leaders", Laws(bad, sc))
    assert r.verdict == "violated" and r.where["k"] == 5
    assert r.where["label"] in ("(Xf)", "(Xf+)", "(u)")


def test_terminal_invariance_fails_for_a_set_that_is_not_invariant():
    sc, trace, _ = _run("one_leader")
    laws = Laws(trace, sc)
    law = laws.law(1)
    # a set 10x thinner than designed: the recorded terminal states leave it
    law.design = dataclasses.replace(law.design, E_inv=law.design.E_inv * 100.0)
    r = terminal_invariance(trace, sc, [1], "leaders", laws)
    assert r.verdict == "violated"


def _moved(trace, dz_move):
    """The trace with agent 1's terminal planned states moved by ``dz_move`` (K, 6)."""
    N = int(trace.horizon[0])
    zp = trace.z_plan.copy()
    zp[:, 0, N] += dz_move
    return dataclasses.replace(trace, z_plan=zp)


@pytest.mark.parametrize("eps", [1e-3, 3e-2])
def test_the_terminal_row_bounds_cover_every_move_of_the_state_within_the_residual(eps):
    """The truth the bounds claim: a terminal state known to ``eps`` in every coordinate
    moves each row's margin by at most the row's bound.  Moves: 40 random vertices of
    the eps-box and, per row, the vertex against the row's finite-difference gradient
    (the first-order worst), at every k; and the pull-back ``dz / (1 + s)`` into X_f
    the solved cone's residual allows.  The raw residual (the old bound) is beaten."""
    sc = scenario("one_leader", "controller.variant=terminal-lqr", "simulation.steps=8")
    trace = simulate(sc)
    laws = Laws(trace, sc)
    K = trace.n_steps
    res = np.full(K, eps)
    base, bound = row_margins(trace, sc, 1, laws, res)
    rng = np.random.default_rng(0)
    moves = [eps * rng.choice([-1.0, 1.0], size=(K, 6)) for _ in range(40)]
    for label in base:
        grad = np.zeros((K, 6))
        for c in range(6):
            step = np.zeros((K, 6))
            step[:, c] = 1e-7
            grad[:, c] = (row_margins(_moved(trace, step), sc, 1, laws, res)[0][label]
                          - base[label]) / 1e-7
        moves.append(-eps * np.where(grad >= 0, 1.0, -1.0))
    worst_ratio = 0.0
    for move in moves:
        moved, _ = row_margins(_moved(trace, move), sc, 1, laws, res)
        for label in base:
            change = np.abs(moved[label] - base[label])
            assert np.all(change <= bound[label] * (1 + 1e-9) + 1e-12), (label, change, bound)
            worst_ratio = max(worst_ratio, float(np.max(change / eps)))
    N = int(trace.horizon[0])
    s = _CONE_SLOPE * eps
    z_r, _ = _references(trace, sc, 1, laws, N)
    dz = trace.z_plan[:, 0, N] - z_r
    pulled, _ = row_margins(_moved(trace, dz / (1 + s) - dz), sc, 1, laws, res)
    for label in base:
        change = np.abs(pulled[label] - base[label])
        assert np.all(change <= bound[label] + 1e-12), label
        worst_ratio = max(worst_ratio, float(np.max(change / eps)))
    assert worst_ratio > 1.0  # the raw residual is no bound on these margins


def test_the_variant_keeps_the_obstacle_rows_and_drops_the_vo_rows():
    sc = scenario("small_group", "controller.variant=terminal-lqr")
    law = make_law(sc, build_model(sc), 1)
    labels = set(law.problem.constraints)
    assert {"(22.g)", "(14.c)", "(14.c+)", "(Xf)"} <= labels
    assert not labels & {"(15.a)", "(15.b)", "(15.c)"}


def test_gfc_verify_run_takes_the_variant(tmp_path, capsys):
    from gfc_verify.cli import main

    assert main(["run", "paper-4.1", "--set", "controller.variant=terminal-lqr", "--steps", "3",
                 "--no-plots", "--quiet", "--no-refine", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "report.json").exists()
    assert main(["scenarios", "list"]) == 0
    assert "terminal-lqr" in capsys.readouterr().out
