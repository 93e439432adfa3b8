"""One way to call the solver for every problem module: status is data, never an exception.

The methods are declared once, as solver classes, in
:mod:`gfc_verify.solve_methods` (``"compiled"``, ``"condensed"``,
``"condensed-qoco"``, ``"dpp"``); all solve the same CVXPY model with the
same :data:`~gfc_verify.tolerances.SOLVER_SETTINGS`.
``tests/test_compiled.py`` shows ``"compiled"`` equal to ``"dpp"``;
``tests/test_condensed.py`` the condensed methods equal to ``"dpp"`` to the
solver's tolerance, per solve.  :data:`DEFAULT_METHOD` is ``"compiled"``:
the same iterates as CVXPY's own solve.  The condensed methods are faster
per solve (``gfc-verify bench``), but a closed loop amplifies their 1e-8
differences into a different run, so a scenario opts into them with
``controller.solve_method`` (recorded in its file, hence reproduced by
every replay).

Every method reports a ``cvxpy.error.SolverError`` and Clarabel's failure
statuses as ``"solver_error"`` (tests/test_p1_terminal_leader.py forces both
through ``clarabel.DefaultSolver``, the call the methods share).
"""

from __future__ import annotations

import sys
import time
from typing import TYPE_CHECKING

from gfc_verify.solve_method_names import DEFAULT_METHOD, NAMES
from gfc_verify.solve_methods import get_method

if TYPE_CHECKING:
    import cvxpy as cp

__all__ = ["SOLVED", "METHODS", "DEFAULT_METHOD", "solve_status"]

#: Statuses whose primal point is used.
SOLVED = ("optimal", "optimal_inaccurate")

#: The solve methods of :func:`solve_status` (the registry's names).
METHODS = NAMES


def solve_status(
    problem: cp.Problem, warm_start: bool = True, method: str | None = None
) -> tuple[str, float]:
    """Solve with Clarabel and :data:`SOLVER_SETTINGS`; return (status, seconds).

    Parameters
    ----------
    problem : cvxpy.Problem
    warm_start : bool, optional
        Reuse the Clarabel solver of the previous solve through its data
        update; False builds a fresh solver.
    method : str, optional
        A name of :data:`~gfc_verify.solve_methods.METHODS`;
        :data:`DEFAULT_METHOD` when None.

    Returns
    -------
    status : str
        CVXPY's status string; solver errors become ``"solver_error"``.
    seconds : float
        Wall time of the solve.

    Raises
    ------
    ValueError
        For an unknown method, or one whose solver is not installed.
    """
    solver = get_method(DEFAULT_METHOD if method is None else method)
    start = time.perf_counter()
    try:
        status = solver.solve(problem, warm_start)
    except Exception as exc:
        # only CVXPY raises a SolverError, so one can be raised only once it is imported
        cvxpy = sys.modules.get("cvxpy")
        if cvxpy is None or not isinstance(exc, cvxpy.error.SolverError):
            raise
        status = "solver_error"
    return status, time.perf_counter() - start
