"""One way to call Clarabel for every problem module: status is data, never an exception."""

from __future__ import annotations

import time
import warnings

import cvxpy as cp

from gfc_verify.tolerances import SOLVER_SETTINGS

__all__ = ["SOLVED", "solve_status"]

#: Statuses whose primal point is used.
SOLVED = ("optimal", "optimal_inaccurate")


def solve_status(problem: cp.Problem, warm_start: bool = True) -> tuple[str, float]:
    """Solve with Clarabel and :data:`SOLVER_SETTINGS`; return (status, seconds).

    Solver errors become the status ``"solver_error"``.  CVXPY's "may be
    inaccurate" warning is silenced because the status
    ``"optimal_inaccurate"`` already records it and is reported.
    """
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            problem.solve(solver=cp.CLARABEL, warm_start=warm_start, **SOLVER_SETTINGS)
        status = str(problem.status)
    except cp.error.SolverError:
        status = "solver_error"
    return status, time.perf_counter() - start
