"""Problems 2, 4 and 5 with the exact velocity-obstacle window: (15) for every t >= 0.

The paper's VO rows (15.a)-(15.c) ask the velocity-hold ray
``p(N) + t v(N)`` to stay clear of the neighbours' and obstacles' rays for
``t = Ts, 2Ts, ...``; a solver gets the finite window ``t = Ts..W Ts``
(erratum E8), whose last row has no antecedent at the previous step, so the
shifted candidate can break it (step F4 of ``proofs/theorem1.md``).  Here
the whole family ``t >= 0`` is imposed through a finite convex
representation (``proofs/variant-exact-vo.md``): for a unit normal ``n``
fixed for the ray,

    n . (q + t w) >= r  for every t >= 0   <=>   n . q >= r  and  n . w >= 0,

and ``n . x <= ||x||`` makes it an inner approximation of
``||q + t w|| >= r`` for every t >= 0.  The families, replacing (15.a)-(15.c)::

    (X15.b)  n_ij . (p(N) - c_ij) >= R,       n_ij . (v(N) - w_ij) >= 0    each j it avoids
    (X15.c)  n_s . (p(N) - p_s) >= R + r_s,   n_s . (v(N) - v_s) >= 0      each obstacle s (x, y)
    (X22.c)  |v(N)| <= min(v_max, u_max)                                  the terminal velocity

with ``c_ij = (hat p_i(N) + hat p_j(N))/2`` and ``w_ij = (hat v_i(N) + hat
v_j(N))/2`` the mid-point of the two assumed rays (so i and j, which compute
the same plane from the same exchanged data with opposite normals, each keep
R on their side: their rays stay 2R apart for every t >= 0), ``p_s``,
``v_s`` the obstacle's axis and velocity at k+N (horizontal components).
(X22.c) closes the box gap F2: the candidate's appended input u = v(N) and
its new last state must lie in U and Z.

Precision.  A velocity row met only up to the solve's residual eps lets the
ray drift eps per second towards the keep-out region: a ray of a nearly
stopped agent can cross an obstacle 1e7 s ahead, and the shifted candidate
inherits that (``paper-4.1``: 5 mm at (X15.c), k = 16, from a solve accurate
to 3e-9).  :meth:`margin_amplification` reports the factor ``1 + t* + Ts``
by which a candidate's position row can be off (t* the time of the nearest
point of its ray), so the claims' error bounds carry it.  An inward margin
on the velocity rows would remove the drift but makes a hovering agent
between two obstacles infeasible (both rows ask it to move away).

The normal of each ray pair is the direction of the point of the *assumed*
relative ray ``dq + t dw`` (t >= 0) nearest the origin (``dq``, ``dw``: the
assumed relative position and velocity at k+N).  With this rule the shifted
candidate meets every (X15) row at k+1 by construction whenever the plans at
k met theirs and the obstacle moves uniformly: its relative ray is a tail of
the one planned at k, whose distance from the origin was >= the radius, and
at the nearest point the ray is not approaching (``n . dw >= 0``).  (15.a),
the compatibility of the ray that the mu-chain (12) needed, is not needed by
the mid-point plane and is dropped, as are (15.b), (15.c); ``vo_steps`` then
only sizes (32) of the follower problems, and (X15) is imposed whatever it is.

Built once per agent with :class:`cvxpy.Parameter` (DPP, tested), solved
like Problem 2 through :mod:`gfc_verify.problems.compiled`.
"""

from __future__ import annotations

import numpy as np

from gfc_verify.problems.convexify import unit_normals
from gfc_verify.problems.cvxpy_names import lazy_cvxpy as cp
from gfc_verify.problems.p2_leader import LeaderProblem
from gfc_verify.problems.p4_follower_member import FollowerProblem
from gfc_verify.problems.p5_follower_group import GroupFollowerProblem
from gfc_verify.problems.params import assign
from gfc_verify.tolerances import GEOMETRY_ATOL

__all__ = [
    "EXACT_VO_LABELS",
    "REPLACED_LABELS",
    "STOPPED",
    "moving",
    "ray_normals",
    "ray_clearance",
    "ExactVOLeaderProblem",
    "ExactVOFollowerProblem",
    "ExactVOGroupFollowerProblem",
]

#: Families the exact window adds, with their meaning (``proofs/variant-exact-vo.md``).
EXACT_VO_LABELS: dict[str, str] = {
    "(X15.b)": "collision avoidance along the whole velocity-hold ray, t >= 0 (mid-point plane)",
    "(X15.c)": "obstacle avoidance along the whole velocity-hold ray, t >= 0 (relative velocity)",
    "(X22.c)": "terminal velocity |v(N)| <= min(v_max, u_max)",
}

# A clearance below this (m) counts as zero: the rays meet.
_TINY = 1e-12

#: Relative speed (m/s) below which a ray's normal is taken as if it did not move
#: (:func:`ray_normals`): the solver's feasibility floor, GEOMETRY_ATOL in m/s.  The
#: shifted candidate then meets the velocity row up to this speed (within precision).
STOPPED = GEOMETRY_ATOL


def moving(dw: np.ndarray) -> np.ndarray:
    """``dw`` with the relative velocities below :data:`STOPPED` set to zero."""
    slow = np.linalg.norm(dw, axis=-1, keepdims=True) < STOPPED
    return np.where(slow, 0.0, dw)

#: The paper's finite-window families the exact window replaces.
REPLACED_LABELS = ("(15.a)", "(15.b)", "(15.c)")


def ray_normals(dq: np.ndarray, dw: np.ndarray) -> np.ndarray:
    """Unit direction of the point of the ray ``dq + t dw``, t >= 0, nearest the origin.

    Parameters
    ----------
    dq, dw : ndarray, shape (..., d)
        Relative position and velocity (the ray's origin and direction).

    Returns
    -------
    ndarray, shape (..., d)
        ``q*/||q*||`` with ``q* = dq + t* dw`` (:func:`ray_clearance`);
        ``dw``'s direction where ``q* = 0`` (the rays meet; a fixed unit
        vector if ``dw = 0`` too).  A relative velocity below
        :data:`STOPPED` counts as zero (``t* = 0``, ``n = dq/||dq||``): the
        nearest point of a ray that barely moves lies ~1/||dw|| ahead in the
        direction of the solver's noise.  Otherwise
        ``n . dw >= 0`` and ``n . dq = ||q*||``: the normal that gives the
        ray its true clearance, and the one the proof's step X2 uses.
    """
    d, t = ray_clearance(dq, moving(dw))
    n = unit_normals(dq + t[..., None] * dw, np.zeros_like(dq))
    # the rays meet (q* = 0): any normal is as bad; dw's keeps n . dw >= 0
    return np.where((d > _TINY)[..., None], n, unit_normals(dw, np.zeros_like(dw)))


def ray_clearance(dq: np.ndarray, dw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``min_{t >= 0} ||dq + t dw||`` along the last axis, and the minimising t.

    The true (non-convex) distance of a relative ray from the origin, in
    closed form: ``t* = max(0, -dq.dw/||dw||^2)`` (0 where ``dw = 0``).
    """
    ww = np.sum(dw * dw, axis=-1, keepdims=True)
    qw = np.sum(dq * dw, axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(ww > 0, np.maximum(0.0, -qw / np.where(ww > 0, ww, 1.0)), 0.0)
    return np.linalg.norm(dq + t * dw, axis=-1), t[..., 0]


class _ExactVO:
    """The exact window on top of a Problem 2 / 4 / 5 class (the paper's (15) left out).

    Like every problem it has ``boundary_tol = TANGENT_SWITCH_TOL``: an
    assumed point inside a keep-out region by no more than a solve's error
    keeps the normal through its nearest boundary point, so the shifted
    candidate meets (22.f)-(22.g) and (14.b)-(14.c) with its true margin
    (with 0 the rule switches to the tangent from z(k) there and can cut
    the candidate off: step X4 of ``proofs/variant-exact-vo.md``).
    """

    def __init__(self, *args, drop: tuple[str, ...] = (), **kwargs) -> None:
        # (15.a)-(15.c) are not part of this problem; user drops still apply
        super().__init__(*args, drop=tuple(drop) + REPLACED_LABELS, **kwargs)

    def _parameters(self) -> None:
        super()._parameters()
        par = self.par
        if self.n_nb:
            par["A_xb"] = cp.Parameter((2 * self.n_nb, 6), name="A_X15b")
            par["b_xb"] = cp.Parameter(2 * self.n_nb, name="b_X15b")
        if self.n_obs:
            par["A_xc"] = cp.Parameter((2 * self.n_obs, 6), name="A_X15c")
            par["b_xc"] = cp.Parameter(2 * self.n_obs, name="b_X15c")

    def _constraints(self, slack):
        cons = super()._constraints(slack)

        def s(label):
            return 0.0 if slack is None else slack.get(label, 0.0)

        z_N, par = self.z[self.N], self.par
        v_cap = np.minimum(self.v_max, self.u_max)
        extra = {"(X22.c)": [cp.abs(z_N[3:6]) <= v_cap + s("(X22.c)")]}
        if self.n_nb:
            extra["(X15.b)"] = [par["A_xb"] @ z_N + s("(X15.b)") >= par["b_xb"]]
        if self.n_obs:
            extra["(X15.c)"] = [par["A_xc"] @ z_N + s("(X15.c)") >= par["b_xc"]]
        cons.update({k: v for k, v in extra.items() if k not in self.drop})
        return cons

    def margin_amplification(self) -> dict[str, np.ndarray]:
        """Per row of (X15.b)-(X15.c), the factor ``1 + t* + Ts`` on a plan's residual.

        For the data last set, t* is the time of the nearest point of the
        assumed relative ray (:func:`ray_clearance`); velocity rows get 1.
        Evaluated on the shifted candidate (whose ray is the tail t >= Ts of
        the plan's), a position row's margin is the plan's ray clearance at
        t* + Ts, which the plan's own rows bound only up to eps (1 + t* + Ts).
        """
        return dict(self._amplification)

    def set_data(self, data) -> None:
        super().set_data(data)
        N, par = self.N, self.par
        z_hat_N = data.z_hat[N]
        self._amplification: dict[str, np.ndarray] = {}

        def amplification(dq, dw):
            f = np.ones(2 * dq.shape[0])
            f[0::2] = 1.0 + ray_clearance(dq, moving(dw))[1] + self.Ts
            return f

        if self.n_nb:
            nb_N = data.z_hat_nb[:, N]  # (n_nb, 6)
            dq, dw = z_hat_N[None, 0:3] - nb_N[:, 0:3], z_hat_N[None, 3:6] - nb_N[:, 3:6]
            n = ray_normals(dq, dw)
            self._amplification["(X15.b)"] = amplification(dq, dw)
            mid = (z_hat_N[None] + nb_N) / 2.0
            A = np.zeros((2 * self.n_nb, 6))
            A[0::2, 0:3], A[1::2, 3:6] = n, n
            b = np.empty(2 * self.n_nb)
            b[0::2] = np.sum(n * mid[:, 0:3], axis=1) + self.R
            b[1::2] = np.sum(n * mid[:, 3:6], axis=1)
            assign(par["A_xb"], A)
            assign(par["b_xb"], b)
        if self.n_obs:
            c_N, v_s = data.obs_centre[:, N], data.obs_velocity  # (n_obs, 2)
            dq, dw = z_hat_N[None, 0:2] - c_N, z_hat_N[None, 3:5] - v_s
            n = ray_normals(dq, dw)
            self._amplification["(X15.c)"] = amplification(dq, dw)
            A = np.zeros((2 * self.n_obs, 6))
            A[0::2, 0:2], A[1::2, 3:5] = n, n
            b = np.empty(2 * self.n_obs)
            b[0::2] = np.sum(n * c_N, axis=1) + self.R + self.obstacle_radii
            b[1::2] = np.sum(n * v_s, axis=1)
            assign(par["A_xc"], A)
            assign(par["b_xc"], b)


class ExactVOLeaderProblem(_ExactVO, LeaderProblem):
    """Problem 2 with (15.a)-(15.c) replaced by (X15.b), (X15.c), (X22.c)."""


class ExactVOFollowerProblem(_ExactVO, FollowerProblem):
    """Problem 4 with (15.a)-(15.c) replaced by (X15.b), (X15.c), (X22.c); (30)-(32) kept."""


class ExactVOGroupFollowerProblem(_ExactVO, GroupFollowerProblem):
    """Problem 5 with (15.a)-(15.b) replaced by (X15.b), (X22.c) (no obstacle rows)."""
