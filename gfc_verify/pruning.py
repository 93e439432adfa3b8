"""Neighbour pruning: the collision rows the compatibility cones imply (``proofs/pruning.md``).

For agent i, neighbour j and step l, Problem 2 (and Problems 4/5, which
inherit its rows) holds two rows built from the assumed positions:

* (22.e)  ``||p(l) - hat p_i(l)|| <= mu_i(l)``,  ``mu_i = min_j mu_ij``, eq. (11);
* (22.f)  ``n_ij(l)^T (p(l) - hat p_j(l)) >= 2R + mu_ij(l)``, the half-plane of
  :func:`gfc_verify.problems.convexify.ball_exclusion_rows`.

Lemma 1 of ``proofs/pruning.md``: where (22.e) holds, every (22.f) row holds,
for every neighbour, near or far, because ``mu_i <= mu_ij`` and the
half-plane's normal is the unit vector from hat p_j to hat p_i whenever
``mu_ij(l) >= 0`` (and where ``mu_ij(l) < 0``, (22.e) at l is infeasible by
itself).  The same holds for (14.a)/(14.b) at l = N and for (15.a)/(15.b)
along the velocity-hold ray.  So the feasible set, hence the unique
minimiser of the strictly convex cost, does not change when the collision
half-planes are left out: each agent's problem then has a fixed number of
rows whatever the number of neighbours (``mu_i`` still takes the minimum over
all of them, in numpy).  Lemma 2 gives the distance criterion the issue asked
for (a neighbour farther than ``2R + 2 D_i(l)`` cannot bind within the horizon,
``D_i`` the reach bound of :func:`reach_bound`); it is what decides, in
:func:`binding_neighbours`, how many neighbours could constrain an agent at
all, which the trace records as data.

Only the problem solved each step is pruned.  The unpruned problem stays the
source of truth for everything that inspects rows (claims, refinement,
certification, the elastic diagnosis after a failed solve).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "COLLISION_FAMILIES",
    "IMPLIED_BY",
    "prunable_families",
    "implied_margin",
    "reach_bound",
    "binding_neighbours",
]

#: The collision half-plane families, one row per neighbour and step.
COLLISION_FAMILIES = ("(22.f)", "(14.b)", "(15.b)")

#: The compatibility cone that implies each collision family (Lemma 1).
IMPLIED_BY = {"(22.f)": "(22.e)", "(14.b)": "(14.a)", "(15.b)": "(15.a)"}


def prunable_families(rule: str, drop: tuple[str, ...]) -> tuple[str, ...]:
    """Collision families the rule ``rule`` leaves out, given the dropped families.

    Parameters
    ----------
    rule : {"off", "implied"}
        ``controller.prune`` (:data:`gfc_verify.scenario.schema.PRUNE_RULES`).
    drop : tuple of str
        ``controller.drop``: a collision family whose compatibility cone is
        dropped is no longer implied and is kept.

    Returns
    -------
    tuple of str
        The families to leave out (already-dropped ones excluded).
    """
    if rule == "off":
        return ()
    if rule != "implied":
        raise ValueError(f"unknown prune rule {rule!r}")
    return tuple(f for f in COLLISION_FAMILIES if f not in drop and IMPLIED_BY[f] not in drop)


def implied_margin(
    p_hat_i: np.ndarray, p_hat_j: np.ndarray, R: float, deviation: np.ndarray
) -> np.ndarray:
    """Lower bound on the (22.f) margin of any point within ``deviation`` of hat p_i.

    ``||hat p_i - hat p_j|| - deviation - (2R + mu_ij) = mu_ij - deviation``
    (the triangle inequality of Lemma 1).  With ``deviation = mu_i`` it is
    ``mu_ij - mu_i >= 0``: the row is implied by (22.e).

    Parameters
    ----------
    p_hat_i, p_hat_j : ndarray, shape (..., 3)
        Assumed positions.
    R : float
    deviation : ndarray, shape (...)
        Bound on ``||p - hat p_i||``.
    """
    mu_ij = (np.linalg.norm(p_hat_i - p_hat_j, axis=-1) - 2.0 * R) / 2.0
    return mu_ij - deviation


def reach_bound(
    G: np.ndarray, H: np.ndarray, z0: np.ndarray, p_hat: np.ndarray, u_max: np.ndarray
) -> np.ndarray:
    """``D(l) >= ||p(l) - hat p(l)||`` for every plan meeting (22.a), (22.b) and (22.d).

    ``p(l) = [G^l z0]_p + sum_{t<l} [G^{l-1-t} H]_p u(t)`` with ``|u(t)| <=
    u_max`` componentwise, so each axis deviates from ``[G^l z0]_p`` by at
    most ``sum_t |[G^{l-1-t} H]_p| u_max`` (Lemma 2's reach).

    Parameters
    ----------
    G, H : ndarray (6, 6), (6, 3)
    z0 : ndarray (6,)
    p_hat : ndarray (N+1, 3)
        The agent's assumed positions.
    u_max : ndarray (3,)

    Returns
    -------
    ndarray (N+1,)
    """
    n = p_hat.shape[0]
    free = np.empty((n, 6))
    free[0] = z0
    radius = np.zeros((n, 3))
    absG, absH = np.abs(G), np.abs(H)
    acc = np.zeros((6, 3))  # >= sum_{t<l} |G^{l-1-t} H| entrywise, as |G^a H| <= |G|^a |H|
    for l in range(1, n):
        free[l] = G @ free[l - 1]
        acc = absG @ acc + absH
        radius[l] = acc[0:3] @ np.asarray(u_max, dtype=float)
    return np.linalg.norm(free[:, 0:3] - p_hat, axis=1) + np.linalg.norm(radius, axis=1)


def binding_neighbours(
    p_hat_i: np.ndarray, p_hat_nb: np.ndarray, R: float, reach: np.ndarray
) -> np.ndarray:
    """Mask of neighbours whose rows could bind within the horizon (Lemma 2).

    Covers l = 0..N, i.e. (22.e)-(22.f) and (14.a)-(14.b); the ray rows
    (15.a)-(15.b) are not part of this count.  A neighbour with
    ``mu_ij(l) >= D_i(l)`` at every l, i.e. assumed positions farther apart
    than ``2R + 2 D_i(l)``, has neither its (22.e) share nor its (22.f) rows
    active at any plan meeting the input box.

    Parameters
    ----------
    p_hat_i : ndarray (N+1, 3)
    p_hat_nb : ndarray (n_nb, N+1, 3)
    R : float
    reach : ndarray (N+1,)
        :func:`reach_bound` of agent i.

    Returns
    -------
    ndarray of bool, shape (n_nb,)
    """
    if p_hat_nb.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    return (implied_margin(p_hat_i[None], p_hat_nb, R, reach[None]) < 0).any(axis=1)
