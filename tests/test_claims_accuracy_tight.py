"""The cost error bound of :func:`gfc_verify.claims.accuracy.cost_bounds` against the truth.

J is what the production solve returns (the compiled Clarabel path at
``SOLVER_SETTINGS``, the number a trace records) and its bound the solve's
``s'z + |z'r|`` plus float rounding.  The truth J* is a fresh CVXPY solve of
the same model (CVXPY's own canonicalisation, nothing of the compiled map but
the model) at gap and feasibility 1e-12, or 1e-10 where Clarabel cannot reach
1e-12; an instance neither reaches is no truth and is skipped.  The property
is |J - J*| <= bound + the truth's own stopping tolerance, on random instances
of Problems 2, 4 and 5 (random data, one instance per example: 15 derandomised
examples per problem in the ``ci`` profile, 200 in the slow thorough tests) and
on every solve of short runs of every law, terminal-lqr's problems included.
It can fail: with Clarabel's reported gap as the bound (the old one) it does.
Measured ratios |J - J*| / bound: ``proofs/certification.md``, "The cost bound
against tight re-solves".
"""

from __future__ import annotations

import dataclasses
import functools
import warnings

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import assume, given, settings

from gfc_verify.claims.accuracy import Laws, cost_bounds, rounding, solve_gaps
from gfc_verify.claims.premises import solved
from gfc_verify.problems.solver import SOLVED
from gfc_verify.tolerances import TIGHT_SOLVER_SETTINGS
from tests.helpers import run, scenario
from tests.test_certify import (
    N,
    follower_data,
    follower_problem,
    group_problem,
    leader_data,
    leader_problem,
)

#: The truth's settings, tightest first.
TRUTH_SETTINGS = (
    {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12, "tol_ktratio": 1e-10,
     "max_iter": 2000},
    TIGHT_SOLVER_SETTINGS,
)


def truth(problem) -> tuple[float, float] | None:
    """(J*, its own tolerance) of a fresh CVXPY solve of ``problem`` (data set); None if none
    reaches "optimal" (an inaccurate solve is no truth)."""
    for s in TRUTH_SETTINGS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                problem.problem.solve(solver=cp.CLARABEL, warm_start=False, **s)
            except cp.error.SolverError:
                continue
        if str(problem.problem.status) == "optimal":
            J = float(problem.problem.value)
            return J, float(s["tol_gap_abs"]) + float(s["tol_gap_rel"]) * abs(J)
    return None


def _excess(problem, data) -> float:
    """|J - J*| / (bound + own) of the production solve of ``data``; skipped without a truth."""
    problem.set_data(data)
    sol = problem.solve()
    assume(sol.status in SOLVED)
    J, bound = sol.cost, sol.cost_error + float(rounding(sol.cost))
    t = truth(problem)
    assume(t is not None)
    J_star, own = t
    return abs(J - J_star) / (bound + own)


def _no_obstacles(data):
    return dataclasses.replace(data, obs_centre=np.zeros((0, N + 1, 2)),
                               obs_velocity=np.zeros((0, 2)))


@given(leader_data())
def test_the_cost_bound_contains_the_tight_optimum_problem_2(data):
    assert _excess(leader_problem(), data) <= 1.0


@given(follower_data())
def test_the_cost_bound_contains_the_tight_optimum_problem_4(data):
    assert _excess(follower_problem(), data) <= 1.0


@given(follower_data())
def test_the_cost_bound_contains_the_tight_optimum_problem_5(data):
    assert _excess(group_problem(), _no_obstacles(data)) <= 1.0


@pytest.mark.slow
@settings(max_examples=200)
@given(leader_data())
def test_the_cost_bound_contains_the_tight_optimum_thorough_problem_2(data):
    assert _excess(leader_problem(), data) <= 1.0


@pytest.mark.slow
@settings(max_examples=200)
@given(follower_data())
def test_the_cost_bound_contains_the_tight_optimum_thorough_problem_4(data):
    assert _excess(follower_problem(), data) <= 1.0


@pytest.mark.slow
@settings(max_examples=200)
@given(follower_data())
def test_the_cost_bound_contains_the_tight_optimum_thorough_problem_5(data):
    assert _excess(group_problem(), _no_obstacles(data)) <= 1.0


# ------------------------------------------------------------ every solve of short runs

@functools.cache
def _truths(name: str, overrides: tuple[str, ...]) -> tuple[tuple[int, int, float, float], ...]:
    """(k, column, J*, own) on up to 16 solved agent-steps of the run, spread evenly."""
    trace, sc = run(name, *overrides), scenario(name, *overrides)
    laws = Laws(trace, sc)
    steps = np.argwhere(solved(trace))
    out = []
    for k, a in steps[:: max(1, len(steps) // 16)]:
        i = int(trace.agent_ids[a])
        problem = laws.law(i).problem
        problem.set_data(trace.problem_data(int(k), i))
        t = truth(problem)
        if t is not None:
            out.append((int(k), int(a), *t))
    return tuple(out)


def _ratios(name, overrides, bounds) -> list[float]:
    """|J recorded - J*| / (bound + own) on the run's solves with a truth."""
    trace = run(name, *overrides)
    return [abs(J_star - trace.cost[k, a]) / (bounds[k, a] + own)
            for k, a, J_star, own in _truths(name, overrides)]


RUNS = [
    ("two_leaders", ()),  # Problem 2
    ("small_group", ()),  # Problems 2 and 4
    ("small_group", ('controller.strategy="group"',)),  # Problems 2 and 5
    ("small_group", ('controller.variant="terminal-lqr"',)),  # terminal-lqr's
    ("small_group", ('controller.variant="terminal-lqr"', 'controller.strategy="group"')),
]


@pytest.mark.parametrize(("name", "overrides"), RUNS)
def test_every_recorded_cost_is_within_its_bound_of_the_tight_optimum(name, overrides):
    ratios = _ratios(name, overrides, cost_bounds(run(name, *overrides)))
    assert len(ratios) >= 8
    assert max(ratios) <= 1.0, max(ratios)


def test_the_containment_fails_with_the_reported_gap_as_the_bound():
    """The property can fail: Clarabel's gap |g_p - g_d| misses J* where z'r matters."""
    ratios = _ratios("two_leaders", (), solve_gaps(run("two_leaders")))
    assert sum(r > 1.0 for r in ratios) >= 2
