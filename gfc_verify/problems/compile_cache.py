"""One compile per problem structure: a bounded cache of :class:`~.compiled.ConicMap`.

CVXPY's compilation of a DPP problem is a function of its expression tree
alone: the atoms and their data, the shapes and attributes of its
parameters and variables, and the values of its constants.  Two problems
whose trees agree in all of that, parameters and variables matched by
position, have the same conic map up to the renaming of their leaves, so
one compile serves both: identical agents of a swarm, and the same
structure again in the next hunt or sweep example (same dims, horizon,
neighbour and obstacle counts, drop set and constant weights).

:func:`structure_key` walks the tree and hashes exactly that; constants
are hashed by value, so two problems that differ in any constant (a weight,
a bound, the model matrices) never share a map.  The cache keeps the
:data:`MAX_ENTRIES` most recently used maps.

The cache does not know how a map is built: :func:`conic_map` takes the
builder (:class:`~.compiled.ConicMap`, which :func:`~.compiled.compiled`
passes), so this module imports nothing of :mod:`~.compiled` and the two
form no import cycle.
"""

from __future__ import annotations

import hashlib
import time
from collections import OrderedDict
from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol, TypeVar

import numpy as np
import scipy.sparse as sp

from gfc_verify.problems import map_store
from gfc_verify.problems.compiled import CONDENSE_TIME, CompiledProblem, ConicMap

if TYPE_CHECKING:
    import cvxpy as cp

__all__ = ["MAX_ENTRIES", "STORE_ATTR", "structure_key", "conic_map", "compiled", "adopt",
           "raw_data", "cache_info", "clear"]

#: Attribute under which the compiled form is cached on the ``cvxpy.Problem``.
_CACHE_ATTR = "_gfc_compiled"

#: Attribute of a ``cvxpy.Problem`` asking :func:`compiled` to store its map:
#: ``(key, labels)`` of :func:`~gfc_verify.problems.map_store.save`.
STORE_ATTR = "_gfc_store"

#: Maps kept (least recently used dropped first); a map of Problem 2 is ~100 kB.
MAX_ENTRIES = 64

class _Map(Protocol):
    def matches(self, problem: cp.Problem) -> bool: ...


M = TypeVar("M", bound=_Map)

_CACHE: OrderedDict[bytes, _Map] = OrderedDict()
_STATS: dict = {"hits": 0, "misses": 0, "compile_s": 0.0}


def _leaf_bytes(value) -> bytes:
    if sp.issparse(value):
        value = value.tocsc()
        return b"".join((repr(value.shape).encode(), value.indptr.tobytes(),
                         value.indices.tobytes(), np.asarray(value.data, float).tobytes()))
    arr = np.asarray(value, dtype=float)
    return repr(arr.shape).encode() + np.ascontiguousarray(arr).tobytes()


def structure_key(problem: cp.Problem) -> bytes:
    """A digest of everything CVXPY's compilation of ``problem`` depends on.

    Parameters
    ----------
    problem : cvxpy.Problem

    Returns
    -------
    bytes
        Equal for two problems exactly when their expression trees agree
        node by node (atom type, shape, atom data such as axes and indices,
        constant values, and the position, shape and attributes of each
        parameter and variable).
    """
    from cvxpy.constraints.constraint import Constraint
    from cvxpy.expressions.constants.constant import Constant
    from cvxpy.expressions.constants.parameter import Parameter
    from cvxpy.expressions.variable import Variable

    from gfc_verify.problems.leaves import StoredProblem

    if isinstance(problem, StoredProblem):  # the structure is the model's
        problem = problem.model()
    params = {p.id: i for i, p in enumerate(problem.parameters())}
    variables = {v.id: i for i, v in enumerate(problem.variables())}
    h = hashlib.blake2b(digest_size=20)

    def walk(expr) -> None:
        h.update(type(expr).__name__.encode())
        h.update(repr(getattr(expr, "shape", None)).encode())
        if isinstance(expr, Parameter):
            h.update(b"P%d" % params[expr.id])
            h.update(repr(sorted((k, repr(v)) for k, v in expr.attributes.items())).encode())
        elif isinstance(expr, Variable):
            h.update(b"V%d" % variables[expr.id])
            h.update(repr(sorted((k, repr(v)) for k, v in expr.attributes.items())).encode())
        elif isinstance(expr, Constant):
            h.update(_leaf_bytes(expr.value))
        elif isinstance(expr, Constraint):
            # a constraint's data ends with its own id, which is no part of its structure
            h.update(repr([d for d in expr.get_data() if d != expr.id]).encode())
        else:
            h.update(repr(expr.get_data()).encode())
        h.update(b"(")
        for arg in expr.args:
            walk(arg)
        h.update(b")")

    h.update(type(problem.objective).__name__.encode())
    walk(problem.objective.expr)
    for c in problem.constraints:
        walk(c)
    return h.digest()


def conic_map(problem: cp.Problem, build: Callable[[cp.Problem], M]) -> M:
    """The conic map of ``problem``'s structure, compiled only if no identical one was.

    Parameters
    ----------
    problem : cvxpy.Problem
        A DPP problem.
    build : callable
        Compiles a map of ``problem`` on a miss
        (:class:`~gfc_verify.problems.compiled.ConicMap`).

    Returns
    -------
    object
        What ``build`` returned for the first problem of this structure, shared
        with every structurally identical problem (see the module
        docstring); bind it with :class:`~.compiled.CompiledProblem`.
    """
    key = structure_key(problem)
    found = _CACHE.get(key)
    if found is not None and found.matches(problem):
        _CACHE.move_to_end(key)
        _STATS["hits"] += 1
        return found
    _STATS["misses"] += 1
    start = time.perf_counter()
    found = build(problem)
    _STATS["compile_s"] += time.perf_counter() - start
    _CACHE[key] = found
    while len(_CACHE) > MAX_ENTRIES:
        _CACHE.popitem(last=False)
    return found


def cache_info() -> dict:
    """``hits``, ``misses`` (compiles), ``size`` and ``compile_s`` in this process.

    ``compile_s`` is the wall time spent compiling (CVXPY's compilation and
    the condensation), which a timed first solve includes.
    """
    return {**_STATS, "compile_s": _STATS["compile_s"] + CONDENSE_TIME["seconds"],
            "size": len(_CACHE)}


def clear() -> None:
    """Empty the cache and reset its counters (tests and benchmarks)."""
    _CACHE.clear()
    _STATS.update(hits=0, misses=0, compile_s=0.0)
    CONDENSE_TIME["seconds"] = 0.0


def compiled(problem: cp.Problem) -> CompiledProblem:
    """The :class:`CompiledProblem` of ``problem``, bound on first use and cached on it.

    Its :class:`~.compiled.ConicMap` comes from the structure cache
    (:func:`conic_map`), so a structurally
    identical problem compiled before is not compiled again.

    Parameters
    ----------
    problem : cvxpy.Problem

    Returns
    -------
    CompiledProblem
    """
    cached = getattr(problem, _CACHE_ATTR, None)
    if cached is None:
        cached = CompiledProblem(problem, conic_map(problem, ConicMap))
        setattr(problem, _CACHE_ATTR, cached)
        request = getattr(problem, STORE_ATTR, None)
        if request is not None:  # a problem module asked for its map to be kept on disk
            key, labels = request
            map_store.save(key, cached.map, [p.name() for p in problem.parameters()],
                           [v.name() for v in problem.variables()], labels,
                           structure_key(problem))
    return cached


def adopt(problem: cp.Problem, comp: CompiledProblem, key: bytes) -> None:
    """Make ``comp`` (bound to ``problem``) its compiled form, its map the structure's.

    For a model built after its problem was solved from a stored map
    (:class:`~gfc_verify.problems.leaves.StoredProblem`): later problems of
    the same structure share the stored map instead of compiling it again.
    ``key`` is ``problem``'s :func:`structure_key`.
    """
    setattr(problem, _CACHE_ATTR, comp)
    if key not in _CACHE:
        _CACHE[key] = comp.map
        while len(_CACHE) > MAX_ENTRIES:
            _CACHE.popitem(last=False)


def raw_data(problem: cp.Problem) -> dict:
    """Clarabel's data for ``problem``'s current parameter values, for timing the floor.

    Parameters
    ----------
    problem : cvxpy.Problem

    Returns
    -------
    dict
        ``P``, ``q``, ``A``, ``b`` (scipy CSC / numpy), ``cones`` and
        ``offset``: exactly what the ``"compiled"`` solver hands to Clarabel.
    """
    comp = compiled(problem)
    P_data, q, d, A_data, b = comp.conic_data()
    P, A = comp.matrices(P_data, A_data)
    return {"P": P, "q": q, "A": A, "b": b, "cones": comp.cones, "offset": d}
