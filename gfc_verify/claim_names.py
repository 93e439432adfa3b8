"""The paper's claims in report order per scope (and the control laws), read without the checkers.

The checkers (``gfc_verify.claims``) import numpy, CVXPY and the solvers;
the command line needs only the names, to list them in ``hunt --help``
before anything heavy is imported (``tests/test_cli_lazy.py``).  So the
names are read from the claim modules' source, never imported:

* **Discovery.**  A paper's claim module is a module directly in
  ``gfc_verify/claims/`` that assigns ``PAPER_SPECS`` at module level: a
  tuple of calls (to :class:`~gfc_verify.claims.spec.ClaimSpec` or a
  module-local helper returning one) with literal ``name=`` and ``scopes=``
  keywords and, optionally, a literal ``order=``.  Modules are read in name
  order, each one's specs in its tuple's order: the *discovery order*.  A
  module with a line starting ``PAPER_SPECS`` is parsed whole (:mod:`ast`)
  and only its module-level assignment is read (an example in a docstring
  is none), once per process and only when a table is first read (every command imports
  this module through its parsers; only ``hunt`` and the checks read it).
* **Report order** of a scope kind: its specs by ``order`` (ascending, a
  spec without one after every ordered spec), ties in discovery order.

A variant's claims are its ``Variant.adds``, not discovered here.  The
registry (:mod:`gfc_verify.claims.registry`) imports the modules of
:data:`PAPER_MODULES` and checks on import that their specs are exactly
those read here.  Adding a paper claim is one module (or a spec in one)
plus its proof step in :data:`gfc_verify.steps.STEPS`.
"""

from __future__ import annotations

import ast
import functools
import re
from dataclasses import dataclass
from pathlib import Path

__all__ = ["CHAIN_CLAIMS", "CLAIMS", "DECLARED", "FOLLOWER_CLAIMS", "FOLLOWER_ONLY_CLAIMS",
           "HUNTABLE_CLAIMS", "PAPER_MODULES", "SUPPORTED_LAWS", "SWARM_CLAIMS", "Declared",
           "report_order"]

#: The control laws a scenario space draws from (``hunt --law``): the leader law, and
#: follower groups under the member-level or the group-level law.
SUPPORTED_LAWS = ("leader", "member", "group")

#: The claim modules' directory (this file's sibling package, never imported here).
_CLAIMS_DIR = Path(__file__).resolve().parent / "claims"

# a line starting with the name: a module with none declares no claim (and is not parsed)
_MENTION = re.compile(r"^PAPER_SPECS\b", re.M)


@dataclass(frozen=True, kw_only=True)
class Declared:
    """One paper claim as its module's source declares it: what the command line needs."""

    name: str
    scopes: tuple[str, ...]
    order: int | None
    module: str  # the module's name under gfc_verify.claims


def _statement(path: Path, text: str) -> ast.expr | None:
    """The value assigned to ``PAPER_SPECS`` at module level in ``text`` (file ``path``).

    The whole module is parsed, so a docstring's example of a declaration is
    no declaration, and a statement continued in any valid way (a
    triple-quoted string at column 0 among them) is read whole.
    """
    try:
        tree = ast.parse(text, filename=str(path))
    except SyntaxError as err:
        raise RuntimeError(f"{path} line {err.lineno}: not valid Python: {err.msg}") from None
    for node in tree.body:
        targets = (node.targets if isinstance(node, ast.Assign)
                   else [node.target] if isinstance(node, ast.AnnAssign) else [])
        if any(isinstance(t, ast.Name) and t.id == "PAPER_SPECS" for t in targets):
            if node.value is None:
                raise RuntimeError(f"{path} line {node.lineno}: PAPER_SPECS must be assigned "
                                   "a tuple of specs")
            return node.value
    return None


def _literal(path: Path, call: ast.Call, key: str, required: bool):
    for kw in call.keywords:
        if kw.arg == key:
            try:
                return ast.literal_eval(kw.value)
            except ValueError:
                raise RuntimeError(f"{path} line {call.lineno}: {key}= of a paper spec must be "
                                   "a literal (the command line reads it without importing "
                                   "the checkers)") from None
    if required:
        raise RuntimeError(f"{path} line {call.lineno}: a paper spec needs a literal {key}=")
    return None


def _read(path: Path) -> tuple[Declared, ...]:
    text = path.read_text(encoding="utf-8")
    value = _statement(path, text) if _MENTION.search(text) else None
    if value is None:
        return ()
    if not isinstance(value, ast.Tuple | ast.List) or not all(
            isinstance(e, ast.Call) for e in value.elts):
        raise RuntimeError(f"{path}: PAPER_SPECS must be a tuple of spec calls, one per claim")
    return tuple(Declared(name=_literal(path, call, "name", True),
                          scopes=tuple(_literal(path, call, "scopes", True)),
                          order=_literal(path, call, "order", False), module=path.stem)
                 for call in value.elts)


def _discover(directory: Path) -> tuple[Declared, ...]:
    return tuple(d for path in sorted(directory.glob("*.py")) if path.name != "__init__.py"
                 for d in _read(path))


def report_order(kind: str, declared: tuple[Declared, ...] | None = None) -> tuple[str, ...]:
    """The names of the claims of scope kind ``kind`` (of ``declared``: every paper claim by
    default), in report order."""
    declared = _tables()["DECLARED"] if declared is None else declared
    mine = [(i, d) for i, d in enumerate(declared) if kind in d.scopes]
    mine.sort(key=lambda p: (p[1].order is None, p[1].order or 0, p[0]))
    return tuple(d.name for _, d in mine)


@functools.cache
def _tables() -> dict[str, tuple]:
    """The tables below, read once per process, on first use (``gfc-verify --help`` and
    ``run`` import this module through the command line's parsers but need none of them)."""
    declared = _discover(_CLAIMS_DIR)
    tables = {"DECLARED": declared,
              "PAPER_MODULES": tuple(dict.fromkeys(d.module for d in declared))}
    claims = report_order("leaders", declared)
    followers = report_order("group", declared)
    only = tuple(c for c in followers if c not in claims)
    tables |= {"CLAIMS": claims, "FOLLOWER_CLAIMS": followers, "FOLLOWER_ONLY_CLAIMS": only,
               "HUNTABLE_CLAIMS": claims + only, "SWARM_CLAIMS": report_order("swarm", declared),
               "CHAIN_CLAIMS": tuple(d.name for d in declared
                                     if d.module == "chain" and "group" in d.scopes)}
    return tables


# The tables, declared here and computed by _tables on first access (PEP 562: an
# annotated name without a value is no attribute, so __getattr__ answers it).

#: Every paper claim, in discovery order.
DECLARED: tuple[Declared, ...]

#: The paper's claim modules (names under ``gfc_verify.claims``), in discovery order.
PAPER_MODULES: tuple[str, ...]

#: Theorem 1's claims (leaders), in report order.
CLAIMS: tuple[str, ...]

#: The links of the chain (33) -> (39) -> (40) -> (41), one claim each
#: (:mod:`gfc_verify.claims.chain`'s group claims, in its order).
CHAIN_CLAIMS: tuple[str, ...]

#: Claim names of a follower group (Theorems 2-3), in report order.
FOLLOWER_CLAIMS: tuple[str, ...]

#: Claims that only follower groups have (Theorems 2-3: (30)-(32), (40)).
FOLLOWER_ONLY_CLAIMS: tuple[str, ...]

#: Every claim name a hunt or a sweep knows: Theorem 1's, then the follower-only ones.
HUNTABLE_CLAIMS: tuple[str, ...]

#: Claims of the whole swarm (scope ``"swarm"``), in report order.
SWARM_CLAIMS: tuple[str, ...]


def __getattr__(name: str):
    tables = _tables()
    if name in tables:
        return tables[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
