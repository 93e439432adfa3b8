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

A problem solved from a map stored on disk (:mod:`.map_store`) before its
CVXPY model is built has a :class:`StoredProblem` in place of its
``cvxpy.Problem``; its compiled form is bound to the stored map, and the
model, once built, takes it over (:func:`adopt`).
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
           "raw_data", "cache_info", "clear", "StoredProblem"]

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
    (:class:`StoredProblem`): later problems of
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


class _StoredObjective:
    """``problem.objective`` of a :class:`StoredProblem`: its value from the owner's mirror.

    Anything else (``expr``, ``args``, ...) is the model's objective's.
    """

    def __init__(self, stored: StoredProblem) -> None:
        self._stored = stored

    @property
    def value(self) -> float:
        return self._stored._owner.objective_value()

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self._stored.model().objective, name)


class StoredProblem:
    """Stands for the ``cvxpy.Problem`` of a problem solved from a stored conic map.

    What the compiled solve path reads and writes (``parameters()``,
    ``variables()``, ``objective.value``, ``status``, ``value``) it answers
    from the stand-in leaves and the owner's numpy objective; anything else
    builds the owner's CVXPY model (``owner.ensure_model()``) and is read
    from the model's problem, to which every write is forwarded from then on.

    Parameters
    ----------
    owner : LeaderProblem
        The problem module object whose model this stands for.
    entry : gfc_verify.problems.map_store.Entry
    params, variables : list of gfc_verify.problems.leaves.LightLeaf
        In the map's positions (the entry's names).
    """

    def __init__(self, owner, entry, params: list, variables: list) -> None:
        d = self.__dict__
        d.update(_owner=owner, _entry=entry, _params=params, _variables=variables, _real=None,
                 _state=None, _status=None, _value=None, _solution=None, _solver_cache={})
        d["_gfc_compiled"] = CompiledProblem(self, entry.conic_map)

    def parameters(self) -> list:
        return list(self._params) if self._real is None else self._real.parameters()

    def variables(self) -> list:
        return list(self._variables) if self._real is None else self._real.variables()

    @property
    def objective(self):
        return _StoredObjective(self) if self._real is None else self._real.objective

    @property
    def status(self):
        return self._status if self._real is None else self._real.status

    @property
    def value(self):
        return self._value if self._real is None else self._real.value

    def model(self):
        """The ``cvxpy.Problem`` of the owner's model, built now if it was not."""
        self._owner.ensure_model()
        return self._real

    def __getattr__(self, name: str):
        # anything the stand-in does not answer is the model's
        if name.startswith("__") or self.__dict__.get("_owner") is None:
            raise AttributeError(name)
        return getattr(self.model(), name)

    def __setattr__(self, name: str, value) -> None:
        real = self.__dict__.get("_real")
        if real is not None and name != "_gfc_compiled":
            setattr(real, name, value)
        else:
            self.__dict__[name] = value

    def model_state(self) -> dict:
        """Build the owner's CVXPY model once; the attributes that build set on the owner.

        Every stand-in leaf is bound to the model's leaf of its name (its
        value handed over), the compiled form is rebound to the model's
        problem with its solver kept, and the status and value are handed
        over too.

        Raises
        ------
        gfc_verify.problems.map_store.StaleMapError
            When the model's structure is not the stored one (the entry is deleted).
        """
        if self._state is not None:
            return self._state
        owner, entry = self._owner, self._entry
        light = list(owner.__dict__.get("_leaves", ()))
        before = dict(vars(owner))
        owner._build_model()
        state = {k: v for k, v in vars(owner).items() if k not in before or before[k] is not v}
        real = state["problem"]
        names = ([p.name() for p in real.parameters()], [v.name() for v in real.variables()])
        digest = structure_key(real)
        if (names != (list(entry.param_names), list(entry.variable_names))
                or digest != entry.structure_key):
            map_store.discard(entry.key)
            raise map_store.StaleMapError(
                f"the stored conic map {entry.key} is not the structure of "
                f"{type(owner).__name__}'s model (deleted)")
        made = {leaf.name(): leaf for leaf in state["_leaves"]}
        for leaf in light:
            leaf.bind(made[leaf.name()])
        real._status, real._value = self._status, self._value
        comp = self._gfc_compiled
        comp.rebind(real)
        adopt(real, comp, digest)
        self.__dict__.update(_real=real, _state=state)
        return state
