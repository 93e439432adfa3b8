"""Verdict types shared by every theorem's checkers.

A claim is checked on many rows (steps, agents, constraint rows).  Each row
has a signed margin ``m`` (positive: the claim holds with that much room), a
tolerance ``tol`` from :mod:`gfc_verify.tolerances` and an error bound ``e``
derived from the solves the margin depends on
(:mod:`gfc_verify.claims.accuracy`); the tolerance is the bound's floor, and
below ``tol`` reads ``max(tol, e)``.  A row is *evaluated*
only where the claim's premise holds (:mod:`gfc_verify.claims.premises`):
rows where it does not are counted in ``n_premise_unmet`` and never decide
the verdict.  Over the evaluated rows the verdict is

* ``"holds"`` if every row has ``m >= tol``;
* ``"within_precision"`` if some row has ``|m| < tol`` and none ``m < -tol``:
  the numbers cannot tell, so this is never reported as a clean pass;
* ``"violated"`` if some row has ``m < -tol``;
* ``"not_checked"`` if no row could be evaluated: there was none (a single
  leader has no collision pairs), the premise held on none, or no row had a
  finite tolerance.  ``reason`` says which; such a claim is never "holds".
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Literal, get_args

import numpy as np

__all__ = [
    "VERDICTS", "ClaimResult", "Verdict", "classify", "deciding_bound", "effective_bound",
    "summarise", "summarise_identity",
]

#: A claim's verdict (module docstring); the report and every result use this set.
Verdict = Literal["holds", "within_precision", "violated", "not_checked"]

VERDICTS: tuple[Verdict, ...] = get_args(Verdict)


@dataclass(frozen=True, kw_only=True)
class ClaimResult:
    """Outcome of one claim over a run.

    Attributes
    ----------
    claim : str          claim name, e.g. ``"eta_nonpositive"``
    scope : str          ``"leaders"`` or ``"group m"``
    holds : bool         False only when the verdict is ``"violated"`` (checked)
    verdict : Verdict    one of :data:`VERDICTS` (checked at construction)
    worst_margin : float margin at the deciding row (nan if none): the smallest
                         margin, except for a violated claim, where it is the
                         margin of the row furthest beyond its own bound
                         (smallest ``m + max(tol, e)`` among violated rows); a
                         smaller margin inside its own bound is then reported in
                         ``extra["smallest_margin"]`` and ``"smallest_margin_where"``
    where : dict         where the deciding row is: k, agent, label, ...
    violations : int     evaluated rows with margin < -tol
    tolerance : float    tolerance at the deciding row
    n_checked : int      rows evaluated (premise held, finite tolerance)
    within_precision : int  evaluated rows with |margin| < tol
    note : str           what was checked and what was excluded
    extra : dict         claim-specific details
    premise : str        the hypothesis a row needs to be evaluated
    n_premise_unmet : int  rows where the premise failed (never violations)
    reason : str         why the verdict is ``"not_checked"`` (empty otherwise)
    error_bound : float  bound on |margin - exact margin| at the deciding row, the
                         tolerance as its floor (nan when not checked)
    certified : bool or None  for a violated claim: whether the deciding row's
                         violation was certified (exact arithmetic or a rigorous
                         bracket); None when not attempted or not possible
    certified_by : str   what certified it, or why it could not be
    """

    claim: str
    scope: str
    holds: bool
    verdict: Verdict
    worst_margin: float
    where: dict
    violations: int
    tolerance: float
    n_checked: int
    within_precision: int = 0
    note: str = ""
    extra: dict = field(default_factory=dict)
    premise: str = ""
    n_premise_unmet: int = 0
    reason: str = ""
    error_bound: float = float("nan")
    certified: bool | None = None
    certified_by: str = ""

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"{self.scope} {self.claim}: verdict {self.verdict!r} is not one "
                             f"of {', '.join(VERDICTS)}")
        if self.holds != (self.verdict != "violated"):
            raise ValueError(f"{self.scope} {self.claim}: holds={self.holds} contradicts "
                             f"verdict {self.verdict!r}")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["worst_margin"] = None if not np.isfinite(self.worst_margin) else self.worst_margin
        d["error_bound"] = None if not np.isfinite(self.error_bound) else self.error_bound
        return d


def classify(margin: float, tol: float) -> Verdict:
    """Verdict of a single margin against its tolerance."""
    if margin >= tol:
        return "holds"
    if margin >= -tol:
        return "within_precision"
    return "violated"


def deciding_bound(result: ClaimResult) -> float:
    """The bound a certificate of ``result``'s deciding row must beat: its error bound.

    The error bound has the tolerance as its floor (the tolerance where the
    bound is NaN); a violation certified only against the tolerance, or only
    below 0, could be the solve's own error.
    """
    b = result.error_bound if math.isfinite(result.error_bound) else result.tolerance
    return float(max(b, 0.0))


def effective_bound(tol, error_bound, shape) -> np.ndarray:
    """Per-row ``max(tol, error_bound)`` (flat); a NaN bound falls back to ``tol``."""
    tol_arr = np.broadcast_to(np.asarray(tol, dtype=float), shape).reshape(-1)
    if error_bound is None:
        return tol_arr
    e = np.broadcast_to(np.asarray(error_bound, dtype=float), shape).reshape(-1)
    return np.where(np.isfinite(tol_arr), np.fmax(tol_arr, e), tol_arr)


def _selection(shape, tol, premise, empty_reason="no rows to check"):
    """Flat indices of the rows to evaluate, the unmet-premise count and the reason if none."""
    size = int(np.prod(shape, dtype=int))
    tol_arr = np.broadcast_to(np.asarray(tol, dtype=float), shape).reshape(-1)
    ok = (np.ones(size, dtype=bool) if premise is None
          else np.broadcast_to(np.asarray(premise, dtype=bool), shape).reshape(-1).copy())
    unmet = int(size - ok.sum())
    finite_tol = np.isfinite(tol_arr)
    nonfinite = int(np.sum(ok & ~finite_tol))
    ok &= finite_tol
    reason = ""
    if not ok.any():
        if size == 0:
            reason = empty_reason
        elif unmet == size:
            reason = f"the premise holds on none of the {size} rows"
        else:
            reason = f"no row has a finite tolerance ({nonfinite} rows with a non-finite one)"
    return np.flatnonzero(ok), tol_arr, unmet, nonfinite, reason


def _not_checked(claim, scope, tol_arr, note, extra, premise, unmet, reason) -> ClaimResult:
    finite = tol_arr[np.isfinite(tol_arr)]
    return ClaimResult(claim=claim, scope=scope, holds=True, verdict="not_checked",
                       worst_margin=float("nan"), where={}, violations=0,
                       tolerance=float(np.max(finite, initial=0.0)), n_checked=0,
                       within_precision=0, note=note, extra=extra or {}, premise=premise,
                       n_premise_unmet=unmet, reason=reason)


def _prepare(claim, scope, shape, tol, premise, empty_reason, note, extra, premise_text):
    """The rows to evaluate and the extra dict, or the ``not_checked`` result if none."""
    rows, tol_arr, unmet, nonfinite, reason = _selection(shape, tol, premise, empty_reason)
    extra = dict(extra or {})
    if nonfinite:
        extra["n_nonfinite_tolerance"] = nonfinite
    empty = (None if rows.size else
             _not_checked(claim, scope, tol_arr, note, extra, premise_text, unmet, reason))
    return rows, tol_arr, unmet, extra, empty


def _startup_extra(extra: dict | None, startup, shape) -> dict | None:
    """``extra`` with the start-up row count (``"startup"``) when there are any."""
    if startup is None or not np.any(startup):
        return extra
    count = int(np.count_nonzero(np.broadcast_to(np.asarray(startup, dtype=bool), shape)))
    return {**(extra or {}), "startup": count}


def _locate(where, row: int) -> dict:
    return where(row) if callable(where) else (where[row] if where else {})


def summarise(
    claim: str,
    scope: str,
    margins: np.ndarray,
    tol: np.ndarray | float,
    where: list[dict] | None = None,
    note: str = "",
    extra: dict | None = None,
    premise: np.ndarray | None = None,
    premise_text: str = "",
    empty_reason: str = "no rows to check",
    error_bound: np.ndarray | float | None = None,
    startup: np.ndarray | None = None,
) -> ClaimResult:
    """Fold per-row margins into a :class:`ClaimResult`.

    Parameters
    ----------
    margins : ndarray
        One margin per row (any shape); NaN means the quantity is undefined
        on a row whose premise holds, and counts as a violation.
    tol : float or ndarray broadcastable to ``margins``
        Rows with a non-finite tolerance cannot be judged and are left out
        (counted in ``extra["n_nonfinite_tolerance"]``).
    where : list of dict or callable, optional
        ``where[r]`` describes flat row ``r`` of ``margins``; a callable
        taking the flat row index is cheap for large grids.
    premise : bool ndarray broadcastable to ``margins``, optional
        Rows where the claim's hypothesis holds; the others are counted in
        ``n_premise_unmet`` and never evaluated.  Default: every row.
    premise_text : str
        The hypothesis, in words.
    empty_reason : str
        The ``reason`` of a claim with no rows at all (e.g. "no pairs").
    error_bound : float or ndarray broadcastable to ``margins``, optional
        Per-row bound on the margin's error, derived from the solves it
        depends on (:mod:`gfc_verify.claims.accuracy`).  A row is violated
        only when ``m < -max(tol, e)``, holds only when ``m >= max(tol, e)``;
        default: the tolerance alone (``e = tol``).
    startup : bool ndarray broadcastable to ``margins``, optional
        Rows outside the premise only because they fall in a group-level
        follower's start-up window k < N_f (:func:`gfc_verify.claims.premises.startup`);
        counted in ``n_premise_unmet`` like any unmet row and reported apart
        as ``extra["startup"]`` when there are any.
    """
    m_full = np.asarray(margins, dtype=float)
    extra = _startup_extra(extra, startup, m_full.shape)
    rows, tol_arr, unmet, extra, empty = _prepare(claim, scope, m_full.shape, tol, premise,
                                                  empty_reason, note, extra, premise_text)
    if empty is not None:
        return empty
    m = m_full.reshape(-1)[rows]
    t = tol_arr[rows]
    b = effective_bound(tol, error_bound, m_full.shape)[rows]
    m_eff = np.where(np.isnan(m), -np.inf, m)
    violated = m_eff < -b
    violations = int(np.sum(violated))
    # a violated claim is decided by the row furthest beyond its own bound (a certifier
    # must beat that row's bound); the smallest margin may sit inside a large bound
    worst = (int(np.argmin(np.where(violated, m_eff + b, np.inf))) if violations
             else int(np.argmin(m_eff)))
    smallest = int(np.argmin(m_eff))
    if violations and m_eff[smallest] < m_eff[worst]:
        extra = {**extra, "smallest_margin": float(m[smallest]),
                 "smallest_margin_where": _locate(where, int(rows[smallest]))}
    # the three bands of classify: holds m >= b, within -b <= m < b, violated m < -b
    within = int(np.sum((m_eff >= -b) & (m_eff < b)))
    verdict = "violated" if violations else ("within_precision" if within else "holds")
    loc = _locate(where, int(rows[worst]))
    return ClaimResult(
        claim=claim, scope=scope, holds=verdict != "violated", verdict=verdict,
        worst_margin=float(m[worst]), where=loc, violations=violations,
        tolerance=float(t[worst]), n_checked=int(m.size), within_precision=within, note=note,
        extra=extra, premise=premise_text, n_premise_unmet=unmet, error_bound=float(b[worst]),
    )


def summarise_identity(
    claim: str,
    scope: str,
    residuals: np.ndarray,
    tol: np.ndarray | float,
    where=None,
    note: str = "",
    extra: dict | None = None,
    premise: np.ndarray | None = None,
    premise_text: str = "",
    startup: np.ndarray | None = None,
) -> ClaimResult:
    """Fold the residuals of an identity: it holds where ``|r| <= tol``, else it is violated.

    An identity cannot hold "with margin"; ``worst_margin`` is ``-max |r|``.
    ``premise``, ``premise_text`` and ``startup`` as in :func:`summarise`.
    """
    r_full = np.abs(np.asarray(residuals, dtype=float))
    extra = _startup_extra(extra, startup, r_full.shape)
    rows, tol_arr, unmet, extra, empty = _prepare(claim, scope, r_full.shape, tol, premise,
                                                  "no rows to check", note, extra, premise_text)
    if empty is not None:
        return empty
    r = r_full.reshape(-1)[rows]
    t = tol_arr[rows]
    r_eff = np.where(np.isnan(r), np.inf, r)
    # the worst row is the one furthest past its own tolerance, relatively
    worst = int(np.argmax(r_eff / np.where(t > 0, t, np.finfo(float).tiny)))
    violations = int(np.sum(r_eff > t))
    verdict = "violated" if violations else "holds"
    loc = _locate(where, int(rows[worst]))
    return ClaimResult(claim=claim, scope=scope, holds=not violations, verdict=verdict,
                       worst_margin=-float(r[worst]), where=loc, violations=violations,
                       tolerance=float(t[worst]), n_checked=int(r.size), within_precision=0,
                       note=note, extra=extra, premise=premise_text, n_premise_unmet=unmet,
                       error_bound=float(t[worst]))
