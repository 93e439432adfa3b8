"""The compiled solve paths: CVXPY's parametric conic data applied in numpy, solved directly.

CVXPY compiles a DPP problem into an affine map from the stacked parameter
vector ``theta`` (with a trailing 1 for constants) to the conic data
``(P, q, d, A, b)`` (``Problem.get_problem_data`` returns it as
``data["param_prob"]``).  Re-solving through ``Problem.solve`` re-enters the
reduction chain, validates parameters, rebuilds the scipy matrices, inverts
the chain and unpacks the duals on every call; for the small problems of this
package that is most of the time.  :class:`ConicMap` keeps only the map:
each solve is three sparse mat-vecs into arrays of a fixed sparsity pattern,
one solver call, and a slice of the primal vector per variable.

Three solve methods use the map (:mod:`gfc_verify.solve_methods`, the
classes whose ``solve`` binds a problem here): ``"compiled"``, Clarabel on
CVXPY's conic data as it is; ``"condensed"``, Clarabel on the condensed form
of :mod:`gfc_verify.problems.condensed` (the equality constraints and
CVXPY's epigraph variables eliminated, a problem in the inputs only; the
full primal is recovered and the gap and residual are those of the original
problem); ``"condensed-qoco"``, QOCO on the same condensed form, Clarabel on
it where QOCO stops without an accurate solution (QOCO detects no
infeasibility, so the status then comes from Clarabel) or where its point
misses Clarabel's stopping rule on the original problem.

The CVXPY model stays the single source of truth: the map *is* CVXPY's
compilation of it, and the results are written back into the model so that
``problem.status``, ``problem.value``, ``variable.value`` and
``expression.value`` read as after ``problem.solve``.  Constraint duals are
not written back (no module of gfc_verify reads them).

The map depends only on the problem's structure, so structurally identical
problems (identical agents, identical scenarios across hunt examples) share
one: :mod:`gfc_verify.problems.compile_cache` keys it by structure and binds
a problem to it (:func:`~gfc_verify.problems.compile_cache.compiled`).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import clarabel
import numpy as np
import scipy.sparse as sp

from gfc_verify.problems import cvxpy_names as cps
from gfc_verify.problems.cvxpy_names import (
    CLARABEL_STATUS_MAP,
    ConeDims,
    parse_clarabel_settings,
    solver_cones,
)
from gfc_verify.problems.kkt import cost_error
from gfc_verify.tolerances import active_settings

if TYPE_CHECKING:
    import cvxpy as cp

__all__ = [
    "CONDENSE_TIME",
    "ConicMap",
    "CompiledProblem",
    "clarabel_settings",
]

#: Wall time spent condensing maps in this process (read and reset by
#: :mod:`gfc_verify.problems.compile_cache`, which counts it as compilation).
CONDENSE_TIME: dict[str, float] = {"seconds": 0.0}


def clarabel_settings(settings: dict | None = None) -> clarabel.DefaultSettings:
    """Clarabel settings equal to what CVXPY passes for ``**SOLVER_SETTINGS``.

    Parameters
    ----------
    settings : dict, optional
        Solver options; :func:`~gfc_verify.tolerances.active_settings` when None.

    Returns
    -------
    clarabel.DefaultSettings
        Quiet, with the settings applied by CVXPY's own option parser, so
        every path asks for the same thing.
    """
    return parse_clarabel_settings(dict(active_settings() if settings is None else settings))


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


class ConicMap:
    """CVXPY's compilation of one problem structure: parameters -> Clarabel's conic data.

    Parameters and variables are referred to by their position in
    ``problem.parameters()`` / ``problem.variables()``, so the map applies
    to every structurally identical problem (:func:`bind` checks shapes).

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
        import cvxpy as cp
        from cvxpy import settings as cvxpy_settings
        from cvxpy.lin_ops.lin_op import CONSTANT_ID
        from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import CLARABEL

        data, chain, inverse_data = problem.get_problem_data(cp.CLARABEL, solver_opts={})
        prog = data[cvxpy_settings.PARAM_PROB]
        position = {p.id: i for i, p in enumerate(problem.parameters())}
        self.param_layout = []  # (position, column, size)
        for pid, col in prog.param_id_to_col.items():
            if pid == CONSTANT_ID:
                continue
            if pid not in position:
                raise NotImplementedError(
                    "the compiled path needs CVXPY's parameters to be the problem's own"
                )
            self.param_layout.append((position[pid], col, prog.param_id_to_size[pid]))
        self.param_shapes = tuple(p.shape for p in problem.parameters())
        self.n_theta = int(prog.total_param_size + 1)
        self.constant_col = int(prog.param_id_to_col[CONSTANT_ID])
        self.n = int(prog.x.size)
        self.q_tensor = sp.csr_array(prog.q)

        self.A_tensor, self.A_take, self.A_pattern, b_part = _fixed_pattern(
            prog.reduced_A, self.n
        )
        self.m = int(prog.reduced_A.problem_data_index[2][0])
        self.A_index = prog.reduced_A.problem_data_index  # (rows, indptr, shape) of [A b]
        self.P_index = prog.reduced_P.problem_data_index if prog.P is not None else None
        self.b_pos, self.b_rows = b_part if b_part is not None else (np.zeros(0, int),) * 2
        if prog.P is not None:
            self.P_tensor, self.P_take, P_pattern, _ = _fixed_pattern(prog.reduced_P, self.n, True)
        else:
            self.P_tensor, self.P_take, P_pattern = None, np.zeros(0, dtype=int), None
        self.P_pattern = P_pattern if P_pattern is not None else sp.csc_array((self.n, self.n))
        self.dims = ConeDims.of(data[CLARABEL.DIMS])
        self.cones = solver_cones(self.dims)
        self.variable_layout, self.variable_shapes = self._variable_layout(
            problem, chain, inverse_data, prog
        )
        self.dual_select = self._dual_select(problem, chain, inverse_data)
        self._condensation = None  # built on first use (condensed.condense)
        self._condensed_tried = False

    @staticmethod
    def _variable_layout(problem, chain, inverse_data, prog) -> tuple[list, tuple]:
        """(position, column, size, project) for every variable of ``problem``.

        CvxAttr2Constr replaces a variable with attributes (``nonneg=True``)
        by a plain one and projects the value back on inversion; the same
        projection is applied here so values match ``problem.solve``.
        """
        from cvxpy.reductions.cvx_attr2constr import CvxAttr2Constr

        renamed: dict[int, int] = {}
        for reduction, inv in zip(chain.reductions, inverse_data, strict=True):
            if isinstance(reduction, CvxAttr2Constr) and inv:
                renamed = {vid: new.id for vid, new in inv[0].items()}
        out, shapes = [], []
        for i, v in enumerate(problem.variables()):
            if v.attributes["diag"] or v.attributes["sparsity"] or v.attributes["symmetric"]:
                raise NotImplementedError(f"variable {v.name()}: structured attributes")
            col = prog.var_id_to_col[renamed.get(v.id, v.id)]
            project = any(bool(val) for key, val in v.attributes.items() if key != "bounds")
            out.append((i, col, v.size, project))
            shapes.append(v.shape)
        return out, tuple(shapes)

    def _dual_select(self, problem, chain, inverse_data) -> tuple | None:
        """Where each constraint's ``dual_value`` sits in Clarabel's dual vector ``z``.

        CVXPY's inversion of the chain moves duals by selection and sign
        only; it is run once on two probes (``z = 1..m`` and a random ``z``)
        and read back: entry ``e`` of constraint ``j``'s dual is
        ``sign[e] * z[index[e]]``.  Returns a tuple (one ``(index, sign)`` pair
        of arrays of the dual's shape per constraint, in ``problem.constraints``
        order), or None when the inversion is not such a selection (the
        callers then read duals through ``problem.solve``).
        """
        from types import SimpleNamespace

        probe = np.arange(1.0, self.m + 1.0)
        rng = np.random.default_rng(0)
        check = rng.uniform(1.0, 2.0, self.m)

        def invert(z):
            sol = SimpleNamespace(status="Solved", x=np.zeros(self.n), z=z,
                                  s=np.zeros(self.m), obj_val=0.0, obj_val_dual=0.0,
                                  solve_time=0.0, iterations=0)
            return chain.invert(sol, inverse_data).dual_vars

        try:
            first, second = invert(probe), invert(check)
        except (AttributeError, KeyError, TypeError, ValueError):
            return None
        out = []
        for c in problem.constraints:
            if c.id not in first or c.id not in second:
                return None
            v = np.asarray(first[c.id], dtype=float)
            index = np.abs(v).astype(int) - 1
            sign = np.sign(v)
            if (not np.array_equal(np.abs(v), index + 1.0) or (index < 0).any()
                    or not np.array_equal(sign * check[index],
                                          np.asarray(second[c.id], dtype=float))):
                return None
            out.append((index, sign))
        return tuple(out)

    def theta(self, params: list) -> np.ndarray:
        """The stacked parameter vector of ``params`` (a problem's, in position order)."""
        theta = np.zeros(self.n_theta)
        theta[self.constant_col] = 1.0  # CVXPY's constant column holds the 1 of the map
        for pos, col, size in self.param_layout:
            v = params[pos].value
            # the method, not np.ravel: a few microseconds per parameter, every solve
            theta[col : col + size] = (v.ravel(order="F") if type(v) is np.ndarray
                                       else np.ravel(v, order="F"))
        return theta

    def conic_data(self, theta: np.ndarray) -> tuple:
        """Clarabel's data at ``theta``.

        Returns
        -------
        P_data, q, d, A_data, b : ndarray
            Values of the upper triangle of P and of A (in the fixed CSC
            patterns :attr:`P_pattern` / :attr:`A_pattern`, A with Clarabel's
            sign ``A x + s = b``), the linear cost, the constant cost offset
            and the right-hand side.
        """
        q_full = self.q_tensor @ theta
        a_vals = self.A_tensor @ theta
        b = np.zeros(self.m)
        b[self.b_rows] = a_vals[self.b_pos]
        # CVXPY stores A x + b in K; Clarabel wants b - A x in K, hence -A.
        A_data = -a_vals[self.A_take]
        P_data = (self.P_tensor @ theta)[self.P_take] if self.P_tensor is not None \
            else np.zeros(0)
        return P_data, q_full[: self.n], float(q_full[self.n]), A_data, b

    def matrices(self, P_data: np.ndarray, A_data: np.ndarray) -> tuple:
        """scipy CSC matrices P (upper triangle) and A from :meth:`conic_data` values."""
        P = self.P_pattern.copy()
        P.data = P_data.copy() if P.nnz else P.data
        A = self.A_pattern.copy()
        A.data = A_data.copy()
        return P, A

    def condensation(self):
        """The :class:`~gfc_verify.problems.condensed.Condensation` of this map, or None.

        Built on first use and shared by every problem bound to the map;
        None where the structure does not condense (see
        :func:`~gfc_verify.problems.condensed.condense`).
        """
        if not self._condensed_tried:
            from gfc_verify.problems.condensed import condense

            start = time.perf_counter()
            self._condensation = condense(self)
            CONDENSE_TIME["seconds"] += time.perf_counter() - start
            self._condensed_tried = True
        return self._condensation

    def matches(self, problem: cp.Problem) -> bool:
        """Whether ``problem``'s parameters and variables have this map's shapes, in order."""
        return (tuple(p.shape for p in problem.parameters()) == self.param_shapes
                and tuple(v.shape for v in problem.variables()) == self.variable_shapes)

    # ------------------------------------------------------------- storage
    def to_arrays(self) -> dict[str, np.ndarray]:
        """Every field of the map as named numpy arrays (what :mod:`.map_store` writes).

        :meth:`from_arrays` of the result is the same map, array for array
        (the condensation is not stored: it is rebuilt from the map on first use).
        """
        out: dict[str, np.ndarray] = {
            "sizes": np.array([self.n_theta, self.constant_col, self.n, self.m]),
            "param_layout": np.array(self.param_layout, dtype=np.int64).reshape(-1, 3),
            "variable_layout": np.array(self.variable_layout, dtype=np.int64).reshape(-1, 4),
            "A_take": self.A_take, "b_pos": self.b_pos, "b_rows": self.b_rows,
            "P_take": self.P_take,
            "dims": np.array([self.dims.zero, self.dims.nonneg, self.dims.exp]),
            "dims_soc": np.array(self.dims.soc, dtype=np.int64),
            "dims_psd": np.array(self.dims.psd, dtype=np.int64),
            "dims_p3d": np.array(self.dims.p3d, dtype=float),
        }
        for name, shapes in (("param", self.param_shapes), ("variable", self.variable_shapes)):
            out[f"{name}_ndim"] = np.array([len(s) for s in shapes], dtype=np.int64)
            out[f"{name}_dims"] = np.array([d for s in shapes for d in s], dtype=np.int64)
        for name in ("q_tensor", "A_tensor", "A_pattern", "P_tensor", "P_pattern"):
            mat = getattr(self, name)
            if mat is not None:
                for part in ("data", "indices", "indptr"):
                    out[f"{name}.{part}"] = getattr(mat, part)
                out[f"{name}.shape"] = np.array(mat.shape)
        for name in ("A_index", "P_index"):
            index = getattr(self, name)
            if index is not None:
                out[f"{name}.indices"], out[f"{name}.indptr"] = index[0], index[1]
                out[f"{name}.shape"] = np.array(index[2])
        if self.dual_select is not None:
            out["dual_count"] = np.array(len(self.dual_select))
            for j, (index, sign) in enumerate(self.dual_select):
                out[f"dual{j}.index"], out[f"dual{j}.sign"] = index, sign
        return out

    @classmethod
    def from_arrays(cls, arrays) -> ConicMap:
        """The map :meth:`to_arrays` wrote (``arrays``: a mapping of name -> ndarray).

        Raises
        ------
        KeyError, ValueError
            For arrays that are not a map's (a missing field, inconsistent sizes).
        """
        self = cls.__new__(cls)

        def shapes(name):
            ndim, dims = arrays[f"{name}_ndim"], arrays[f"{name}_dims"]
            ends = np.cumsum(ndim)
            if ends.size and ends[-1] != dims.size:
                raise ValueError(f"{name} shapes do not add up")
            return tuple(tuple(int(d) for d in dims[e - k:e]) for k, e in zip(ndim, ends,
                                                                           strict=True))

        def matrix(name, kind):
            if f"{name}.data" not in arrays:
                return None
            shape = tuple(int(d) for d in arrays[f"{name}.shape"])
            return kind((arrays[f"{name}.data"], arrays[f"{name}.indices"],
                         arrays[f"{name}.indptr"]), shape=shape)

        def index(name):
            if f"{name}.indices" not in arrays:
                return None
            return (arrays[f"{name}.indices"], arrays[f"{name}.indptr"],
                    tuple(int(d) for d in arrays[f"{name}.shape"]))

        self.n_theta, self.constant_col, self.n, self.m = (int(v) for v in arrays["sizes"])
        self.param_layout = [tuple(int(v) for v in row) for row in arrays["param_layout"]]
        self.variable_layout = [(int(a), int(b), int(c), bool(d))
                                for a, b, c, d in arrays["variable_layout"]]
        self.param_shapes, self.variable_shapes = shapes("param"), shapes("variable")
        self.q_tensor = matrix("q_tensor", sp.csr_array)
        self.A_tensor = matrix("A_tensor", sp.csr_array)
        self.A_pattern = matrix("A_pattern", sp.csc_array)
        self.P_tensor = matrix("P_tensor", sp.csr_array)
        self.P_pattern = matrix("P_pattern", sp.csc_array)
        self.A_index, self.P_index = index("A_index"), index("P_index")
        self.A_take, self.b_pos, self.b_rows = (arrays[k] for k in ("A_take", "b_pos", "b_rows"))
        self.P_take = arrays["P_take"]
        zero, nonneg, exp = (int(v) for v in arrays["dims"])
        self.dims = ConeDims(zero=zero, nonneg=nonneg, exp=exp,
                             soc=tuple(int(d) for d in arrays["dims_soc"]),
                             psd=tuple(int(d) for d in arrays["dims_psd"]),
                             p3d=tuple(float(a) for a in arrays["dims_p3d"]))
        self.cones = solver_cones(self.dims)
        if "dual_count" in arrays:
            self.dual_select = tuple((arrays[f"dual{j}.index"], arrays[f"dual{j}.sign"])
                                     for j in range(int(arrays["dual_count"])))
        else:
            self.dual_select = None
        self._condensation, self._condensed_tried = None, False
        cone_rows = (zero + nonneg + sum(self.dims.soc) + 3 * (exp + len(self.dims.p3d))
                     + sum(d * (d + 1) // 2 for d in self.dims.psd))
        if (self.A_pattern is None or self.A_pattern.shape != (self.m, self.n)
                or self.m != cone_rows or self.A_take.size != self.A_pattern.nnz
                or self.q_tensor.shape != (self.n + 1, self.n_theta)):
            raise ValueError("the stored map's sizes are inconsistent")
        return self


class CompiledProblem:
    """One ``cvxpy.Problem`` bound to its :class:`ConicMap` and solved without CVXPY's chain.

    Parameters
    ----------
    problem : cvxpy.Problem
        A DPP problem.
    conic_map : ConicMap, optional
        A map compiled from a structurally identical problem (the structure
        cache's); compiled from ``problem`` when None.

    Attributes
    ----------
    last_gap, last_residual, last_cost_error : float
        Accuracy of the last solve for the original problem (NaN if it
        returned no solution): see :meth:`_record_accuracy`.
    last_solver : str
        The solver that decided the last status (``"clarabel"``, ``"qoco"``).
    last_dual : ndarray or None
        Clarabel's dual vector ``z`` of the last solve on the full data when
        it returned a solution (read by :meth:`constraint_duals`).
    """

    def __init__(self, problem: cp.Problem, conic_map: ConicMap | None = None) -> None:
        self.problem = problem
        self.map = ConicMap(problem) if conic_map is None else conic_map
        if not self.map.matches(problem):
            raise ValueError("the conic map was compiled for a problem of another structure")
        self._params = problem.parameters()
        self._variables = problem.variables()
        self.reset()

    def rebind(self, problem: cp.Problem) -> None:
        """Solve ``problem`` from now on, keeping the solver and the last accuracy.

        For a problem solved from a stored map before its CVXPY model was
        built (:mod:`.map_store`): the model's problem takes over from the
        stand-in, with the same parameters and variables in the same order.
        """
        if not self.map.matches(problem):
            raise ValueError("the conic map was compiled for a problem of another structure")
        self.problem = problem
        self._params = problem.parameters()
        self._variables = problem.variables()

    def reset(self) -> None:
        """Forget every solve: no kept solver, no accuracy, the settings in force now.

        The state of a fresh binding to the same map (a problem reused by
        :mod:`gfc_verify.problems.reuse` solves as a freshly built one does).
        """
        self._solver: clarabel.DefaultSolver | None = None
        self._condensed_solvers: dict = {}
        self.last_gap = float("nan")
        self.last_residual = float("nan")
        self.last_cost_error = float("nan")
        self.last_solver = ""
        self.last_dual: np.ndarray | None = None
        # Parsed once (Clarabel copies it); the settings in force at binding time.
        self._settings_dict = dict(active_settings())
        self._settings = clarabel_settings(self._settings_dict)

    # ------------------------------------------------------------ conic data
    def conic_data(self) -> tuple:
        """The Clarabel data for the current parameter values (:meth:`ConicMap.conic_data`)."""
        return self.map.conic_data(self.map.theta(self._params))

    def matrices(self, P_data: np.ndarray, A_data: np.ndarray) -> tuple:
        """scipy CSC matrices P (upper triangle) and A from :meth:`conic_data` values."""
        return self.map.matrices(P_data, A_data)

    @property
    def cones(self) -> list:
        """Clarabel's cones of the full conic data."""
        return self.map.cones

    # ----------------------------------------------------------------- solve
    def solve(self, warm_start: bool = True, settings: dict | None = None,
              method=None) -> str:
        """Solve for the current parameter values and write the result into the problem.

        Parameters
        ----------
        warm_start : bool, optional
            As for ``problem.solve``: reuse the solver through its data
            update (same sparsity pattern, so no new symbolic
            factorisation); False builds a fresh solver.
        settings : dict, optional
            Clarabel settings for this solve only (e.g. the refinement's
            ``TIGHT_SOLVER_SETTINGS``): a fresh Clarabel solver on the full
            data, not kept for warm starts (``method`` is then ignored).
        method : gfc_verify.solve_methods.SolveMethod, optional
            Its ``condensed`` and ``qoco`` say which form and solver (the
            module docstring); None is ``"compiled"``.  A structure that
            does not condense is solved as by ``"compiled"``.

        Returns
        -------
        str
            The CVXPY status string (Clarabel's status through CVXPY's own
            :attr:`CLARABEL.STATUS_MAP`); ``"solver_error"`` leaves the
            problem's previous state untouched, as CVXPY's SolverError does.
        """
        self.last_gap = self.last_residual = self.last_cost_error = float("nan")
        self.last_dual = None
        theta = self.map.theta(self._params)
        if settings is None and method is not None and method.condensed:
            cond = self.map.condensation()
            if cond is not None:
                from gfc_verify.problems.condensed import solve_condensed

                out = solve_condensed(self, cond, theta, warm_start, qoco=method.qoco)
                self.last_solver = out.solver
                if out.status in cps.ERROR:
                    return out.status
                if out.status in cps.SOLUTION_PRESENT:
                    self.last_gap, self.last_residual = out.gap, out.residual
                    self.last_cost_error = out.cost_error
                self._unpack(out.status, out.x, out.value)
                return out.status
        P_data, q, d, A_data, b = self.map.conic_data(theta)
        clar = self._solver
        if settings is not None:
            P, A = self.matrices(P_data, A_data)
            clar = clarabel.DefaultSolver(P, q, A, b, self.map.cones,
                                          clarabel_settings(settings))
        elif warm_start and clar is not None and clar.is_data_update_allowed():
            clar.update(P=P_data, q=q, A=A_data, b=b)
        else:
            P, A = self.matrices(P_data, A_data)
            clar = clarabel.DefaultSolver(P, q, A, b, self.map.cones, self._settings)
            self._solver = clar
        result = clar.solve()
        self.last_solver = "clarabel"
        status = CLARABEL_STATUS_MAP.get(str(result.status), cps.SOLVER_ERROR)
        if status in cps.ERROR:
            return status
        if status in cps.SOLUTION_PRESENT:
            self._record_accuracy(result, A_data, b)
            self.last_dual = np.asarray(result.z)
        self._unpack(status, np.asarray(result.x))
        return status

    def constraint_duals(self) -> list | None:
        """Every constraint's dual of the last full-data solve, as ``constraint.dual_value``.

        One array per entry of ``problem.constraints`` (in that order, each of
        the dual's shape), read from Clarabel's ``z`` through the map's
        :attr:`ConicMap.dual_select`; None when the last solve returned no
        dual or the map has no selection.
        """
        if self.last_dual is None or self.map.dual_select is None:
            return None
        return [sign * self.last_dual[index] for index, sign in self.map.dual_select]

    def constraint_rows(self, position: int) -> np.ndarray:
        """Rows of Clarabel's data holding constraint ``position``'s dual (C order)."""
        if self.map.dual_select is None:
            raise ValueError("this structure's duals are not a selection of Clarabel's")
        return np.ravel(self.map.dual_select[position][0])

    def solve_shifted(self, rows: np.ndarray, delta: float, settings: dict) -> tuple:
        """Solve with ``b[rows]`` lowered by ``delta`` (those rows' slacks >= delta), fresh.

        For rows of the nonnegative cone this tightens ``s >= 0`` to
        ``s >= delta``, i.e. the inequality behind each row by ``delta`` in
        its own units.  The problem's variables are left untouched.

        Returns
        -------
        status : str
        x : ndarray or None
            Clarabel's primal vector when a solution is present.
        """
        P_data, q, _, A_data, b = self.map.conic_data(self.map.theta(self._params))
        b = b.copy()
        b[rows] -= delta
        P, A = self.matrices(P_data, A_data)
        result = clarabel.DefaultSolver(P, q, A, b, self.map.cones,
                                        clarabel_settings(settings)).solve()
        status = CLARABEL_STATUS_MAP.get(str(result.status), cps.SOLVER_ERROR)
        return status, (np.asarray(result.x) if status in cps.SOLUTION_PRESENT else None)

    def variable_value(self, x: np.ndarray, variable: cp.Variable) -> np.ndarray:
        """``variable``'s value in the primal vector ``x`` (as :meth:`_unpack` writes it)."""
        for pos, col, size, project in self.map.variable_layout:
            v = self._variables[pos]
            if v.id == variable.id:
                val = x[col : col + size].reshape(v.shape, order="F")
                return v.project(val) if project else val
        raise ValueError(f"{variable.name()} is not a variable of this problem")

    def _record_accuracy(self, result, A_data: np.ndarray, b: np.ndarray) -> None:
        """The solver's own accuracy at termination, kept for the verdicts' error bounds.

        ``last_gap`` = |primal - dual objective|; ``last_residual`` =
        ||A x + s - b||_inf, the primal residual of the returned point in the
        rows' own units (m, m/s): with the slack s in its cone, no row is
        violated by more (a cone row by the residual's norm over the cone's
        rows).  ``last_cost_error`` = ``s'z + |z'r|``, the bound on
        |J - J*| of :func:`gfc_verify.problems.kkt.cost_error` (the gap alone
        bounds it only when r = 0).  Read by :mod:`gfc_verify.claims.accuracy`
        through the trace.
        """
        self.last_gap = abs(float(result.obj_val) - float(result.obj_val_dual))
        A = self.map.A_pattern.copy()
        A.data = A_data
        s = np.asarray(result.s)
        r = A @ np.asarray(result.x) + s - b
        self.last_residual = float(np.abs(r).max(initial=0.0))
        self.last_cost_error = cost_error(np.asarray(result.z), s, r)

    def _unpack(self, status: str, x: np.ndarray | None, value: float | None = None) -> None:
        """Write values and status as ``Problem.unpack`` does after the chain's inversion.

        ``value`` is the optimal value when the caller has it (the condensed
        path: the original objective at the recovered point, as CVXPY's
        solution value is); else the objective is evaluated.
        """
        problem = self.problem
        if status in cps.SOLUTION_PRESENT:
            for pos, col, size, project in self.map.variable_layout:
                v = self._variables[pos]
                val = x[col : col + size].reshape(v.shape, order="F")
                v.save_value(v.project(val) if project else val)
            problem._value = problem.objective.value if value is None else value
        else:
            for v in self._variables:
                v.save_value(None)
            # CVXPY's failure_solution: +inf infeasible, -inf unbounded (minimisation).
            problem._value = np.inf if status in (cps.INFEASIBLE, cps.INFEASIBLE_INACCURATE) \
                else -np.inf
        problem._status = status
