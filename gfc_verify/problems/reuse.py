"""Built problems reused across a hunt's examples: one build per construction.

A law builds its problem once per simulation (:mod:`gfc_verify.dmpc`), with
the step data in :class:`cvxpy.Parameter` objects; what the build depends on
is its construction: the class, the model matrices, the horizon, the
weights, the bounds, the neighbour and obstacle counts, the radii and the
drop set.  A hunt simulates one scenario after another, and the shrinker
revisits the same few constructions again and again, so inside
:func:`reusing_problems` a problem whose construction equals one built for
an earlier example is taken back instead of built, its Parameters filled
by the next ``set_data`` as every step does (a DPP re-solve).

A taken problem is restored to its state as built: the instance attributes
it had then (what a solve or ``set_data`` added later is dropped), every
Parameter and Variable value cleared, CVXPY's status and solver cache
cleared, and its compiled form (:mod:`.compiled`) rebound to the same conic
map with a fresh solver and the settings in force now (``--tight`` inside
``tight_solves``).  It is lent to one law until the example ends
(:meth:`ProblemPool.example`), so two agents of one scenario never share
one; a hunt makes a scenario's simulation and its checks two examples
(:func:`gfc_verify.hunt.evaluate`), so the checks' laws take back the
simulation's problems.  tests/test_reuse.py checks that a reused problem gives the traces
and verdicts of a freshly built one.
"""

from __future__ import annotations

import contextlib
from collections import OrderedDict
from collections.abc import Hashable, Iterator

import numpy as np

from gfc_verify.problems import p2_leader

__all__ = ["MAX_FREE", "ProblemPool", "construction_key", "reusing_problems", "active_pool",
           "build"]

#: Problems kept between examples (least recently released dropped first); 0: none.
MAX_FREE = 256

_ACTIVE: list[ProblemPool] = []


def _freeze(value) -> Hashable:
    """A hashable value equal exactly when the construction argument is (floats by bits)."""
    if isinstance(value, np.ndarray):
        return ("nd", value.dtype.str, value.shape, np.ascontiguousarray(value).tobytes())
    if isinstance(value, bool | np.bool_):
        return ("b", bool(value))
    if isinstance(value, int | np.integer):
        return ("i", int(value))
    if isinstance(value, float | np.floating):
        return ("f", float(value).hex())  # -0.0 and 0.0 are two constructions
    if value is None or isinstance(value, str):
        return ("s", value)
    if isinstance(value, tuple | list):
        return ("seq", tuple(_freeze(v) for v in value))
    raise TypeError(f"no construction key for a {type(value).__name__}")


def construction_key(cls: type, args: tuple, kwargs: dict) -> Hashable | None:
    """The key under which a problem built as ``cls(*args, **kwargs)`` is reused.

    Equal keys mean equal arguments, value for value, and the same module
    default of the convexification's normal rule (read at construction).
    None when an argument has no key (such a problem is built every time).
    """
    try:
        frozen = (_freeze(args), tuple(sorted((k, _freeze(v)) for k, v in kwargs.items())))
    except TypeError:
        return None
    return (cls, p2_leader.DEFAULT_NORMAL_RULE, frozen)


def _restore(problem, as_built: dict) -> None:
    """Put a problem back to its state as built (see the module docstring)."""
    state = vars(problem)
    state.clear()
    state.update(as_built)
    prob = problem.problem
    for leaf in (*prob.parameters(), *prob.variables()):
        leaf.value = None
    prob._status, prob._value, prob._solution = None, None, None
    prob._solver_cache = {}
    compiled = getattr(prob, "_gfc_compiled", None)
    if compiled is not None:
        compiled.reset()


class ProblemPool:
    """Problems built during one hunt, lent to one law at a time.

    Attributes
    ----------
    builds, reuses : int
        Problems built, and taken back instead of built.
    """

    def __init__(self) -> None:
        self._free: OrderedDict[Hashable, list] = OrderedDict()
        self._lent: list[tuple[Hashable, object]] = []
        self._as_built: dict[int, dict] = {}
        self.builds = 0
        self.reuses = 0

    def take(self, cls: type, args: tuple, kwargs: dict):
        """``cls(*args, **kwargs)``, or a free problem of the same construction, restored."""
        key = construction_key(cls, args, kwargs)
        free = self._free.get(key) if key is not None else None
        if free:
            problem = free.pop()
            if not free:
                del self._free[key]
            _restore(problem, self._as_built[id(problem)])
            self.reuses += 1
        else:
            problem = cls(*args, **kwargs)
            self.builds += 1
            if key is None:
                return problem
            self._as_built[id(problem)] = dict(vars(problem))
        self._lent.append((key, problem))
        return problem

    def release(self) -> None:
        """Every problem lent is free again (the laws holding them are done)."""
        for key, problem in self._lent:
            self._free.setdefault(key, []).append(problem)
            self._free.move_to_end(key)
        self._lent.clear()
        kept = sum(len(v) for v in self._free.values())
        while kept > MAX_FREE:
            key, problems = next(iter(self._free.items()))
            dropped = problems.pop(0)
            del self._as_built[id(dropped)]
            kept -= 1
            if not problems:
                del self._free[key]

    @contextlib.contextmanager
    def example(self) -> Iterator[None]:
        """One example's simulation and checks: its problems are released at the end.

        Nothing built inside may be used after the block (the hunt keeps only
        the scenario and its claim results).
        """
        try:
            yield
        finally:
            self.release()


@contextlib.contextmanager
def reusing_problems() -> Iterator[ProblemPool]:
    """Inside this block the laws' problems come from one :class:`ProblemPool`."""
    pool = ProblemPool()
    _ACTIVE.append(pool)
    try:
        yield pool
    finally:
        _ACTIVE.remove(pool)


def active_pool() -> ProblemPool | None:
    """The pool of the innermost :func:`reusing_problems` block, None outside one."""
    return _ACTIVE[-1] if _ACTIVE else None


def build(cls: type, *args, **kwargs):
    """Build ``cls(*args, **kwargs)``, from the active pool inside :func:`reusing_problems`."""
    if not _ACTIVE:
        return cls(*args, **kwargs)
    return _ACTIVE[-1].take(cls, args, kwargs)
