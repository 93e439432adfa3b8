"""What the compiled solve path reads from CVXPY, restated so a solve imports no CVXPY.

A run whose conic maps are cached (:mod:`.map_store`) solves without ever
importing CVXPY (about 0.8 s of CPU), so the few names the solve needs are
restated here: CVXPY's status strings and its Clarabel status map, the
settings parser CVXPY applies to Clarabel's options, its cone dimensions and
their Clarabel cones.  ``tests/test_map_store.py`` checks each equal to
CVXPY's own, so a CVXPY release that changes one fails there.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["OPTIMAL", "OPTIMAL_INACCURATE", "INFEASIBLE", "INFEASIBLE_INACCURATE",
           "SOLVER_ERROR", "SOLUTION_PRESENT", "ERROR", "CLARABEL_STATUS_MAP",
           "ConeDims", "solver_cones", "parse_clarabel_settings", "lazy_cvxpy"]

OPTIMAL = "optimal"
OPTIMAL_INACCURATE = "optimal_inaccurate"
INFEASIBLE = "infeasible"
INFEASIBLE_INACCURATE = "infeasible_inaccurate"
UNBOUNDED = "unbounded"
UNBOUNDED_INACCURATE = "unbounded_inaccurate"
USER_LIMIT = "user_limit"
SOLVER_ERROR = "solver_error"

#: ``cvxpy.settings.SOLUTION_PRESENT``: statuses with a primal point.
SOLUTION_PRESENT = (OPTIMAL, OPTIMAL_INACCURATE, USER_LIMIT)
#: ``cvxpy.settings.ERROR``.
ERROR = (SOLVER_ERROR,)

#: ``CLARABEL.STATUS_MAP``: Clarabel's status string -> CVXPY's status.
CLARABEL_STATUS_MAP: dict[str, str] = {
    "Solved": OPTIMAL,
    "PrimalInfeasible": INFEASIBLE,
    "DualInfeasible": UNBOUNDED,
    "AlmostSolved": OPTIMAL_INACCURATE,
    "AlmostPrimalInfeasible": INFEASIBLE_INACCURATE,
    "AlmostDualInfeasible": UNBOUNDED_INACCURATE,
    "MaxIterations": USER_LIMIT,
    "MaxTime": USER_LIMIT,
    "NumericalError": SOLVER_ERROR,
    "InsufficientProgress": SOLVER_ERROR,
    "Unsolved": SOLVER_ERROR,
}


@dataclass(frozen=True, kw_only=True)
class ConeDims:
    """The cone dimensions of a conic program (CVXPY's ``ConeDims``, the fields it has).

    ``zero`` and ``nonneg`` rows first, then one second-order cone per entry
    of ``soc``, then ``psd``, ``exp``, ``p3d`` and ``pnd`` cones (Clarabel's order).
    """

    zero: int
    nonneg: int
    soc: tuple[int, ...]
    psd: tuple[int, ...] = ()
    exp: int = 0
    p3d: tuple[float, ...] = ()
    pnd: tuple = ()

    @classmethod
    def of(cls, dims) -> ConeDims:
        """The dimensions of CVXPY's ``ConeDims`` ``dims``."""
        return cls(zero=int(dims.zero), nonneg=int(dims.nonneg),
                   soc=tuple(int(d) for d in dims.soc), psd=tuple(int(d) for d in dims.psd),
                   exp=int(dims.exp), p3d=tuple(float(a) for a in dims.p3d),
                   pnd=tuple(getattr(dims, "pnd", ())))


def solver_cones(dims: ConeDims) -> list:
    """Clarabel's cones of ``dims`` (CVXPY's ``dims_to_solver_cones``)."""
    import clarabel

    if dims.pnd:
        raise NotImplementedError("generalised power cones are not restated")
    cones = []
    if dims.zero > 0:
        cones.append(clarabel.ZeroConeT(dims.zero))
    if dims.nonneg > 0:
        cones.append(clarabel.NonnegativeConeT(dims.nonneg))
    cones += [clarabel.SecondOrderConeT(d) for d in dims.soc]
    cones += [clarabel.PSDTriangleConeT(d) for d in dims.psd]
    cones += [clarabel.ExponentialConeT() for _ in range(dims.exp)]
    cones += [clarabel.PowerConeT(a) for a in dims.p3d]
    return cones


def parse_clarabel_settings(opts: dict):
    """``CLARABEL.parse_solver_opts(False, opts)``: quiet Clarabel settings with ``opts`` set.

    Raises
    ------
    TypeError
        For an option of the wrong type or one Clarabel does not have (CVXPY's messages).
    """
    import clarabel

    settings = clarabel.DefaultSettings()
    settings.verbose = False
    for opt in opts:
        if opt in ("use_quad_obj", "accept_unknown"):  # canonicalisation options
            continue
        try:
            settings.__setattr__(opt, opts[opt])
        except TypeError as e:
            raise TypeError(f"Clarabel: Incorrect type for setting '{opt}'.") from e
        except AttributeError as e:
            raise TypeError(f"Clarabel: unrecognized solver setting '{opt}'.") from e
    return settings


class _LazyCvxpy:
    """``cvxpy``, imported on the first attribute read (a model build, not a solve)."""

    def __getattr__(self, name: str):
        import cvxpy

        return getattr(cvxpy, name)


#: Stands for ``import cvxpy as cp`` in the problem modules: imported when a model is built.
lazy_cvxpy = _LazyCvxpy()
