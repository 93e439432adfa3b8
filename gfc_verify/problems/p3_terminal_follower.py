"""Problem 3: the follower's terminal-gain problem, eq. (33)-(35).

Problem 3 is Problem 1 (eq. (21)) with the follower's matrix

    Lambda_{i-f}(K) = Lambda_i(K) + 2 sum_{j in N_i} (beta_i + beta_j) I      (33)

and the follower's eta,

    eta_{i-f} = ||dz_N||^2_{Lambda_{i-f}} - (1 - gamma) alpha ||dz(k|k)||^2
                - beta sum_j ||hat z_ij(k|k)||^2 - rho ||du(k|k)||^2            (35)

Since the extra term is a multiple of the identity, Lambda_{i-f} is Lambda
with alpha replaced by ``alpha + kappa``, ``kappa = 2 sum_j (beta_i + beta_j)``;
the problem is therefore the same CVXPY model as Problem 1 with that weight
and with the stage part of (35) as its ``L(k|k)``.  It inherits Problem 1's
degeneracy: on the feasible set K dz_N = w its objective is a constant, so
eta_{i-f} is :meth:`~gfc_verify.problems.p1_terminal_leader.TerminalProblem.closed_form`
of this model (proofs/terminal_problems.md).
"""

from __future__ import annotations

import numpy as np

from gfc_verify.problems.p1_terminal_leader import TerminalProblem

__all__ = ["kappa", "follower_stage_cost", "FollowerTerminalProblem"]


def kappa(beta_i: float, beta_neighbours: np.ndarray) -> float:
    """``2 sum_{j in N_i} (beta_i + beta_j)``, the identity term of Lambda_{i-f}, eq. (33)."""
    beta_neighbours = np.asarray(beta_neighbours, dtype=float)
    return float(2.0 * np.sum(beta_i + beta_neighbours))


def follower_stage_cost(
    alpha: float, beta: float, rho: float, gamma: float,
    dz0: np.ndarray, z_ij0: np.ndarray, du0: np.ndarray,
) -> float:
    """The part of eta_{i-f} subtracted from ||dz_N||^2_{Lambda_{i-f}}, eq. (35).

    ``(1 - gamma) alpha |dz(k|k)|^2 + beta sum_j |hat z_ij(k|k)|^2 + rho |du(k|k)|^2``,
    with ``z_ij0`` of shape (n_neighbours, 6).
    """
    return float(
        (1.0 - gamma) * alpha * dz0 @ dz0 + beta * np.sum(z_ij0**2) + rho * du0 @ du0
    )


class FollowerTerminalProblem(TerminalProblem):
    """Problem 3 (eq. (34)) for one follower: Problem 1 with Lambda_{i-f}.

    Parameters
    ----------
    G, H, P, alpha, rho :
        As for :class:`~gfc_verify.problems.p1_terminal_leader.TerminalProblem`.
    beta : float
        Formation weight beta_i (uniform over the swarm, as in Section 4).
    n_neighbours : int
        |N_i|, the size of the formation neighbour set.
    """

    # (34.a)/(34.b) are (21.a)/(21.b) with Lambda_{i-f}; labelled as such for reports.
    _LABELS = ("(34.a)", "(34.b)")

    def __init__(self, G, H, P, alpha: float, rho: float, beta: float, n_neighbours: int):
        self.kappa = kappa(beta, np.full(n_neighbours, beta))
        super().__init__(G, H, P, alpha + self.kappa, rho)
