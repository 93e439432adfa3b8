"""Problem 4: the member-level follower problem, eq. (36) with (27)-(32).

For follower ``i`` of group ``m``, with assumed states hat z_j of its
formation neighbours N_i and assumed positions of its collision set::

    min_u  sum_{l<N} alpha ||dz(l)||^2 + beta sum_{j in N_i} ||z(l) - hat z_j(l) - d_ij^z||^2
           + rho ||du(l)||^2 + ||dz(N)||_P^2                                   (27)-(28)
    s.t.   (22.a)-(22.d)                       dynamics, boxes
           (22.e)-(22.g) = (29)                compatibility, collision, obstacles, l < N
           ||z(l) - hat z_i(l)|| <= nu_i(k, N-1),           l < N              (30)
           (14.a)-(14.c), (15.a)-(15.c)        terminal rows, as for leaders
           ||z(N) - hat z_i(N)|| <= nu_i(k, N)                                 (31)
           ||G^t (z(N) - hat z_i(N)) + p(t, G) H (v(N) - hat v_i(N))|| <= nu'_i(k, N, t)   (32)

with ``nu`` the positive root of ``a nu^2 + b nu + c = 0``, ``a = sum_j (beta_i
+ 2 beta_j)``, ``b = sum_j 2 beta_j phi_ij``, ``c = -(gamma alpha / M)
||dz(k|k)||^2`` (M = N-1 for (30), N for (31), N + t/Ts for (32)), and
``phi_ij = max_l ||hat z_i(l) - hat z_j(l) - d_ij^z||``.

Readings (``proofs/errata.md``).  The printed phi'_ij of (32) contains the
decision variable z_i(k+N|k), which would make nu' depend on the solution;
it is read with the assumed states extended by velocity hold (E11).  The
root is computed in the cancellation-free form ``nu = 2|c| / (b + sqrt(b^2
- 4ac))``, identical to the paper's ``(-b + sqrt(b^2 - 4ac)) / 2a``.

The matrix ``G^t + p(t, G) H [0 I]`` maps z(N) to the state t/Ts steps later
under velocity hold, so (32) is (30) along the extension the VO rows use.
Convexification and the DPP structure are those of Problem 2 (see
:mod:`.p2_leader`); (30)-(32) are second-order cones, convex as stated.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from gfc_verify.problems.cvxpy_names import lazy_cvxpy as cp
from gfc_verify.problems.p2_leader import LeaderData, LeaderProblem
from gfc_verify.problems.params import put

__all__ = [
    "FOLLOWER_LABELS",
    "FollowerData",
    "CompatibilityBounds",
    "NU_UNBOUNDED",
    "nu_root",
    "hold_extension",
    "compatibility_bounds",
    "state_margins",
    "FollowerProblem",
]

#: Families a follower's problem adds to Problem 2's.
FOLLOWER_LABELS: dict[str, str] = {
    "(30)": "state compatibility, l < N",
    "(31)": "state compatibility at l = N",
    "(32)": "state compatibility along the velocity-hold extension (VO)",
}


@dataclass(frozen=True)
class FollowerData(LeaderData):
    """Problem 2's data plus the formation neighbours'.

    Attributes
    ----------
    z_hat_form : (n_form, N+1, 6)  assumed states of the neighbours N_i
    d_form : (n_form, 3)           desired offsets d_ij = d_i - d_j, eq. (58)
    """

    z_hat_form: np.ndarray
    d_form: np.ndarray


@dataclass(frozen=True)
class CompatibilityBounds:
    """The quantities of (30)-(32) for one step (all numpy).

    ``a`` (scalar), ``b``: (b(N-1), b(N)), ``nu``: (nu(k,N-1), nu(k,N)),
    ``b_ray``, ``nu_ray``: (W,), ``S`` = gamma alpha ||dz(k|k)||^2.
    """

    a: float
    b: np.ndarray
    nu: np.ndarray
    b_ray: np.ndarray
    nu_ray: np.ndarray
    S: float


#: nu when (30) bounds nothing (a = b = 0: beta = 0), in m; a solver needs a finite value.
NU_UNBOUNDED = 1e6


def nu_root(a: float, b: np.ndarray, S: float, M: np.ndarray) -> np.ndarray:
    """Positive root of ``a nu^2 + b nu - S/M = 0`` (eq. (30)), cancellation-free.

    With ``a = b = 0`` (no formation weight) the equation has no root and (30)
    constrains nothing: :data:`NU_UNBOUNDED` is returned.
    """
    c_abs = S / np.asarray(M, dtype=float)
    den = b + np.sqrt(b**2 + 4.0 * a * c_abs)
    with np.errstate(divide="ignore", invalid="ignore"):
        nu = np.where(den > 0, 2.0 * c_abs / np.where(den > 0, den, 1.0), NU_UNBOUNDED)
    nu = np.where(c_abs == 0, 0.0, nu)  # a nu^2 + b nu = 0: the root nu = 0
    return np.minimum(nu, NU_UNBOUNDED)


def hold_extension(G: np.ndarray, H: np.ndarray, z_N: np.ndarray, W: int) -> np.ndarray:
    """States z(N+1..N+W) under velocity hold u = v(N): rows of shape (W, 6)."""
    out = np.empty(z_N.shape[:-1] + (W, 6))
    z = z_N
    for t in range(W):
        z = z @ G.T + z[..., 3:6] @ H.T
        out[..., t, :] = z
    return out


def compatibility_bounds(
    G: np.ndarray, H: np.ndarray, alpha: float, beta: float, gamma: float, W: int,
    data: FollowerData,
) -> CompatibilityBounds:
    """nu_i(k, N-1), nu_i(k, N) and nu'_i(k, N, t) of eq. (30)-(32)."""
    N = data.z_hat.shape[0] - 1
    n_form = data.z_hat_form.shape[0]
    d_z = np.concatenate([data.d_form, np.zeros((n_form, 3))], axis=1)[:, None, :]
    dz0 = data.z0 - data.z_ref[0]
    S = gamma * alpha * float(dz0 @ dz0)
    a = float(n_form * 3.0 * beta)  # sum_j (beta_i + 2 beta_j), uniform beta
    rel = np.linalg.norm(data.z_hat[None] - data.z_hat_form - d_z, axis=-1)  # (n_form, N+1)
    phi_N1 = rel[:, 1:N].max(axis=1) if N > 1 else np.zeros(n_form)
    phi_N = rel[:, 1 : N + 1].max(axis=1)
    b = 2.0 * beta * np.array([phi_N1.sum(), phi_N.sum()])
    nu = nu_root(a, b, S, np.array([N - 1, N]))
    # own and neighbours' extensions in one call (the recursion is row by row)
    ext = hold_extension(G, H, np.concatenate([data.z_hat[None, N], data.z_hat_form[:, N]]), W)
    ext_i, ext_j = ext[0], ext[1:]
    rel_ext = np.linalg.norm(ext_i[None] - ext_j - d_z, axis=-1)  # (n_form, W)
    phi_ray = np.maximum(phi_N[:, None], np.maximum.accumulate(rel_ext, axis=1))
    b_ray = 2.0 * beta * phi_ray.sum(axis=0)
    nu_ray = nu_root(a, b_ray, S, N + np.arange(1, W + 1))
    return CompatibilityBounds(a, b, nu, b_ray, nu_ray, S)


class FollowerProblem(LeaderProblem):
    """Problem 4 (eq. (36)) for one member-level follower, built once and re-solved.

    Parameters are those of :class:`LeaderProblem` (with ``N`` the follower
    horizon) plus ``beta``, ``gamma`` and ``n_formation`` = |N_i|.
    """

    def __init__(self, *args, beta: float, gamma: float, n_formation: int, **kwargs) -> None:
        self.beta, self.gamma, self.n_form = float(beta), float(gamma), int(n_formation)
        super().__init__(*args, **kwargs)

    def _parameters(self) -> None:
        super()._parameters()
        N, W = self.N, self.vo_steps
        if self.n_form:
            self.par["form_target"] = self._leaf((self.n_form * N, 6), "form_target")
            self.par["z_hat"] = self._leaf((N + 1, 6), "z_hat")
            self.par["nu"] = self._leaf(2, "nu", nonneg=True)
            if W:
                self.par["ray_state_hat"] = self._leaf(6 * W, "ray_state_hat")
                self.par["nu_ray"] = self._leaf(W, "nu_ray", nonneg=True)

    def _objective(self) -> cp.Expression:
        cost = super()._objective()
        if not self.n_form:
            return cost
        # beta sum_j ||z(l) - hat z_j(l) - d_ij^z||^2, l < N, eq. (28)
        tile = np.tile(np.eye(self.N), (self.n_form, 1))
        return cost + self.beta * cp.sum_squares(tile @ self.z[: self.N] - self.par["form_target"])

    def _hold_maps(self) -> np.ndarray:
        """Stacked ``G^t + p(t, G) H [0 I]`` (6W x 6), eq. (32)."""
        cached = getattr(self, "_hold_maps_cache", None)
        if cached is not None:  # built once: the same array every step
            return cached
        M = np.eye(6)
        maps = []
        hold = np.hstack([np.zeros((3, 3)), np.eye(3)])
        for _ in range(self.vo_steps):
            M = self.G @ M + self.H @ hold @ M
            maps.append(M)
        cached = np.vstack(maps)
        cached.flags.writeable = False
        self._hold_maps_cache = cached
        return cached

    def _constraints(self, slack):
        cons = super()._constraints(slack)
        if not self.n_form:
            return cons

        def s(label):
            return 0.0 if slack is None else slack.get(label, 0.0)

        N, W, z, par = self.N, self.vo_steps, self.z, self.par
        extra = {
            "(30)": [cp.norm(z[:N] - par["z_hat"][:N], 2, axis=1) <= par["nu"][0] + s("(30)")],
            "(31)": [cp.norm(z[N] - par["z_hat"][N], 2) <= par["nu"][1] + s("(31)")],
        }
        if W:
            dev = cp.reshape(self._hold_maps() @ z[N] - par["ray_state_hat"], (W, 6), order="C")
            extra["(32)"] = [cp.norm(dev, 2, axis=1) <= par["nu_ray"] + s("(32)")]
        cons.update({k: v for k, v in extra.items() if k not in self.drop})
        return cons

    def _numpy_cost(self, u: np.ndarray, z: np.ndarray, v: dict | None = None) -> float:
        v = self._parameter_values() if v is None else v
        cost = super()._numpy_cost(u, z, v)
        if not self.n_form:
            return cost
        dev = np.tile(z[: self.N], (self.n_form, 1)) - v["form_target"]
        return cost + self.beta * float(np.sum(dev**2))

    def _numpy_margins(self, u: np.ndarray, z: np.ndarray,
                       v: dict | None = None) -> dict[str, np.ndarray]:
        v = self._parameter_values() if v is None else v
        out = super()._numpy_margins(u, z, v)
        if not self.n_form:
            return out
        N, W = self.N, self.vo_steps
        z_hat, nu = v["z_hat"], v["nu"]
        extra = {
            "(30)": nu[0] - np.linalg.norm(z[:N] - z_hat[:N], axis=1),
            "(31)": np.array([nu[1] - np.linalg.norm(z[N] - z_hat[N])]),
        }
        if W:
            dev = (self._hold_maps() @ z[N] - v["ray_state_hat"]).reshape(W, 6)
            extra["(32)"] = v["nu_ray"] - np.linalg.norm(dev, axis=1)
        out.update({lbl: m for lbl, m in extra.items() if lbl in self.labels})
        return out

    def _data_values(self, data: FollowerData) -> dict[str, np.ndarray]:
        """:meth:`set_data`'s values (batch axes kept); nu and friends entry by entry."""
        out = super()._data_values(data)
        if not self.n_form:
            return out
        N = self.N
        d_z = np.concatenate([data.d_form, np.zeros(data.d_form.shape[:-1] + (3,))], axis=-1)
        target = data.z_hat_form[..., :, :N, :] + d_z[..., :, None, :]
        out["form_target"] = target.reshape(target.shape[:-3] + (-1, 6))
        out["z_hat"] = data.z_hat
        batch = data.z0.shape[:-1]
        # compatibility_bounds reads one step's data: the steps of a batch one by one
        steps = [data] if not batch else [
            type(data)(**{f.name: getattr(data, f.name)[b] for f in dataclasses.fields(data)})
            for b in range(batch[0])]
        bounds = [self.bounds(d) for d in steps]
        out["nu"] = np.reshape([bnd.nu for bnd in bounds], batch + (2,))
        if self.vo_steps:
            out["ray_state_hat"] = np.reshape(
                [(self._hold_maps() @ d.z_hat[N]).reshape(-1) for d in steps], batch + (-1,))
            out["nu_ray"] = np.reshape([bnd.nu_ray for bnd in bounds], batch + (-1,))
        return out

    def objective_value(self) -> float:
        """:meth:`LeaderProblem.objective_value` plus the formation term of (28), as CVXPY."""
        value = super().objective_value()
        if not self.n_form:
            return value
        tile = np.tile(np.eye(self.N), (self.n_form, 1))
        dev = tile @ self.z.value[: self.N] + (-self.par["form_target"].value)
        return value + np.multiply(self.beta, np.square(dev).sum() / 1.0)

    _numpy_objective_of = _objective
    _numpy_constraints_of = _constraints

    def bounds(self, data: FollowerData) -> CompatibilityBounds:
        """nu and friends of (30)-(32) for ``data`` (reused for the data last set)."""
        last = getattr(self, "_last_bounds", None)
        if last is not None and last[0] is data:
            return last[1]
        bnd = compatibility_bounds(
            self.G, self.H, self.alpha, self.beta, self.gamma, self.vo_steps, data
        )
        self._last_bounds = (data, bnd)
        return bnd

    def set_data(self, data: FollowerData) -> None:
        super().set_data(data)
        if not self.n_form:
            return
        N, par = self.N, self.par
        d_z = np.concatenate([data.d_form, np.zeros((self.n_form, 3))], axis=1)
        put(par["form_target"], (data.z_hat_form[:, :N] + d_z[:, None, :]).reshape(-1, 6))
        put(par["z_hat"], data.z_hat)
        bnd = self.bounds(data)
        put(par["nu"], bnd.nu)
        if self.vo_steps:
            put(par["ray_state_hat"], (self._hold_maps() @ data.z_hat[N]).reshape(-1))
            put(par["nu_ray"], bnd.nu_ray)

    _numpy_set_data_of = set_data


def state_margins(G, H, W: int, dev: np.ndarray, nu: np.ndarray,
                  nu_ray: np.ndarray) -> dict[str, np.ndarray]:
    """Margins ``nu - ||.||`` of (30), (31), (32) for plan deviations ``dev = z* - hat z``.

    The state-compatibility rows of this problem evaluated on plans (the
    ``state_compatibility`` claim and the refinement's tight plans read them).
    ``dev`` (K, N+1, 6), ``nu`` (K, 2), ``nu_ray`` (K, W); returns (K, rows) arrays.
    """
    N = dev.shape[1] - 1
    ext = hold_extension(G, H, dev[:, N], W)  # linear: M_t (z* - hat z)
    return {"(30)": nu[:, [0]] - np.linalg.norm(dev[:, :N], axis=-1),
            "(31)": (nu[:, 1] - np.linalg.norm(dev[:, N], axis=-1))[:, None],
            "(32)": nu_ray - np.linalg.norm(ext, axis=-1)}
