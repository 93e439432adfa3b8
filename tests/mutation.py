"""Apply one curated mutant in-process and run the tests that must kill it.

A mutant (``tests/mutants/catalogue.toml``) is a small source patch: a file,
an ``old`` snippet that occurs exactly once in it, and its ``new`` text.
:func:`applied` compiles the patched module, takes the function or method
whose body contains the change, and puts its code in place of the original
function's code with ``monkeypatch``, so every reference to the function
(``from module import name`` copies, dispatch tables) runs the mutant with
the original module's globals.
Nothing is written to disk and no process is started, so the whole
catalogue runs in seconds of CPU; the cached fixture runs of
``tests.helpers`` stay valid because every mutant lives in a checker, never
in the simulator.

:func:`killed_by` calls the killing tests (plain, fixture-free functions, or
functions taking ``monkeypatch``; parametrised ones by ``id``) and reports
the first one that fails.  ``python -m tests.mutation`` prints the score.
A mutant must lie inside a function or method (module-level constants are
not patched this way).
"""

from __future__ import annotations

import ast
import importlib
import inspect
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

__all__ = ["Mutant", "load_catalogue", "applied", "resolve", "call", "killed_by", "CATALOGUE",
           "ROOT"]

ROOT = Path(__file__).resolve().parents[1]
CATALOGUE = Path(__file__).parent / "mutants" / "catalogue.toml"


@dataclass(frozen=True, kw_only=True)
class Mutant:
    """One curated mutant: ``old`` -> ``new`` in ``file``, killed by any of ``killed_by``."""

    name: str
    file: str
    old: str
    new: str
    killed_by: tuple[str, ...]
    why: str

    @property
    def module(self) -> str:
        return self.file.removesuffix(".py").replace("/", ".")


def load_catalogue(path: Path = CATALOGUE) -> tuple[Mutant, ...]:
    """Every ``[[mutant]]`` of the catalogue, in file order."""
    raw = tomllib.loads(path.read_text(encoding="utf-8"))["mutant"]
    return tuple(Mutant(name=m["name"], file=m["file"], old=m["old"], new=m["new"],
                        killed_by=tuple(m["killed_by"]), why=m["why"]) for m in raw)


def _patched_source(m: Mutant) -> tuple[str, int]:
    """The mutated source and the 1-based line where the change starts."""
    src = (ROOT / m.file).read_text(encoding="utf-8")
    n = src.count(m.old)
    if n != 1:
        raise AssertionError(f"mutant {m.name}: 'old' occurs {n} times in {m.file}, not once")
    at = src.index(m.old)
    return src.replace(m.old, m.new), src.count("\n", 0, at) + 1


def _target(tree: ast.Module, line: int) -> tuple[str | None, str]:
    """(class name or None, function name) of the top-level def or method holding ``line``."""
    for node in tree.body:
        if not (node.lineno <= line <= node.end_lineno):
            continue
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            return None, node.name
        if isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, ast.FunctionDef) and item.lineno <= line <= item.end_lineno:
                    return node.name, item.name
    raise AssertionError(f"line {line} is not inside a function or method")


def applied(m: Mutant, monkeypatch: pytest.MonkeyPatch) -> None:
    """Give the targeted function of ``m`` the mutated code, for the duration of ``monkeypatch``.

    The code object is swapped on the original function, so every reference to
    it (imported copies, dispatch tables, bound methods) runs the mutant, with
    the original module's globals.
    """
    src, line = _patched_source(m)
    cls, name = _target(ast.parse(src), line)
    module = importlib.import_module(m.module)
    ns: dict = {"__name__": m.module, "__file__": str(ROOT / m.file)}
    exec(compile(src, str(ROOT / m.file), "exec"), ns)  # the mutated module, unattached
    if cls is None:
        old, new = getattr(module, name), ns[name]
    else:
        old, new = getattr(module, cls).__dict__[name], ns[cls].__dict__[name]
    if isinstance(old, property):
        old, new = old.fget, new.fget
    if isinstance(old, staticmethod | classmethod):
        old, new = old.__func__, new.__func__
    if hasattr(old, "cache_clear"):  # its cache would answer for the unmutated code
        raise AssertionError(f"mutant {m.name}: {name} is memoised; patch what it calls")
    old, new = inspect.unwrap(old), inspect.unwrap(new)
    if old.__code__.co_freevars != new.__code__.co_freevars:
        raise AssertionError(f"mutant {m.name}: the mutated {name} has other free variables")
    monkeypatch.setattr(old, "__code__", new.__code__)


def resolve(node_id: str) -> tuple[Callable, dict]:
    """The test function of ``tests/test_x.py::name`` or ``...::name[id]`` and its arguments.

    A parametrised test is named by its ``ids`` entry, or by the value itself
    where it has none (pytest's id for a string value).
    """
    path, _, func = node_id.partition("::")
    func, _, param = func.partition("[")
    mod = importlib.import_module(path.removesuffix(".py").replace("/", "."))
    fn = getattr(mod, func)
    kwargs: dict = {}
    if param:
        param = param.removesuffix("]")
        mark = next(mk for mk in getattr(fn, "pytestmark", []) if mk.name == "parametrize")
        names = [n.strip() for n in mark.args[0].split(",")]
        values = list(mark.args[1])
        ids = list(mark.kwargs.get("ids") or [str(v) for v in values])
        value = values[ids.index(param)]
        kwargs = dict(zip(names, value if len(names) > 1 else (value,), strict=True))
    return fn, kwargs


def call(node_id: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Run one test (see :func:`resolve`); ``monkeypatch`` is passed where it asks for it."""
    fn, kwargs = resolve(node_id)
    if "monkeypatch" in inspect.signature(fn).parameters:
        kwargs["monkeypatch"] = monkeypatch
    fn(**kwargs)


def killed_by(m: Mutant) -> str | None:
    """The first test of ``m.killed_by`` that fails with ``m`` applied, or None (it survives)."""
    for node_id in m.killed_by:
        resolve(node_id)  # a misnamed test is an error here, never a kill
    with pytest.MonkeyPatch.context() as mp:
        applied(m, mp)
        for node_id in m.killed_by:
            with pytest.MonkeyPatch.context() as inner:
                try:
                    call(node_id, inner)
                except (Exception, pytest.fail.Exception):  # an assertion, or a crash
                    return node_id
    return None


def main() -> int:
    """``python -m tests.mutation``: apply every mutant of the catalogue, print the score."""
    mutants = load_catalogue()
    survivors = []
    for m in mutants:
        by = killed_by(m)
        print(f"{'killed  ' if by else 'SURVIVED'}  {m.name}" + (f"  by {by}" if by else ""))
        if by is None:
            survivors.append(m.name)
    print(f"mutation score: {len(mutants) - len(survivors)} / {len(mutants)} killed")
    return 1 if survivors else 0


if __name__ == "__main__":
    raise SystemExit(main())
