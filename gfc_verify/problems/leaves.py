"""Stand-ins for CVXPY's Parameter and Variable while a problem's model is not built.

A problem whose conic map is cached on disk (:mod:`.map_store`) is solved
from the map alone (:mod:`.compiled`); what it needs of CVXPY's leaves is a
name, a shape, a value and, for a ``nonneg`` Parameter, that attribute's
check.  :class:`LightLeaf` is exactly that, without importing CVXPY.  When
the model is built later (:meth:`~.p2_leader.LeaderProblem.ensure_model`),
each light leaf is bound to the CVXPY leaf of the same name: its value is
copied there, and from then on the light leaf reads and writes that leaf, so
a reference taken before the build stays valid.
(:class:`~.compile_cache.StoredProblem` stands for the ``cvxpy.Problem`` in
the same way.)
"""

from __future__ import annotations

import itertools

import numpy as np

__all__ = ["LightLeaf"]

_IDS = itertools.count(1)

#: ``cvxpy.settings.GENERAL_PROJECTION_TOL``: how far a value may be from its projection.
_PROJECTION_TOL = 1e-10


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
            raise ValueError(f"Invalid dimensions {arr.shape} for {self.kind.capitalize()} value.")
        # CVXPY's check: the value within GENERAL_PROJECTION_TOL of its projection
        # (NaN never is), the value itself stored
        projection = self.project(arr)
        with np.errstate(invalid="ignore"):
            delta = np.abs(arr - projection)
            delta = np.where(np.isnan(delta) & (arr == projection), 0.0, delta)  # inf - inf
            if not np.allclose(delta, 0.0, atol=_PROJECTION_TOL):
                what = "nonnegative" if self.attributes["nonneg"] else "real"
                raise ValueError(f"{self.kind.capitalize()} value must be {what}.")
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

