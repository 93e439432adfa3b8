"""Controller variants: the paper's scheme and its repairs, selected by ``controller.variant``.

* :mod:`gfc_verify.variants.base` -- the protocol: what a variant supplies
  (its per-agent law and problem, its candidate for recursive feasibility,
  its eta / terminal formula, its claims) and how to write one;
* :mod:`gfc_verify.variants.registry` -- built-in names and the
  ``gfc_verify.variants`` entry-point group for third-party variants;
* :mod:`gfc_verify.variants.paper` -- ``"paper"``, the default.

This package's ``__init__`` imports only the (light) registry, so the
scenario loader can validate names without importing the solvers.
"""

from gfc_verify.variants.registry import (
    BUILTIN,
    DEFAULT_VARIANT,
    ENTRY_POINT_GROUP,
    VariantError,
    VariantInfo,
    available_variants,
    get_variant,
    is_known,
    variant_names,
)

__all__ = [
    "BUILTIN",
    "DEFAULT_VARIANT",
    "ENTRY_POINT_GROUP",
    "VariantError",
    "VariantInfo",
    "available_variants",
    "get_variant",
    "is_known",
    "variant_names",
]
