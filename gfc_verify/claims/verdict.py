"""Verdict types shared by every theorem's checkers.

A claim is checked on many rows (steps, agents, constraint rows).  Each row
has a signed margin ``m`` (positive: the claim holds with that much room) and
a tolerance ``tol`` from :mod:`gfc_verify.tolerances`.  The verdict is

* ``"holds"`` if every row has ``m >= tol``;
* ``"within_precision"`` if some row has ``|m| < tol`` and none ``m < -tol``:
  the numbers cannot tell, so this is never reported as a clean pass;
* ``"violated"`` if some row has ``m < -tol``;
* ``"not_checked"`` if there was no row to check (e.g. a single leader has no
  collision pairs).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

__all__ = ["VERDICTS", "ClaimResult", "classify", "summarise", "summarise_identity"]

VERDICTS = ("holds", "within_precision", "violated", "not_checked")


@dataclass(frozen=True)
class ClaimResult:
    """Outcome of one claim over a run.

    Attributes
    ----------
    claim : str          claim name, e.g. ``"eta_nonpositive"``
    scope : str          ``"leaders"``, later ``"group m"``
    holds : bool         False only when the verdict is ``"violated"``
    verdict : str        one of :data:`VERDICTS`
    worst_margin : float smallest margin over all rows (nan if none)
    where : dict         where the worst margin occurs: k, agent, label, ...
    violations : int     rows with margin < -tol
    tolerance : float    tolerance at the worst row
    n_checked : int      rows checked
    within_precision : int  rows with |margin| < tol
    note : str           what was checked and what was excluded
    """

    claim: str
    scope: str
    holds: bool
    verdict: str
    worst_margin: float
    where: dict
    violations: int
    tolerance: float
    n_checked: int
    within_precision: int = 0
    note: str = ""
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["worst_margin"] = None if not np.isfinite(self.worst_margin) else self.worst_margin
        return d


def classify(margin: float, tol: float) -> str:
    """Verdict of a single margin against its tolerance."""
    if margin >= tol:
        return "holds"
    if margin >= -tol:
        return "within_precision"
    return "violated"


def summarise(
    claim: str,
    scope: str,
    margins: np.ndarray,
    tol: np.ndarray | float,
    where: list[dict] | None = None,
    note: str = "",
    extra: dict | None = None,
) -> ClaimResult:
    """Fold per-row margins into a :class:`ClaimResult`.

    ``where[r]`` describes row ``r``; it may also be a callable taking the
    flat row index (cheap for large grids).
    """
    m_full = np.asarray(margins, dtype=float)
    tol_arr = np.broadcast_to(np.asarray(tol, dtype=float), m_full.shape).reshape(-1)
    m = m_full.reshape(-1)
    if m.size == 0:
        return ClaimResult(claim, scope, True, "not_checked", float("nan"), {}, 0,
                           float(np.max(tol_arr, initial=0.0)), 0, 0, note, extra or {})
    # NaN margins mean the quantity is undefined there: they count as violations.
    m_eff = np.where(np.isnan(m), -np.inf, m)
    worst = int(np.argmin(m_eff))
    violations = int(np.sum(m_eff < -tol_arr))
    within = int(np.sum(np.abs(m_eff) < tol_arr))
    verdict = "violated" if violations else ("within_precision" if within else "holds")
    loc = where(worst) if callable(where) else (where[worst] if where else {})
    return ClaimResult(
        claim, scope, verdict != "violated", verdict, float(m[worst]), loc, violations,
        float(tol_arr[worst]), int(m.size), within, note, extra or {},
    )


def summarise_identity(
    claim: str,
    scope: str,
    residuals: np.ndarray,
    tol: np.ndarray | float,
    where=None,
    note: str = "",
    extra: dict | None = None,
) -> ClaimResult:
    """Fold the residuals of an identity: it holds where ``|r| <= tol``, else it is violated.

    An identity cannot hold "with margin"; ``worst_margin`` is ``-max |r|``.
    """
    r = np.abs(np.asarray(residuals, dtype=float)).reshape(-1)
    tol_arr = np.broadcast_to(np.asarray(tol, dtype=float), np.shape(residuals)).reshape(-1)
    if r.size == 0:
        return ClaimResult(claim, scope, True, "not_checked", float("nan"), {}, 0,
                           float(np.max(tol_arr, initial=0.0)), 0, 0, note, extra or {})
    r_eff = np.where(np.isnan(r), np.inf, r)
    worst = int(np.argmax(r_eff - tol_arr))
    violations = int(np.sum(r_eff > tol_arr))
    verdict = "violated" if violations else "holds"
    loc = where(worst) if callable(where) else (where[worst] if where else {})
    return ClaimResult(claim, scope, not violations, verdict, -float(r[worst]), loc, violations,
                       float(tol_arr[worst]), int(r.size), 0, note, extra or {})
