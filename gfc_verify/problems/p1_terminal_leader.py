"""Problem 1: the leader's online terminal-gain problem, eq. (20)-(21).

For leader ``i`` at step ``k``, with ``dz_N = Delta z_i(k+N|k)`` and
``w = v_i(k+N|k) - u_r(k+N)`` taken from the solution of Problem 2::

    min_K   ||dz_N||^2_{Lambda(K)}                                     (21)
    s.t.    K dz_N = w                     terminal law (17)           (21.a)
            eta = ||dz_N||^2_{Lambda(K)} - L_i(k|k) <= 0               (21.b)

with ``Lambda(K) = alpha I + rho K^T K + (G + H K)^T P (G + H K) - P`` of
eq. (20).  The paper optimises over ``(K, P)`` but selects ``P`` offline
(Algorithm 1), so ``P`` is fixed data here.

Degeneracy.  ``dz_N^T Lambda(K) dz_N = alpha |dz_N|^2 + rho |K dz_N|^2
+ |G dz_N + H K dz_N|_P^2 - |dz_N|_P^2`` depends on ``K`` only through
``K dz_N``, which (21.a) fixes to ``w``.  On the feasible set the objective
is the constant :func:`terminal_value_closed_form`: Problem 1 does not choose
anything; it only tests whether that constant is ``<= L_i(k|k)``.

So the simulator does not solve Problem 1: :meth:`TerminalProblem.closed_form`
gives eta from the plan (status :data:`CLOSED_FORM`; proof in
``proofs/terminal_problems.md``).  Under ``controller.terminal_eta = "solve"``
it calls :meth:`TerminalProblem.solve` instead, which also reports how far the
solve agrees with the closed form (``TerminalSolution.check_margin``).

The CVXPY model is built on first use (a run that never solves Problem 1
never builds it), once, with :class:`cvxpy.Parameter`, and is DPP
(``problem.is_dcp(dpp=True)``); :meth:`TerminalProblem.solve` re-solves it
with Clarabel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gfc_verify.problems.cvxpy_names import lazy_cvxpy as cp
from gfc_verify.problems.params import assign
from gfc_verify.problems.solver import SOLVED, solve_status
from gfc_verify.tolerances import COST_ATOL, COST_RTOL

__all__ = [
    "CLOSED_FORM",
    "TerminalSolution",
    "TerminalProblem",
    "terminal_value_closed_form",
    "terminal_value_scale",
    "check_margin",
]

#: ``TerminalSolution.status`` (and the trace's ``p1_status``) when eta was
#: taken from the closed form and Problem 1 / 3 was not solved.
CLOSED_FORM = "closed_form"


def terminal_value_closed_form(
    G: np.ndarray,
    H: np.ndarray,
    P: np.ndarray,
    alpha: float,
    rho: float,
    dz_N: np.ndarray,
    w: np.ndarray,
) -> float:
    """Value of ``||dz_N||^2_{Lambda(K)}`` for every K with ``K dz_N = w``.

    Parameters
    ----------
    G, H : ndarray
        Discrete model of eq. (3).
    P : ndarray
        Terminal weight of eq. (18).
    alpha, rho : float
        Stage-cost weights of eq. (7).
    dz_N : ndarray, shape (n,)
        Terminal error ``Delta z_i(k+N|k)``.
    w : ndarray, shape (m,)
        ``v_i(k+N|k) - u_r(k+N)``, the value (17) imposes on ``K dz_N``.

    Returns
    -------
    float
        ``alpha |dz_N|^2 + rho |w|^2 + |G dz_N + H w|_P^2 - |dz_N|_P^2``, the
        objective of eq. (21) on its whole feasible set.
    """
    dz_N = np.asarray(dz_N, dtype=float)
    w = np.asarray(w, dtype=float)
    z_next = G @ dz_N + H @ w
    return float(alpha * dz_N @ dz_N + rho * w @ w + z_next @ P @ z_next - dz_N @ P @ dz_N)


def terminal_value_scale(
    G: np.ndarray, H: np.ndarray, P: np.ndarray, alpha: float, rho: float,
    dz_N: np.ndarray, w: np.ndarray,
) -> float:
    """Sum of the magnitudes of the four terms of :func:`terminal_value_closed_form`.

    The terms cancel (up to ~1e4 each on the presets for a value near 0), so
    a solver's error is relative to this sum, not to the value.
    """
    dz_N = np.asarray(dz_N, dtype=float)
    w = np.asarray(w, dtype=float)
    z_next = G @ dz_N + H @ w
    return float(alpha * dz_N @ dz_N + rho * w @ w + z_next @ P @ z_next + dz_N @ P @ dz_N)


def check_margin(status: str, eta_solved: float, eta_closed_form: float, scale: float,
                 dz_N: np.ndarray, w: np.ndarray) -> float:
    """How far a solve of Problem 1 / 3 agrees with the closed form (>= 0: agrees).

    With ``tol = COST_ATOL + COST_RTOL * scale`` (``scale`` from
    :func:`terminal_value_scale`):

    * solved (``SOLVED``): ``tol - |eta_solved - eta_closed_form|``;
    * ``"infeasible"``: the closed form predicts infeasibility when
      ``eta_closed_form > 0`` (21.b fails for every K) or when ``dz_N = 0``
      and ``w != 0`` ((21.a) has no solution): ``inf`` in the latter case,
      else ``eta_closed_form + tol``;
    * any other status (a solver failure): NaN, nothing was checked.

    Returns
    -------
    float
        Negative exactly when the solve contradicts the closed form beyond tolerance.
    """
    tol = COST_ATOL + COST_RTOL * scale
    if status in SOLVED:
        return float(tol - abs(eta_solved - eta_closed_form))
    if status == "infeasible":
        if not np.any(dz_N) and np.any(w):
            return float("inf")
        return float(eta_closed_form + tol)
    return float("nan")


@dataclass(frozen=True)
class TerminalSolution:
    """Outcome of one solve of Problem 1.

    Attributes
    ----------
    status : str
        CVXPY status; ``"infeasible"`` when (21.a)-(21.b) admit no K (data,
        not an error); ``"solver_error"`` if the solver failed.
    K : ndarray or None
        A minimiser, shape (m, n); None unless solved.  Any K with
        ``K dz_N = w`` is equally optimal (see the module docstring).
    objective : float
        Solver's optimal value of eq. (21); nan unless solved.
    eta : float
        ``objective - L_i(k|k)``; nan unless solved.
    eta_closed_form : float
        ``terminal_value_closed_form(...) - L_i(k|k)``, always computed.
    check_margin : float
        :func:`check_margin` of this solve (>= 0: the solve agrees with the
        closed form; NaN: nothing checked, e.g. status :data:`CLOSED_FORM`).
    """

    status: str
    K: np.ndarray | None
    objective: float
    eta: float
    eta_closed_form: float
    check_margin: float = float("nan")


class TerminalProblem:
    """Problem 1 (eq. (21)) for one leader, built once and re-solved.

    Parameters
    ----------
    G, H : ndarray, shapes (n, n) and (n, m)
        Discrete model of eq. (3).
    P : ndarray, shape (n, n)
        Terminal weight of eq. (18), symmetric positive definite, fixed
        offline as in Algorithm 1.
    alpha, rho : float
        Stage-cost weights of eq. (7).

    Attributes
    ----------
    G, H, P, alpha, rho :
        The data, as given (all :meth:`closed_form` needs).
    K : cvxpy.Variable
        The terminal gain of eq. (16).  This and the attributes below form the
        CVXPY model, built on first access.
    dz_N, w, constant, stage_cost_0 : cvxpy.Parameter
        ``Delta z_i(k+N|k)``; ``v_i(k+N|k) - u_r(k+N)``;
        ``alpha |dz_N|^2 - |dz_N|_P^2``; ``L_i(k|k)``.
    terminal_value : cvxpy.Expression
        ``||dz_N||^2_{Lambda(K)}`` of eq. (20).
    eta : cvxpy.Expression
        ``eta_i(k)`` of eq. (21).
    constraints : dict[str, cvxpy.Constraint]
        The constraints by equation label, ``"(21.a)"`` and ``"(21.b)"``.
    problem : cvxpy.Problem
    """

    def __init__(
        self,
        G: np.ndarray,
        H: np.ndarray,
        P: np.ndarray,
        alpha: float,
        rho: float,
    ) -> None:
        # ------------------------------------------------------------ data
        self.G = np.asarray(G, dtype=float)
        self.H = np.asarray(H, dtype=float)
        self.P = np.asarray(P, dtype=float)
        self.alpha = float(alpha)
        self.rho = float(rho)
        if not np.allclose(self.P, self.P.T):
            raise ValueError("P must be symmetric")
        # |x|_P^2 = |P_half x|^2 with P = L L^T, P_half = L^T; Cholesky also
        # rejects a P that is not positive definite.
        self._P_half = np.linalg.cholesky(self.P).T

    def __getattr__(self, name: str):
        # Called only for attributes not yet set: the CVXPY model's, on first use.
        if name in self._MODEL_ATTRIBUTES and "_P_half" in self.__dict__:
            self._build_model()
            return self.__dict__[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    #: The attributes :meth:`_build_model` sets (built on first access).
    _MODEL_ATTRIBUTES = frozenset(
        ("dz_N", "w", "constant", "stage_cost_0", "K", "terminal_value", "eta",
         "constraints", "problem")
    )
    #: Labels of the two constraint families (Problem 3 relabels them (34.a)/(34.b)).
    _LABELS = ("(21.a)", "(21.b)")

    def _build_model(self) -> None:
        n, m = self.H.shape
        P_half = self._P_half

        # ------------------------------------------------------ parameters
        self.dz_N = cp.Parameter(n, name="dz_N")
        self.w = cp.Parameter(m, name="w")
        # The K-free part alpha |dz_N|^2 - |dz_N|_P^2 of ||dz_N||^2_Lambda is
        # computed numerically in solve(): written in dz_N it is concave in a
        # Parameter, which DPP (parameters treated as affine) rejects.
        self.constant = cp.Parameter(name="constant")
        self.stage_cost_0 = cp.Parameter(name="stage_cost_0")

        # ------------------------------------------------------- variables
        self.K = cp.Variable((m, n), name="K")

        # ------------------------------------------------------- objective
        du_N = self.K @ self.dz_N  # Delta u^K(k+N|k), eq. (16)
        dz_next = self.G @ self.dz_N + self.H @ du_N  # Delta z(k+N+1|k), eq. (19)
        self.terminal_value = (
            self.rho * cp.sum_squares(du_N) + cp.sum_squares(P_half @ dz_next) + self.constant
        )
        self.eta = self.terminal_value - self.stage_cost_0

        # ----------------------------------------------------- constraints
        label_a, label_b = self._LABELS
        self.constraints = {
            label_a: du_N == self.w,  # u^K(k+N|k) = v_i(k+N|k), eq. (17)
            label_b: self.eta <= 0,
        }

        # --------------------------------------------------------- problem
        self.problem = cp.Problem(cp.Minimize(self.terminal_value), list(self.constraints.values()))

    def closed_form(self, dz_N: np.ndarray, w: np.ndarray, stage_cost_0: float
                    ) -> TerminalSolution:
        """Problem 1's value and eta without solving it (status :data:`CLOSED_FORM`).

        Parameters and returns as for :meth:`solve`; ``objective`` is
        :func:`terminal_value_closed_form`, ``K`` is None and ``check_margin``
        NaN (nothing was solved to check).
        """
        value = terminal_value_closed_form(self.G, self.H, self.P, self.alpha, self.rho, dz_N, w)
        eta = value - float(stage_cost_0)
        return TerminalSolution(status=CLOSED_FORM, K=None, objective=value, eta=eta,
                                eta_closed_form=eta)

    def solve(self, dz_N: np.ndarray, w: np.ndarray, stage_cost_0: float) -> TerminalSolution:
        """Solve Problem 1 for one terminal error; solver failures are reported, not raised.

        Parameters
        ----------
        dz_N : ndarray, shape (n,)
            ``Delta z_i(k+N|k)`` from Problem 2.
        w : ndarray, shape (m,)
            ``v_i(k+N|k) - u_r(k+N)``.
        stage_cost_0 : float
            ``L_i(k|k) = alpha |Delta z_i(k|k)|^2 + rho |Delta u_i(k|k)|^2``.

        Returns
        -------
        TerminalSolution
        """
        dz_N = np.asarray(dz_N, dtype=float)
        w = np.asarray(w, dtype=float)
        assign(self.dz_N, dz_N)
        assign(self.w, w)
        assign(self.constant, float(self.alpha * dz_N @ dz_N - dz_N @ self.P @ dz_N))
        assign(self.stage_cost_0, float(stage_cost_0))
        eta_closed_form = terminal_value_closed_form(
            self.G, self.H, self.P, self.alpha, self.rho, dz_N, w
        ) - float(stage_cost_0)
        # warm_start=False builds a fresh Clarabel solver each time: with
        # CVXPY's default in-place data update, re-solves of this problem
        # returned wrong "optimal" points and solver errors in the
        # Hypothesis test; a fresh solver costs well under a millisecond.
        status, _ = solve_status(self.problem, warm_start=False)
        scale = terminal_value_scale(self.G, self.H, self.P, self.alpha, self.rho, dz_N, w)
        if status in SOLVED and self.K.value is not None:
            objective = float(self.problem.value)  # the solver's, not re-evaluated
            eta = objective - float(stage_cost_0)
            return TerminalSolution(
                status=status,
                K=self.K.value.copy(),
                objective=objective,
                eta=eta,
                eta_closed_form=eta_closed_form,
                check_margin=check_margin(status, eta, eta_closed_form, scale, dz_N, w),
            )
        return TerminalSolution(
            status=status,
            K=None,
            objective=float("nan"),
            eta=float("nan"),
            eta_closed_form=eta_closed_form,
            check_margin=check_margin(status, float("nan"), eta_closed_form, scale, dz_N, w),
        )
