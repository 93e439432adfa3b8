"""The constraint families, declared once: label, equation, kind, problems and every form.

Each labelled constraint family of Problems 2, 4, 5 and of the variants'
problems (``problem.constraints``, keyed by the label) has one
:class:`Family` here, in :data:`FAMILIES`, with its forms beside each other:

* **CVXPY** -- the constraint as solved, built by the problem classes named
  in :attr:`Family.problems` (``_constraints``; the reverse-convex rows as
  the half-planes of :mod:`gfc_verify.problems.convexify`);
* **numpy** -- :attr:`Family.margin`, the row margins on the paper's own
  (non-convex) inequality recomputed from the step's data, for a batch of
  plans (None where the solved row *is* the paper's row: the boxes, the
  cones, the equalities; their numpy form is the problem's
  :meth:`~gfc_verify.problems.p2_leader.LeaderProblem.evaluate`);
* **exact** -- :attr:`Family.exact`, one row decided in rational arithmetic
  on the recorded floats against the paper's inequality (is the exact
  margin below ``-bound``?), or :attr:`Family.refused`, the reason there is
  no exact model (a certificate is then refused with it, never skipped);
* **certification rows** -- :attr:`Family.rows`, the rows of the solved
  convex problem appended to a :class:`~gfc_verify.certify.rows.RowModel`
  (cones ``||F (x - g) - h|| <= r`` and half-planes ``a . x >= b``; None
  for the equalities (22.a)-(22.b), which the row model holds as ``z0``,
  ``G``, ``H``).

:mod:`gfc_verify.paper_rows` (numpy and exact decisions),
:mod:`gfc_verify.certify.rows` (:func:`~gfc_verify.certify.rows.row_model`)
and the reports read this registry; ``tests/test_families.py`` walks it:
every label of every problem of every variant is declared here, and the
forms agree with each other and with the CVXPY constraint's own violation.
Problems 1 and 3 are not here: their (21.a)-(21.b) and (34.a)-(34.b)
constrain the terminal gain K, not a plan, and are decided through eta's
closed form (``eta_nonpositive``, certified by its brackets).

The paper's inequalities (the numpy and exact forms):

* (22.f), (14.b), (15.b): ``||q - hat q_j|| >= 2R + mu_ij``, with
  ``mu_ij = (||hat q_i - hat q_j|| - 2R)/2`` recomputed from the assumed
  points (eq. (10)-(11), (15)), so the margin is
  ``||q - hat q_j|| - R - ||hat q_i - hat q_j||/2``;
* (22.g), (14.c), (15.c): the distance to the obstacle's axis segment
  ``{(c_x, c_y, h) : h in [h_min, h_max]}`` ``>= R + r_s`` (eq. (13) with
  Section 4.1's ``p_s^obst``): ``sqrt(d_xy^2 + d_h^2)``, ``d_h`` the
  height outside the span (zero inside; the horizontal distance there), as
  :func:`gfc_verify.metrics.run.obstacle_distances` measures (46);
* (22.e), (14.a), (15.a): ``mu_i - ||q - hat q_i||`` with ``mu_i = min_j mu_ij``
  recomputed (eq. (11), (15));
* (14.c+) (terminal-lqr): (13) (the segment distance) at the terminal law's first state
  ``z(N+1) = A_cl z(N) + G z_r(N) + H u_r(N) - A_cl z_r(N)``;
* (Xf) (terminal-lqr): ``x_a^T E_a^{-1} x_a <= 1`` per axis, on the
  design's ``E_a^{-1}`` (not its Cholesky factor), ``|dz| = 0`` on an
  equality axis;
* (X15.b), (X15.c) (exact-vo): the ray ``p(N) + t v(N)`` clear of the
  mid-point ray / the obstacle's ray for every t >= 0 (the non-convex
  inequality the variant's two half-planes approximate; (X15.c) on the
  infinite cylinder, the variant's row), through
  :func:`gfc_verify.problems.exact_vo.ray_clearance`, with the variant's
  convention that a relative speed below :data:`~gfc_verify.problems.exact_vo.STOPPED`
  does not move (:func:`~gfc_verify.problems.exact_vo.moving`);
* boxes (22.c), (22.d), (X22.c) and the equalities (22.a)-(22.b) are
  already the paper's rows.

Exactly: distances are compared squared, sums of square roots through
:func:`gfc_verify.exact_signs.sign_sqrt_sum`; no normal, mu or root is
built in floating point first.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from fractions import Fraction
from types import MappingProxyType
from typing import Any, Literal, get_args

import numpy as np

from gfc_verify.exact_signs import sign_sqrt_sum
from gfc_verify.problems.exact_vo import moving, ray_clearance
from gfc_verify.problems.p2_leader import pairwise_mu, ray_points

__all__ = [
    "KINDS",
    "Kind",
    "Family",
    "FAMILIES",
    "family",
    "clearance_below",
]

#: What a family is: an equality or half-plane of the data (affine), a box, a
#: second-order cone, a keep-out distance (reverse-convex: solved as half-planes)
#: or a velocity-obstacle row along a ray (reverse-convex too).
Kind = Literal["affine", "box", "cone", "keep-out", "VO"]

KINDS: tuple[Kind, ...] = get_args(Kind)

#: numpy form: (problem, data, z (..., N+1, 6), label) -> margins (..., rows).
MarginForm = Callable[[Any, Any, np.ndarray, str], np.ndarray]
#: exact form: (problem, data, u, z, label, row, bound) -> (beyond the bound, what was compared).
ExactForm = Callable[[Any, Any, np.ndarray, np.ndarray, str, int, Fraction], tuple[bool, str]]
#: certification rows: (problem, sink, label) -> None; the sink appends rows
#: (:class:`gfc_verify.certify.rows.RowSink`).
RowsForm = Callable[[Any, Any, str], None]


@dataclass(frozen=True, kw_only=True)
class Family:
    """One constraint family and its forms (module docstring).

    Attributes
    ----------
    label : str          the key in ``problem.constraints``, the paper's equation number
    equation : str       the inequality, as the paper (or the variant) states it
    kind : Kind
    unit : str           unit of its margins: ``"m"``, ``"m/s"`` or ``"1"`` (a level)
    problems : tuple     names of the problem classes whose ``_constraints`` build it
    margin : callable or None  numpy form on the paper's inequality; None: the solved row is it
    exact : callable or None   exact form; None when there is no exact model, and then
    refused : str        says why (certificates are refused with it)
    rows : callable or None    certification rows; None: an equality of the row model
    """

    label: str
    equation: str
    kind: Kind
    unit: str
    problems: tuple[str, ...]
    margin: MarginForm | None = None
    exact: ExactForm | None = None
    refused: str = ""
    rows: RowsForm | None = None

    def __post_init__(self) -> None:
        problems = []
        if self.kind not in KINDS:
            problems.append(f"kind {self.kind!r} not one of {KINDS}")
        if (self.exact is None) == (not self.refused.strip()):
            problems.append("exactly one of exact and refused (the reason) is needed")
        if self.kind in ("keep-out", "VO") and self.margin is None:
            problems.append("a reverse-convex family needs its paper margin (its solved row is "
                            "a half-plane, not the paper's)")
        if self.rows is None and self.kind != "affine":
            problems.append("only an equality of the row model may have no certification rows")
        if not self.problems:
            problems.append("no problem class builds it")
        if problems:
            raise ValueError(f"constraint family {self.label}: " + "; ".join(problems))

    @property
    def recomputed(self) -> bool:
        """Whether the paper's row is recomputed from the data (else the solved row is it)."""
        return self.margin is not None

    def paper(self, problem, data, z: np.ndarray) -> np.ndarray:
        """The numpy form: margins (..., rows) on the paper's inequality for plans ``z``."""
        return self.margin(problem, data, z, self.label)

    def decide(self, problem, data, u, z, row: int, bound: Fraction) -> tuple[bool | None, str]:
        """The exact form on one row (None and the reason when there is no exact model)."""
        if self.exact is None:
            return None, f"no exact model for {self.label}: {self.refused}"
        return self.exact(problem, data, u, z, self.label, row, bound)


# ================================================================== geometry
# Every numpy helper takes ``data`` and ``z`` with any leading batch axes
# (steps of one agent, stacked: :func:`gfc_verify.paper_rows.paper_rows_batch`)
# before the per-step shapes of :class:`~gfc_verify.problems.p2_leader.LeaderData`;
# the rows are pointwise in the batch, so one call evaluates every step.
def _mid_rays(problem, data):
    """(X15.b): mid-point of the own and each neighbour's assumed ray at k+N: (c, w)."""
    N = problem.N
    nb = data.z_hat_nb[..., :, N, :]
    own = data.z_hat[..., N, None, :]
    return (own[..., 0:3] + nb[..., 0:3]) / 2.0, (own[..., 3:6] + nb[..., 3:6]) / 2.0


def _next_state_offset(problem, data) -> np.ndarray:
    """(14.c+): ``G z_r(N) + H u_r(N) - A_cl z_r(N)``, so z(N+1) = A_cl z(N) + offset."""
    N, A = problem.N, problem.design.A_cl
    zr, ur = data.z_ref[..., N, :], data.u_ref[..., N, :]
    return zr @ problem.G.T + ur @ problem.H.T - zr @ A.T


def _points(problem, data, z, label):
    """Evaluated points, their centres and the assumed own points of a distance family.

    Returns ``(q, c, q_hat)``: ``q`` (..., L, d), ``c`` (..., rows, L, d)
    (one block per neighbour/obstacle, the solved family's order), ``q_hat``
    (..., L, d) (None for obstacles, whose ``q`` is 3-D and ``c`` the axis in
    (x, y)).
    """
    N, t = problem.N, problem.ray_t
    if label in ("(22.f)", "(14.b)", "(22.e)", "(14.a)"):
        ls = np.arange(N) if label in ("(22.f)", "(22.e)") else np.array([N])
        return z[..., ls, 0:3], data.z_hat_nb[..., :, ls, 0:3], data.z_hat[..., ls, 0:3]
    if label in ("(15.b)", "(15.a)"):
        return (ray_points(z[..., N, :], t), ray_points(data.z_hat_nb[..., :, N, :], t),
                ray_points(data.z_hat[..., N, :], t))
    if label in ("(22.g)", "(14.c)"):
        ls = np.arange(N) if label == "(22.g)" else np.array([N])
        return z[..., ls, 0:3], data.obs_centre[..., :, ls, :], None
    if label == "(15.c)":
        ray_o = (data.obs_centre[..., :, N, None, :]
                 + t[:, None] * data.obs_velocity[..., :, None, :])
        return ray_points(z[..., N, :], t)[..., 0:3], ray_o, None
    if label == "(14.c+)":
        q = (z[..., N, :] @ problem.design.A_cl.T + _next_state_offset(problem, data))
        c = data.obs_centre[..., :, N, :] + problem.Ts * data.obs_velocity
        return q[..., None, 0:3], c[..., None, :], None
    raise KeyError(label)


def _flat(rows: np.ndarray) -> np.ndarray:
    """(..., blocks, L) -> (..., blocks * L): block (neighbour/obstacle) major."""
    return rows.reshape(rows.shape[:-2] + (-1,))


def _ray_rows(problem, data, z, label):
    """(X15.b)/(X15.c): relative ray origin, direction and radius per neighbour/obstacle."""
    N = problem.N
    own = z[..., N, None, :]
    if label == "(X15.b)":
        c, w = _mid_rays(problem, data)
        return own[..., 0:3] - c, own[..., 3:6] - w, np.full(c.shape[-2], problem.R)
    c, v = data.obs_centre[..., :, N, :], data.obs_velocity
    return own[..., 0:2] - c, own[..., 3:5] - v, problem.R + problem.obstacle_radii


def _terminal():
    # terminal_lqr imports python-control (and with it matplotlib); only the
    # terminal-lqr families need it, so the simulation loop and reports stay light
    from gfc_verify.problems import terminal_lqr

    return terminal_lqr


def _xf_axes(problem):
    eq = np.array(problem.design.equality_axes, dtype=bool)
    return np.flatnonzero(~eq), np.flatnonzero(eq)


# ---------------------------------------------------------------- numpy forms
def _pair_margin(problem, data, z, label) -> np.ndarray:
    """(22.f), (14.b), (15.b): ``||q - hat q_j|| - (2R + mu_ij)``, neighbour major."""
    q, c, q_hat = _points(problem, data, z, label)
    mu = pairwise_mu(q_hat[..., None, :, :], c, problem.R)
    return _flat(np.linalg.norm(q[..., None, :, :] - c, axis=-1) - (2 * problem.R + mu))


def _compat_margin(problem, data, z, label) -> np.ndarray:
    """(22.e), (14.a), (15.a): ``min_j mu_ij - ||q - hat q_i||``."""
    q, c, q_hat = _points(problem, data, z, label)
    mu = pairwise_mu(q_hat[..., None, :, :], c, problem.R).min(axis=-2)
    return mu - np.linalg.norm(q - q_hat, axis=-1)


def _obstacle_margin(problem, data, z, label) -> np.ndarray:
    """(22.g), (14.c), (15.c), (14.c+): distance to the axis segment less R + r_s."""
    q, c, _ = _points(problem, data, z, label)
    r = (problem.R + problem.obstacle_radii)[:, None]
    lo, hi = problem.obstacle_heights[:, 0:1], problem.obstacle_heights[:, 1:2]
    # the distance to the axis segment of eq. (13): horizontal beside it, to
    # the nearer end point above or below it
    d_xy = np.linalg.norm(q[..., None, :, 0:2] - c, axis=-1)
    h = q[..., None, :, 2]
    d_h = np.maximum(np.maximum(lo - h, h - hi), 0.0)
    return _flat(np.hypot(d_xy, d_h) - r)


def _ray_margin(problem, data, z, label) -> np.ndarray:
    """(X15.b), (X15.c): ray clearance for every t >= 0 less the radius."""
    dq, dw, r = _ray_rows(problem, data, z, label)
    return ray_clearance(dq, moving(dw))[0] - r


def _xf_margin(problem, data, z, label) -> np.ndarray:
    """(Xf): ``1 - sqrt(x_a' E_a^-1 x_a)`` per ellipse axis, then ``-|dz|`` on equality axes."""
    dz = z[..., problem.N, :] - data.z_ref[..., problem.N, :]
    ax, eq = _xf_axes(problem)
    levels = _terminal().terminal_set_levels(problem.design.E_inv, dz)
    eq_states = np.array([i for a in eq for i in _terminal().AXIS_STATES[a]], dtype=int)
    return np.concatenate([1.0 - np.sqrt(np.maximum(levels[..., ax], 0.0)),
                           -np.abs(dz[..., eq_states])], axis=-1)


# ---------------------------------------------------------------- exact forms
def _q(x) -> Fraction:
    return Fraction(float(x))


def _qv(a) -> list[Fraction]:
    return [Fraction(float(v)) for v in np.ravel(a)]


def _sq(a: list, b: list) -> Fraction:
    return sum(((x - y) ** 2 for x, y in zip(a, b, strict=True)), Fraction(0))


def _exact_point(problem, data, z, label, r):
    """Exact rational (q, c, q_hat, radius) of row ``r`` of a distance family."""
    N, R = problem.N, _q(problem.R)
    Ts = _q(problem.Ts)
    if label in ("(22.f)", "(22.e)", "(22.g)"):
        n_l = N
    else:
        n_l = 1 if label in ("(14.b)", "(14.a)", "(14.c)", "(14.c+)") else problem.vo_steps
    if label in ("(22.e)", "(14.a)", "(15.a)"):
        j, idx = None, r
    else:
        j, idx = divmod(r, n_l)
    ray = label in ("(15.a)", "(15.b)", "(15.c)")
    t = Ts * (idx + 1) if ray else None
    l = N if label in ("(14.a)", "(14.b)", "(14.c)") or ray else idx

    def point(state, dims=3):
        p = _qv(state[0:dims])
        if not ray:
            return p
        return [a + t * b for a, b in zip(p, _qv(state[3 : 3 + dims]), strict=True)]

    if label in ("(22.f)", "(14.b)", "(15.b)", "(22.e)", "(14.a)", "(15.a)"):
        q, q_hat = point(z[l]), point(data.z_hat[l])
        nbs = [point(data.z_hat_nb[m, l]) for m in range(data.z_hat_nb.shape[0])]
        return q, (nbs if j is None else nbs[j]), q_hat, R
    s = j
    radius = R + _q(problem.obstacle_radii[s])
    if label == "(14.c+)":
        A = problem.design.A_cl
        zq, off = _qv(z[N]), _qv(_exact_offset(problem, data))
        q = [sum((_q(A[i, c]) * zq[c] for c in range(6)), Fraction(0)) + off[i]
             for i in range(3)]
        c = [_q(data.obs_centre[s, N, i]) + Ts * _q(data.obs_velocity[s, i]) for i in range(2)]
        return q, c, None, radius
    if label == "(15.c)":
        c = [_q(data.obs_centre[s, N, i]) + t * _q(data.obs_velocity[s, i]) for i in range(2)]
        return point(z[l]), c, None, radius
    return point(z[l]), _qv(data.obs_centre[s, l]), None, radius


def _obstacle_index(problem, label: str, row: int) -> int:
    """The obstacle of row ``row`` of an obstacle family (rows obstacle major)."""
    n_l = {"(22.g)": problem.N, "(14.c)": 1, "(14.c+)": 1}.get(label, problem.vo_steps)
    return row // n_l


def _height_excess(h: Fraction, lo: float, hi: float) -> Fraction:
    """Exact distance of height ``h`` outside ``[lo, hi]`` (zero inside; infinite ends allowed)."""
    below = _q(lo) - h if np.isfinite(lo) else Fraction(0)
    above = h - _q(hi) if np.isfinite(hi) else Fraction(0)
    return max(below, Fraction(0), above)


def _exact_offset(problem, data):
    """The (14.c+) offset, exactly: ``G z_r(N) + H u_r(N) - A_cl z_r(N)`` in rationals."""
    N = problem.N
    zr, ur = _qv(data.z_ref[N]), _qv(data.u_ref[N])
    G, H, A = problem.G, problem.H, problem.design.A_cl
    return [sum((_q(G[i, c]) * zr[c] - _q(A[i, c]) * zr[c] for c in range(6)), Fraction(0))
            + sum((_q(H[i, c]) * ur[c] for c in range(3)), Fraction(0)) for i in range(6)]


def clearance_below(dq: list, dw: list, level: Fraction) -> bool:
    """Exact: ``min_{t >= 0} ||dq + t dw|| < level`` (level > 0), for rational ``dq``, ``dw``.

    The squared clearance ``dq.dq - (dq.dw)^2 / dw.dw`` where the ray
    approaches (``dq.dw < 0``), else ``dq.dq``, compared with ``level^2``
    after multiplying by ``dw.dw > 0``: no division, no root.
    """
    qq = sum((x * x for x in dq), Fraction(0))
    qw = sum((x * y for x, y in zip(dq, dw, strict=True)), Fraction(0))
    ww = sum((x * x for x in dw), Fraction(0))
    if ww == 0 or qw >= 0:
        return qq < level * level
    # squared clearance qq - qw^2/ww, compared after multiplying by ww > 0
    return qq * ww - qw * qw < level * level * ww


def _box_exact(problem, data, u, z, label, row, b):
    N = problem.N
    if label == "(X22.c)":
        a = row
        val, cap = _q(z[N, 3 + a]), min(_q(problem.v_max[a]), _q(problem.u_max[a]))
    else:
        l, a = divmod(row, 3)
        val = _q(z[l, 3 + a] if label == "(22.c)" else u[l, a])
        cap = _q((problem.v_max if label == "(22.c)" else problem.u_max)[a])
    return abs(val) > cap + b, "exact: |component| exceeds the box by more than the error bound"


def _equality_exact(problem, data, u, z, label, row, b):
    N = problem.N
    if label == "(22.a)":
        res = _q(z[0, row]) - _q(data.z0[row])
    else:
        i, l = divmod(row, N)  # evaluate's rows: component major, then l
        zl, ul = _qv(z[l]), _qv(u[l])
        nxt = (sum((_q(problem.G[i, c]) * zl[c] for c in range(6)), Fraction(0))
               + sum((_q(problem.H[i, c]) * ul[c] for c in range(3)), Fraction(0)))
        res = nxt - _q(z[l + 1, i])
    return abs(res) > b, f"exact rational residual of {label} > its error bound"


def _xf_exact(problem, data, u, z, label, row, b):
    N = problem.N
    ax, eq = _xf_axes(problem)
    AXIS_STATES = _terminal().AXIS_STATES
    dz = [x - y for x, y in zip(_qv(z[N]), _qv(data.z_ref[N]), strict=True)]
    if row < ax.size:
        a = int(ax[row])
        ip, iv = AXIS_STATES[a]
        x = [dz[ip], dz[iv]]
        E = [[_q(v) for v in r_] for r_ in problem.design.E_inv[a]]
        level = sum((x[i] * E[i][j] * x[j] for i in range(2) for j in range(2)), Fraction(0))
        return level > (1 + b) ** 2, "exact: x_a' E_a^-1 x_a > (1 + error bound)^2"
    comps = [i for a in eq for i in AXIS_STATES[a]]
    return abs(dz[comps[row - ax.size]]) > b, "exact: |dz| on an equality axis > bound"


def _ray_exact(problem, data, u, z, label, row, b):
    N, R = problem.N, _q(problem.R)
    _, dw_f, _ = _ray_rows(problem, data, z, label)
    stopped = not moving(dw_f[row][None])[0].any()  # the variant's convention, a threshold
    if label == "(X15.b)":
        c = [(x + y) / 2 for x, y in zip(_qv(data.z_hat[N, 0:3]),
                                         _qv(data.z_hat_nb[row, N, 0:3]), strict=True)]
        w = [(x + y) / 2 for x, y in zip(_qv(data.z_hat[N, 3:6]),
                                         _qv(data.z_hat_nb[row, N, 3:6]), strict=True)]
        dq = [x - y for x, y in zip(_qv(z[N, 0:3]), c, strict=True)]
        dw = [x - y for x, y in zip(_qv(z[N, 3:6]), w, strict=True)]
        radius = R
    else:
        dq = [x - y for x, y in zip(_qv(z[N, 0:2]), _qv(data.obs_centre[row, N]), strict=True)]
        dw = [x - y for x, y in zip(_qv(z[N, 3:5]), _qv(data.obs_velocity[row]), strict=True)]
        radius = R + _q(problem.obstacle_radii[row])
    if stopped:
        dw = [Fraction(0)] * len(dw)
    level = radius - b
    return (level > 0 and clearance_below(dq, dw, level),
            "exact: squared ray clearance (t >= 0) < (radius - error bound)^2")


def _compat_exact(problem, data, u, z, label, row, b):
    q, c, q_hat, _ = _exact_point(problem, data, z, label, row)
    R = _q(problem.R)
    # 2 (mu_i - ||q - hat q|| + b) = min_j (||hat q - hat q_j|| - 2R) - 2||q - hat q|| + 2b
    D = _sq(q, q_hat)
    below = any(sign_sqrt_sum(2 * b - 2 * R, 1, _sq(q_hat, qj), -2, D) < 0 for qj in c)
    return below, "exact sign of mu_i - ||q - hat q|| + bound (square roots squared away)"


def _pair_exact(problem, data, u, z, label, row, b):
    q, c, q_hat, _ = _exact_point(problem, data, z, label, row)
    # ||q - hat q_j|| - R - ||hat q - hat q_j||/2 + b
    s = sign_sqrt_sum(b - _q(problem.R), 1, _sq(q, c), Fraction(-1, 2), _sq(q_hat, c))
    return s < 0, "exact: ||q - hat q_j|| < 2R + mu_ij - bound (square roots squared away)"


def _obstacle_exact(problem, data, u, z, label, row, b):
    q, c, _, radius = _exact_point(problem, data, z, label, row)
    lo, hi = problem.obstacle_heights[_obstacle_index(problem, label, row)]
    d_h = _height_excess(q[2], lo, hi)
    level = radius - b
    return (level > 0 and _sq(q[0:2], c) + d_h * d_h < level * level,
            "exact: squared distance to the axis segment < (R + r_s - error bound)^2")


# ------------------------------------------------------- certification rows
# Each appends the family's rows, in the order of the CVXPY constraint's own
# entries, to a sink (gfc_verify.certify.rows.RowSink) that holds the column
# maps of x = [u, z], the problem's Parameter values and the row lists.
def _box_rows(problem, s, label) -> None:
    """(22.c) ``|v(l)| <= v_max`` and (22.d) ``|u(l)| <= u_max``: one 1-D cone per entry."""
    for l in range(problem.N):
        for a in range(3):
            if label == "(22.c)":
                s.cone(label, s.z_cols(l)[3 + a : 4 + a], s.one, [0.0], [0.0], problem.v_max[a])
            else:
                s.cone(label, s.u_cols(l)[a : a + 1], s.one, [0.0], [0.0], problem.u_max[a])


def _terminal_box_rows(problem, s, label) -> None:
    """(X22.c) ``|v(N)| <= min(v_max, u_max)``."""
    cap = np.minimum(problem.v_max, problem.u_max)
    for a in range(3):
        s.cone(label, s.z_cols(problem.N)[3 + a : 4 + a], s.one, [0.0], [0.0], cap[a])


def _compat_rows(problem, s, label) -> None:
    """(22.e), (14.a): ``||p(l) - hat p(l)|| <= mu(l)``; (15.a) along the ray."""
    N, par = problem.N, problem.par
    if label == "(15.a)":
        W = problem.vo_steps
        ray_map = problem._ray_map().reshape(W, 3, 6)
        ray_hat, mu_ray = s.value(par["ray_hat"]).reshape(W, 3), s.value(par["mu_ray"])
        for t in range(W):
            s.cone(label, s.z_cols(N), ray_map[t], np.zeros(6), ray_hat[t], mu_ray[t])
        return
    p_hat, mu = s.value(par["p_hat"]), s.value(par["mu"])
    for l in (range(N) if label == "(22.e)" else (N,)):
        s.cone(label, s.z_cols(l, slice(0, 3)), s.eye3, p_hat[l], np.zeros(3), mu[l])


def _half_plane_rows(A_key: str, b_key: str, tiled: bool) -> RowsForm:
    """The rows ``a_r . z(l_r) >= b_r`` of Parameters ``A_key``, ``b_key``.

    ``tiled``: the rows of (22.f)/(22.g), one per neighbour/obstacle and
    l < N (row r acts on z(r mod N)); otherwise every row acts on z(N).
    """
    def rows(problem, s, label) -> None:
        N = problem.N
        s.half_planes(label, problem.par[A_key], problem.par[b_key],
                      (lambda r: s.z_cols(r % N)) if tiled else (lambda r: s.z_cols(N)))
    return rows


def _state_rows(problem, s, label) -> None:
    """(30) ``||z(l) - hat z(l)|| <= nu(N-1)``, (31) at l = N, (32) along the extension."""
    N, par = problem.N, problem.par
    if label == "(32)":
        W = problem.vo_steps
        maps = problem._hold_maps().reshape(W, 6, 6)
        hat = s.value(par["ray_state_hat"]).reshape(W, 6)
        nu_ray = s.value(par["nu_ray"])
        for t in range(W):
            s.cone(label, s.z_cols(N), maps[t], np.zeros(6), hat[t], nu_ray[t])
        return
    z_hat, nu = s.value(par["z_hat"]), s.value(par["nu"])
    if label == "(30)":
        for l in range(N):
            s.cone(label, s.z_cols(l), s.eye6, z_hat[l], np.zeros(6), nu[0])
    else:
        s.cone(label, s.z_cols(N), s.eye6, z_hat[N], np.zeros(6), nu[1])


def _xf_rows(problem, s, label) -> None:
    """(Xf): ``||L_a^T dz_a(N)|| <= 1`` per ellipse axis, ``|dz| <= 0`` on an equality axis."""
    N = problem.N
    eq = np.asarray(problem.design.equality_axes, dtype=bool)
    xf, z_ref_N = problem._xf_map, s.z_ref[N]
    for a in np.flatnonzero(~eq):
        s.cone(label, s.z_cols(N), xf[2 * a : 2 * a + 2], z_ref_N, np.zeros(2), 1.0)
    for a in np.flatnonzero(eq):  # X_f = {0} on this axis: |dz| <= 0
        for i in (a, 3 + a):
            s.cone(label, s.z_cols(N)[i : i + 1], s.one, z_ref_N[i : i + 1], [0.0], 0.0)


# ================================================================ the registry
_P2 = ("LeaderProblem",)
_P4 = ("FollowerProblem",)
_LQR = ("TerminalSetMixin",)
_XVO = ("_ExactVO",)
_NU = ("nu of {} is the root of a nu^2 + b nu = S/M with b a sum of maxima of norms; "
       "no exact model of the root, only its float value")

_DECLARED = (
    Family(label="(22.a)", equation="z_i(k|k) = z_i(k)", kind="affine", unit="m",
           problems=_P2, exact=_equality_exact),
    Family(label="(22.b)", equation="z_i(k+l+1|k) = G z_i(k+l|k) + H u_i(k+l|k), l < N (3)",
           kind="affine", unit="m", problems=_P2, exact=_equality_exact),
    Family(label="(22.c)", equation="|v_i(k+l|k)| <= v_max, l < N (Z_i)", kind="box",
           unit="m/s", problems=_P2, exact=_box_exact, rows=_box_rows),
    Family(label="(22.d)", equation="|u_i(k+l|k)| <= u_max, l < N (U_i)", kind="box",
           unit="m/s", problems=_P2, exact=_box_exact, rows=_box_rows),
    Family(label="(22.e)", equation="||p_i(k+l|k) - hat p_i(k+l)|| <= mu_i(k+l) = min_j "
           "mu_ij(k+l), l < N (11)", kind="cone", unit="m", problems=_P2,
           margin=_compat_margin, exact=_compat_exact, rows=_compat_rows),
    Family(label="(22.f)", equation="||p_i(k+l|k) - hat p_j(k+l)|| >= 2R + mu_ij(k+l), "
           "l < N (10)", kind="keep-out", unit="m", problems=_P2, margin=_pair_margin,
           exact=_pair_exact, rows=_half_plane_rows("A_f", "b_f", tiled=True)),
    Family(label="(22.g)", equation="dist(p_i(k+l|k), axis segment of obstacle s at k+l) >= "
           "R + r_s, l < N (13)", kind="keep-out", unit="m", problems=_P2,
           margin=_obstacle_margin, exact=_obstacle_exact,
           rows=_half_plane_rows("A_g", "b_g", tiled=True)),
    Family(label="(14.a)", equation="(22.e) at l = N", kind="cone", unit="m", problems=_P2,
           margin=_compat_margin, exact=_compat_exact, rows=_compat_rows),
    Family(label="(14.b)", equation="(22.f) at l = N", kind="keep-out", unit="m", problems=_P2,
           margin=_pair_margin, exact=_pair_exact,
           rows=_half_plane_rows("A_14b", "b_14b", tiled=False)),
    Family(label="(14.c)", equation="(22.g) at l = N", kind="keep-out", unit="m", problems=_P2,
           margin=_obstacle_margin, exact=_obstacle_exact,
           rows=_half_plane_rows("A_14c", "b_14c", tiled=False)),
    Family(label="(15.a)", equation="(22.e) along the velocity-hold ray p(N) + t v(N), "
           "t = Ts..W Ts, with mu'", kind="cone", unit="m", problems=_P2,
           margin=_compat_margin, exact=_compat_exact, rows=_compat_rows),
    Family(label="(15.b)", equation="||ray_i(t) - hat ray_j(t)|| >= 2R + mu'_ij(t), "
           "t = Ts..W Ts", kind="VO", unit="m", problems=_P2, margin=_pair_margin,
           exact=_pair_exact, rows=_half_plane_rows("A_15b", "b_15b", tiled=False)),
    Family(label="(15.c)", equation="dist(ray_i(t), obstacle axis p_s(k+N) + t v_s) >= R + r_s, "
           "t = Ts..W Ts", kind="VO", unit="m", problems=_P2, margin=_obstacle_margin,
           exact=_obstacle_exact, rows=_half_plane_rows("A_15c", "b_15c", tiled=False)),
    Family(label="(30)", equation="||z_i(k+l|k) - hat z_i(k+l)|| <= nu_i(k, N-1), l < N",
           kind="cone", unit="m", problems=_P4, refused=_NU.format("(30)"), rows=_state_rows),
    Family(label="(31)", equation="||z_i(k+N|k) - hat z_i(k+N)|| <= nu_i(k, N)",
           kind="cone", unit="m", problems=_P4, refused=_NU.format("(31)"), rows=_state_rows),
    Family(label="(32)", equation="||M_t (z_i(k+N|k) - hat z_i(k+N))|| <= nu'_i(k, N, t), "
           "t = Ts..W Ts", kind="cone", unit="m", problems=_P4,
           refused="nu' of (32) is the root of a quadratic in maxima of norms of the "
                   "velocity-hold extension (or ||M_t||_2 nu for (32')); no exact model, only "
                   "its float value", rows=_state_rows),
    Family(label="(Xf)", equation="x_a' E_a^-1 x_a <= 1 per axis a, x_a = (z(N) - z_r(N))_a; "
           "x_a = 0 on an equality axis (terminal-lqr)", kind="cone", unit="1",
           problems=_LQR, margin=_xf_margin, exact=_xf_exact, rows=_xf_rows),
    Family(label="(14.c+)", equation="(13) at z(N+1) = A_cl z(N) + G z_r(N) + H u_r(N) - "
           "A_cl z_r(N) (terminal-lqr)", kind="keep-out", unit="m", problems=_LQR,
           margin=_obstacle_margin, exact=_obstacle_exact,
           rows=_half_plane_rows("A_14c+", "b_14c+", tiled=False)),
    Family(label="(14.a+)", equation="n_ij . (q_i(N+1) - m_ij) >= R, the mid-plane of the "
           "assumed appended points (terminal-lqr's half-plane)", kind="affine", unit="m",
           problems=_LQR,
           refused="terminal-lqr's own half-plane towards (14.a)-(14.b) one step later, not an "
                   "inequality of the paper: decided as solved; the paper's (14.a)/(14.b) are "
                   "checked on their own rows",
           rows=_half_plane_rows("A_14a+", "b_14a+", tiled=False)),
    Family(label="(X15.b)", equation="min_{t >= 0} ||(p(N) - c_ij) + t (v(N) - w_ij)|| >= R, "
           "(c_ij, w_ij) the mid-point of the assumed rays (exact-vo)", kind="VO", unit="m",
           problems=_XVO, margin=_ray_margin, exact=_ray_exact,
           rows=_half_plane_rows("A_xb", "b_xb", tiled=False)),
    Family(label="(X15.c)", equation="min_{t >= 0} ||(p(N) - p_s) + t (v(N) - v_s)||_xy >= "
           "R + r_s (exact-vo)", kind="VO", unit="m", problems=_XVO, margin=_ray_margin,
           exact=_ray_exact, rows=_half_plane_rows("A_xc", "b_xc", tiled=False)),
    Family(label="(X22.c)", equation="|v(N)| <= min(v_max, u_max) (exact-vo)", kind="box",
           unit="m/s", problems=_XVO, exact=_box_exact, rows=_terminal_box_rows),
)

#: Every constraint family by label, in the order the row model lists their rows.
FAMILIES: Mapping[str, Family] = MappingProxyType({f.label: f for f in _DECLARED})


def family(label: str) -> Family:
    """The declared family of ``label``.

    Raises
    ------
    KeyError
        For a label no family declares (a problem built a constraint this
        registry does not know: its forms are missing, so it cannot be
        checked or certified).
    """
    try:
        return FAMILIES[label]
    except KeyError:
        raise KeyError(f"no constraint family {label} is declared in gfc_verify.families "
                       f"(known: {', '.join(FAMILIES)})") from None
