"""The compiled solve path: CVXPY's parametric conic data applied in numpy, solved by Clarabel.

CVXPY compiles a DPP problem into an affine map from the stacked parameter
vector ``theta`` (with a trailing 1 for constants) to the conic data
``(P, q, d, A, b)`` (``Problem.get_problem_data`` returns it as
``data["param_prob"]``).  Re-solving through ``Problem.solve`` re-enters the
reduction chain, validates parameters, rebuilds the scipy matrices, inverts
the chain and unpacks the duals on every call; for the small problems of this
package that is most of the time.  :class:`CompiledProblem` keeps only the
map: each solve is three sparse mat-vecs into arrays of a fixed sparsity
pattern, one Clarabel call, and a slice of the primal vector per variable.

The CVXPY model stays the single source of truth: the map *is* CVXPY's
compilation of it, and the results are written back into the model so that
``problem.status``, ``problem.value``, ``variable.value`` and
``expression.value`` read as after ``problem.solve``.  Constraint duals are
not written back (no module of gfc_verify reads them).
"""

from __future__ import annotations

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from cvxpy import settings as cps
from cvxpy.lin_ops.lin_op import CONSTANT_ID
from cvxpy.reductions.cvx_attr2constr import CvxAttr2Constr
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import (
    CLARABEL,
    dims_to_solver_cones,
)

from gfc_verify.tolerances import active_settings

__all__ = ["CompiledProblem", "compiled", "raw_data", "clarabel_settings"]

#: Attribute under which the compiled form is cached on the ``cvxpy.Problem``.
_CACHE_ATTR = "_gfc_compiled"


def clarabel_settings() -> clarabel.DefaultSettings:
    """Clarabel settings equal to what CVXPY passes for ``**SOLVER_SETTINGS``.

    Returns
    -------
    clarabel.DefaultSettings
        Quiet, with :data:`~gfc_verify.tolerances.SOLVER_SETTINGS` applied
        by CVXPY's own option parser, so both paths ask for the same thing.
    """
    return CLARABEL.parse_solver_opts(False, dict(active_settings()))


def _fixed_pattern(reduced, n_cols: int, upper: bool = False):
    """Index arrays turning ``reduced.reduced_mat @ theta`` into CSC data of a fixed pattern.

    ``reduced`` is CVXPY's ``ReducedMat``: its rows are the structurally
    non-zero entries of a CSC matrix given by ``problem_data_index``.  The
    pattern is structural, so it is the same for every parameter value,
    which is what lets Clarabel's ``update()`` take the values alone.

    Returns
    -------
    tensor : scipy.sparse.csr_array or None
        ``reduced_mat`` (None when the matrix is structurally empty).
    take : ndarray of int
        Positions in ``tensor @ theta`` of the CSC data of the first
        ``n_cols`` columns, row indices sorted within each column (and
        restricted to the upper triangle when ``upper``).
    matrix : scipy.sparse.csc_array
        The pattern, with ``take`` as its data (shape ``(rows, n_cols)``).
    last : (positions, rows) of ndarray or None
        Entries of column ``n_cols`` (CVXPY's constant column, i.e. ``b``).
    """
    reduced.cache()
    if reduced.problem_data_index is None:
        return None, np.zeros(0, dtype=int), None, None
    indices, indptr, shape = reduced.problem_data_index
    order = sp.csc_array(
        (np.arange(indices.size, dtype=float), indices, indptr), shape=shape
    )
    head = order[:, :n_cols].tocsc()
    if upper:
        head = sp.triu(head, format="csc")
    head.sort_indices()
    last = None
    if shape[1] > n_cols:
        lo, hi = indptr[n_cols], indptr[n_cols + 1]
        last = (np.arange(lo, hi), indices[lo:hi])
    take = head.data.astype(int)
    return reduced.reduced_mat.tocsr(), take, head, last


class CompiledProblem:
    """One ``cvxpy.Problem`` compiled once into CVXPY's affine map and solved with Clarabel.

    Parameters
    ----------
    problem : cvxpy.Problem
        A DPP problem; it is compiled for Clarabel here (this also fills
        CVXPY's own cache, shared with ``problem.solve``).

    Raises
    ------
    NotImplementedError
        For features the compiled path does not map back (parameters that
        CVXPY rewrites, such as DGP or complex ones, and variables with
        dimension-reducing attributes).
    """

    def __init__(self, problem: cp.Problem) -> None:
        self.problem = problem
        data, chain, inverse_data = problem.get_problem_data(cp.CLARABEL, solver_opts=None)
        prog = data[cps.PARAM_PROB]
        own = {p.id: p for p in problem.parameters()}
        self._params = []
        for pid, col in prog.param_id_to_col.items():
            if pid == CONSTANT_ID:
                continue
            if pid not in own:
                raise NotImplementedError(
                    "the compiled path needs CVXPY's parameters to be the problem's own"
                )
            self._params.append((own[pid], col, prog.param_id_to_size[pid]))
        self._theta = np.zeros(prog.total_param_size + 1)
        # CVXPY's constant column holds the 1 of the affine map.
        self._theta[prog.param_id_to_col[CONSTANT_ID]] = 1.0
        self.n = int(prog.x.size)
        self._q = sp.csr_array(prog.q)

        self._A, self._A_take, A_pattern, b_part = _fixed_pattern(prog.reduced_A, self.n)
        self.m = int(prog.reduced_A.problem_data_index[2][0])
        self._b_pos, self._b_rows = b_part if b_part is not None else (np.zeros(0, int),) * 2
        self._A_pattern = A_pattern
        if prog.P is not None:
            self._P, self._P_take, P_pattern, _ = _fixed_pattern(prog.reduced_P, self.n, True)
        else:
            self._P, self._P_take, P_pattern = None, np.zeros(0, dtype=int), None
        self._P_pattern = (
            P_pattern if P_pattern is not None else sp.csc_array((self.n, self.n))
        )
        self.cones = dims_to_solver_cones(data[CLARABEL.DIMS])
        self._variables = self._variable_map(problem, chain, inverse_data, prog)
        self._solver: clarabel.DefaultSolver | None = None
        self.last_gap = float("nan")
        self.last_residual = float("nan")
        self._settings = clarabel_settings()  # parsed once; Clarabel copies it

    @staticmethod
    def _variable_map(problem, chain, inverse_data, prog) -> list:
        """(variable, column, project) for every variable of ``problem``.

        CvxAttr2Constr replaces a variable with attributes (``nonneg=True``)
        by a plain one and projects the value back on inversion; the same
        projection is applied here so values match ``problem.solve``.
        """
        renamed: dict[int, int] = {}
        for reduction, inv in zip(chain.reductions, inverse_data, strict=True):
            if isinstance(reduction, CvxAttr2Constr) and inv:
                renamed = {vid: new.id for vid, new in inv[0].items()}
        out = []
        for v in problem.variables():
            if v.attributes["diag"] or v.attributes["sparsity"] or v.attributes["symmetric"]:
                raise NotImplementedError(f"variable {v.name()}: structured attributes")
            col = prog.var_id_to_col[renamed.get(v.id, v.id)]
            project = any(bool(val) for key, val in v.attributes.items() if key != "bounds")
            out.append((v, col, project))
        return out

    # ------------------------------------------------------------ conic data
    def conic_data(self) -> tuple:
        """The Clarabel data for the current parameter values.

        Returns
        -------
        P_data, q, d, A_data, b : ndarray
            Values of the upper triangle of P and of A (in the fixed CSC
            patterns :attr:`P_pattern` / :attr:`A_pattern`, A with Clarabel's
            sign ``A x + s = b``), the linear cost, the constant cost offset
            and the right-hand side.
        """
        theta = self._theta
        for param, col, size in self._params:
            theta[col : col + size] = np.ravel(param.value, order="F")
        q_full = self._q @ theta
        a_vals = self._A @ theta
        b = np.zeros(self.m)
        b[self._b_rows] = a_vals[self._b_pos]
        # CVXPY stores A x + b in K; Clarabel wants b - A x in K, hence -A.
        A_data = -a_vals[self._A_take]
        P_data = (self._P @ theta)[self._P_take] if self._P is not None else np.zeros(0)
        return P_data, q_full[: self.n], float(q_full[self.n]), A_data, b

    def matrices(self, P_data: np.ndarray, A_data: np.ndarray) -> tuple:
        """scipy CSC matrices P (upper triangle) and A from :meth:`conic_data` values."""
        P = self._P_pattern.copy()
        P.data = P_data.copy() if P.nnz else P.data
        A = self._A_pattern.copy()
        A.data = A_data.copy()
        return P, A

    # ----------------------------------------------------------------- solve
    def solve(self, warm_start: bool = True, settings: dict | None = None) -> str:
        """Solve for the current parameter values and write the result into the problem.

        Parameters
        ----------
        warm_start : bool, optional
            As for ``problem.solve``: reuse the Clarabel solver through
            ``update()`` (same sparsity pattern, so no new symbolic
            factorisation); False builds a fresh solver.
        settings : dict, optional
            Clarabel settings for this solve only (e.g. the refinement's
            ``TIGHT_SOLVER_SETTINGS``): a fresh solver, not kept for warm starts.

        Returns
        -------
        str
            The CVXPY status string (Clarabel's status through CVXPY's own
            :attr:`CLARABEL.STATUS_MAP`); ``"solver_error"`` leaves the
            problem's previous state untouched, as CVXPY's SolverError does.
        """
        P_data, q, d, A_data, b = self.conic_data()
        solver = self._solver
        if settings is not None:
            P, A = self.matrices(P_data, A_data)
            solver = clarabel.DefaultSolver(P, q, A, b, self.cones,
                                            CLARABEL.parse_solver_opts(False, dict(settings)))
        elif warm_start and solver is not None and solver.is_data_update_allowed():
            solver.update(P=P_data, q=q, A=A_data, b=b)
        else:
            P, A = self.matrices(P_data, A_data)
            solver = clarabel.DefaultSolver(P, q, A, b, self.cones, self._settings)
            self._solver = solver
        result = solver.solve()
        self.last_gap = self.last_residual = float("nan")
        status = CLARABEL.STATUS_MAP.get(str(result.status), cps.SOLVER_ERROR)
        if status in cps.ERROR:
            return status
        if status in cps.SOLUTION_PRESENT:
            self._record_accuracy(result, A_data, b)
        self._unpack(status, result, d)
        return status

    def _record_accuracy(self, result, A_data: np.ndarray, b: np.ndarray) -> None:
        """The solver's own accuracy at termination, kept for the verdicts' error bounds.

        ``last_gap`` = |primal - dual objective|; ``last_residual`` =
        ||A x + s - b||_inf, the primal residual of the returned point in the
        rows' own units (m, m/s): with the slack s in its cone, no row is
        violated by more.  Read by :mod:`gfc_verify.claims.accuracy` through
        the trace.
        """
        self.last_gap = abs(float(result.obj_val) - float(result.obj_val_dual))
        A = self._A_pattern.copy()
        A.data = A_data
        r = A @ np.asarray(result.x) + np.asarray(result.s) - b
        self.last_residual = float(np.abs(r).max(initial=0.0))

    def _unpack(self, status: str, result, d: float) -> None:
        """Write values and status as ``Problem.unpack`` does after the chain's inversion."""
        problem = self.problem
        if status in cps.SOLUTION_PRESENT:
            x = np.asarray(result.x)
            for v, col, project in self._variables:
                value = x[col : col + v.size].reshape(v.shape, order="F")
                v.save_value(v.project(value) if project else value)
            problem._value = problem.objective.value
        else:
            for v, _, _ in self._variables:
                v.save_value(None)
            # CVXPY's failure_solution: +inf infeasible, -inf unbounded (minimisation).
            problem._value = np.inf if status in (cps.INFEASIBLE, cps.INFEASIBLE_INACCURATE) \
                else -np.inf
        problem._status = status


def compiled(problem: cp.Problem) -> CompiledProblem:
    """The :class:`CompiledProblem` of ``problem``, compiled on first use and cached on it.

    Parameters
    ----------
    problem : cvxpy.Problem

    Returns
    -------
    CompiledProblem
    """
    cached = getattr(problem, _CACHE_ATTR, None)
    if cached is None:
        cached = CompiledProblem(problem)
        setattr(problem, _CACHE_ATTR, cached)
    return cached


def raw_data(problem: cp.Problem) -> dict:
    """Clarabel's data for ``problem``'s current parameter values, for timing the floor.

    Parameters
    ----------
    problem : cvxpy.Problem

    Returns
    -------
    dict
        ``P``, ``q``, ``A``, ``b`` (scipy CSC / numpy), ``cones`` and
        ``offset``: exactly what the compiled path hands to Clarabel.
    """
    comp = compiled(problem)
    P_data, q, d, A_data, b = comp.conic_data()
    P, A = comp.matrices(P_data, A_data)
    return {"P": P, "q": q, "A": A, "b": b, "cones": comp.cones, "offset": d}
