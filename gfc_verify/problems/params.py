"""Writing step data into CVXPY leaves without the per-assignment validation overhead.

``Parameter.value = x`` converts ``x`` (``cvxpy.interface.convert``), checks
its shape, then projects it onto the leaf's attribute set and compares (about
30 us per assignment, most of ``set_data``).  For a leaf with no attributes
the projection is the identity, so the check reduces to "real and not NaN";
:func:`assign` performs exactly those checks and stores the very array
``Parameter.value`` would store.  Leaves with attributes (``nonneg=True``, ...)
go through CVXPY's setter unchanged.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from gfc_verify.problems.leaves import LightLeaf

if TYPE_CHECKING:
    from cvxpy.expressions.leaf import Leaf

__all__ = ["assign", "put"]


def assign(leaf: Leaf, value) -> None:
    """``leaf.value = value``, with the same result and errors, minus the projection check.

    Parameters
    ----------
    leaf : cvxpy Parameter or Variable, or its stand-in (:class:`~.leaves.LightLeaf`)
    value : array_like or scalar

    Raises
    ------
    ValueError
        Wrong shape, or a complex or NaN value for a real attribute-free
        leaf (what CVXPY's setter raises).
    """
    if isinstance(leaf, LightLeaf) or leaf.num_attributes or leaf.sparse_idx is not None \
            or leaf.is_complex():
        leaf.value = value  # a stand-in's setter makes CVXPY's checks (.leaves)
        return
    from cvxpy import interface as intf

    val = intf.convert(value)
    if intf.shape(val) != leaf.shape:
        raise ValueError(f"Invalid dimensions {intf.shape(val)} for {type(leaf).__name__} value.")
    arr = np.asarray(val)
    if np.iscomplexobj(arr) or np.isnan(arr).any():
        # CVXPY's projection check rejects these; let it raise its own message.
        leaf.value = value
        return
    leaf.save_value(val)


def put(leaf: Leaf, value: np.ndarray) -> None:
    """:func:`assign` with a shortcut for the arrays ``set_data`` derives.

    A float64 ndarray of the leaf's shape, with no NaN, written into a
    real leaf that is attribute-free, or ``nonneg`` only with the value
    ``>= 0`` (its projection is then the value itself), is stored as is:
    what ``Parameter.value`` stores (``intf.convert`` returns such an array
    unchanged).  Anything else goes through :func:`assign`, with its checks
    and errors.
    """
    if (type(value) is np.ndarray and value.dtype == np.float64 and value.shape == leaf.shape
            and leaf.sparse_idx is None and not leaf.is_complex()
            and not np.isnan(value).any()):
        n_attr = leaf.num_attributes
        if not n_attr or (n_attr == 1 and leaf.attributes["nonneg"] and (value >= 0).all()):
            leaf.save_value(value)
            return
    assign(leaf, value)
