"""Stand-ins for CVXPY's Parameter and Variable while a problem's model is not built.

A problem whose conic map is cached on disk (:mod:`.map_store`) is solved
from the map alone (:mod:`.compiled`); what it needs of CVXPY's leaves is a
name, a shape, a value and, for a ``nonneg`` Parameter, that attribute's
check.  :class:`LightLeaf` is exactly that, without importing CVXPY.  When
the model is built later (:meth:`~.p2_leader.LeaderProblem.ensure_model`),
each light leaf is bound to the CVXPY leaf of the same name: its value is
copied there, and from then on the light leaf reads and writes that leaf, so
a reference taken before the build stays valid.  :class:`StoredProblem`
stands for the ``cvxpy.Problem`` in the same way.
"""

from __future__ import annotations

import itertools

import numpy as np

__all__ = ["LightLeaf", "StoredProblem"]

_IDS = itertools.count(1)


class LightLeaf:
    """A Parameter or Variable of a given shape, name and attributes, held in numpy.

    Parameters
    ----------
    shape : int or tuple of int
    name : str
    kind : {"parameter", "variable"}
    nonneg : bool, optional
        The only attribute the problem modules give a leaf.

    Attributes
    ----------
    id : int
        Unique in the process (as CVXPY's ids are; never equal to one of them
        that matters, since a light leaf is compared only with light leaves).
    """

    def __init__(self, shape, *, name: str, kind: str, nonneg: bool = False) -> None:
        self.shape = (int(shape),) if isinstance(shape, int | np.integer) else tuple(shape)
        self.size = int(np.prod(self.shape, dtype=int))
        self._name = name
        self.kind = kind
        self.attributes = {"nonneg": bool(nonneg)}
        self.num_attributes = int(bool(nonneg))
        self.sparse_idx = None
        self.id = next(_IDS)
        self._value: np.ndarray | None = None
        self.real = None  # the CVXPY leaf once the model is built

    def name(self) -> str:
        return self._name

    def is_complex(self) -> bool:
        return False

    @property
    def value(self):
        return self._value if self.real is None else self.real.value

    @value.setter
    def value(self, value) -> None:
        if self.real is not None:
            self.real.value = value
            return
        if value is None:
            self._value = None
            return
        arr = np.asarray(value, dtype=float) if not np.iscomplexobj(value) else None
        if arr is None:
            raise ValueError(f"{self._name}: a real value is needed")
        if arr.shape != self.shape:
            raise ValueError(f"Invalid dimensions {arr.shape} for {self.kind} value.")
        if np.isnan(arr).any():
            raise ValueError(f"{self._name}: NaN value")
        if self.attributes["nonneg"] and (arr < 0).any():
            raise ValueError(f"{self.kind.capitalize()} value must be nonnegative.")
        self._value = arr

    def save_value(self, value) -> None:
        """Store ``value`` unchecked (CVXPY's ``Leaf.save_value``)."""
        if self.real is not None:
            self.real.save_value(value)
        else:
            self._value = value

    def project(self, value: np.ndarray) -> np.ndarray:
        """The value projected onto the attribute set (CVXPY's ``Leaf.project``)."""
        return np.maximum(value, 0.0) if self.attributes["nonneg"] else value

    def bind(self, real) -> None:
        """Hand the value to the CVXPY leaf ``real`` and forward to it from now on."""
        if real.shape != self.shape:
            raise ValueError(f"{self._name}: the model's leaf has shape {real.shape}, "
                             f"the cached structure {self.shape}")
        if self._value is not None:
            real.save_value(self._value)
        self._value = None
        self.real = real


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
    params, variables : list of LightLeaf
        In the map's positions (the entry's names).
    """

    def __init__(self, owner, entry, params: list, variables: list) -> None:
        from gfc_verify.problems.compiled import CompiledProblem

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
        from gfc_verify.problems import map_store
        from gfc_verify.problems.compile_cache import adopt, structure_key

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
                f"{type(owner).__name__}'s model: deleted; run again")
        made = {leaf.name(): leaf for leaf in state["_leaves"]}
        for leaf in light:
            leaf.bind(made[leaf.name()])
        real._status, real._value = self._status, self._value
        comp = self._gfc_compiled
        comp.rebind(real)
        adopt(real, comp, digest)
        self.__dict__.update(_real=real, _state=state)
        return state
