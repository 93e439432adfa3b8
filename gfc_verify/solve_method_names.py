"""The names of the solve methods (``controller.solve_method``), a leaf module.

The scenario schema validates a name while a scenario loads; the methods
themselves (:mod:`gfc_verify.solve_methods`) import the problems when they
solve.  Holding the names here, importing nothing of the package, keeps the
scenario package's imports clear of the solvers' run-time ones;
:mod:`gfc_verify.solve_methods` checks on import that its registry names
exactly these, in this order.
"""

from __future__ import annotations

from typing import Literal, get_args

__all__ = ["DEFAULT_METHOD", "NAMES", "SolveMethodName"]

#: The solve methods' names, in the order the schema lists them.
SolveMethodName = Literal["compiled", "condensed", "condensed-qoco", "dpp"]

#: The method names (``controller.solve_method``'s allowed values).
NAMES: tuple[SolveMethodName, ...] = get_args(SolveMethodName)

#: The method used when none is given.
DEFAULT_METHOD: SolveMethodName = "compiled"
