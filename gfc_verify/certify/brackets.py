"""A rigorous bracket ``lower <= J* <= upper`` of one solve of Problem 2, 4 or 5.

:func:`bracket` turns one Clarabel solve on the structure's compiled conic
data (:func:`solve_with_duals`) into an interval containing the optimal
value J* of the convex problem as it was posed (the rows of
:func:`~gfc_verify.certify.rows.row_model`), after Jansson's method for conic
programs (VSDP); derivations in ``proofs/certification.md``.

* Lower bound (:func:`jansson_lower_bound`): the Lagrangian of (22) at the
  solver's point with the solver's multipliers (cone multipliers shrunk into
  the dual cone exactly), the equality multipliers of (22.a)-(22.b) chosen
  by the adjoint recursion so that dL/dz = 0 and no a-priori bound on the
  states is needed, and the remaining dL/du corrected over the a-priori box
  (22.d) |u| <= u_max (:func:`box_correction`).  Weak duality makes it a
  lower bound for any admissible multipliers.
* Upper bound (:func:`certified_point`): the cost of a point whose
  feasibility is decided exactly -- the solver's inputs clipped to the box
  and rolled out, or the same for a re-solve with every inequality
  tightened by ``delta`` on the compiled data.

Every sum is in arb ball arithmetic (:mod:`gfc_verify.intervals`) with each
float taken exactly; a row the balls cannot decide is decided in rational
arithmetic (:mod:`gfc_verify.certify.rows`), so the bracket is exact for
the data and its floats are rounded outward.  :func:`tight_resolve` is the
refinement re-solve at :data:`~gfc_verify.tolerances.TIGHT_SOLVER_SETTINGS`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from flint import arb, arb_mat

from gfc_verify.certify.rows import (
    ConeRow,
    RowModel,
    exact_objective,
    exact_rollout,
    exact_violations,
    float_violations,
    fractions_of,
    round_up,
    row_model,
)
from gfc_verify.intervals import (
    Interval,
    arb_matrix,
    arb_of,
    arb_vector,
    float_bounds,
    squared_norm,
)
from gfc_verify.problems.compile_cache import compiled
from gfc_verify.problems.cvxpy_names import lazy_cvxpy as cp
from gfc_verify.problems.p2_leader import LeaderProblem
from gfc_verify.problems.solver import SOLVED
from gfc_verify.tolerances import SOLVER_SETTINGS, TIGHT_SOLVER_SETTINGS
from gfc_verify.warning_filters import ignore_solver_chatter

__all__ = [
    "Bracket",
    "DualSolve",
    "solve_with_duals",
    "jansson_lower_bound",
    "box_correction",
    "certified_point",
    "bracket",
    "TightSolve",
    "tight_resolve",
]


@dataclass(frozen=True)
class Bracket:
    """A rigorous bracket ``lower <= J* <= upper`` of one solve (:func:`bracket`).

    Attributes
    ----------
    status : str
        Status of the solve the bracket is built from.
    value : float
        The solver's optimal value (nan unless solved).
    lower : float
        Lower bound on J* (-inf when none could be derived).
    upper : float
        Upper bound on J* (+inf when no point was certified feasible).
    upper_source : str
        ``"solution"`` (the solver's inputs, clipped and rolled out, are
        exactly feasible), ``"tightened"`` (same for a re-solve with every
        row tightened by ``delta``) or ``"none"``.
    dual_residual : float
        Largest |d L / d u| at the solver's point (what the box corrects).
    box_correction : float
        The correction subtracted for it, ``sum_i |g_i| u_max,i + g_i u^_i``
        (:func:`box_correction`).
    primal_violation : float
        Largest violation (m, m/s) of any row by the solver's own (u, z).
    u_upper : ndarray or None
        The certified feasible inputs whose cost is ``upper``.
    delta : float
        Tightening used for ``"tightened"`` (0 otherwise).
    """

    status: str
    value: float
    lower: float
    upper: float
    upper_source: str
    dual_residual: float = math.nan
    box_correction: float = math.nan
    primal_violation: float = math.nan
    u_upper: np.ndarray | None = field(default=None, repr=False)
    delta: float = 0.0

    @property
    def width(self) -> float:
        return self.upper - self.lower

    @property
    def interval(self) -> Interval:
        return Interval(self.lower, self.upper)

    def __contains__(self, x: float) -> bool:
        return self.lower <= x <= self.upper


@dataclass(frozen=True, kw_only=True)
class DualSolve:
    """One solve of a problem with its multipliers: what a :class:`Bracket` is built from.

    ``duals`` maps each inequality family's label to its multipliers, in the
    order of the family's CVXPY entries (C order), as ``constraint.dual_value``
    reads after ``problem.solve``; ``u``, ``z`` and ``duals`` are None unless
    a solution is present.
    """

    status: str
    value: float
    u: np.ndarray | None
    z: np.ndarray | None
    duals: dict | None


def _family_duals(problem: LeaderProblem, per_constraint: list) -> dict:
    """Per-constraint duals (``problem.problem.constraints`` order) grouped by family label."""
    position = {c.id: j for j, c in enumerate(problem.problem.constraints)}
    return {label: np.concatenate([np.ravel(np.asarray(per_constraint[position[c.id]],
                                                       dtype=float)) for c in cs])
            for label, cs in problem.constraints.items()
            if label not in ("(22.a)", "(22.b)")}


def solve_with_duals(problem: LeaderProblem, settings: dict) -> DualSolve:
    """Solve ``problem`` (data set) afresh on its compiled conic data and read the duals.

    Clarabel afresh on the structure's :class:`~gfc_verify.problems.compiled.ConicMap`
    (compiled once per structure), the duals read from Clarabel's ``z``
    through the map's selection.  A structure whose duals are not a
    selection of ``z`` is solved through CVXPY instead (the same Clarabel
    call, ``tests/test_compiled.py``).
    """
    comp = compiled(problem.problem)
    try:
        status = comp.solve(warm_start=False, settings=settings)
    except cp.error.SolverError:  # status is data: an unsolved problem has no bracket
        return DualSolve(status="solver_error", value=math.nan, u=None, z=None, duals=None)
    if status not in SOLVED or problem.u.value is None:
        return DualSolve(status=status, value=math.nan, u=None, z=None, duals=None)
    per = comp.constraint_duals()
    if per is None:
        with warnings.catch_warnings():
            ignore_solver_chatter()
            try:
                problem.problem.solve(solver=cp.CLARABEL, warm_start=False, **settings)
            except cp.error.SolverError:
                return DualSolve(status="solver_error", value=math.nan, u=None, z=None,
                                 duals=None)
        status = str(problem.problem.status)
        if status not in SOLVED or problem.u.value is None:
            return DualSolve(status=status, value=math.nan, u=None, z=None, duals=None)
        per = [c.dual_value for c in problem.problem.constraints]
    return DualSolve(status=status, value=float(problem.problem.value),
                     u=problem.u.value.copy(), z=problem.z.value.copy(),
                     duals=_family_duals(problem, per))


# ----------------------------------------------------- ball arithmetic of the model
class _Balls:
    """The row model's float data as exact arbs, converted once per matrix.

    Every float enters as the exact dyadic rational it is (radius 0); the
    results are balls containing the exact value of the same expression
    (:mod:`gfc_verify.intervals`), so a bound read from a ball's end is
    rigorous.
    """

    def __init__(self, model: RowModel) -> None:
        self.model = model
        self._rows: dict[int, tuple] = {}
        self._vecs: dict[int, tuple] = {}
        self.G, self.H = arb_matrix(model.G), arb_matrix(model.H)
        self.GT, self.HT = arb_matrix(model.G.T), arb_matrix(model.H.T)

    def rows(self, F: np.ndarray) -> tuple | None:
        """``F``'s non-zero entries per row as arbs; None for an identity."""
        key = id(F)
        if key not in self._rows:
            if F.shape[0] == F.shape[1] and np.array_equal(F, np.eye(F.shape[0])):
                self._rows[key] = (F, None)
            else:
                self._rows[key] = (F, tuple(tuple((int(c), arb_of(F[r, c]))
                                                  for c in np.flatnonzero(F[r]))
                                            for r in range(F.shape[0])))
        return self._rows[key][1]

    def vec(self, a: np.ndarray) -> list:
        """The float array ``a`` (flattened) as exact arbs, converted once per array."""
        key = id(a)
        if key not in self._vecs:
            self._vecs[key] = (a, arb_vector(a))  # the array kept: its id stays its own
        return self._vecs[key][1]

    def matvec(self, F: np.ndarray, d: list) -> list:
        rows = self.rows(F)
        if rows is None:
            return list(d)
        return [sum((f * d[c] for c, f in row), _ARB0) for row in rows]

    def rmatvec(self, F: np.ndarray, y: list) -> list:
        """``F' y``."""
        rows = self.rows(F)
        if rows is None:
            return list(y)
        out = [_ARB0] * F.shape[1]
        for row, yr in zip(rows, y, strict=True):
            for c, f in row:
                out[c] = out[c] + f * yr
        return out

    def objective(self, x: list) -> tuple[arb, list]:
        """J(x) and its gradient (balls)."""
        J, grad = _ARB0, [_ARB0] * self.model.n
        for w, F, idx, g in self.model.objective:
            wq = arb_of(w)
            d = [x[i] - gi for i, gi in zip(idx, self.vec(g), strict=True)]
            arg = self.matvec(F, d)
            J += wq * squared_norm(arg)
            for i, gr in zip(idx, self.rmatvec(F, arg), strict=True):
                grad[i] = grad[i] + 2 * wq * gr
        return J, grad

    def cone_arg(self, c: ConeRow, x: list) -> list:
        d = [x[i] - gi for i, gi in zip(c.idx, self.vec(c.g), strict=True)]
        return [a - hi for a, hi in zip(self.matvec(c.F, d), self.vec(c.h), strict=True)]

    def rollout(self, u: list) -> list:
        """States z(0..N) of inputs ``u`` (exact floats), flattened."""
        z = arb_matrix(np.reshape(self.model.z0, (6, 1)))
        out = [z[e, 0] for e in range(6)]
        for l in range(self.model.N):
            z = self.G * z + self.H * arb_mat([[u[3 * l + a]] for a in range(3)])
            out += [z[e, 0] for e in range(6)]
        return out

    def feasible(self, x: list) -> bool | None:
        """Whether every row holds at ``x``: True/False when the balls decide, else None."""
        undecided = False
        for row in self.model.linear:
            m = sum((a * x[i] for a, i in zip(self.vec(row.a), row.idx, strict=True)),
                    _ARB0) - arb_of(row.b)
            if m < 0:
                return False
            undecided = undecided or not m >= 0
        for c in self.model.cones:
            if c.r < 0:
                return False
            excess = squared_norm(self.cone_arg(c, x)) - arb_of(c.r) ** 2
            if excess > 0:
                return False
            undecided = undecided or not excess <= 0
        return None if undecided else True


_ARB0 = arb(0)


def jansson_lower_bound(model: RowModel, u: np.ndarray, z: np.ndarray, duals: dict,
                 balls: _Balls | None = None):
    """Jansson's bound: L(x_hat) + min over the box of grad_u L (u - u_hat), in balls.

    Returns (lower bound, largest |d L / d u|, box correction rounded up).
    The multipliers are exact numbers (floats, or the exact adjoint solution
    the balls contain), so the ball of the bound contains the bound of one
    admissible choice of multipliers: its lower end is a valid lower bound on
    J* (weak duality, ``proofs/certification.md``).
    """
    N = model.N
    balls = _Balls(model) if balls is None else balls
    x = arb_vector(model.stack(u, z))
    J, grad = balls.objective(x)
    L = J
    per_label: dict[str, int] = {}

    def multiplier(label) -> float:
        q = per_label.get(label, 0)
        per_label[label] = q + 1
        d = duals.get(label)
        return max(0.0, float(d[q])) if d is not None and q < d.size else 0.0

    for c in model.cones:
        lam = multiplier(c.label)
        if lam == 0:
            continue
        w = balls.cone_arg(c, x)
        wf = np.array([float(v.mid()) for v in w])
        nrm = float(np.linalg.norm(wf))
        y = lam * wf / nrm if nrm > 0 else np.zeros(len(w))
        lam_a = arb_of(lam)
        # y must lie in the dual cone exactly (||y|| <= lam): shrink until the balls say so
        while not squared_norm(arb_vector(y)) <= lam_a * lam_a:
            y = np.nextafter(y, 0.0)
        ya = arb_vector(y)
        L += sum((a * b for a, b in zip(ya, w, strict=True)), _ARB0) - lam_a * arb_of(c.r)
        for i, gr in zip(c.idx, balls.rmatvec(c.F, ya), strict=True):
            grad[i] = grad[i] + gr
    for row in model.linear:
        lam = multiplier(row.label)
        if lam == 0:
            continue
        lam_a, aq = arb_of(lam), balls.vec(row.a)
        L += lam_a * (arb_of(row.b) - sum((a * x[i] for a, i in zip(aq, row.idx, strict=True)),
                                          _ARB0))
        for a, i in zip(aq, row.idx, strict=True):
            grad[i] = grad[i] - lam_a * a
    # Equality multipliers: the exact solution of the adjoint recursion (contained in the
    # balls), so that dL/dz = 0 and the states need no a-priori bound.
    col = [arb_mat([[v] for v in grad[3 * N + 6 * l : 3 * N + 6 * l + 6]])
           for l in range(N + 1)]
    nu = [None] * (N + 1)
    nu[N] = col[N]
    for l in range(N - 1, -1, -1):
        nu[l] = col[l] + balls.GT * nu[l + 1]
    zs = [arb_mat([[v] for v in x[3 * N + 6 * l : 3 * N + 6 * l + 6]]) for l in range(N + 1)]
    us = [arb_mat([[v] for v in x[3 * l : 3 * l + 3]]) for l in range(N)]
    r0 = arb_matrix(np.reshape(model.z0, (6, 1))) - zs[0]
    L += (nu[0].transpose() * r0)[0, 0]
    for l in range(N):
        dyn = balls.G * zs[l] + balls.H * us[l] - zs[l + 1]
        L += (nu[l + 1].transpose() * dyn)[0, 0]
    g_u = []
    for l in range(N):
        hn = balls.HT * nu[l + 1]
        g_u += [grad[3 * l + a] + hn[a, 0] for a in range(3)]
    residual = max((abs(float(g.mid())) + float(g.rad()) for g in g_u), default=0.0)
    if model.u_max is None:
        exact_zero = all(g.is_exact() and g.is_zero() for g in g_u)
        return (float_bounds(L)[0] if exact_zero else -math.inf), residual, math.inf
    correction = box_correction(g_u, x[: 3 * N], arb_vector(np.tile(model.u_max, N)))
    return float_bounds(L - correction)[0], residual, float_bounds(correction)[1]


def box_correction(g: list, u_hat: list, box: list):
    """``-min over |u| <= box of g . (u - u_hat)`` = ``sum_i |g_i| box_i + g_i u_hat_i``.

    The linear term of Jansson's bound (``proofs/certification.md``): the
    convexity of L gives ``J* >= L(x_hat) + g . (u* - u_hat)`` and the box
    (22.d) holds at u*, so the worst case over it is subtracted.  Each
    coordinate's minimum of ``g_i (u_i - u_hat_i)`` is at ``u_i = -sign(g_i)
    box_i``: ``-|g_i| box_i - g_i u_hat_i``.  Exact for Fractions; for arb
    balls a ball containing the exact sum (no term is skipped: a ball
    around 0 is not 0).
    """
    return sum((abs(gi) * bi + gi * ui for gi, ui, bi in zip(g, u_hat, box, strict=True)), 0)


#: Relative size (to the rows' magnitudes) above which a float violation rejects a point
#: before the exact check: float rounding of the rollout and the rows is ~1e-15 of it, and
#: a wrong rejection would only cost a certificate, never make a false one.
_PRESCREEN_RTOL = 1e-11


def certified_point(model: RowModel, u: np.ndarray, prescreen: bool = True,
                   balls: _Balls | None = None):
    """(cost rounded up, inputs) of ``u`` clipped to the box and rolled out, if exactly feasible.

    The rows are decided in ball arithmetic; a row the balls cannot decide
    (the point on a boundary to within 2^-128 or so) is decided in exact
    rational arithmetic instead, so the decision is the exact one either way
    (``tests/test_certify_compiled.py`` compares it with the rational one).
    With ``prescreen``, a point whose float rollout violates a row by more
    than :data:`_PRESCREEN_RTOL` of the rows' magnitude is rejected without
    the exact evaluation (the exact one would reject it too).
    """
    if model.u_max is not None:
        u = np.clip(u, -model.u_max, model.u_max)
    if prescreen:
        uf = np.asarray(u, dtype=float).reshape(model.N, 3)
        z = np.empty((model.N + 1, 6))
        z[0] = model.z0
        for l in range(model.N):
            z[l + 1] = model.G @ z[l] + model.H @ uf[l]
        lin, cone, scale = float_violations(model, model.stack(uf, z))
        if max(lin, cone) > _PRESCREEN_RTOL * (1.0 + scale):
            return None
    u_out = np.asarray(u, dtype=float).reshape(model.N, 3)
    balls = _Balls(model) if balls is None else balls
    ua = arb_vector(np.ravel(u))
    x = ua + balls.rollout(ua)
    ok = balls.feasible(x)
    if ok is None:
        uq = fractions_of(np.ravel(u))
        xq = uq + exact_rollout(model, uq)
        lin, cone = exact_violations(model, xq)
        if lin > 0 or cone > 0:
            return None
        return round_up(exact_objective(model, xq)[0]), u_out
    if not ok:
        return None
    return float_bounds(balls.objective(x)[0])[1], u_out


def _tightened_solve(problem: LeaderProblem, model: RowModel, delta: float, settings: dict):
    """Re-solve with every inequality of the problem tightened by ``delta``; inputs or None.

    At the bracket's own ``settings`` (a point short of them by more than
    ``delta`` would not be certified), on the compiled conic data: the rows
    of Clarabel's nonnegative cone that carry the families' inequalities
    (the rows their duals are read from) get slack >= ``delta``, i.e. each
    inequality ``g(x) <= r`` becomes ``g(x) <= r - delta``.  Nothing rests
    on this solve: the point it returns is certified and priced exactly
    afterwards.
    """
    if any(c.r - delta < 0 for c in model.cones):
        return None
    comp = compiled(problem.problem)
    if comp.map.dual_select is None:
        return None
    dims = comp.map.dims
    lo, hi = dims.zero, dims.zero + dims.nonneg
    position = {c.id: j for j, c in enumerate(problem.problem.constraints)}
    rows = [comp.constraint_rows(position[c.id]) for label, cs in problem.constraints.items()
            if label not in ("(22.a)", "(22.b)") for c in cs]
    rows = np.concatenate(rows) if rows else np.zeros(0, int)
    rows = rows[(rows >= lo) & (rows < hi)]
    status, x = comp.solve_shifted(rows, delta, settings)
    if status not in SOLVED or x is None:
        return None
    return comp.variable_value(x, problem.u)


def bracket(
    problem: LeaderProblem,
    settings: dict | None = None,
    deltas: tuple[float, ...] = (1e-7, 1e-5),
    solve: DualSolve | None = None,
) -> Bracket:
    """Solve ``problem`` (data already set) and bracket its optimal value rigorously.

    Parameters
    ----------
    problem : LeaderProblem or FollowerProblem (or GroupFollowerProblem)
        With ``set_data`` called for the step.
    settings : dict, optional
        Clarabel settings (default :data:`~gfc_verify.tolerances.SOLVER_SETTINGS`,
        i.e. the default solve's bracket).
    deltas : tuple of float
        Tightenings tried, in order, for the upper bound when the solver's
        own point is not exactly feasible.
    solve : DualSolve, optional
        A solve of this problem with this data already done at ``settings``
        (:func:`solve_with_duals`), so it is not solved again.

    Returns
    -------
    Bracket
        For a failed solve: ``lower = -inf``, ``upper = inf``, ``upper_source = "none"``.

    Notes
    -----
    Everything reads the structure's compiled conic data: the solve and its
    duals, and the tightened re-solves (:func:`_tightened_solve`); the sums
    are in ball arithmetic.  See ``proofs/certification.md``.
    """
    settings = SOLVER_SETTINGS if settings is None else settings
    s = solve_with_duals(problem, settings) if solve is None else solve
    if s.u is None:
        return Bracket(s.status, math.nan, -math.inf, math.inf, "none")
    u, z, value = s.u, s.z, s.value
    model = row_model(problem)
    balls = _Balls(model)
    lower, residual, correction = jansson_lower_bound(model, u, z, s.duals, balls)
    # a diagnostic of the solver's point: floats suffice
    lin, cone, _ = float_violations(model, model.stack(u, z))
    violation = max(lin, math.sqrt(cone))
    found, source, used = certified_point(model, u, balls=balls), "solution", 0.0
    for delta in deltas:
        if found is not None:
            break
        u_t = _tightened_solve(problem, model, delta, settings)
        if u_t is not None:
            found, source, used = certified_point(model, u_t, balls=balls), "tightened", delta
    if found is None:
        return Bracket(s.status, value, lower, math.inf, "none", residual, correction,
                       violation)
    J_up, u_up = found
    return Bracket(s.status, value, lower, J_up, source, residual, correction, violation,
                   u_up, used)


@dataclass(frozen=True)
class TightSolve:
    """The refinement re-solve (:func:`tight_resolve`)."""

    status: str
    value: float
    u: np.ndarray | None
    z: np.ndarray | None


def tight_resolve(problem: LeaderProblem, settings: dict | None = None) -> TightSolve:
    """Re-solve ``problem`` (data set) at :data:`~gfc_verify.tolerances.TIGHT_SOLVER_SETTINGS`.

    A fresh Clarabel solver (no warm start), through CVXPY; the problem's
    variables hold the tight solution afterwards.
    """
    settings = TIGHT_SOLVER_SETTINGS if settings is None else settings
    with warnings.catch_warnings():
        ignore_solver_chatter()
        try:
            problem.problem.solve(solver=cp.CLARABEL, warm_start=False, **settings)
        except cp.error.SolverError:
            return TightSolve("solver_error", math.nan, None, None)
    status = str(problem.problem.status)
    if status in SOLVED and problem.u.value is not None:
        return TightSolve(status, float(problem.problem.value), problem.u.value.copy(),
                          problem.z.value.copy())
    return TightSolve(status, math.nan, None, None)
