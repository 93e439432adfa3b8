"""Agent model, eq. (1)-(3) of the paper.

Each UAV is a double integrator whose velocity loop is a first-order lag
driven by a velocity command, eq. (1)-(2)::

    z = [p; v],   dz/dt = A z + B u,
    A = [[0, I], [0, -tau_v I]],   B = [[0], [tau_v I]].

Eq. (3) is the exact zero-order-hold discretisation ``G = e^{A Ts}``,
``H = (int_0^Ts e^{A t} dt) B``.  Note that ``tau_v`` multiplies, so it is the
inverse of a time constant (the paper calls it the time constant).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

__all__ = [
    "continuous_matrices",
    "zoh_closed_form",
    "discretise",
    "BoxSets",
    "LinearModel",
]


def continuous_matrices(tau_v: float) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(A, B)`` of eq. (2) for the velocity-loop constant ``tau_v``."""
    eye, zero = np.eye(3), np.zeros((3, 3))
    A = np.block([[zero, eye], [zero, -tau_v * eye]])
    B = np.vstack([zero, tau_v * eye])
    return A, B


def discretise(tau_v: float, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation ``(G, H)`` of eq. (3).

    The matrix exponential of the augmented matrix (Van Loan):
    ``e^{[[A, B], [0, 0]] Ts} = [[G, H], [0, I]]``, which is how
    python-control's ``c2d(method="zoh")`` computes it too (through
    ``scipy.signal.cont2discrete``); called directly because importing
    python-control imports matplotlib and costs every run about a second of CPU.
    tests/test_model.py checks it against ``control.c2d`` and the closed form.
    """
    A, B = continuous_matrices(tau_v)
    n, m = B.shape
    M = scipy.linalg.expm(np.block([[A, B], [np.zeros((m, n + m))]]) * Ts)
    return M[:n, :n], M[:n, n:]


def zoh_closed_form(tau_v: float, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed form of eq. (3) per axis, used to test :func:`discretise`.

    With ``e = exp(-tau_v Ts)``::

        G = [[I, (1 - e)/tau_v I], [0, e I]]
        H = [[(Ts - (1 - e)/tau_v) I], [(1 - e) I]]
    """
    e = np.exp(-tau_v * Ts)
    eye, zero = np.eye(3), np.zeros((3, 3))
    G = np.block([[eye, (1.0 - e) / tau_v * eye], [zero, e * eye]])
    H = np.vstack([(Ts - (1.0 - e) / tau_v) * eye, (1.0 - e) * eye])
    return G, H


@dataclass(frozen=True)
class BoxSets:
    """The sets Z_i and U_i of eq. (3): per-component bounds on v and u.

    Positions are unconstrained; ``|v_c| <= v_max[c]`` and ``|u_c| <= u_max[c]``.
    """

    v_max: tuple[float, float, float]
    u_max: tuple[float, float, float]

    def contains_state(self, z: np.ndarray, atol: float = 0.0) -> np.ndarray:
        """Boolean mask over leading axes: is ``z[..., 3:6]`` inside Z_i."""
        return np.all(np.abs(z[..., 3:6]) <= np.asarray(self.v_max) + atol, axis=-1)

    def contains_input(self, u: np.ndarray, atol: float = 0.0) -> np.ndarray:
        """Boolean mask over leading axes: is ``u[..., :3]`` inside U_i."""
        return np.all(np.abs(u[..., :3]) <= np.asarray(self.u_max) + atol, axis=-1)


@dataclass(frozen=True)
class LinearModel:
    """The discrete model of eq. (3) with its box sets."""

    tau_v: float
    Ts: float
    G: np.ndarray
    H: np.ndarray
    boxes: BoxSets

    @classmethod
    def from_parameters(
        cls,
        tau_v: float,
        Ts: float,
        v_max: tuple[float, float, float],
        u_max: tuple[float, float, float],
    ) -> LinearModel:
        G, H = discretise(tau_v, Ts)
        return cls(tau_v, Ts, G, H, BoxSets(tuple(v_max), tuple(u_max)))

    def step(self, z: np.ndarray, u: np.ndarray) -> np.ndarray:
        """One step of eq. (3): ``z(k+1) = G z(k) + H u(k)``."""
        return self.G @ z + self.H @ u

    def rollout(self, z0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """States ``z(0..L)`` under inputs ``u(0..L-1)`` (shape ``(L, 3)``)."""
        z = np.empty((u.shape[0] + 1, 6))
        z[0] = z0
        for l in range(u.shape[0]):
            z[l + 1] = self.G @ z[l] + self.H @ u[l]
        return z
