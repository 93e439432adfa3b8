"""Solve methods, declared once: a small registry of solver classes.

After CVXPY's own ``ConicSolver`` classes: each method is a class with a
name, what it needs and how it solves a problem module's ``cvxpy.Problem``
with :func:`~gfc_verify.tolerances.active_settings`.  The scenario schema
(``controller.solve_method``), :func:`gfc_verify.problems.solver.solve_status`,
the compiled path (:meth:`gfc_verify.problems.compiled.CompiledProblem.solve`)
and ``gfc-verify bench`` read the registry; none keeps its own list.

``"compiled"``
    Clarabel on CVXPY's conic data through the structure's compiled map
    (:mod:`gfc_verify.problems.compiled`): the same iterates as ``"dpp"``.
``"condensed"``
    Clarabel on the condensed form (:mod:`gfc_verify.problems.condensed`).
``"condensed-qoco"``
    QOCO on the condensed form, Clarabel re-solving where QOCO returns no
    accurate solution or one that misses Clarabel's stopping rule.
``"dpp"``
    ``problem.solve(solver=CLARABEL)``: CVXPY's own DPP path.

Why ``"compiled"`` stays the default: measured as ensembles (3 replicas,
60 steps, one BLAS thread, every claim refined) on each paper preset, the
condensed QOCO path changes robust verdicts and adds failed solves the
compiled path does not have, so by the rule that a default must do neither
it is not the default.  ``paper-4.2-member``: failed solves per replica
41/41/41 against 13/11/0; group 3's ``collision_safety``, ``obstacle_safety``
and ``intersample_collision_safety`` robust "violated 3" against robust
"holds 3"; group 1's ``recursive_feasibility`` robust "holds 3" against
robust "violated 3".  ``paper-4.2-group``: 16/16/16 failed solves against
none, group 1's ``recursive_feasibility`` robust "violated 3" against
robust "within_precision 3".  ``paper-4.1``: ``eta_nonpositive`` (leaders)
fragile "holds 2 / violated 1" against robust "violated 3".  CPU per
ensemble: 0.80x on ``paper-4.1-leader``, 0.85x on ``paper-4.2-group``, but
1.07-1.27x on the other three (failed solves re-solved by Clarabel).

This module imports neither CVXPY nor a solver; a method imports what it
solves with when it solves.  The names are :mod:`gfc_verify.solve_method_names`'
(a leaf the schema reads while a scenario loads).
"""

from __future__ import annotations

import warnings
from abc import ABC, abstractmethod
from importlib.util import find_spec
from typing import ClassVar

from gfc_verify.solve_method_names import DEFAULT_METHOD, NAMES, SolveMethodName

__all__ = ["SolveMethodName", "SolveMethod", "Compiled", "Condensed", "CondensedQoco", "Dpp",
           "METHODS", "NAMES", "DEFAULT_METHOD", "get_method"]

class SolveMethod(ABC):
    """One way of solving a problem module's model.

    Attributes
    ----------
    name : str
        The name a scenario file gives (``controller.solve_method``).
    condensed : bool
        Whether it solves the condensed form (states eliminated).
    qoco : bool
        Whether QOCO solves first (an optional solver: see :meth:`available`).
    """

    name: ClassVar[str]
    condensed: ClassVar[bool] = False
    qoco: ClassVar[bool] = False

    def available(self) -> bool:
        """Whether the solvers this method calls are installed."""
        return not self.qoco or find_spec("qoco") is not None

    @abstractmethod
    def solve(self, problem, warm_start: bool) -> str:
        """Solve ``problem`` (a ``cvxpy.Problem`` with its parameters set); CVXPY's status.

        Raises ``cvxpy.error.SolverError`` as ``problem.solve`` does
        (:func:`~gfc_verify.problems.solver.solve_status` turns it into the
        status ``"solver_error"``).
        """


class _OnTheMap(SolveMethod):
    """A method solving on the structure's compiled conic map."""

    def solve(self, problem, warm_start: bool) -> str:
        from gfc_verify.problems.compile_cache import compiled

        return compiled(problem).solve(warm_start=warm_start, method=self)


class Compiled(_OnTheMap):
    """Clarabel on CVXPY's conic data, applied in numpy (the default)."""

    name = "compiled"


class Condensed(_OnTheMap):
    """Clarabel on the condensed conic data."""

    name = "condensed"
    condensed = True


class CondensedQoco(_OnTheMap):
    """QOCO on the condensed data, Clarabel behind it."""

    name = "condensed-qoco"
    condensed = True
    qoco = True


class Dpp(SolveMethod):
    """CVXPY's ``problem.solve`` on its cached DPP compilation."""

    name = "dpp"

    def solve(self, problem, warm_start: bool) -> str:
        import cvxpy as cp

        from gfc_verify.tolerances import active_settings
        from gfc_verify.warning_filters import ignore_solver_chatter

        with warnings.catch_warnings():
            # the status "optimal_inaccurate" records what CVXPY's warnings say
            ignore_solver_chatter()
            problem.solve(solver=cp.CLARABEL, warm_start=warm_start, **active_settings())
        return str(problem.status)


#: Every solve method, by name, in the order the schema lists them
#: (:data:`gfc_verify.solve_method_names.NAMES`, re-exported here with
#: ``SolveMethodName`` and ``DEFAULT_METHOD``).
METHODS: dict[str, SolveMethod] = {m.name: m for m in (Compiled(), Condensed(),
                                                        CondensedQoco(), Dpp())}

if tuple(METHODS) != NAMES:
    raise RuntimeError(f"the solve methods {tuple(METHODS)} and their names {NAMES} "
                       "(gfc_verify/solve_method_names.py) disagree")


def get_method(name: str) -> SolveMethod:
    """The registered method ``name``.

    Raises
    ------
    ValueError
        For an unknown name (the message lists the known ones), or a method
        whose solver is not installed.
    """
    method = METHODS.get(name)
    if method is None:
        raise ValueError(f"solve method must be one of {NAMES}, got {name!r}")
    if not method.available():
        raise ValueError(f"solve method {name!r} needs QOCO: pip install qoco")
    return method
