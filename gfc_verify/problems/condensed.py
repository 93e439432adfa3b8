"""The condensed form of a compiled problem: equalities and epigraph variables eliminated.

CVXPY's conic data for one agent's Problem 2 (``min 1/2 x'Px + q'x + d``,
``A x + b in K`` in CVXPY's sign) has about 150 variables: the inputs, the
states, and CVXPY's auxiliary variables (one epigraph variable per ``abs``
entry and per norm, and the stacked residuals of the quadratic cost).
Two exact reductions, built once per structure from the map
(:class:`~gfc_verify.problems.compiled.ConicMap`), leave a problem in about
15 variables (``proofs/condensation.md`` proves both):

1. **Epigraph variables** (Fourier-Motzkin on one variable).  A variable
   ``t`` with no cost, no equality row, parameter-free coefficients, exactly
   one nonnegative row bounding it above (``t <= U(x)``) and otherwise only
   rows it helps (positive coefficient in a nonnegative row or in the head of
   a second-order cone) is eliminated: ``t := U(x)`` is feasible whenever any
   ``t`` is, so each helped row gets the upper row added in the multiple that
   cancels ``t``, and the upper row is dropped.  This is a constant row
   operation ``S`` on ``[A b]``.
2. **Equalities** (substitution).  The zero-cone rows ``E x + e(theta) = 0``
   have a parameter-free matrix ``E`` (the dynamics and ``z(0) = z0``; the
   right-hand side carries the parameters).  The pivoted QR of ``E`` picks
   independent columns ``D`` (states, cost residuals) to solve for and
   leaves the rest free (the inputs): every solution is ``x = x_p + Z w``,
   ``x_p = -M e(theta)``, ``Z = [-E_D^-1 E_F; I]``, a basis that keeps the
   dynamics' sparsity.

Per solve the data is ``[G h](theta)`` (one sparse mat-vec of the composed
tensor ``kron(S, select) @ T``), ``A_c = G Z`` (one sparse mat-vec of that
tensor composed with ``Z``), ``b_c = G x_p + h`` (bilinear in ``theta``
through ``x_p``, so computed, not mapped) and ``q_c = Z'(q + P x_p)`` with
``Z'PZ`` fixed.  A structure where
``E`` or ``P`` depends on a parameter, where ``E`` is rank deficient, or
with cones other than zero, nonnegative and second-order ones is not
condensed (:func:`condense` returns None and the full data is solved).

Accuracy is reported for the *original* problem: the full primal is
recovered (``x = x_p + Z w``, each ``t = U(x)``), the residual is that of
the recovered point in CVXPY's full conic data, ``||y - Pi_K(y)||_inf`` with
``y = A x + b`` (zero on an exact solution; equality rows included), and
the gap is ``|J(x) - D|`` with ``J`` the original objective at the recovered
point and ``D`` the condensed dual objective, a lower bound on the condensed
optimum which equals the original optimum (weak duality, as for the full
problem's gap).
"""

from __future__ import annotations

from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from gfc_verify.problems import cvxpy_names as cps
from gfc_verify.problems.cvxpy_names import CLARABEL_STATUS_MAP
from gfc_verify.problems.kkt import cost_error, project_onto_cones

__all__ = [
    "Condensation",
    "CondensedResult",
    "condense",
    "solve_condensed",
    "qoco_available",
    "qoco_settings",
]

#: Relative pivot below which a column of E' counts as dependent (E rank deficient).
_RANK_RTOL = 1e-10

#: QOCO's exit codes whose point is taken, as CVXPY statuses.  QOCO detects no
#: infeasibility and returns "solved inaccurate" on infeasible data, so every
#: other code (that one included) is left to Clarabel.
_QOCO_STATUS = {"QOCO_SOLVED": cps.OPTIMAL}


def qoco_available() -> bool:
    """Whether QOCO is installed (a core dependency), found without importing it."""
    from importlib.util import find_spec

    return find_spec("qoco") is not None


def qoco_settings(settings: dict) -> dict:
    """QOCO options matching Clarabel's ``settings`` (gap, feasibility, iterations)."""
    return {
        "verbose": False,
        "abstol": float(min(settings["tol_gap_abs"], settings["tol_feas"])),
        "reltol": float(settings["tol_gap_rel"]),
        "max_iters": int(settings["max_iter"]),
    }


@dataclass(frozen=True)
class CondensedResult:
    """One condensed solve, mapped back to the original problem.

    Attributes
    ----------
    status : str
        CVXPY's status string.
    x : ndarray or None
        The full primal of CVXPY's conic data (None without a solution).
    value : float
        The original objective at ``x`` (NaN without a solution).
    gap, residual : float
        For the original problem (module docstring); NaN without a solution.
    cost_error : float
        ``s'z + |z'r_p|`` of the condensed solve
        (:func:`gfc_verify.problems.compiled.cost_error`): bounds |value - J*|
        to first order; NaN without a solution.
    solver : str
        ``"clarabel"`` or ``"qoco"``: the solver whose status this is.
    """

    status: str
    x: np.ndarray | None
    value: float
    gap: float
    residual: float
    solver: str
    cost_error: float = float("nan")


def _entry_coordinates(index) -> tuple[np.ndarray, np.ndarray]:
    """Row and column of each stored entry of a CVXPY CSC ``problem_data_index``."""
    rows, indptr, shape = index
    cols = np.repeat(np.arange(shape[1]), np.diff(indptr))
    return np.asarray(rows), cols


def _row_nnz(matrix) -> np.ndarray:
    """Stored entries per row of a sparse matrix (explicit zeros dropped)."""
    m = sp.csr_array(matrix)
    m.eliminate_zeros()
    return np.diff(m.indptr)


def _varying(tensor: sp.csr_array, constant_col: int) -> np.ndarray:
    """Rows of a CVXPY tensor with a coefficient on some parameter (not the constant)."""
    t = tensor.tocsc()
    t = t[:, [c for c in range(t.shape[1]) if c != constant_col]]
    return _row_nnz(t) > 0


class Condensation:
    """The condensed form of one :class:`~gfc_verify.problems.compiled.ConicMap` (see module).

    Built by :func:`condense`; all arrays are fixed, shared by every problem
    bound to the map.
    """

    def __init__(self, cmap, eliminated, upper_row, upper_coef, S, cones, piv) -> None:
        n, m = cmap.n, cmap.m
        self.n, self.m = n, m
        self.n_eq = int(cmap.dims.zero)
        self.eliminated = eliminated  # epigraph variables t
        self.upper_row, self.upper_coef = upper_row, upper_coef
        self.kept = np.setdiff1d(np.arange(n), eliminated)
        n_k = self.kept.size
        self.rows_e, self.cols_e = _entry_coordinates(cmap.A_index)
        self.A_tensor = cmap.A_tensor

        # [G h](theta) after the row operation, columns = kept variables + b.
        n_e = self.rows_e.size
        flat = self.rows_e * (n + 1) + self.cols_e
        to_dense = sp.csr_array((np.ones(n_e), (flat, np.arange(n_e))), shape=(m * (n + 1), n_e))
        select = sp.csr_array(
            (np.ones(n_k + 1), (np.arange(n_k + 1), np.append(self.kept, n))),
            shape=(n_k + 1, n + 1),
        )
        composed = (sp.kron(S, select, format="csr") @ to_dense @ cmap.A_tensor).tocsr()
        present = np.flatnonzero(_row_nnz(composed) > 0)
        self.pos = present
        self.T = composed[present]
        m_k = S.shape[0]
        self.shape = (m_k, n_k + 1)

        # E: parameter-free (checked by condense); its constant values.
        theta1 = np.zeros(cmap.n_theta)
        theta1[cmap.constant_col] = 1.0
        full = self._augmented(theta1)
        E = full[: self.n_eq, :n_k]
        if self.n_eq:
            # Substitution: the pivoted QR of E picks n_eq independent columns
            # (the states and cost residuals) to solve for; the rest (the
            # inputs) stay free.  Z = [-E_dep^-1 E_free; I] keeps the
            # structure of the dynamics (a state depends on earlier inputs
            # only), so A_c = G Z stays sparse.
            dep, free = piv[: self.n_eq], np.sort(piv[self.n_eq :])
            # one factorisation, one solve: [E_D^-1 E_F, E_D^-1]
            sol = sla.lu_solve(sla.lu_factor(E[:, dep]),
                               np.hstack([E[:, free], np.eye(self.n_eq)]))
            self.Z = np.zeros((n_k, free.size))
            self.Z[dep] = -sol[:, : free.size]
            self.Z[free, np.arange(free.size)] = 1.0
            self.M = np.zeros((n_k, self.n_eq))
            self.M[dep] = sol[:, free.size :]
        else:
            self.Z, self.M = np.eye(n_k), np.zeros((n_k, 0))
        self.k = self.Z.shape[1]

        # Cost: P constant (checked), q(theta) on the kept variables.
        if cmap.P_tensor is not None:
            rp, cp_ = _entry_coordinates(cmap.P_index)
            vals = (cmap.P_tensor @ theta1)
            P = sp.csc_array((vals, (rp, cp_)), shape=(n, n)).toarray()
        else:
            P = np.zeros((n, n))
        self.P_k = P[np.ix_(self.kept, self.kept)]
        self.q_tensor = cmap.q_tensor[np.append(self.kept, n)]
        self.ZtP = self.Z.T @ self.P_k
        Pc = self.ZtP @ self.Z
        Pc = 0.5 * (Pc + Pc.T)
        self.P_c = sp.csc_array(np.triu(Pc))
        self.P_c_dense = Pc
        self.cones = cones
        self.m_c = m_k - self.n_eq
        # Structural pattern of A_c = G Z (G's pattern is structural in theta).
        g_rows, g_cols = np.divmod(self.pos, self.shape[1])
        in_G = (g_rows >= self.n_eq) & (g_cols < n_k)
        G_pattern = sp.csr_array((np.ones(int(in_G.sum())),
                                  (g_rows[in_G] - self.n_eq, g_cols[in_G])),
                                 shape=(self.m_c, n_k))
        pattern = sp.csc_array(G_pattern @ sp.csr_array((self.Z != 0).astype(float)))
        pattern.sort_indices()
        self.A_c_rows = pattern.indices.copy()
        self.A_c_cols = np.repeat(np.arange(self.k), np.diff(pattern.indptr))
        pattern.data = np.arange(pattern.nnz, dtype=float)
        self.A_c_pattern = pattern
        self._soc_groups = _soc_groups(cmap.dims, self.n_eq + int(cmap.dims.nonneg))
        self._nonneg = slice(self.n_eq, self.n_eq + int(cmap.dims.nonneg))
        self._runtime_maps(g_rows, g_cols, in_G, n_k)

    def _runtime_maps(self, rows, cols, in_G, n_k) -> None:
        """Sparse per-solve maps (no dense BLAS: small threaded products stall on a busy CPU)."""
        n_eq = self.n_eq
        e_sel = (rows < n_eq) & (cols == n_k)
        h_sel = (rows >= n_eq) & (cols == n_k)
        self._e_idx, self._e_rows = np.flatnonzero(e_sel), rows[e_sel]
        self._h_idx, self._h_rows = np.flatnonzero(h_sel), rows[h_sel] - n_eq
        self._g_idx = np.flatnonzero(in_G)
        self._g_rows, self._g_cols = rows[in_G] - n_eq, cols[in_G]
        # A_c(r, j) = sum_c G(r, c) Z(c, j): compose the tensor of G with Z once.
        Zs = sp.csr_array(self.Z)
        counts = np.diff(Zs.indptr)[self._g_cols]
        entry = np.repeat(np.arange(self._g_idx.size), counts)
        offset = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        zi = np.repeat(Zs.indptr[self._g_cols], counts) + offset
        lookup = -np.ones((self.m_c, self.k), dtype=int)
        lookup[self.A_c_rows, self.A_c_cols] = np.arange(self.A_c_rows.size)
        C = sp.csr_array((Zs.data[zi], (lookup[self._g_rows[entry], Zs.indices[zi]], entry)),
                         shape=(self.A_c_rows.size, self._g_idx.size))
        self._T_Ac = sp.csr_array(C @ self.T[self._g_idx])
        self._Zs, self._ZsT = Zs, sp.csr_array(self.Z.T)
        self._Ms = sp.csr_array(self.M)
        self._Pk = sp.csr_array(self.P_k)
        self._ZtP = sp.csr_array(self.ZtP)
        # Every product with theta a solve needs, as one mat-vec (the blocks' rows stacked):
        # q(theta), [G h e](theta), A_c(theta) and the full [A b](theta) for the recovery.
        blocks = (self.q_tensor, self.T, self._T_Ac, self.A_tensor)
        self._stacked = sp.csr_array(sp.vstack(blocks, format="csr"))
        ends = np.cumsum([b.shape[0] for b in blocks])
        self._splits = ends[:-1]

    # -------------------------------------------------------------- per solve
    def _augmented(self, theta: np.ndarray) -> np.ndarray:
        buf = np.zeros(self.shape[0] * self.shape[1])
        buf[self.pos] = self.T @ theta
        return buf.reshape(self.shape)

    def data(self, q_tensor_theta: np.ndarray, theta: np.ndarray) -> tuple:
        """Condensed data at ``theta`` in Clarabel's sign, and what recovery needs.

        Returns
        -------
        q_c, A_c, b_c : ndarray
            Linear cost, the values of the constraint matrix in the CSC
            pattern :attr:`A_c_pattern` (``A_c w + s = b_c``) and the
            right-hand side.
        d_c : float
            Constant cost.
        x_p : ndarray
            The particular solution on the kept variables.
        """
        return self._data(q_tensor_theta, self.T @ theta, self._T_Ac @ theta)

    def products(self, theta: np.ndarray) -> tuple:
        """``(q_tensor @ theta, T @ theta, T_Ac @ theta, A_tensor @ theta)`` in one mat-vec."""
        return tuple(np.split(self._stacked @ theta, self._splits))

    def _data(self, q_tensor_theta: np.ndarray, v: np.ndarray, ac: np.ndarray) -> tuple:
        """:meth:`data` from the products of :meth:`products` (v: [G h] and e, ac: A_c)."""
        e = np.zeros(self.n_eq)
        e[self._e_rows] = v[self._e_idx]
        x_p = -(self._Ms @ e)
        b_c = np.zeros(self.m_c)
        b_c[self._h_rows] = v[self._h_idx]
        # + G x_p: bilinear in theta, so computed here rather than mapped
        b_c += np.bincount(self._g_rows, v[self._g_idx] * x_p[self._g_cols],
                           minlength=self.m_c)
        q, d = q_tensor_theta[:-1], float(q_tensor_theta[-1])
        q_c = self._ZsT @ q + self._ZtP @ x_p
        d_c = d + float(q @ x_p) + 0.5 * float(x_p @ (self._Pk @ x_p))
        return q_c, -ac, b_c, d_c, x_p

    def recover(self, theta: np.ndarray, x_p: np.ndarray, w: np.ndarray) -> tuple:
        """Full primal of the original data and its residual ``||y - Pi_K(y)||_inf``, y = Ax+b."""
        return self._recover(self.A_tensor @ theta, x_p, w)

    def _recover(self, a: np.ndarray, x_p: np.ndarray, w: np.ndarray) -> tuple:
        """:meth:`recover` from ``a = A_tensor @ theta`` (:meth:`products`)."""
        x = np.zeros(self.n + 1)
        x[self.n] = 1.0  # the b column
        x[self.kept] = x_p + self._Zs @ w
        if self.eliminated.size:
            rest = np.bincount(self.rows_e, a * x[self.cols_e], minlength=self.m)
            x[self.eliminated] = -rest[self.upper_row] / self.upper_coef
        y = np.bincount(self.rows_e, a * x[self.cols_e], minlength=self.m)
        res = np.abs(y[: self.n_eq]).max(initial=0.0)
        res = max(res, float(np.maximum(-y[self._nonneg], 0.0).max(initial=0.0)))
        for idx in self._soc_groups:
            c = y[idx]  # (cones, size)
            t, v = c[:, 0], c[:, 1:]
            nv = np.linalg.norm(v, axis=1)
            # distance to the second-order cone
            dist = np.where(nv <= t, 0.0, np.where(nv <= -t, np.hypot(t, nv),
                                                   (nv - t) / np.sqrt(2.0)))
            res = max(res, float(dist.max(initial=0.0)))
        return x[: self.n], res

    def objective(self, x: np.ndarray, q_tensor_theta: np.ndarray) -> float:
        """The original objective ``1/2 x'Px + q'x + d`` at a full primal ``x``."""
        xk = x[self.kept]
        return float(0.5 * xk @ (self._Pk @ xk) + q_tensor_theta[:-1] @ xk + q_tensor_theta[-1])


def _soc_groups(dims, start: int) -> list[np.ndarray]:
    """Row indices of the second-order cones, one (cones, size) array per cone size."""
    groups: dict[int, list] = {}
    row = start
    for size in dims.soc:
        groups.setdefault(size, []).append(np.arange(row, row + size))
        row += size
    return [np.array(v) for v in groups.values()]


def condense(cmap) -> Condensation | None:
    """The :class:`Condensation` of a conic map, or None where the reductions do not apply.

    Parameters
    ----------
    cmap : gfc_verify.problems.compiled.ConicMap

    Returns
    -------
    Condensation or None
        None when the cones are not only zero, nonnegative and second-order,
        when ``P`` or the equality matrix depends on a parameter, or when the
        equality matrix is rank deficient.
    """
    dims = cmap.dims
    if dims.psd or dims.exp or getattr(dims, "p3d", None) or getattr(dims, "pnd", None):
        return None
    n, m, n_eq, n_nn = cmap.n, cmap.m, int(dims.zero), int(dims.nonneg)
    rows_e, cols_e = _entry_coordinates(cmap.A_index)
    varying = _varying(cmap.A_tensor, cmap.constant_col)
    if cmap.P_tensor is not None and _varying(cmap.P_tensor, cmap.constant_col).any():
        return None
    theta1 = np.zeros(cmap.n_theta)
    theta1[cmap.constant_col] = 1.0
    value = cmap.A_tensor @ theta1

    # 1. epigraph variables
    costed = _row_nnz(cmap.q_tensor)[:n] > 0
    if cmap.P_tensor is not None:
        _, pc = _entry_coordinates(cmap.P_index)
        costed[pc[pc < n]] = True
    heads = np.zeros(m, bool)
    start = n_eq + n_nn
    for size in dims.soc:
        heads[start] = True
        start += size
    upper: dict[int, tuple[int, float]] = {}
    bad = costed.copy()
    is_var = cols_e < n
    for e in np.flatnonzero(is_var):
        c, r, a = cols_e[e], rows_e[e], value[e]
        if bad[c]:
            continue
        if varying[e] or r < n_eq or a == 0.0:
            bad[c] = True
        elif r < n_eq + n_nn:
            if a < 0:
                if c in upper:
                    bad[c] = True
                else:
                    upper[c] = (r, a)
        elif not (heads[r] and a > 0):
            bad[c] = True
    cand = {c: ru for c, ru in upper.items() if not bad[c]}
    # An upper row must bound its variable alone (then t := U(x) is explicit).
    row_vars: dict[int, set] = {}
    for e in np.flatnonzero(is_var):
        if cols_e[e] in cand:
            row_vars.setdefault(rows_e[e], set()).add(cols_e[e])
    cand = {c: ru for c, ru in cand.items() if row_vars[ru[0]] == {c}}
    elim = np.array(sorted(cand), dtype=int)
    upper_row = np.array([cand[c][0] for c in elim], dtype=int)
    upper_coef = np.array([cand[c][1] for c in elim], dtype=float)

    # Row operation S: helped rows += (a / -a_U) * upper row; upper rows dropped.
    keep = np.setdiff1d(np.arange(m), upper_row)
    new_index = -np.ones(m, dtype=int)
    new_index[keep] = np.arange(keep.size)
    sr, sc, sv = list(new_index[keep]), list(keep), [1.0] * keep.size
    urow = dict(zip(elim.tolist(), zip(upper_row.tolist(), upper_coef.tolist(), strict=True),
                    strict=True))
    for e in np.flatnonzero(is_var):
        c, r = int(cols_e[e]), int(rows_e[e])
        if c in urow and r != urow[c][0]:
            ru, au = urow[c]
            sr.append(new_index[r])
            sc.append(ru)
            sv.append(value[e] / -au)
    S = sp.csr_array((sv, (sr, sc)), shape=(keep.size, m))

    cones = []
    if n_nn - elim.size:
        cones.append(clarabel.NonnegativeConeT(n_nn - elim.size))
    cones += [clarabel.SecondOrderConeT(size) for size in dims.soc]

    # 2. the equality matrix must be parameter-free and of full row rank
    if n_eq:
        eq_var = (rows_e < n_eq) & is_var
        if varying[eq_var].any():
            return None
        kept = np.setdiff1d(np.arange(n), elim)
        E = sp.csc_array((value[eq_var], (rows_e[eq_var], cols_e[eq_var])), shape=(n_eq, n))
        E = E[:, kept].toarray()
        # pivoted QR of E: full row rank iff its n_eq leading pivots are nonzero
        # (the pivots also pick the columns to solve for, see Condensation)
        R, piv = sla.qr(E, mode="r", pivoting=True)
        d = np.abs(np.diag(R))
        if d.size < n_eq or d.min(initial=np.inf) <= _RANK_RTOL * max(d.max(initial=0.0), 1.0):
            return None
    else:
        piv = None
    return Condensation(cmap, elim, upper_row, upper_coef, S, cones, piv)


def _clarabel_condensed(comp, cond, q_c, A_c, b_c, warm_start):
    """Clarabel on the condensed data (warm: ``update()`` of the problem's kept solver)."""
    A_data = A_c
    solver = comp._condensed_solvers.get("clarabel")
    if warm_start and solver is not None and solver.is_data_update_allowed():
        solver.update(q=q_c, A=A_data, b=b_c)
    else:
        A = cond.A_c_pattern.copy()
        A.data = A_data
        solver = clarabel.DefaultSolver(cond.P_c, q_c, A, b_c, cond.cones, comp._settings)
        comp._condensed_solvers["clarabel"] = solver
    out = solver.solve()
    status = CLARABEL_STATUS_MAP.get(str(out.status), cps.SOLVER_ERROR)
    return status, np.asarray(out.x), np.asarray(out.z)


def _int32(pattern: sp.csc_array, data: np.ndarray) -> sp.csc_matrix:
    """``pattern`` with ``data``, as the int32-indexed CSC matrix QOCO's extension takes."""
    return sp.csc_matrix((np.asarray(data, float), pattern.indices.astype(np.int32),
                          pattern.indptr.astype(np.int32)), shape=pattern.shape)


def _qoco_condensed(comp, cond, q_c, A_c, b_c):
    """QOCO on the condensed data; (None, ...) where it returns no solution."""
    A_data = A_c
    solver = comp._condensed_solvers.get("qoco")
    if solver is None:
        import qoco

        A = _int32(cond.A_c_pattern, A_data)
        l_ = cond.m_c - sum(c.dim for c in cond.cones
                            if isinstance(c, clarabel.SecondOrderConeT))
        socs = [c.dim for c in cond.cones if isinstance(c, clarabel.SecondOrderConeT)]
        solver = qoco.QOCO()
        solver.setup(cond.k, cond.m_c, 0, _int32(cond.P_c, cond.P_c.data), q_c, None, None,
                     A, b_c, l_, len(socs), np.array(socs, dtype=np.int32),
                     **qoco_settings(comp._settings_dict))
        comp._condensed_solvers["qoco"] = solver
    else:
        solver.update_vector_data(c=q_c, h=b_c)
        solver.update_matrix_data(G=A_data)
    out = solver.solve()
    status = _QOCO_STATUS.get(out.status)
    if status is None:
        return None, None, None
    return status, np.asarray(out.x), np.asarray(out.z)


def solve_condensed(comp, cond: Condensation, theta: np.ndarray, warm_start: bool,
                    qoco: bool) -> CondensedResult:
    """Solve ``comp``'s problem at ``theta`` in condensed form and map the result back.

    Parameters
    ----------
    comp : gfc_verify.problems.compiled.CompiledProblem
        Holds the solver objects kept for warm starts and the settings.
    cond : Condensation
    theta : ndarray
        The stacked parameter vector.
    warm_start : bool
        Reuse Clarabel through ``update()`` (QOCO is always updated in place).
    qoco : bool
        False: Clarabel; True: QOCO with Clarabel re-solving where QOCO stops without
        an accurate solution or its point misses Clarabel's stopping rule
        (:func:`_meets_clarabel_rule`).

    Returns
    -------
    CondensedResult
    """
    qt, v, ac, a = cond.products(theta)
    q_c, A_c, b_c, d_c, x_p = cond._data(qt, v, ac)
    if qoco:
        status, w, z = _qoco_condensed(comp, cond, q_c, A_c, b_c)
        if status is not None:
            out = _mapped_back(cond, a, qt, x_p, A_c, b_c, d_c, status, w, z, "qoco")
            if _meets_clarabel_rule(out, comp._settings_dict, b_c):
                return out
    status, w, z = _clarabel_condensed(comp, cond, q_c, A_c, b_c, warm_start)
    if status not in cps.SOLUTION_PRESENT:
        return CondensedResult(status, None, float("nan"), float("nan"), float("nan"), "clarabel")
    return _mapped_back(cond, a, qt, x_p, A_c, b_c, d_c, status, w, z, "clarabel")


def _mapped_back(cond, a, qt, x_p, A_c, b_c, d_c, status, w, z, name) -> CondensedResult:
    """The full primal, value, gap, residual and cost error of the original problem.

    ``a`` is ``A_tensor @ theta`` (:meth:`Condensation.products`).  The cost
    error is that of the condensed problem, whose optimum is the original's
    (module docstring): slack ``s = Pi_K(b_c - A_c w)``, residual ``s - (b_c -
    A_c w)``.
    """
    x, residual = cond._recover(a, x_p, w)
    dual = -0.5 * float(w @ cond.P_c_dense @ w) - float(b_c @ z) + d_c
    value = cond.objective(x, qt)
    A = cond.A_c_pattern.copy()
    A.data = A_c
    y = b_c - A @ w
    s = project_onto_cones(y, cond.cones)
    err = cost_error(np.asarray(z, dtype=float), s, s - y)
    return CondensedResult(status, x, value, abs(value - dual), residual, name, err)


def _meets_clarabel_rule(out: CondensedResult, settings: dict, b_c: np.ndarray) -> bool:
    """Whether a QOCO point meets what Clarabel's stopping rule guarantees for the original.

    QOCO's own criteria differ from Clarabel's; a point is taken only with
    gap <= tol_gap_abs + tol_gap_rel |J| (what the verdicts' error bounds
    assume of a solve, :func:`gfc_verify.claims.accuracy.solve_gaps`) and
    residual <= tol_feas max(1, ||b||_inf); otherwise Clarabel re-solves.
    """
    gap_ok = out.gap <= (float(settings["tol_gap_abs"])
                         + float(settings["tol_gap_rel"]) * abs(out.value))
    feas = float(settings["tol_feas"]) * max(1.0, float(np.abs(b_c).max(initial=0.0)))
    return bool(gap_ok and out.residual <= feas)
