"""The solved convex problem as rows of data, and its exact rational evaluation.

What every certificate of :mod:`gfc_verify.certify` and the exact re-checks
of :mod:`gfc_verify.rational_checks` evaluate: :func:`row_model` reads
Problem 2, 4 or 5 (``problems.p2_leader``, ``p4_follower_member``,
``p5_follower_group``) with its Parameter values into a :class:`RowModel`,
exactly the problem the solver received before CVXPY's reformulation.  The
variable is ``x = [u, z]``; the objective ``sum_t w_t ||F_t (x_t - g_t)||^2``
(the stage and terminal costs of (22), with the formation term of (33) for
followers); the equalities z(0) = z0 and z(l+1) = G z(l) + H u(l),
(22.a)-(22.b); the inequalities as :class:`ConeRow` ``||F (x - g) - h|| <= r``
((22.c)-(22.e), (14.a), (15.a), (30)-(32), (Xf), (X22.c)) and
:class:`LinearRow` ``a . x >= b`` (the half-planes (22.f)-(22.g), (14.b)-(14.c),
(15.b)-(15.c) and the variants'), each family's rows built by the form it
declares in :mod:`gfc_verify.families` (:attr:`~gfc_verify.families.Family.rows`).

The evaluations read every float as the exact rational it is
(:func:`fractions_of`) and compute in :class:`fractions.Fraction`:
:func:`exact_objective` (J and its gradient), :func:`exact_rollout` (the
states of (22.b)), :func:`exact_violations` (a cone row in squared form,
``||w||^2 - r^2``), :func:`equality_residual`; :func:`round_down` and
:func:`round_up` leave by outward rounding.  :func:`float_violations` is
their float mirror, a diagnostic and a pre-screen, never a certificate.
Derivations in ``proofs/certification.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from gfc_verify.exact_signs import sign_of
from gfc_verify.families import FAMILIES
from gfc_verify.problems.p2_leader import LeaderProblem
from gfc_verify.problems.p4_follower_member import FollowerProblem

__all__ = [
    "F0",
    "round_down",
    "round_up",
    "fractions_of",
    "exact_dot",
    "exact_matvec",
    "sign_of",
    "ConeRow",
    "LinearRow",
    "RowModel",
    "RowSink",
    "row_model",
    "exact_objective",
    "cone_argument",
    "exact_rollout",
    "exact_violations",
    "float_violations",
    "equality_residual",
]

#: Exact zero, the start of every rational sum.
F0 = Fraction(0)


def round_down(q: Fraction) -> float:
    """The largest float <= q."""
    f = float(q)
    return f if Fraction(f) <= q else math.nextafter(f, -math.inf)


def round_up(q: Fraction) -> float:
    """The smallest float >= q."""
    f = float(q)
    return f if Fraction(f) >= q else math.nextafter(f, math.inf)


def fractions_of(a) -> list:
    """Exact Fractions of a float array (nested lists, same shape)."""
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 0:
        return Fraction(float(arr))
    return [fractions_of(x) for x in arr]


def exact_dot(a, b) -> Fraction:
    # zero coefficients skipped (exactly 0; most rows are unit or [I tI] maps)
    return sum((x * y for x, y in zip(a, b, strict=True) if x), F0)


def exact_matvec(M, x) -> list:
    return [exact_dot(row, x) for row in M]


@dataclass(frozen=True)
class ConeRow:
    """``||F (x[idx] - g) - h|| <= r`` (a box row is the case d = 1)."""

    label: str
    idx: np.ndarray
    F: np.ndarray
    g: np.ndarray
    h: np.ndarray
    r: float


@dataclass(frozen=True)
class LinearRow:
    """``a @ x[idx] >= b`` (a convexified half-plane)."""

    label: str
    idx: np.ndarray
    a: np.ndarray
    b: float


@dataclass(frozen=True)
class RowModel:
    """The solved convex problem, as data: what the brackets and the exact row checks evaluate.

    Read by :func:`~gfc_verify.certify.brackets.bracket` and
    :func:`~gfc_verify.rational_checks.row_check`.  The variable is
    ``x = [u.ravel(), z.ravel()]`` (row-major ``u`` (N, 3), ``z`` (N+1, 6)).
    Objective ``sum_t w_t ||F_t (x[idx_t] - g_t)||^2``; equalities
    ``z(0) = z0`` and ``z(l+1) = G z(l) + H u(l)`` (22.a)-(22.b); rows in
    :attr:`cones` and :attr:`linear`, in the order of the CVXPY
    constraint's own entries (so duals map one to one).  Built from the
    problem's Parameter values and constants, i.e. exactly the problem the
    solver received before CVXPY's reformulation.
    """

    N: int
    G: np.ndarray
    H: np.ndarray
    z0: np.ndarray
    objective: tuple[tuple[float, np.ndarray, np.ndarray, np.ndarray], ...]
    cones: tuple[ConeRow, ...]
    linear: tuple[LinearRow, ...]
    u_max: np.ndarray | None  # the a-priori box, None when (22.d) is dropped

    @property
    def n(self) -> int:
        return 3 * self.N + 6 * (self.N + 1)

    def u_cols(self, l: int) -> np.ndarray:
        return np.arange(3 * l, 3 * l + 3)

    def z_cols(self, l: int, sl: slice = slice(0, 6)) -> np.ndarray:
        return 3 * self.N + 6 * l + np.arange(6)[sl]

    def stack(self, u: np.ndarray, z: np.ndarray) -> np.ndarray:
        return np.concatenate([np.ravel(u), np.ravel(z)])

    def labels(self) -> list[str]:
        """Family label of every row, cones first then linear rows."""
        return [c.label for c in self.cones] + [r.label for r in self.linear]


def _value(p) -> np.ndarray:
    return np.asarray(p.value, dtype=float)


class RowSink:
    """Where a family's certification rows go (:attr:`gfc_verify.families.Family.rows`).

    Holds the column maps of ``x = [u, z]`` (:meth:`u_cols`, :meth:`z_cols`),
    the problem's reference ``z_ref`` and unit blocks, and appends
    :class:`ConeRow` (:meth:`cone`) and :class:`LinearRow` (:meth:`half_planes`)
    rows in the order they are given.
    """

    one = np.ones((1, 1))
    eye3 = np.eye(3)
    eye6 = np.eye(6)

    def __init__(self, problem: LeaderProblem, probe: RowModel) -> None:
        self.u_cols, self.z_cols = probe.u_cols, probe.z_cols
        self.z_ref = _value(problem.z_ref)
        self.cones: list[ConeRow] = []
        self.linear: list[LinearRow] = []

    @staticmethod
    def value(p) -> np.ndarray:
        """A Parameter's value as a float array."""
        return _value(p)

    def cone(self, label, idx, F, g, h, r) -> None:
        """Append ``||F (x[idx] - g) - h|| <= r``."""
        self.cones.append(ConeRow(label, np.asarray(idx), np.atleast_2d(F),
                                  np.asarray(g, float), np.asarray(h, float), float(r)))

    def half_planes(self, label, A, b, cols_of_row) -> None:
        """Append ``A[r] . x[cols_of_row(r)] >= b[r]`` for every row r of Parameters A, b."""
        A, b = _value(A), _value(b).reshape(-1)
        for r in range(b.size):
            self.linear.append(LinearRow(label, cols_of_row(r), A.reshape(b.size, 6)[r],
                                         float(b[r])))


def row_model(problem: LeaderProblem) -> RowModel:
    """The :class:`RowModel` of ``problem`` with its current data (after ``set_data``).

    Every family of ``problem.constraints`` is modelled, the variants' (Xf),
    (14.c+), (X15.b), (X15.c), (X22.c) included.

    Raises
    ------
    ValueError
        For a family it has no model of (a certificate built without it
        would not be one).
    """
    N, par, cons = problem.N, problem.par, problem.constraints
    probe = RowModel(N, problem.G, problem.H, _value(problem.z0), (), (), (), None)
    u_cols, z_cols = probe.u_cols, probe.z_cols
    z_ref, u_ref = _value(problem.z_ref), _value(problem.u_ref)
    eye6, eye3 = np.eye(6), np.eye(3)
    obj = [(problem.alpha, eye6, z_cols(l), z_ref[l]) for l in range(N)]
    obj += [(problem.rho, eye3, u_cols(l), u_ref[l]) for l in range(N)]
    obj.append((1.0, problem._P_half, z_cols(N), z_ref[N]))
    if isinstance(problem, FollowerProblem) and problem.n_form:
        target = _value(par["form_target"]).reshape(problem.n_form, N, 6)
        obj += [(problem.beta, eye6, z_cols(l), target[j, l])
                for j in range(problem.n_form) for l in range(N)]

    sink = RowSink(problem, probe)
    for label, fam in FAMILIES.items():
        if label in cons and fam.rows is not None:
            fam.rows(problem, sink, label)
    cones, linear = sink.cones, sink.linear
    equalities = {label for label, fam in FAMILIES.items() if fam.rows is None}
    modelled = {c.label for c in cones} | {r.label for r in linear} | equalities
    missing = sorted(set(cons) - modelled)
    if missing:
        # a point "certified feasible" without these rows might violate them: refuse
        raise ValueError(f"no row model for {', '.join(missing)} of {type(problem).__name__}")
    u_max = np.asarray(problem.u_max, float) if "(22.d)" in cons else None
    return RowModel(N, problem.G, problem.H, _value(problem.z0), tuple(obj), tuple(cones),
                    tuple(linear), u_max)


# ------------------------------------------------------- exact evaluations
def exact_objective(model: RowModel, x: list) -> tuple[Fraction, list]:
    """J(x) and its gradient, exactly."""
    J, grad = F0, [F0] * model.n
    for w, F, idx, g in model.objective:
        wq = Fraction(float(w))
        d = [x[i] - gi for i, gi in zip(idx, fractions_of(g), strict=True)]
        Fq = fractions_of(F)
        arg = exact_matvec(Fq, d)
        J += wq * exact_dot(arg, arg)
        for col, i in enumerate(idx):
            grad[i] += 2 * wq * sum((Fq[r][col] * arg[r] for r in range(len(arg))
                                     if Fq[r][col]), F0)
    return J, grad


def cone_argument(c: ConeRow, x: list) -> list:
    d = [x[i] - gi for i, gi in zip(c.idx, fractions_of(c.g), strict=True)]
    return [a - hi for a, hi in zip(exact_matvec(fractions_of(c.F), d), fractions_of(c.h),
                                    strict=True)]


def exact_rollout(model: RowModel, u: list) -> list:
    """States z(0..N) of exact rational inputs, flattened."""
    Gq, Hq = fractions_of(model.G), fractions_of(model.H)
    z = fractions_of(model.z0)
    out = list(z)
    for l in range(model.N):
        ul = u[3 * l : 3 * l + 3]
        z = [a + b for a, b in zip(exact_matvec(Gq, z), exact_matvec(Hq, ul), strict=True)]
        out += z
    return out


def exact_violations(model: RowModel, x: list) -> tuple[Fraction, Fraction]:
    """(largest linear-row violation, largest cone violation in squared form) at x, exactly."""
    worst_lin, worst_cone = F0, F0
    for row in model.linear:
        m = exact_dot(fractions_of(row.a), [x[i] for i in row.idx]) - Fraction(row.b)
        worst_lin = max(worst_lin, -m)
    for c in model.cones:
        w = cone_argument(c, x)
        r = Fraction(c.r)
        excess = exact_dot(w, w) - r * r if r >= 0 else exact_dot(w, w) + r * r + 1
        worst_cone = max(worst_cone, excess)
    return worst_lin, worst_cone


def float_violations(model: RowModel, x: np.ndarray) -> tuple[float, float, float]:
    """:func:`exact_violations` in floating point, and the scale of its terms.

    Returns (largest linear-row violation, largest cone excess in squared
    form, sum of the rows' magnitudes ``|a||x| + |b|`` / ``||w||^2 + r^2``):
    a diagnostic and a pre-screen, never a certificate.
    """
    worst_lin, worst_cone, scale = 0.0, 0.0, 0.0
    if model.linear:
        for row in model.linear:
            xi = x[row.idx]
            worst_lin = max(worst_lin, float(row.b - row.a @ xi))
            scale = max(scale, float(np.abs(row.a) @ np.abs(xi)) + abs(row.b))
    for c in model.cones:
        w = c.F @ (x[c.idx] - c.g) - c.h
        ww = float(w @ w)
        excess = ww - c.r * c.r if c.r >= 0 else ww + c.r * c.r + 1
        worst_cone = max(worst_cone, excess)
        scale = max(scale, ww + c.r * c.r)
    return worst_lin, worst_cone, scale


def equality_residual(model: RowModel, x: list) -> tuple[list, list]:
    """(z0 - z(0), [G z(l) + H u(l) - z(l+1) for l < N]) exactly."""
    Gq, Hq = fractions_of(model.G), fractions_of(model.H)
    N = model.N
    z = [x[3 * N + 6 * l : 3 * N + 6 * l + 6] for l in range(N + 1)]
    r0 = [a - b for a, b in zip(fractions_of(model.z0), z[0], strict=True)]
    dyn = []
    for l in range(N):
        nxt = [a + b for a, b in zip(exact_matvec(Gq, z[l]), exact_matvec(Hq, x[3 * l : 3 * l + 3]),
                                     strict=True)]
        dyn.append([a - b for a, b in zip(nxt, z[l + 1], strict=True)])
    return r0, dyn
