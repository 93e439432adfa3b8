"""Problem 2: the leader's synchronous DMPC problem, eq. (22) with (14)-(15).

For leader ``i`` at step ``k``, with assumed trajectories (5)-(6) of itself
(hat z_i) and of its neighbours (hat z_j)::

    min_u   sum_{l<N} alpha ||dz(l)||^2 + rho ||du(l)||^2 + ||dz(N)||_P^2   (7)-(8)
    s.t.    z(0) = z_i(k)                                                   (22.a)
            z(l+1) = G z(l) + H u(l)                                        (22.b)
            |v(l)| <= v_max,  |u(l)| <= u_max,            l < N             (22.c), (22.d)
            ||p(l) - hat p_i(l)|| <= mu_i(l)                                (22.e)
            ||p(l) - hat p_j(l)|| >= 2R + mu_ij(l)                          (22.f)
            ||p(l) - p_s(k+l)||   >= R + r_s                                (22.g) = (13)
            the same three at l = N                                         (14.a)-(14.c)
            the same three along the velocity-hold ray p(N) + t v(N),
            t = Ts, ..., vo_steps*Ts                                        (15.a)-(15.c)

The paper prints (22.g) as a copy of (22.f); the obstacle constraint (13) is
meant (erratum E1 in ``proofs/errata.md``).  ``mu_ij = (||hat p_i - hat p_j||
- 2R)/2`` and ``mu_i = min_j mu_ij`` (eq. (11)); ``mu'`` is the same along
the ray (eq. (15)).

Convexification.  (22.f), (22.g), (14.b), (14.c), (15.b) and (15.c) are
reverse-convex.  Each is replaced by the half-plane through the boundary
point nearest to the *assumed* point, or, where the assumed point lies
inside the keep-out region, by the tangent where the segment from the
current position z(k) to it enters the region (see :mod:`.convexify` and
``proofs/convexification.md``); every such half-plane admits only points
that satisfy the original.  The shifted candidate (24)-(25) at
``k+1`` is the assumed trajectory at ``k+1``, so it meets each half-plane
with the margin it has in the original constraint: for (22.f)
``||hat p_i - hat p_j|| - 2R - mu_ij = mu_ij``, which is >= 0 exactly when
the assumed plans are 2R apart.  It need not hold where the candidate's
own margin is negative: the last VO row at ``k+1`` (``t = vo_steps*Ts``)
corresponds to an unconstrained row ``t = (vo_steps+1)Ts`` at ``k``, and a
moving obstacle whose velocity changes over a step leaves the ray of (15.c).
The recursive-feasibility claim measures both.

The problem is built once per agent with :class:`cvxpy.Parameter`; it is
DPP (``problem.is_dcp(dpp=True)``) and re-solved with Clarabel each step.
When its structure's conic map is stored (:mod:`.map_store`), the CVXPY model
is built only when something needs it (:meth:`LeaderProblem.ensure_model`):
until then the Parameters and Variables are stand-ins (:mod:`.leaves`) and
the problem is solved from the stored map, which imports no CVXPY.

Longer than 800 lines because the CVXPY model, its numpy mirror (``evaluate``,
``evaluate_batch``, the objective value the stored-map path reports) and the
keep-out rows both read sit side by side, so that a reader checks each numpy form
against the CVXPY constraint it mirrors on one page; the next seam is the numpy
mirror, into a module of its own, once the follower problems' mirrors go with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gfc_verify.problems import map_store
from gfc_verify.problems.compile_cache import STORE_ATTR, StoredProblem
from gfc_verify.problems.convexify import segment_normals, tangent_normals
from gfc_verify.problems.cvxpy_names import lazy_cvxpy as cp
from gfc_verify.problems.leaves import LightLeaf
from gfc_verify.problems.params import assign, put
from gfc_verify.problems.solver import SOLVED, solve_status
from gfc_verify.tolerances import TANGENT_SWITCH_TOL

__all__ = [
    "LeaderData",
    "LeaderSolution",
    "LeaderProblem",
    "LABELS",
    "LABEL_UNITS",
    "pairwise_mu",
    "ray_points",
    "NORMAL_RULES",
    "DEFAULT_NORMAL_RULE",
]

#: Half-plane normal rules of :class:`LeaderProblem` (see :mod:`.convexify`).
NORMAL_RULES = ("reference", "assumed")

#: Rule used when a problem is built without one (read at construction, so a
#: test can reproduce the earlier rule's artifacts by setting it to "assumed").
DEFAULT_NORMAL_RULE = "reference"

#: Every constraint family of Problem 2, with its meaning.
LABELS: dict[str, str] = {
    "(22.a)": "initial state z(k|k) = z(k)",
    "(22.b)": "dynamics (3)",
    "(22.c)": "velocity box Z_i, l < N",
    "(22.d)": "input box U_i, l < N",
    "(22.e)": "position compatibility (11), l < N",
    "(22.f)": "collision avoidance (10), l < N",
    "(22.g)": "obstacle avoidance (13), l < N (printed as (22.f) in the paper)",
    "(14.a)": "position compatibility at l = N",
    "(14.b)": "collision avoidance at l = N",
    "(14.c)": "obstacle avoidance at l = N",
    "(15.a)": "position compatibility along the velocity-hold ray",
    "(15.b)": "collision avoidance along the velocity-hold ray (VO)",
    "(15.c)": "obstacle avoidance along the velocity-hold ray (VO)",
}

#: Unit in which each family's margin or slack is measured.
LABEL_UNITS: dict[str, str] = {
    label: ("m/s" if label in ("(22.c)", "(22.d)") else "m") for label in LABELS
}


def pairwise_mu(p_hat_i: np.ndarray, p_hat_j: np.ndarray, R: float) -> np.ndarray:
    """``mu_ij = (||hat p_i - hat p_j|| - 2R) / 2`` along the last axis, eq. (11)."""
    return (np.linalg.norm(p_hat_i - p_hat_j, axis=-1) - 2.0 * R) / 2.0


def _heights(heights, n_obs: int) -> np.ndarray:
    """``(n_obs, 2)`` height spans; None: unbounded (an infinite cylinder)."""
    if heights is None or len(heights) == 0:
        return np.tile([-np.inf, np.inf], (n_obs, 1))
    h = np.asarray(heights, dtype=float).reshape(-1, 2)
    if h.shape[0] != n_obs or not (h[:, 0] < h[:, 1]).all():
        raise ValueError(f"obstacle_heights must be {n_obs} spans (h_min < h_max), got {h}")
    return h


def ray_points(z_N: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Points ``p(N) + t v(N)`` of the velocity-hold ray, eq. (15); shape ``t.shape + (3,)``."""
    return z_N[..., None, 0:3] + t[:, None] * z_N[..., None, 3:6]


@dataclass(frozen=True)
class LeaderData:
    """What changes from step to step in one leader's Problem 2.

    Attributes
    ----------
    z0 : (6,)            measured state z_i(k), (22.a)
    z_ref : (N+1, 6)     z_ir(k+l) = z_r(k+l) + d_ir^z, eq. (8)
    u_ref : (N, 3)       u_r(k+l)
    z_hat : (N+1, 6)     own assumed state, eq. (6)
    z_hat_nb : (n_nb, N+1, 6)  neighbours' assumed states (exchanged)
    obs_centre : (n_obs, N+1, 2)  obstacle axes at k+l
    obs_velocity : (n_obs, 2)     obstacle axis velocity at k+N, for (15.c)
    """

    z0: np.ndarray
    z_ref: np.ndarray
    u_ref: np.ndarray
    z_hat: np.ndarray
    z_hat_nb: np.ndarray
    obs_centre: np.ndarray
    obs_velocity: np.ndarray


@dataclass(frozen=True)
class LeaderSolution:
    """Outcome of one solve; ``u``/``z`` are None unless a solution was returned."""

    status: str
    u: np.ndarray | None
    z: np.ndarray | None
    cost: float
    solve_time: float
    gap: float = float("nan")  # |primal - dual objective| Clarabel reported (compiled path)
    residual: float = float("nan")  # ||A x + s - b||_inf at termination (compiled path)
    cost_error: float = float("nan")  # s'z + |z'r|, bound on |cost - J*| (problems.kkt)

    @property
    def usable(self) -> bool:
        return self.status in SOLVED and self.u is not None


class LeaderProblem:
    """Problem 2 for one leader, built once and re-solved (eq. (22)).

    Parameters
    ----------
    G, H : ndarray
        Discrete model, eq. (3).
    N : int
        Prediction horizon.
    alpha, rho : float
        Stage weights, eq. (8).
    P : ndarray (6, 6)
        Terminal weight, eq. (8); fixed offline as in Section 3.2.4.
    R : float
        Safety radius.
    v_max, u_max : array_like (3,)
        Box bounds of Z_i and U_i.
    vo_steps : int
        Number of rows t = Ts, ..., vo_steps*Ts of (15).
    Ts : float
        Sampling period.
    n_neighbours : int
        Number of leaders j != i whose assumed positions enter (10)-(11).
    obstacle_radii : array_like (n_obs,)
        Threat radii r_s of the obstacles (plus any extra safety radius).
    obstacle_heights : array_like (n_obs, 2), optional
        Height span ``[h_min, h_max]`` of each obstacle's axis segment
        (Section 4.1's ``p_s^obst``); default: unbounded (an infinite
        cylinder).  The keep-out rows are the distance to the segment
        (:func:`~.convexify.segment_normals`).
    drop : tuple of str
        Constraint families left out (diagnosis runs, ``controller.drop``).
    normal_rule : {"reference", "assumed"}, optional
        Half-plane normals (:mod:`.convexify`), default
        :data:`DEFAULT_NORMAL_RULE`: ``"reference"``
        switches to the tangent seen from the current position ``z(k)``
        where the assumed point is inside the keep-out region;
        ``"assumed"`` is the earlier rule (always through the assumed point),
        kept to reproduce its artifacts.
    """

    #: Assumed points inside a keep-out region by at most this much (m) take the
    #: normal through their nearest boundary point (:func:`.convexify.tangent_normals`):
    #: at least a solved plan's residual, so the shifted candidate of a plan on an
    #: active row meets its half-plane up to that residual.
    boundary_tol: float = TANGENT_SWITCH_TOL

    #: The solve method (:data:`gfc_verify.problems.solver.METHODS`); None: the
    #: module default.  The law sets it from ``controller.solve_method``.
    solve_method: str | None = None

    def __init__(
        self,
        G: np.ndarray,
        H: np.ndarray,
        N: int,
        alpha: float,
        rho: float,
        P: np.ndarray,
        R: float,
        v_max,
        u_max,
        vo_steps: int,
        Ts: float,
        n_neighbours: int,
        obstacle_radii,
        drop: tuple[str, ...] = (),
        normal_rule: str | None = None,
        obstacle_heights=None,
    ) -> None:
        normal_rule = DEFAULT_NORMAL_RULE if normal_rule is None else normal_rule
        if normal_rule not in NORMAL_RULES:
            raise ValueError(f"normal_rule must be one of {NORMAL_RULES}, got {normal_rule!r}")
        self.normal_rule = normal_rule
        self.G, self.H, self.N = np.asarray(G), np.asarray(H), int(N)
        self.alpha, self.rho, self.P = float(alpha), float(rho), np.asarray(P, dtype=float)
        self.R, self.Ts, self.vo_steps = float(R), float(Ts), int(vo_steps)
        self.n_nb = int(n_neighbours)
        self.obstacle_radii = np.asarray(obstacle_radii, dtype=float).reshape(-1)
        self.n_obs = self.obstacle_radii.size
        self.obstacle_heights = _heights(obstacle_heights, self.n_obs)
        self.ray_t = self.Ts * np.arange(1, self.vo_steps + 1)
        self.v_max = np.asarray(v_max, dtype=float)
        self.u_max = np.asarray(u_max, dtype=float)
        self.drop = tuple(drop)
        self._build()
        self._elastic: cp.Problem | None = None

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        """The CVXPY model, or stand-ins solved from the stored map of this structure.

        A class whose formulation :meth:`objective_value` mirrors (the guard
        of :meth:`evaluate`) looks its structure up in :mod:`.map_store`; a
        hit builds stand-ins (:meth:`_build_stored`), a miss the model, whose
        map is stored on its first compile.
        """
        cls = type(self)
        key = (map_store.problem_key(self) if cls._objective is cls._numpy_objective_of
               and cls._constraints is cls._numpy_constraints_of else None)
        entry = map_store.load(key) if key is not None else None
        if entry is not None and self._build_stored(entry):
            return
        self._build_model()
        if key is not None:
            setattr(self.problem, STORE_ATTR, (key, self.labels))

    def _build_model(self) -> None:
        """The CVXPY model: Parameters, Variables, objective, constraints, problem."""
        self._stand_ins = False
        self._leaves: list = []
        self.par: dict[str, cp.Parameter] = {}
        self._parameters()
        # Variables.
        self.u = self._leaf((self.N, 3), "u", variable=True)
        self.z = self._leaf((self.N + 1, 6), "z", variable=True)
        self.cost = self._objective()
        self.constraints = self._constraints(slack=None)
        self.labels = tuple(self.constraints)
        self.problem = cp.Problem(
            cp.Minimize(self.cost), [c for cs in self.constraints.values() for c in cs]
        )

    def _build_stored(self, entry) -> bool:
        """Stand-in leaves and problem on the stored map ``entry``; False if they do not fit."""
        self._stand_ins = True
        self._leaves = []
        self.par = {}
        self._parameters()
        self.u = self._leaf((self.N, 3), "u", variable=True)
        self.z = self._leaf((self.N + 1, 6), "z", variable=True)
        self._P_half = np.linalg.cholesky(self.P).T
        self.labels = entry.labels
        made = {leaf.name(): leaf for leaf in self._leaves}
        try:
            params = [made[name] for name in entry.param_names]
            variables = [made[name] for name in entry.variable_names]
            self.problem = StoredProblem(self, entry, params, variables)
        except (KeyError, ValueError):  # names or shapes of another structure
            map_store.discard(entry.key)  # _build_model then sets every attribute anew
            return False
        return True

    def _leaf(self, shape, name: str, variable: bool = False, **attributes):
        """A Parameter (a Variable if ``variable``) of the model, or its stand-in."""
        if self._stand_ins:
            leaf = LightLeaf(shape, name=name, kind="variable" if variable else "parameter",
                             **attributes)
        else:
            leaf = (cp.Variable if variable else cp.Parameter)(shape, name=name, **attributes)
        self._leaves.append(leaf)
        return leaf

    def ensure_model(self) -> None:
        """Build the CVXPY model now if the problem has been solved from a stored map.

        The stand-ins hand their values to the model's leaves and forward to
        them (:meth:`~.compile_cache.StoredProblem.model_state`); the model's
        attributes (``par``, ``u``, ``z``, ``cost``, ``constraints``,
        ``problem``, ...) replace the stand-ins'.  A no-op otherwise.
        """
        stored = self.__dict__.get("problem")
        if isinstance(stored, StoredProblem):
            self.__dict__.update(stored.model_state())

    def __getattr__(self, name: str):
        # Called only for attributes not set: the model's, when the problem was built
        # on a stored map (ensure_model); the Parameters' stand-ins are set.
        if name in ("cost", "constraints") and \
                isinstance(self.__dict__.get("problem"), StoredProblem):
            self.ensure_model()
            return self.__dict__[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def _parameters(self) -> None:
        """Data that changes each step."""
        N, W, n_nb, n_obs, par = self.N, self.vo_steps, self.n_nb, self.n_obs, self.par
        self.z0 = self._leaf(6, "z0")
        self.z_ref = self._leaf((N + 1, 6), "z_ref")
        self.u_ref = self._leaf((N, 3), "u_ref")
        if n_nb:
            par["p_hat"] = self._leaf((N + 1, 3), "p_hat")
            par["mu"] = self._leaf(N + 1, "mu")
            # A dropped (or pruned, gfc_verify.pruning) collision family has no Parameters.
            if "(22.f)" not in self.drop:
                par["A_f"] = self._leaf((n_nb * N, 6), "A_22f")
                par["b_f"] = self._leaf(n_nb * N, "b_22f")
            if "(14.b)" not in self.drop:
                par["A_14b"] = self._leaf((n_nb, 6), "A_14b")
                par["b_14b"] = self._leaf(n_nb, "b_14b")
            if W:
                par["ray_hat"] = self._leaf(3 * W, "ray_hat")
                par["mu_ray"] = self._leaf(W, "mu_ray")
                if "(15.b)" not in self.drop:
                    par["A_15b"] = self._leaf((n_nb * W, 6), "A_15b")
                    par["b_15b"] = self._leaf(n_nb * W, "b_15b")
        if n_obs:
            par["A_g"] = self._leaf((n_obs * N, 6), "A_22g")
            par["b_g"] = self._leaf(n_obs * N, "b_22g")
            par["A_14c"] = self._leaf((n_obs, 6), "A_14c")
            par["b_14c"] = self._leaf(n_obs, "b_14c")
            if W:
                par["A_15c"] = self._leaf((n_obs * W, 6), "A_15c")
                par["b_15c"] = self._leaf(n_obs * W, "b_15c")

    def _objective(self) -> cp.Expression:
        """J_i of eq. (7)-(8).

        ||x||_P^2 is written ||L^T x||^2 with P = L L^T: a quad_form of a
        parameter-affine argument is not DPP for Clarabel's QP path in cvxpy 1.9.
        """
        self._P_half = np.linalg.cholesky(self.P).T
        dz, du = self.z - self.z_ref, self.u - self.u_ref
        return (
            self.alpha * cp.sum_squares(dz[: self.N])
            + self.rho * cp.sum_squares(du)
            + cp.sum_squares(self._P_half @ dz[self.N])
        )

    def _constraints(self, slack: dict[str, cp.Variable] | None) -> dict[str, list]:
        """The labelled constraint families; with ``slack`` each inequality is relaxed."""
        N, W, par, z, u = self.N, self.vo_steps, self.par, self.z, self.u
        p = z[:, 0:3]

        def s(label):
            # dropped families have no slack (and are removed below)
            return 0.0 if slack is None else slack.get(label, 0.0)

        def rows(A, Z, b, label):
            # a_r @ Z_r >= b_r for every row r (the half-planes of .convexify)
            return [cp.sum(cp.multiply(A, Z), axis=1) + s(label) >= b]

        # Point-stacking maps: the half-plane rows act on z(l) or on z(N).
        tile_l = lambda n: np.tile(np.eye(N), (n, 1))  # noqa: E731
        cons: dict[str, list] = {
            "(22.a)": [z[0] == self.z0],
            "(22.b)": [z[1:].T == self.G @ z[:N].T + self.H @ u.T],
            "(22.c)": [cp.abs(z[:N, 3:6]) <= np.tile(self.v_max, (N, 1)) + s("(22.c)")],
            "(22.d)": [cp.abs(u) <= np.tile(self.u_max, (N, 1)) + s("(22.d)")],
        }
        if self.n_nb:
            cons["(22.e)"] = [
                cp.norm(p[:N] - par["p_hat"][:N], 2, axis=1) <= par["mu"][:N] + s("(22.e)")
            ]
            if "A_f" in par:
                cons["(22.f)"] = rows(par["A_f"], tile_l(self.n_nb) @ z[:N], par["b_f"], "(22.f)")
        if self.n_obs:
            cons["(22.g)"] = rows(par["A_g"], tile_l(self.n_obs) @ z[:N], par["b_g"], "(22.g)")
        if self.n_nb:
            cons["(14.a)"] = [cp.norm(p[N] - par["p_hat"][N], 2) <= par["mu"][N] + s("(14.a)")]
            if "A_14b" in par:
                cons["(14.b)"] = [par["A_14b"] @ z[N] + s("(14.b)") >= par["b_14b"]]
        if self.n_obs:
            cons["(14.c)"] = [par["A_14c"] @ z[N] + s("(14.c)") >= par["b_14c"]]
        if W and self.n_nb:
            S = self._ray_map()
            ray_dev = cp.reshape(S @ z[N] - par["ray_hat"], (W, 3), order="C")
            cons["(15.a)"] = [cp.norm(ray_dev, 2, axis=1) <= par["mu_ray"] + s("(15.a)")]
            if "A_15b" in par:
                cons["(15.b)"] = [par["A_15b"] @ z[N] + s("(15.b)") >= par["b_15b"]]
        if W and self.n_obs:
            cons["(15.c)"] = [par["A_15c"] @ z[N] + s("(15.c)") >= par["b_15c"]]
        return {label: c for label, c in cons.items() if label not in self.drop}

    def _ray_map(self) -> np.ndarray:
        """Stacked ``S_t = [I, t I]`` mapping z(N) to ray points p(N) + t v(N), (3W, 6)."""
        cached = getattr(self, "_ray_map_cache", None)
        if cached is None:  # built once: the same array every step
            eye = np.eye(3)
            cached = np.vstack([np.hstack([eye, t * eye]) for t in self.ray_t])
            cached.flags.writeable = False
            self._ray_map_cache = cached
        return cached

    # ------------------------------------------------------------- step data
    def set_data(self, data: LeaderData) -> None:
        """Write one step's data into the Parameters (derived quantities in numpy).

        Every keep-out family of one kind is derived in one vectorised call
        of :func:`~.convexify.tangent_normals`: the agent-agent rows (22.f),
        (14.b), (15.b) together, and the obstacle rows (22.g), (14.c),
        (15.c) together (the rule is pointwise, so stacking the points
        changes no row).  The row of a point ``S z`` is ``a = n' S``,
        ``b = n' c + r``, with ``S = [I 0]`` at l <= N and ``S_t = [I tI]``
        along the ray (15): ``a = [n, 0]`` and ``[n, t n]``.
        ``tests/test_set_data.py`` checks the Parameters equal those of the
        family-by-family derivation with :func:`~.convexify.ball_exclusion_rows`
        and :func:`~.convexify.cylinder_exclusion_rows`.
        """
        put(self.z0, data.z0)
        put(self.z_ref, data.z_ref)
        put(self.u_ref, data.u_ref)
        self._set_keep_out(data, None)

    def relinearise(self, data: LeaderData, z_lin: np.ndarray) -> None:
        """:meth:`set_data`, with every keep-out row linearised at the states ``z_lin``.

        Each half-plane of (22.f), (22.g), (14.b), (14.c), (15.b), (15.c) is
        the one through the boundary point nearest to the point of ``z_lin``
        (its position at l = 0..N, its velocity-hold ray from ``z_lin[N]``
        for (15)), whatever side it lies on; centres and radii are those of
        ``data`` as in :meth:`set_data`, and every other row is unchanged.  A
        ``z_lin`` outside every keep-out region is then feasible for the
        keep-out rows (``proofs/convexification.md``, "Iterated
        convexification"): the step of :mod:`gfc_verify.scp`.

        Parameters
        ----------
        data : LeaderData
            The step's data.
        z_lin : ndarray (N+1, 6)
            The states to linearise at (a rollout from ``data.z0``).
        """
        self.set_data(data)
        self._set_keep_out(data, np.asarray(z_lin, dtype=float))

    def _set_keep_out(self, data: LeaderData, z_lin: np.ndarray | None) -> None:
        """The keep-out Parameters, linearised at the assumed plan (``z_lin`` None) or ``z_lin``."""
        for name, value in self._keep_out_values(data, z_lin).items():
            put(self.par[name], value)

    def _keep_out_values(self, data: LeaderData, z_lin: np.ndarray | None) -> dict:
        """The keep-out Parameters' values (:meth:`set_data`), by name in ``self.par``.

        Every field of ``data`` (and ``z_lin``) may carry leading batch axes
        (e.g. the steps of one agent, ``trace.problem_data(slice(...), i)``):
        each value then has the same leading axes, each entry the value of
        that entry's data.  The rules are pointwise and every axis is counted
        from the end, so an entry's floats are those of its own call.
        """
        N, W, R, par, n_nb, n_obs = self.N, self.vo_steps, self.R, self.par, self.n_nb, self.n_obs
        out: dict[str, np.ndarray] = {}
        if not (n_nb or n_obs):
            return out
        batch = data.z0.shape[:-1]
        p_hat = data.z_hat[..., 0:3]
        # Reference point of the half-plane rule: the measured position z(k), broadcast
        # over the rows and points of every family.
        p_ref = data.z0[..., None, None, 0:3] if self.normal_rule == "reference" else None
        ray_i = ray_points(data.z_hat[..., N, :], self.ray_t) if W else None  # (..., W, 3)
        # The points the keep-out rows are linearised at: the assumed ones, or z_lin's
        # (then always through the nearest boundary point: no reference point).
        q_pts, q_ray = p_hat, ray_i
        if z_lin is not None:
            q_pts, p_ref = z_lin[..., 0:3], None
            q_ray = ray_points(z_lin[..., N, :], self.ray_t) if W else None
        if n_nb:
            p_hat_nb = data.z_hat_nb[..., 0:3]  # (..., n_nb, N+1, 3)
            mu_ij = pairwise_mu(p_hat[..., None, :, :], p_hat_nb, R)  # (..., n_nb, N+1)
            out["p_hat"] = p_hat
            out["mu"] = mu_ij.min(axis=-2)
            points = "A_f" in par or "A_14b" in par
            rays = bool(W) and "A_15b" in par
            if W:
                ray_j = ray_points(data.z_hat_nb[..., N, :], self.ray_t)  # (..., n_nb, W, 3)
                mu_ray_ij = pairwise_mu(ray_i[..., None, :, :], ray_j, R)  # (..., n_nb, W)
                out["ray_hat"] = ray_i.reshape(batch + (-1,))
                out["mu_ray"] = mu_ray_ij.min(axis=-2)
            if points or rays:
                q, c, r = [], [], []
                if points:
                    q.append(np.broadcast_to(q_pts[..., None, :, :], p_hat_nb.shape))
                    c.append(p_hat_nb)
                    r.append(2 * R + mu_ij)
                if rays:
                    q.append(np.broadcast_to(q_ray[..., None, :, :], ray_j.shape))
                    c.append(ray_j)
                    r.append(2 * R + mu_ray_ij)
                a, b = self._rows(q, c, r, p_ref, 3, rays)
                if points:
                    if "A_f" in par:
                        out["A_f"] = a[..., :N, :].reshape(batch + (-1, 6))
                        out["b_f"] = b[..., :N].reshape(batch + (-1,))
                    if "A_14b" in par:
                        out["A_14b"] = a[..., N, :]
                        out["b_14b"] = b[..., N]
                if rays:
                    out["A_15b"] = a[..., -W:, :].reshape(batch + (-1, 6))
                    out["b_15b"] = b[..., -W:].reshape(batch + (-1,))
        if n_obs:
            r_obs = (R + self.obstacle_radii)[:, None]  # (n_obs, 1)
            centre = data.obs_centre  # (..., n_obs, N+1, 2)
            q = [np.broadcast_to(q_pts[..., None, :, 0:2], centre.shape)]
            c = [centre]
            r = [np.broadcast_to(r_obs, centre.shape[:-1])]
            if W:
                ray_o = (
                    centre[..., :, N, None, :]
                    + self.ray_t[None, :, None] * data.obs_velocity[..., :, None, :]
                )  # (..., n_obs, W, 2)
                q.append(np.broadcast_to(q_ray[..., None, :, 0:2], ray_o.shape))
                c.append(ray_o)
                r.append(np.broadcast_to(r_obs, ray_o.shape[:-1]))
            a, b = self._rows(q, c, r, None if p_ref is None else p_ref[..., 0:2], 2, bool(W))
            a, b = self._off_span_rows(a, b, q_pts, q_ray, centre, r_obs, p_ref, data)
            out["A_g"] = a[..., :N, :].reshape(batch + (-1, 6))
            out["b_g"] = b[..., :N].reshape(batch + (-1,))
            out["A_14c"] = a[..., N, :]
            out["b_14c"] = b[..., N]
            if W:
                out["A_15c"] = a[..., N + 1 :, :].reshape(batch + (-1, 6))
                out["b_15c"] = b[..., N + 1 :].reshape(batch + (-1,))
        return out

    def _off_span_rows(self, a, b, q_pts, q_ray, centre, r_obs, p_ref, data):
        """Replace the obstacle rows whose point is above or below the segment, eq. (13).

        ``a``, ``b``: the cylinder rows of :meth:`_rows` (..., n_obs, N+1[+W]).
        Rows whose linearisation point's height is outside the obstacle's
        ``[h_min, h_max]`` become :func:`~.convexify.segment_normals`' rows
        around the nearer end point; the others are returned untouched (the
        same floats as an infinite cylinder's).
        """
        N, W = self.N, self.vo_steps
        lo, hi = self.obstacle_heights[:, 0:1], self.obstacle_heights[:, 1:2]
        # (..., N+1[+W], 3); leading batch axes as in _keep_out_values
        pts = q_pts if not W else np.concatenate([q_pts, q_ray], axis=-2)
        h = pts[..., None, :, 2]
        if not ((h > hi) | (h < lo)).any():
            return a, b
        c_xy = centre if not W else np.concatenate(
            [centre, centre[..., :, N, None, :] + self.ray_t[None, :, None]
             * data.obs_velocity[..., :, None, :]], axis=-2)
        n, c, off = segment_normals(pts[..., None, :, :], c_xy, lo, hi, r_obs, p_ref,
                                    self.boundary_tol)
        a3 = np.zeros(n.shape[:-1] + (6,))
        a3[..., 0:3] = n
        if W:
            a3[..., -W:, 3:6] = self.ray_t[:, None] * n[..., -W:, :]
        b3 = np.einsum("...i,...i->...", n, c) + r_obs
        return np.where(off[..., None], a3, a), np.where(off, b3, b)

    def _rows(self, q: list, c: list, r: list, p_ref, d: int,
              ray: bool) -> tuple[np.ndarray, np.ndarray]:
        """Half-planes ``a @ z >= b`` of stacked keep-out points (see :meth:`set_data`).

        ``q``, ``c``, ``r``: the assumed points, centres and radii of up to
        two blocks (l = 0..N with ``S = [I 0]``; with ``ray``, the W ray
        points, the last block, with ``S_t = [I tI]``), in the first ``d``
        coordinates.
        """
        # the points axis: next to last of q and c (..., rows, points, d), last of r
        q, c = (np.concatenate(x, axis=-2) if len(x) > 1 else x[0] for x in (q, c))
        r = np.concatenate(r, axis=-1) if len(r) > 1 else r[0]
        n = tangent_normals(q, c, r, p_ref, self.boundary_tol)  # (..., rows, points, d)
        a = np.zeros(n.shape[:-1] + (6,))
        a[..., 0:d] = n
        if ray:
            W = self.vo_steps
            a[..., -W:, 3 : 3 + d] = self.ray_t[:, None] * n[..., -W:, :]
        b = np.einsum("...i,...i->...", n, c) + r
        return a, b

    # ----------------------------------------------------------------- solve
    def solve(self) -> LeaderSolution:
        """Solve with the current data; solver status is returned, never raised."""
        status, elapsed = solve_status(self.problem, method=self.solve_method)
        if status in SOLVED and self.u.value is not None:
            comp = getattr(self.problem, "_gfc_compiled", None)
            gap, res, err = ((comp.last_gap, comp.last_residual, comp.last_cost_error)
                             if comp is not None else (float("nan"),) * 3)
            # The solver's optimal value (problem.value), not a re-evaluation of the cost
            # expression at its point: checkers recompute J from raw data themselves.
            return LeaderSolution(
                status, self.u.value.copy(), self.z.value.copy(), float(self.problem.value),
                elapsed, gap, res, err,
            )
        return LeaderSolution(status, None, None, float("nan"), elapsed)

    def evaluate(self, u: np.ndarray, z: np.ndarray) -> tuple[float, dict[str, np.ndarray]]:
        """Cost and signed per-row margins of a given plan under the current data.

        Positive: satisfied with that much room; for equalities, minus the
        absolute residual.  Rows are in the order of the constraint
        objects' expressions.  The margins are those of the very constraint
        objects that are solved: for a class whose :meth:`_objective` and
        :meth:`_constraints` are the ones :meth:`_numpy_margins` mirrors
        (this class and the followers' of Problems 4-5) they are computed in
        numpy from the same Parameter values, row for row (``tests/
        test_set_data.py`` checks them equal to :meth:`evaluate_cvxpy` on
        random plans and data); any other subclass is evaluated through the
        CVXPY expressions.
        """
        assign(self.u, u)
        assign(self.z, z)
        cls = type(self)
        if cls._objective is cls._numpy_objective_of and \
                cls._constraints is cls._numpy_constraints_of:
            u, z = self.u.value, self.z.value
            return self._numpy_cost(u, z), self._numpy_margins(u, z)
        return self._evaluate_expressions()

    def evaluate_cvxpy(self, u: np.ndarray, z: np.ndarray) -> tuple[float, dict[str, np.ndarray]]:
        """:meth:`evaluate` through the CVXPY expressions (the reference of the numpy path)."""
        assign(self.u, u)
        assign(self.z, z)
        return self._evaluate_expressions()

    def _evaluate_expressions(self) -> tuple[float, dict[str, np.ndarray]]:
        self.ensure_model()
        margins = {}
        for label, cons in self.constraints.items():
            vals = []
            for c in cons:
                expr = np.asarray(c.expr.value, dtype=float).reshape(-1)
                vals.append(-np.abs(expr) if isinstance(c, cp.constraints.Equality) else -expr)
            margins[label] = np.concatenate(vals)
        return float(self.cost.value), margins

    def _numpy_cost(self, u: np.ndarray, z: np.ndarray, v: dict | None = None) -> float:
        """J_i of :meth:`_objective` in numpy (``v``: :meth:`_parameter_values`, default now's)."""
        v = self._parameter_values() if v is None else v
        dz, du = z - v["z_ref"], u - v["u_ref"]
        dN = self._P_half @ dz[self.N]
        return float(self.alpha * np.sum(dz[: self.N] ** 2) + self.rho * np.sum(du**2)
                     + dN @ dN)

    def _parameter_values(self) -> dict[str, np.ndarray]:
        """The Parameters' values by name: ``z0``, ``z_ref``, ``u_ref`` and ``self.par``'s."""
        return {"z0": self.z0.value, "z_ref": self.z_ref.value, "u_ref": self.u_ref.value,
                **{name: p.value for name, p in self.par.items()}}

    def _data_values(self, data: LeaderData) -> dict[str, np.ndarray]:
        """What :meth:`set_data` writes, by :meth:`_parameter_values`' names, batch axes kept."""
        return {"z0": data.z0, "z_ref": data.z_ref, "u_ref": data.u_ref,
                **self._keep_out_values(data, None)}

    def evaluate_batch(self, data: LeaderData, u: np.ndarray, z: np.ndarray):
        """:meth:`evaluate` of plan b under data b, for every b of a batch, without ``set_data``.

        ``data``'s fields carry one leading batch axis (``trace.problem_data(slice, i)``),
        ``u`` is (B, N, 3) and ``z`` (B, N+1, 6).  Returns ``(cost (B,), margins)``,
        each ``margins[label]`` (B, rows), entry b equal to ``set_data(data b)``
        then ``evaluate(u[b], z[b])``: the keep-out rows are derived for the
        whole batch in one call per family (:meth:`_keep_out_values`), the
        rows then evaluated by :meth:`evaluate`'s own numpy code.  None for a
        class whose ``set_data``, objective or constraints that code does not
        mirror (its own ``_numpy_*_of`` names them): call ``set_data`` and
        :meth:`evaluate` per entry instead.  The Parameters are left untouched.
        """
        cls = type(self)
        if not (cls._objective is cls._numpy_objective_of
                and cls._constraints is cls._numpy_constraints_of
                and cls.set_data is cls._numpy_set_data_of):
            return None
        values = self._data_values(data)
        cost = np.empty(len(u))
        margins: dict[str, list] = {}
        for b in range(len(u)):
            v = {name: x[b] for name, x in values.items()}
            ub = np.array(u[b], dtype=float)
            zb = np.array(z[b], dtype=float)
            cost[b] = self._numpy_cost(ub, zb, v)
            for label, m in self._numpy_margins(ub, zb, v).items():
                margins.setdefault(label, []).append(m)
        return cost, {label: np.stack(m) for label, m in margins.items()}

    def objective_value(self) -> float:
        """The objective at the Variables' values, as CVXPY evaluates :meth:`_objective`.

        The same numpy operations on the same arrays, in CVXPY's order
        (``x - y`` is ``x + (-y)``, ``sum_squares`` is ``square(x).sum() / 1``,
        a sum of terms is added left to right), so the value is CVXPY's bit
        for bit (``tests/test_map_store.py``): what ``problem.value`` is after
        a solve on the compiled path, where the model is not built.
        """
        z, u, N = self.z.value, self.u.value, self.N
        dz, du = z + (-self.z_ref.value), u + (-self.u_ref.value)
        return (np.multiply(self.alpha, np.square(dz[:N]).sum() / 1.0)
                + np.multiply(self.rho, np.square(du).sum() / 1.0)
                + np.square(self._P_half @ dz[N]).sum() / 1.0)

    def _numpy_margins(self, u: np.ndarray, z: np.ndarray,
                       v: dict | None = None) -> dict[str, np.ndarray]:
        """The margins of :meth:`_constraints` (slack None) in numpy, row for row.

        ``v``: the Parameters' values (:meth:`_parameter_values`, default now's).
        """
        N, W, par = self.N, self.vo_steps, self.par
        v = self._parameter_values() if v is None else v
        p = z[:, 0:3]
        dyn = z[1:].T - (self.G @ z[:N].T + self.H @ u.T)
        out = {
            "(22.a)": -np.abs(z[0] - v["z0"]),
            "(22.b)": -np.abs(dyn).reshape(-1),
            "(22.c)": (self.v_max - np.abs(z[:N, 3:6])).reshape(-1),
            "(22.d)": (self.u_max - np.abs(u)).reshape(-1),
        }

        def rows(A, n, b):
            # a_r @ z(r mod N) - b_r for the tiled rows of (22.f)/(22.g)
            return np.einsum("rlj,lj->rl", v[A].reshape(n, N, 6), z[:N]).reshape(-1) - v[b]

        if self.n_nb:
            p_hat, mu = v["p_hat"], v["mu"]
            out["(22.e)"] = mu[:N] - np.linalg.norm(p[:N] - p_hat[:N], axis=1)
            if "A_f" in par:
                out["(22.f)"] = rows("A_f", self.n_nb, "b_f")
        if self.n_obs:
            out["(22.g)"] = rows("A_g", self.n_obs, "b_g")
        if self.n_nb:
            out["(14.a)"] = np.array([mu[N] - np.linalg.norm(p[N] - p_hat[N])])
            if "A_14b" in par:
                out["(14.b)"] = v["A_14b"] @ z[N] - v["b_14b"]
        if self.n_obs:
            out["(14.c)"] = v["A_14c"] @ z[N] - v["b_14c"]
        if W and self.n_nb:
            dev = (self._ray_map() @ z[N] - v["ray_hat"]).reshape(W, 3)
            out["(15.a)"] = v["mu_ray"] - np.linalg.norm(dev, axis=1)
            if "A_15b" in par:
                out["(15.b)"] = v["A_15b"] @ z[N] - v["b_15b"]
        if W and self.n_obs:
            out["(15.c)"] = v["A_15c"] @ z[N] - v["b_15c"]
        # a subclass's own families are added by its override (Problem 4: (30)-(32))
        return {label: out[label] for label in self.labels if label in out}

    # The formulation _numpy_cost / _numpy_margins mirror: evaluate's numpy path is taken
    # only while a class's _objective and _constraints are these (a subclass redefines both
    # names together with the formulation, or gets the CVXPY path).
    _numpy_objective_of = _objective
    _numpy_constraints_of = _constraints
    _numpy_set_data_of = set_data

    def diagnose(self) -> dict[str, float]:
        """Elastic re-solve: one slack >= 0 per labelled family, total slack minimised.

        Returns the slack each family needs (in :data:`LABEL_UNITS`) for the
        current data; an empty dict if the elastic problem itself fails.
        """
        self.ensure_model()
        if self._elastic is None:
            relaxable = [k for k in self.constraints if k not in ("(22.a)", "(22.b)")]
            self._slack = {k: cp.Variable(nonneg=True, name=f"s{k}") for k in relaxable}
            cons = self._constraints(slack=self._slack)
            self._elastic = cp.Problem(
                cp.Minimize(cp.sum(cp.hstack(list(self._slack.values())))),
                [c for cs in cons.values() for c in cs],
            )
        status, _ = solve_status(self._elastic, method=self.solve_method)
        self._elastic_plan = None
        if status not in SOLVED or self.u.value is None:
            return {}
        self._elastic_plan = (self.u.value.copy(), self.z.value.copy())
        return {k: float(v.value) for k, v in self._slack.items()}

    def elastic_plan(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(u, z) of the last successful :meth:`diagnose`, None if it failed or never ran.

        The plan minimises the total slack; it meets the dynamics (22.a)-(22.b)
        and violates each relaxed family by at most its slack.
        """
        return getattr(self, "_elastic_plan", None)
