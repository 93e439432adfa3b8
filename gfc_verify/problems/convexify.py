"""Explicit convexification of the reverse-convex constraints (10), (13), (14)-(15).

Every "stay outside a ball" constraint of the paper has the form
``||q - c|| >= r`` with ``q`` affine in the decision variables.  It is
replaced by the half-plane through the point of the ball boundary nearest
to the *assumed* point ``q_hat`` (the shifted plan that was exchanged):

    n^T (q - c) >= r,   n = (q_hat - c) / ||q_hat - c||.

Because ``||x|| >= n^T x`` for every unit ``n``, the half-plane is an inner
approximation: any ``q`` it admits satisfies the original constraint.  At
``q = q_hat`` it holds with the same margin as the original, so the shifted
candidate, which *is* the assumed trajectory, keeps whatever margin it had
(see ``proofs/theorem1.md``, "Convexification").

For obstacles the distance is horizontal (the cylinder's axis is vertical)
and the half-plane lives in (x, y); admitting only points outside the
infinite cylinder is conservative above and below the finite one.

Rows are returned as ``(a, b)`` with the constraint ``a @ z >= b`` on the
6-vector ``z = [p; v]`` (or on a point ``S z``, folded into ``a``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["unit_normals", "ball_exclusion_rows", "cylinder_exclusion_rows"]

# Direction used when the assumed point sits exactly on the centre, where
# the nearest boundary point is undefined; any unit vector is valid.
_FALLBACK = np.array([1.0, 0.0, 0.0])


def unit_normals(q_hat: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Unit vectors from ``c`` to ``q_hat`` along the last axis."""
    d = q_hat - c
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    fallback = np.broadcast_to(_FALLBACK[: d.shape[-1]], d.shape)
    return np.where(norm > 1e-12, d / np.where(norm > 1e-12, norm, 1.0), fallback)


def ball_exclusion_rows(
    q_hat: np.ndarray, c: np.ndarray, r: np.ndarray, S: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Half-planes for ``||S z - c|| >= r`` linearised at ``q_hat``, eq. (10)/(15.b).

    Parameters
    ----------
    q_hat, c : ndarray, shape (..., 3)
        Assumed point and centre (for (10): ``p_hat_i`` and ``p_hat_j``).
    r : ndarray, shape (...)
        Required distance (``2R + mu_ij``).
    S : ndarray, shape (..., 3, 6)
        Map from ``z`` to the point ``q``.

    Returns
    -------
    a : ndarray, shape (..., 6)
    b : ndarray, shape (...)
        The rows ``a @ z >= b``.
    """
    n = unit_normals(q_hat, c)
    a = np.einsum("...i,...ij->...j", n, S)
    b = np.einsum("...i,...i->...", n, c) + r
    return a, b


def cylinder_exclusion_rows(
    q_hat_xy: np.ndarray, c_xy: np.ndarray, r: float, S_xy: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Half-planes for the horizontal distance ``||S_xy z - c_xy|| >= r``, eq. (13)/(15.c)."""
    n = unit_normals(q_hat_xy, c_xy)
    a = np.einsum("...i,...ij->...j", n, S_xy)
    b = np.einsum("...i,...i->...", n, c_xy) + r
    return a, b
