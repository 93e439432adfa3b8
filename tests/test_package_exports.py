"""A package's ``__all__``: each name once and resolving; derived ones export their submodules'.

``gfc_verify.metrics``, ``gfc_verify.plots`` and ``gfc_verify.strategies``
derive their ``__all__`` from their submodules' (a star import and
``__all__ += module.__all__`` per submodule), so a public name is written
once, in the module defining it.
"""

from __future__ import annotations

import importlib
import pkgutil

import pytest

import gfc_verify

DERIVED = ("gfc_verify.metrics", "gfc_verify.plots", "gfc_verify.strategies")

PACKAGES = sorted(m.name for m in pkgutil.walk_packages(gfc_verify.__path__, "gfc_verify.")
                  if m.ispkg)


@pytest.mark.parametrize("name", PACKAGES)
def test_every_listed_name_is_listed_once_and_resolves(name):
    package = importlib.import_module(name)
    listed = list(getattr(package, "__all__", ()))
    assert len(listed) == len(set(listed)), sorted(n for n in listed if listed.count(n) > 1)
    assert [n for n in listed if not hasattr(package, n)] == []


@pytest.mark.parametrize("name", DERIVED)
def test_a_derived_package_exports_every_submodules_names_as_defined_there(name):
    package = importlib.import_module(name)
    subs = [importlib.import_module(m.name)
            for m in pkgutil.iter_modules(package.__path__, name + ".")]
    assert subs
    for sub in subs:
        assert set(sub.__all__) <= set(package.__all__), (sub.__name__, set(sub.__all__)
                                                          - set(package.__all__))
        assert all(getattr(package, n) is getattr(sub, n) for n in sub.__all__), sub.__name__
