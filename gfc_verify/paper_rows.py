"""Constraint rows on the paper's own (non-convex) inequalities: float margins and exact decisions.

The problems are solved with the reverse-convex rows (10), (13), (14.b)-(14.c),
(15.b)-(15.c) replaced by half-planes (:mod:`gfc_verify.problems.convexify`).
A half-plane's margin depends on its normal, which the tangent rule picks
from the assumed point and z(k): a candidate inside a keep-out region by the
solver's residual can meet a tangent seen from metres away and "violate" it
by metres.  The recursive-feasibility claim is about the paper's
constraints, so every row is decided here on the paper's inequality itself,
through the forms each family declares in :mod:`gfc_verify.families` (the
inequalities are listed there).

:func:`paper_margins` returns the float margins (and the convexified ones,
"as solved", a diagnostic).  :func:`exact_beyond` decides one row exactly
in rational arithmetic on the recorded floats: is the exact margin below
``-bound``?  A family without an exact model is in :data:`REFUSED` with the
reason (the certificate is refused, never silently skipped).  The tables
below are views of the registry.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from gfc_verify.families import FAMILIES

__all__ = [
    "EXACT_FAMILIES",
    "REFUSED",
    "ROW_UNITS",
    "NONCONVEX_FAMILIES",
    "row_unit",
    "RECOMPUTED",
    "paper_margins",
    "paper_rows_batch",
    "exact_beyond",
]

#: Families decided on a non-convex inequality here (their solved rows are half-planes).
NONCONVEX_FAMILIES = tuple(lbl for lbl, f in FAMILIES.items() if f.kind in ("keep-out", "VO"))

#: Families :func:`exact_beyond` decides exactly.
EXACT_FAMILIES = frozenset(lbl for lbl, f in FAMILIES.items() if f.exact is not None)

#: Families without an exact model, and why (their certificates are refused).
REFUSED: dict[str, str] = {lbl: f.refused for lbl, f in FAMILIES.items() if f.exact is None}

#: Unit of each family's margin: m/s for the velocity and input boxes, a level (1) for the
#: terminal set, m for positions; (30)-(32) bound a state norm (m and m/s together).
ROW_UNITS: dict[str, str] = {lbl: f.unit for lbl, f in FAMILIES.items()}


def row_unit(label: str) -> str:
    """Unit of ``label``'s margin (:data:`ROW_UNITS`; m for a family it does not know)."""
    return ROW_UNITS.get(label, "m")


#: Families whose paper rows :func:`paper_margins` recomputes from the data (the others
#: are the solved rows themselves).
RECOMPUTED = frozenset(lbl for lbl, f in FAMILIES.items() if f.recomputed)


def paper_rows_batch(problem, data, z: np.ndarray, labels) -> dict[str, np.ndarray]:
    """The recomputed paper rows of ``labels`` for a batch of plans, in one call per family.

    Parameters
    ----------
    problem : LeaderProblem or a subclass
        Only its constants are read (N, R, radii, ray times, the terminal
        design): no ``set_data`` is needed.
    data : LeaderData or FollowerData
        Each field with the same leading batch axes (e.g. the steps of one
        agent, ``trace.data`` sliced), then the per-step shape.
    z : ndarray (..., N+1, 6)
        The plans, one per batch entry.
    labels : iterable of str
        Families to evaluate; those not in :data:`RECOMPUTED` are skipped.

    Returns
    -------
    dict of str to ndarray (..., rows)
        Row margins on the paper's inequality (:mod:`gfc_verify.families`), each
        batch entry equal to :func:`paper_margins`'s ``paper[label]`` of
        that entry's plan and data.
    """
    return {label: FAMILIES[label].paper(problem, data, z) for label in labels
            if label in RECOMPUTED}


def paper_margins(problem, data, u: np.ndarray, z: np.ndarray):
    """Cost and per-family margins of ``(u, z)`` on the paper's inequalities, and as solved.

    Parameters
    ----------
    problem : LeaderProblem or a subclass (Problems 2, 4, 5 and the variants')
        With ``problem.set_data(data)`` called.
    data : LeaderData or FollowerData
        The step's data (the assumed plans, obstacles, references).
    u : ndarray (N, 3)
    z : ndarray (N+1, 6)
        The plan evaluated (for ``recursive_feasibility``, the shifted candidate).

    Returns
    -------
    cost : float
        J of the plan under the data.
    paper : dict of str to ndarray
        Per family, the row margins on the paper's inequality: the
        families of :data:`NONCONVEX_FAMILIES`, (22.e), (14.a), (15.a) and
        (Xf) recomputed from the data (:mod:`gfc_verify.families`), the others as
        solved (they are the paper's rows).  Positive: satisfied; rows in
        the solved family's order (one per neighbour/obstacle for (X15));
        units :func:`row_unit`.
    solved : dict of str to ndarray
        :meth:`~gfc_verify.problems.p2_leader.LeaderProblem.evaluate`'s
        margins, the convexified rows the solver received (a diagnostic).
    """
    cost, solved = problem.evaluate(u, z)
    return cost, {**solved, **paper_rows_batch(problem, data, z, solved)}, solved


def exact_beyond(problem, data, u: np.ndarray, z: np.ndarray, label: str, row: int,
                 bound: float) -> tuple[bool | None, str]:
    """Is the exact margin of row ``row`` of ``label`` at ``(u, z)`` below ``-bound``?

    Decided in rational arithmetic on the recorded floats (``problem``'s
    constants, ``data``, ``u``, ``z``) against the paper's inequality, by
    the family's exact form (:attr:`gfc_verify.families.Family.exact`).

    Parameters
    ----------
    problem, data, u, z
        As for :func:`paper_margins`.
    label : str
        The family.
    row : int
        The row, in the order of :func:`paper_margins`'s ``paper[label]``.
    bound : float
        The row's error bound (>= 0), e.g. ``max(tolerance, error bound)``
        of a claim's deciding row.

    Returns
    -------
    beyond : bool or None
        True if the exact margin is < -bound (violated beyond the bound),
        False if not, None for a family in :data:`REFUSED` or unknown here.
    how : str
        What was compared, or the reason for refusing.

    Raises
    ------
    ValueError
        If ``bound`` is negative.
    """
    b = Fraction(float(bound))
    if b < 0:
        raise ValueError(f"bound must be >= 0, got {bound}")
    fam = FAMILIES.get(label)
    if fam is None:
        return None, f"no exact model for {label}: a family this module does not know"
    return fam.decide(problem, data, u, z, row, b)
