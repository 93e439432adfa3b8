"""Terminal ingredients of Section 3.2.4: the matrix Lambda_i of eq. (20).

The terminal law (16) ``u^K = K dz + u_r`` and cost (18) ``||dz||_P^2`` give
the one-step decrease bound (20) with::

    Lambda(P, K) = alpha I + rho K^T K + (G + H K)^T P (G + H K) - P.

The paper's stability argument (26) needs ``||dz_N||^2_Lambda <= L_i(k|k)``
and its offline rule picks ``P`` so that "the eigenvalues of Lambda tend to
zero or be less than zero".  This module measures those eigenvalues for the
gain the terminal constraints actually impose, the velocity hold of eq. (17),
and compares them with the LQR pair from the discrete Riccati equation.

Facts this module lets one check numerically:

* ``G + H K_hold = [[I, Ts I], [0, I]]``: velocity hold is exact, and the
  closed loop has every eigenvalue at 1 (a Jordan block per axis).
* Under ``K_hold`` the position block of ``Lambda`` is ``alpha I`` for every
  ``P``, so ``lambda_max(Lambda) >= alpha > 0``: no ``P`` makes ``Lambda``
  negative semidefinite.  :func:`sdp_certificate` certifies this by SDP.
* At the DARE solution ``P_dare``,
  ``Lambda(P_dare, K) = (K - K_lqr)^T (rho I + H^T P_dare H) (K - K_lqr)``:
  positive semidefinite for every ``K`` and zero only for ``K = K_lqr``.

A general fact behind the SDP: since ``alpha I + rho K^T K`` is positive
definite, some ``P > 0`` gives ``Lambda(P, K) <= 0`` exactly when
``G + H K`` is Schur stable (the discrete Lyapunov inequality).
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from gfc_verify.problems.solver import SOLVED
from gfc_verify.tolerances import SOLVER_SETTINGS

__all__ = [
    "lambda_matrix",
    "velocity_hold_gain",
    "DareTerminal",
    "dare_terminal",
    "SdpCertificate",
    "sdp_certificate",
    "TerminalAnalysis",
    "analyse_terminal",
]



def _stage_weight(K: np.ndarray, alpha: float, rho: float, extra_diagonal: float) -> np.ndarray:
    """The P-free part ``(alpha + extra_diagonal) I + rho K^T K`` of Lambda."""
    n = K.shape[1]
    return (alpha + extra_diagonal) * np.eye(n) + rho * K.T @ K


def lambda_matrix(
    G: np.ndarray,
    H: np.ndarray,
    K: np.ndarray,
    P: np.ndarray,
    alpha: float,
    rho: float,
    *,
    extra_diagonal: float = 0.0,
) -> np.ndarray:
    """The matrix Lambda_i of eq. (20).

    Parameters
    ----------
    G, H : ndarray, shapes (n, n) and (n, m)
        Discrete model of eq. (3).
    K : ndarray, shape (m, n)
        Terminal gain of eq. (16), ``Delta u = K Delta z``.
    P : ndarray, shape (n, n)
        Terminal weight of eq. (18) (symmetric).
    alpha, rho : float
        Stage-cost weights of eq. (7).
    extra_diagonal : float, optional
        Added as ``extra_diagonal * I``.  The follower layer's
        ``Lambda_{i-f}`` of eq. (33) has ``2 sum_j (beta_i + beta_j)`` there;
        0 gives the leader's Lambda_i of eq. (20).

    Returns
    -------
    ndarray, shape (n, n)
        ``(alpha + extra_diagonal) I + rho K^T K + (G + H K)^T P (G + H K) - P``,
        symmetrised so that rounding cannot make ``eigvalsh`` see an
        asymmetric input.
    """
    A_cl = G + H @ K
    lam = _stage_weight(K, alpha, rho, extra_diagonal) + A_cl.T @ P @ A_cl - P
    return 0.5 * (lam + lam.T)


def velocity_hold_gain() -> np.ndarray:
    """The gain ``K_hold = [0_3, I_3]`` that realises eq. (17) for every Delta z.

    Eq. (17) asks ``K Delta z + u_r = v``.  With ``K_hold``,
    ``K_hold Delta z = v - v_r``, so (17) holds for every ``Delta z`` exactly
    when ``v_r = u_r``: a reference at rest or in steady flight (the paper's
    simulations use a fixed point).

    Returns
    -------
    ndarray, shape (3, 6)
    """
    return np.hstack([np.zeros((3, 3)), np.eye(3)])


@dataclass(frozen=True)
class DareTerminal:
    """The LQR terminal pair from the DARE with ``Q = (alpha + extra) I``, ``R = rho I``.

    Attributes
    ----------
    P : ndarray, shape (n, n)
        Stabilising DARE solution.
    K : ndarray, shape (m, n)
        LQR gain in the paper's sign convention ``Delta u = K Delta z``.
    dare_residual : float
        Max-abs entry of ``G^T P G - P - G^T P H (R + H^T P H)^{-1} H^T P G + Q``.
    lambda_eig_lqr : ndarray
        Ascending eigenvalues of ``Lambda(P, K)`` (zero up to rounding).
    lambda_eig_hold : ndarray
        Ascending eigenvalues of ``Lambda(P, K_hold)``.
    """

    P: np.ndarray
    K: np.ndarray
    dare_residual: float
    lambda_eig_lqr: np.ndarray
    lambda_eig_hold: np.ndarray


def dare_terminal(
    G: np.ndarray,
    H: np.ndarray,
    alpha: float,
    rho: float,
    *,
    extra_diagonal: float = 0.0,
) -> DareTerminal:
    """Solve the DARE and evaluate Lambda of eq. (20) there.

    Parameters
    ----------
    G, H : ndarray
        Discrete model of eq. (3).
    alpha, rho : float
        Stage-cost weights; ``Q = (alpha + extra_diagonal) I``, ``R = rho I``.
    extra_diagonal : float, optional
        As in :func:`lambda_matrix`; it enters Q so that ``Lambda(P, K_lqr)``
        stays the DARE residual.

    Returns
    -------
    DareTerminal

    Notes
    -----
    The Riccati solution is scipy's ``solve_discrete_are``, the solver
    ``control.dare`` wraps (tests/test_terminal.py checks the two agree);
    importing python-control would pull matplotlib into every run's report.
    With ``F = (R + H^T P H)^{-1} H^T P G`` (``u = -F x``), the gain here is
    ``K = -F`` so that ``Delta u = K Delta z`` as in eq. (16).
    """
    from scipy.linalg import solve_discrete_are

    n, m = H.shape
    Q = (alpha + extra_diagonal) * np.eye(n)
    R = rho * np.eye(m)
    P = np.asarray(solve_discrete_are(G, H, Q, R))
    K = -np.linalg.solve(R + H.T @ P @ H, H.T @ P @ G)
    residual = G.T @ P @ G - P - G.T @ P @ H @ np.linalg.solve(R + H.T @ P @ H, H.T @ P @ G) + Q
    return DareTerminal(
        P=P,
        K=K,
        dare_residual=float(np.max(np.abs(residual))),
        lambda_eig_lqr=np.linalg.eigvalsh(
            lambda_matrix(G, H, K, P, alpha, rho, extra_diagonal=extra_diagonal)
        ),
        lambda_eig_hold=np.linalg.eigvalsh(
            lambda_matrix(G, H, velocity_hold_gain(), P, alpha, rho, extra_diagonal=extra_diagonal)
        ),
    )


@dataclass(frozen=True)
class SdpCertificate:
    """Answer to "is there a ``P > 0`` with ``Lambda(P; K) <= 0``?" for one gain K.

    Attributes
    ----------
    status : str
        CVXPY status of the primal SDP (``"solver_error"`` if the solver failed).
    s_star : float
        Primal value ``min s`` s.t. ``Lambda(P) <= s I``, ``P >= I``,
        ``s >= -q`` (``q = alpha + extra_diagonal``); nan if not solved.  It
        equals ``-q`` when some ``P`` works and is ``>= 0`` otherwise.
    P_star : ndarray or None
        The primal minimiser (a witness when ``s_star < 0``).
    witness_lambda_max : float
        ``lambda_max(Lambda(P_star))`` recomputed in numpy; nan without P_star.
    lower_bound : float
        Dual value ``max <Z, alpha I + rho K^T K + extra I>`` s.t. ``Z >= 0``,
        ``tr Z = 1``, ``(G+HK) Z (G+HK)^T - Z >= 0``; a lower bound on
        ``lambda_max(Lambda(P))`` for every ``P >= 0``.  ``-inf`` when that
        dual is infeasible (no obstruction), nan if not solved.
    lower_bound_status : str
        CVXPY status of the dual SDP.
    spectral_radius : float
        Spectral radius of ``G + H K``; ``< 1`` exactly when some P works.
    answer : str
        Plain-language reading of the numbers above.
    """

    status: str
    s_star: float
    P_star: np.ndarray | None
    witness_lambda_max: float
    lower_bound: float
    lower_bound_status: str
    spectral_radius: float
    answer: str


def _solve(problem: cp.Problem) -> str:
    """Solve with Clarabel; a solver failure is reported as a status, not raised."""
    try:
        problem.solve(solver=cp.CLARABEL, **SOLVER_SETTINGS)
    except cp.error.SolverError:
        return "solver_error"
    return str(problem.status)


def sdp_certificate(
    G: np.ndarray,
    H: np.ndarray,
    alpha: float,
    rho: float,
    K: np.ndarray,
    extra_diagonal: float = 0.0,
    *,
    tol: float = 1e-6,
) -> SdpCertificate:
    """Certify whether any ``P > 0`` makes Lambda of eq. (20) negative semidefinite.

    ``Lambda(P; K) = Q + (G+HK)^T P (G+HK) - P`` with
    ``Q = (alpha + extra_diagonal) I + rho K^T K`` is affine in ``P`` for a
    fixed ``K``, so two SDPs answer the question:

    Primal (witness)::

        min s   s.t.   Lambda(P; K) <= s I,   P >= I,   s >= -q,

    with ``q = alpha + extra_diagonal``.  The normalisation ``P >= I`` loses
    nothing for the sign question: if ``Lambda(P) <= 0`` for some ``P > 0``
    then the P-linear part ``L(P) = Lambda(P) - Q <= -Q``, and for ``c >= 1``
    ``Lambda(cP) = Q + c L(P) <= (1 - c) Q``, which is ``<= -q I`` for
    ``c >= 2``; taking ``c`` large also gives ``cP >= I``.  The same scaling
    shows the infimum is ``-inf`` whenever it is negative, so without a floor
    the SDP is unbounded exactly when the answer is "yes"; the floor
    ``s >= -q`` is reached in that case and ``P_star`` is then a witness.
    When the answer is "no", ``s_star >= 0`` is an upper estimate of
    ``inf_{P >= I} lambda_max(Lambda(P))``, which need not be attained (it is
    not for ``K_hold``: ``P_star`` grows without bound and interior-point
    iterations stop slightly above the infimum).

    Dual (obstruction)::

        max <Z, Q>   s.t.   Z >= 0,   tr Z = 1,   A Z A^T - Z >= 0,

    with ``A = G + H K``.  For any feasible ``Z`` and any ``P >= 0``,
    ``<Z, Lambda(P)> = <Z, Q> + <P, A Z A^T - Z> >= <Z, Q>``, so
    ``lambda_max(Lambda(P)) >= <Z, Q>``: the optimal value bounds
    ``lambda_max(Lambda(P))`` from below over all ``P >= 0`` (it is the
    Lagrange dual of the primal with ``P >= 0`` in place of ``P >= I`` and
    no floor).  It is feasible exactly when ``A`` has an eigenvalue of
    modulus ``>= 1``.  Its optimum is attained (compact feasible set), so it
    is computed accurately.

    For ``K_hold`` both values are ``q``: ``Z`` supported on the positions is
    feasible with ``<Z, Q> = q``, and per axis
    ``P = [[2, -b], [-b, b^2 + 1]] (x) I >= I`` gives
    ``Lambda = [[q, 2 Ts], [2 Ts, q + rho + 2 Ts^2 - 2 Ts b]]``, whose largest
    eigenvalue tends to ``q`` as ``b -> inf``.

    Parameters
    ----------
    G, H : ndarray
        Discrete model of eq. (3).
    alpha, rho : float
        Stage-cost weights of eq. (7); ``alpha + extra_diagonal > 0``.
    K : ndarray, shape (m, n)
        Terminal gain.
    extra_diagonal : float, optional
        As in :func:`lambda_matrix`.
    tol : float, optional
        Margin below which a value is read as zero in ``answer``.

    Returns
    -------
    SdpCertificate
    """
    q = alpha + extra_diagonal
    if q <= 0:
        raise ValueError(f"alpha + extra_diagonal must be > 0, got {q}")
    n = G.shape[0]
    A = G + H @ K
    Q = _stage_weight(K, alpha, rho, extra_diagonal)
    spectral_radius = float(np.max(np.abs(np.linalg.eigvals(A))))

    P = cp.Variable((n, n), symmetric=True, name="P")
    s = cp.Variable(name="s")
    lam = Q + A.T @ P @ A - P
    # A^T P A is symmetric for symmetric P, but CVXPY cannot infer it.
    primal = cp.Problem(
        cp.Minimize(s),
        [0.5 * (lam + lam.T) << s * np.eye(n), P >> np.eye(n), s >= -q],
    )
    status = _solve(primal)
    if status in SOLVED and P.value is not None:
        s_star = float(s.value)
        P_star = 0.5 * (P.value + P.value.T)
        witness_lambda_max = float(
            np.linalg.eigvalsh(
                lambda_matrix(G, H, K, P_star, alpha, rho, extra_diagonal=extra_diagonal)
            )[-1]
        )
    else:
        s_star, P_star, witness_lambda_max = float("nan"), None, float("nan")

    Z = cp.Variable((n, n), symmetric=True, name="Z")
    growth = A @ Z @ A.T - Z
    dual = cp.Problem(
        cp.Maximize(cp.trace(Q @ Z)),
        [Z >> 0, cp.trace(Z) == 1, 0.5 * (growth + growth.T) >> 0],
    )
    lower_bound_status = _solve(dual)
    if lower_bound_status in SOLVED:
        lower_bound = float(dual.value)
    elif lower_bound_status == "infeasible":
        lower_bound = float("-inf")
    else:
        lower_bound = float("nan")

    if lower_bound > tol:
        answer = (
            f"No: no P > 0 makes Lambda negative semidefinite under this gain. "
            f"Every P >= 0 has lambda_max(Lambda(P)) >= {lower_bound:.6g} (dual SDP); "
            f"the best P >= I found reaches {s_star:.6g}. "
            f"Spectral radius of G + H K = {spectral_radius:.6g}."
        )
    elif P_star is not None and s_star < -tol and witness_lambda_max <= tol:
        answer = (
            f"Yes: P_star (min eigenvalue {np.linalg.eigvalsh(P_star)[0]:.6g}) gives "
            f"lambda_max(Lambda(P_star)) = {witness_lambda_max:.6g} <= 0. "
            f"Spectral radius of G + H K = {spectral_radius:.6g}."
        )
    else:
        answer = (
            f"Undecided within tolerance {tol:g}: primal {status} s* = {s_star:.6g}, "
            f"dual {lower_bound_status} bound = {lower_bound:.6g}, "
            f"spectral radius of G + H K = {spectral_radius:.6g}."
        )
    return SdpCertificate(
        status=status,
        s_star=s_star,
        P_star=P_star,
        witness_lambda_max=witness_lambda_max,
        lower_bound=lower_bound,
        lower_bound_status=lower_bound_status,
        spectral_radius=spectral_radius,
        answer=answer,
    )


def _floats(a: np.ndarray) -> list:
    """Nested lists of builtin floats, for JSON."""
    return np.asarray(a, dtype=float).tolist()


@dataclass(frozen=True)
class TerminalAnalysis:
    """Terminal ingredients for one (G, H, P, alpha, rho), see :func:`analyse_terminal`.

    Attributes
    ----------
    P : ndarray
        The offline terminal weight being analysed.
    alpha, rho, extra_diagonal : float
        Weights; ``extra_diagonal`` as in :func:`lambda_matrix`.
    lambda_eig_hold : ndarray
        Ascending eigenvalues of ``Lambda(P, K_hold)``.
    lambda_max_position_block_hold : float
        Largest eigenvalue of the position-position block of
        ``Lambda(P, K_hold)`` (``alpha + extra_diagonal`` for every P).
    closed_loop_moduli_hold : ndarray
        Moduli of the eigenvalues of ``G + H K_hold``.
    dare : DareTerminal
        The LQR alternative.
    sdp_hold : SdpCertificate
        Whether any P works under ``K_hold``.
    """

    P: np.ndarray
    alpha: float
    rho: float
    extra_diagonal: float
    lambda_eig_hold: np.ndarray
    lambda_max_position_block_hold: float
    closed_loop_moduli_hold: np.ndarray
    dare: DareTerminal
    sdp_hold: SdpCertificate

    def to_dict(self) -> dict:
        """JSON-ready summary: only dicts, lists, floats and strings.

        ``P_star`` is left out (a 6x6 witness adds nothing to a report);
        ``sdp_hold.lower_bound`` may be ``-inf`` and unsolved values ``nan``.
        """
        sdp = self.sdp_hold
        return {
            "P": _floats(self.P),
            "alpha": float(self.alpha),
            "rho": float(self.rho),
            "extra_diagonal": float(self.extra_diagonal),
            "lambda_eig_hold": _floats(self.lambda_eig_hold),
            "lambda_max_position_block_hold": float(self.lambda_max_position_block_hold),
            "closed_loop_moduli_hold": _floats(self.closed_loop_moduli_hold),
            "dare": {
                "P": _floats(self.dare.P),
                "K": _floats(self.dare.K),
                "dare_residual": float(self.dare.dare_residual),
                "lambda_eig_lqr": _floats(self.dare.lambda_eig_lqr),
                "lambda_eig_hold": _floats(self.dare.lambda_eig_hold),
            },
            "sdp_hold": {
                "status": sdp.status,
                "s_star": float(sdp.s_star),
                "witness_lambda_max": float(sdp.witness_lambda_max),
                "lower_bound": float(sdp.lower_bound),
                "lower_bound_status": sdp.lower_bound_status,
                "spectral_radius": float(sdp.spectral_radius),
                "answer": sdp.answer,
            },
        }


def analyse_terminal(
    G: np.ndarray,
    H: np.ndarray,
    P: np.ndarray,
    alpha: float,
    rho: float,
    extra_diagonal: float = 0.0,
) -> TerminalAnalysis:
    """Eigen-analysis of eq. (20) for the paper's P, the DARE P, and the SDP question.

    Parameters
    ----------
    G, H : ndarray
        Discrete model of eq. (3) (state ``[p; v]``, 6 states, 3 inputs).
    P : ndarray
        Offline terminal weight (e.g. the paper's ``diag(100,100,100,20,20,20)``).
    alpha, rho : float
        Stage-cost weights of eq. (7).
    extra_diagonal : float, optional
        As in :func:`lambda_matrix`.

    Returns
    -------
    TerminalAnalysis
    """
    K_hold = velocity_hold_gain()
    lam = lambda_matrix(G, H, K_hold, P, alpha, rho, extra_diagonal=extra_diagonal)
    return TerminalAnalysis(
        P=np.asarray(P, dtype=float),
        alpha=float(alpha),
        rho=float(rho),
        extra_diagonal=float(extra_diagonal),
        lambda_eig_hold=np.linalg.eigvalsh(lam),
        lambda_max_position_block_hold=float(np.linalg.eigvalsh(lam[:3, :3])[-1]),
        closed_loop_moduli_hold=np.abs(np.linalg.eigvals(G + H @ K_hold)),
        dare=dare_terminal(G, H, alpha, rho, extra_diagonal=extra_diagonal),
        sdp_hold=sdp_certificate(G, H, alpha, rho, K_hold, extra_diagonal),
    )
