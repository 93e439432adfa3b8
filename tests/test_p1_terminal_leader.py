"""Problem 1, eq. (21): DPP form, degeneracy, and infeasibility as data."""

from __future__ import annotations

import functools
from types import SimpleNamespace

import clarabel
import cvxpy as cp
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gfc_verify.model import discretise
from gfc_verify.problems import solver as solver_module
from gfc_verify.problems.p1_terminal_leader import (
    TerminalProblem,
    terminal_value_closed_form,
)
from gfc_verify.problems.solver import METHODS
from gfc_verify.terminal import lambda_matrix

TAU_V, TS, ALPHA, RHO = 3.0, 0.2, 1.0, 0.1
G, H = discretise(TAU_V, TS)
P_LEADER = np.diag([100.0] * 3 + [20.0] * 3)

entries = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
states = arrays(np.float64, 6, elements=entries)
inputs = arrays(np.float64, 3, elements=entries)


@functools.cache
def problem() -> TerminalProblem:
    return TerminalProblem(G, H, P_LEADER, ALPHA, RHO)


def cost_scale(dz: np.ndarray, w: np.ndarray) -> float:
    """Sum of the magnitudes of the terms in the closed form (cancellation-safe)."""
    z_next = G @ dz + H @ w
    return ALPHA * dz @ dz + RHO * w @ w + z_next @ P_LEADER @ z_next + dz @ P_LEADER @ dz


def test_is_dpp_and_labelled():
    tp = problem()
    assert tp.problem.is_dcp(dpp=True)
    assert set(tp.constraints) == {"(21.a)", "(21.b)"}


@settings(deadline=None, max_examples=30)
@given(dz=states, w=inputs)
def test_objective_equals_closed_form(dz, w):
    assume(np.linalg.norm(dz) > 1e-2)
    closed = terminal_value_closed_form(G, H, P_LEADER, ALPHA, RHO, dz, w)
    stage_cost_0 = closed + abs(closed) + 1.0  # large enough that (21.b) holds
    sol = problem().solve(dz, w, stage_cost_0)
    # The constant objective is the sum of terms up to ~1e4 that cancel, so
    # Clarabel occasionally stops at "almost solved"; the value must still match.
    assert sol.status in ("optimal", "optimal_inaccurate")
    scale = cost_scale(dz, w)
    assert abs(sol.objective - closed) <= 1e-6 * scale
    assert abs(sol.eta - sol.eta_closed_form) <= 1e-6 * scale
    assert sol.eta_closed_form == closed - stage_cost_0
    assert sol.K is not None
    np.testing.assert_allclose(sol.K @ dz, w, atol=1e-6 * (1 + np.abs(w).max()))


@settings(deadline=None, max_examples=30)
@given(dz=states, w=inputs, N=arrays(np.float64, (3, 6), elements=entries))
def test_objective_is_constant_on_the_feasible_set(dz, w, N):
    # Every K with K dz = w is w dz^T/|dz|^2 + N (I - dz dz^T/|dz|^2) for some N.
    n2 = dz @ dz
    assume(n2 > 1e-4)
    K = np.outer(w, dz) / n2 + N @ (np.eye(6) - np.outer(dz, dz) / n2)
    value = dz @ lambda_matrix(G, H, K, P_LEADER, ALPHA, RHO) @ dz
    closed = terminal_value_closed_form(G, H, P_LEADER, ALPHA, RHO, dz, w)
    assert abs(value - closed) <= 1e-9 * (cost_scale(dz, w) + np.abs(K).max() ** 2 * n2)


def test_eta_constraint_infeasible_is_reported():
    # dz = e_1 and w = 0: G e_1 = e_1, so the terminal value is alpha = 1 > L(k|k) = 0.
    dz = np.eye(6)[0]
    sol = problem().solve(dz, np.zeros(3), 0.0)
    assert sol.status == "infeasible"
    assert sol.K is None
    assert np.isnan(sol.objective) and np.isnan(sol.eta)
    assert sol.eta_closed_form == pytest.approx(ALPHA, rel=1e-12)


def test_eta_constraint_feasible_is_optimal():
    dz = np.eye(6)[0]
    sol = problem().solve(dz, np.zeros(3), 2.0)
    assert sol.status == "optimal"
    assert sol.eta <= 1e-8
    assert sol.eta == pytest.approx(ALPHA - 2.0, abs=1e-6)


def test_terminal_law_infeasible_at_zero_error():
    # K 0 = w has no solution for w != 0.
    assert problem().solve(np.zeros(6), np.ones(3), 10.0).status == "infeasible"


class _FailingClarabel:
    """Stand-in for ``clarabel.DefaultSolver``, the one call both solve methods make.

    ``mode="raise"``: the constructor raises CVXPY's SolverError; ``mode="status"``:
    ``solve()`` returns Clarabel's NumericalError status and no point.
    """

    mode = "raise"

    def __init__(self, *args, **kwargs):
        if self.mode == "raise":
            raise cp.error.SolverError("forced")

    def is_data_update_allowed(self):
        return False

    def solve(self):
        return SimpleNamespace(
            status="NumericalError", x=None, z=None, s=None,
            obj_val=float("nan"), solve_time=0.0, iterations=0,
        )


@pytest.mark.parametrize("mode", ["raise", "status"])
@pytest.mark.parametrize("method", METHODS)
def test_solver_error_is_reported_not_raised(monkeypatch, method, mode):
    tp = TerminalProblem(G, H, P_LEADER, ALPHA, RHO)
    monkeypatch.setattr(solver_module, "DEFAULT_METHOD", method)
    monkeypatch.setattr(_FailingClarabel, "mode", mode)
    # Both methods look up clarabel.DefaultSolver at call time (CVXPY's
    # Clarabel interface and gfc_verify.problems.compiled alike).
    monkeypatch.setattr(clarabel, "DefaultSolver", _FailingClarabel)
    sol = tp.solve(np.eye(6)[0], np.zeros(3), 2.0)
    assert sol.status == "solver_error"
    assert sol.K is None and np.isnan(sol.objective)
    assert sol.eta_closed_form == pytest.approx(ALPHA - 2.0, rel=1e-12)


def test_rejects_indefinite_P():
    with pytest.raises(ValueError):
        TerminalProblem(G, H, np.diag([1.0, 1.0, 1.0, 1.0, 1.0, -1.0]), ALPHA, RHO)
