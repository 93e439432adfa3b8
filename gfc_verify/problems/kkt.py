"""How far a conic solve's objective can be from the optimum: the KKT residuals at termination.

For Clarabel's form ``min 1/2 x'Px + q'x  s.t.  A x + s = b, s in K`` and a
returned triple (x, s, z) with s in K, z in K* (an interior-point iterate is
strictly inside both), write the primal residual ``r = A x + s - b``.  For the
optimum x* (slack s*, dual z*) convexity and complementarity z*'s* = 0 give
(``proofs/certification.md``, "Error bounds per row")

* ``J(x) - J* <= s'z - z'r`` up to ``r_d'(x - x*)`` (``r_d = Px + A'z + q``),
* ``J* - J(x) <= z*'r``, i.e. ``z'r`` up to ``(z* - z)'r``,
* ``1/2 (x - x*)'P (x - x*) <= J(x) - J* + z*'r <= s'z`` to the same order,

so ``s'z + |z'r|`` (:func:`cost_error`) bounds both |J(x) - J*| and the
ellipsoid of the eta bound.  The neglected terms are products of a residual
(at most the feasibility tolerance, relative) and the distance to the
optimum: second order in the solver's accuracy.  Clarabel's reported gap
|g_p - g_d| equals ``x'r_d + s'z - z'r`` exactly, so it bounds J(x) - J*
only when r = 0: with large duals on a nearly degenerate cone (the (30)-(32)
rows with a small radius) ``z'r`` dominates and the gap alone is not a bound.
"""

from __future__ import annotations

import clarabel
import numpy as np

__all__ = ["cost_error", "project_onto_cones"]


def cost_error(z: np.ndarray, s: np.ndarray, r: np.ndarray) -> float:
    """``s'z + |z'r|``: bound on |J(x) - J*| and on ``1/2 (x - x*)'P(x - x*)`` (module doc).

    Parameters
    ----------
    z, s : ndarray
        Dual and slack of the returned point (in K*, K).
    r : ndarray
        Primal residual ``A x + s - b``.
    """
    z = np.asarray(z, dtype=float)
    return float(abs(z @ np.asarray(s, dtype=float)) + abs(z @ np.asarray(r, dtype=float)))


def project_onto_cones(y: np.ndarray, cones: list) -> np.ndarray:
    """Euclidean projection of ``y`` onto a product of zero, nonnegative and second-order cones.

    ``cones`` are Clarabel cone objects in the order of ``y``'s rows.
    """
    y = np.asarray(y, dtype=float)
    out = np.empty_like(y)
    at = 0
    for cone in cones:
        n = int(cone.dim)
        seg = y[at : at + n]
        if isinstance(cone, clarabel.ZeroConeT):
            out[at : at + n] = 0.0
        elif isinstance(cone, clarabel.NonnegativeConeT):
            out[at : at + n] = np.maximum(seg, 0.0)
        elif isinstance(cone, clarabel.SecondOrderConeT):
            t, v = seg[0], seg[1:]
            nv = float(np.linalg.norm(v))
            if nv <= t:
                out[at : at + n] = seg
            elif nv <= -t:
                out[at : at + n] = 0.0
            else:
                a = (t + nv) / 2.0
                out[at] = a
                out[at + 1 : at + n] = a * v / nv
        else:
            raise ValueError(f"no projection onto {type(cone).__name__}")
        at += n
    return out
