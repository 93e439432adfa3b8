"""The module graph of gfc_verify has no cycle, counting every import statement.

Every ``import`` and ``from ... import`` of every module is read from its
source (:mod:`ast`), wherever it stands: at module level, inside a function
(a lazy import), under ``if TYPE_CHECKING:``.  A relative import is resolved
against its package, ``from pkg import name`` to the submodule ``pkg.name``
when there is one, and ``from gfc_verify import name`` of a lazily exported
name (``gfc_verify._LAZY``) to the module that defines it.  An edge to a
package means its ``__init__``; the implicit import of a submodule's parent
packages is not an edge (a package's ``__init__`` re-exporting its own
submodules is the layout, not a dependency).
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import gfc_verify

PACKAGE = Path(gfc_verify.__file__).parent


@dataclass(frozen=True, kw_only=True)
class Edge:
    """``source`` imports ``target`` at ``line``; ``through_top``: as ``from gfc_verify import``."""

    source: str
    target: str
    line: int
    through_top: bool = False


def modules(root: Path) -> dict[str, tuple[Path, bool]]:
    """Dotted name -> (file, is a package) for every module under the package ``root``."""
    found = {}
    for path in sorted(root.rglob("*.py")):
        parts = [root.name, *path.relative_to(root).with_suffix("").parts]
        package = parts[-1] == "__init__"
        found[".".join(parts[:-1] if package else parts)] = (path, package)
    return found


def _defining(name: str, known: dict) -> str | None:
    while name and name not in known:
        name = name.rpartition(".")[0]
    return name or None


def import_edges(root: Path, lazy: dict[str, str]) -> list[Edge]:
    """Every import between modules of ``root``, each resolved to the module it names."""
    known = modules(root)
    top = root.name
    edges = []
    for name, (path, package) in known.items():
        here = name if package else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            targets: list[tuple[str, bool]] = []
            if isinstance(node, ast.Import):
                targets = [(alias.name, False) for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here.split(".")[: len(here.split(".")) - (node.level - 1)]
                    module = ".".join(base + ([node.module] if node.module else []))
                else:
                    module = node.module or ""
                for alias in node.names:
                    sub = f"{module}.{alias.name}"
                    # ``from gfc_verify import x`` asks the top level's lazy __getattr__
                    # first, even for a submodule; ``__version__`` is the top level's own
                    through = module == top and alias.name != "__version__"
                    if sub in known:
                        targets.append((sub, through))
                    elif module == top and alias.name in lazy:
                        targets.append((lazy[alias.name], through))
                    else:
                        targets.append((module, through))
            for target, via_lazy in targets:
                if target != top and not target.startswith(top + "."):
                    continue
                resolved = _defining(target, known)
                if resolved is not None and resolved != name:
                    edges.append(Edge(source=name, target=resolved, line=node.lineno,
                                      through_top=via_lazy))
    return edges


def cycles(edges: list[Edge]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    graph: dict[str, list[str]] = {}
    for e in edges:
        graph.setdefault(e.source, []).append(e.target)
        graph.setdefault(e.target, [])
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for start in graph:
        if start in index:
            continue
        work = [(start, iter(graph[start]))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            for child in children:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(graph[child])))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        found.append(sorted(component))
    return found


def _describe(component: list[str], edges: list[Edge]) -> str:
    inside = set(component)
    lines = [f"  {e.source} -> {e.target} (line {e.line})" for e in edges
             if e.source in inside and e.target in inside]
    return "cycle among " + ", ".join(component) + ":\n" + "\n".join(sorted(set(lines)))


def test_the_module_graph_is_acyclic():
    edges = import_edges(PACKAGE, gfc_verify._LAZY)
    found = cycles(edges)
    assert not found, "\n".join(_describe(c, edges) for c in found)


def test_internal_modules_import_from_the_defining_module_not_the_lazy_api():
    """``from gfc_verify.x import y`` or ``import gfc_verify.x``, not ``from gfc_verify import``."""
    edges = import_edges(PACKAGE, gfc_verify._LAZY)
    through = sorted(f"{e.source} line {e.line} -> {e.target}" for e in edges if e.through_top)
    assert not through, through


def test_every_lazy_name_is_defined_where_the_top_level_says():
    import importlib

    for name, module in gfc_verify._LAZY.items():
        assert name in vars(importlib.import_module(module)), (name, module)


# --- the checker can fail -------------------------------------------------------------------


def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    root = tmp_path / "pkg"
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return root


def test_a_cycle_held_by_a_function_local_import_is_found(tmp_path):
    root = _package(tmp_path, {
        "__init__.py": "",
        "a.py": "from pkg.b import g\n",
        "b.py": "def g():\n    from pkg import a\n    return a\n",
        "c.py": "import pkg.a\n",
    })
    assert cycles(import_edges(root, {})) == [["pkg.a", "pkg.b"]]


def test_relative_and_type_checking_imports_count(tmp_path):
    root = _package(tmp_path, {
        "__init__.py": "",
        "sub/__init__.py": "from .x import f\n",
        "sub/x.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                    "    from ..y import T\ndef f(): ...\n",
        "y.py": "from .sub import x\nT = int\n",
    })
    edges = import_edges(root, {})
    assert {(e.source, e.target) for e in edges} == {
        ("pkg.sub", "pkg.sub.x"), ("pkg.sub.x", "pkg.y"), ("pkg.y", "pkg.sub.x")}
    assert cycles(edges) == [["pkg.sub.x", "pkg.y"]]


def test_the_lazy_top_level_api_resolves_to_its_defining_module(tmp_path):
    root = _package(tmp_path, {
        "__init__.py": "",
        "core.py": "def run(): ...\n",
        "user.py": "def go():\n    from pkg import run\n    return run\n",
        "deep.py": "from pkg.user import go\nfrom pkg import core\n",
    })
    edges = import_edges(root, {"run": "pkg.core"})
    assert Edge(source="pkg.user", target="pkg.core", line=2, through_top=True) in edges
    # a submodule imported through the top level is that submodule, flagged all the same
    assert Edge(source="pkg.deep", target="pkg.core", line=2, through_top=True) in edges
    assert Edge(source="pkg.deep", target="pkg.user", line=1) in edges
    assert cycles(edges) == []


def _reachable(edges: list[Edge], prefix: str) -> set[str]:
    graph: dict[str, set[str]] = {}
    for e in edges:
        graph.setdefault(e.source, set()).add(e.target)
    todo = [m for m in graph if m == prefix or m.startswith(prefix + ".")]
    seen = set(todo)
    while todo:
        for nxt in graph.get(todo.pop(), ()):
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


def _under(modules: set[str], *prefixes: str) -> set[str]:
    return {m for m in modules if any(m == p or m.startswith(p + ".") for p in prefixes)}


def test_the_laws_sit_below_the_simulator_the_variants_and_the_claims():
    reached = _reachable(import_edges(PACKAGE, gfc_verify._LAZY), "gfc_verify.laws")
    # the scenario schema names its default variant from the variant registry, a
    # leaf (standard library and gfc_verify.errors only); no variant is reached
    reached -= {"gfc_verify.variants", "gfc_verify.variants.registry"}
    assert not _under(reached, "gfc_verify.dmpc", "gfc_verify.variants", "gfc_verify.claims",
                      "gfc_verify.trace", "gfc_verify.pipeline")


def test_the_scenario_package_imports_neither_the_simulator_nor_the_laws():
    """It validates variant names (and refusals) through the registry alone, and solve
    methods' names through their leaf module ``gfc_verify.solve_method_names``."""
    reached = _reachable(import_edges(PACKAGE, gfc_verify._LAZY), "gfc_verify.scenario")
    assert "gfc_verify.solve_method_names" in reached
    assert "gfc_verify.variants.registry" in reached
    assert not _under(reached, "gfc_verify.dmpc", "gfc_verify.laws", "gfc_verify.variants.base",
                      "gfc_verify.problems", "gfc_verify.trace", "gfc_verify.claims")
