"""What a claim declares (:class:`ClaimSpec`) and what its checker reads (:class:`CheckContext`).

A claim is declared once, beside its checker, in its own claims module (a
paper's claim in the module's ``PAPER_SPECS``, found by
:mod:`gfc_verify.claim_names`; a variant's in the module of its checker,
listed in its ``Variant.adds``).  The registry
(:mod:`gfc_verify.claims.registry`) collects the specs and answers every
question the report, the HTML page, the graph conditions and the
certification ask of a claim: its premise, the unit of its margins, its
certifier (or why it has none), its proof steps, the graph conditions its
proof step needs and how important a violation of it is.

A checker is ``check(ctx, scope) -> ClaimResult``: ``ctx`` is the one
:class:`CheckContext` of a check (the trace, the scenario, the controller
variant, each agent's law built once, the refiner when refining), ``scope``
a scope name (``"leaders"``, ``"group m"``, ``"swarm"``, ``"all agents"``).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, get_args

import numpy as np

from gfc_verify.claims.accuracy import Laws
from gfc_verify.claims.cases import Case
from gfc_verify.claims.refine import Refiner
from gfc_verify.problems.cvxpy_names import lazy_cvxpy as cp
from gfc_verify.variants import get_variant

if TYPE_CHECKING:
    from gfc_verify.claims.verdict import ClaimResult
    from gfc_verify.scenario.schema import Scenario
    from gfc_verify.trace import Trace

__all__ = ["CLAIM_NAME", "SCOPE_KINDS", "CheckContext", "ClaimSpec", "ScopeKind", "scope_kind"]

#: Where a claim is checked: the leaders (Theorem 1), each follower group
#: (Theorems 2-3), the whole swarm, or every agent at once (a variant's).
ScopeKind = Literal["leaders", "group", "swarm", "all agents"]

SCOPE_KINDS: tuple[ScopeKind, ...] = get_args(ScopeKind)

#: A claim name: lower-case words joined by underscores (it is a JSON key and a column).
CLAIM_NAME = re.compile(r"[a-z][a-z0-9]*(_[a-z0-9]+)*")

#: A link into a proof file: ``proofs/<file>.md#<anchor>``.
PROOF_LINK = re.compile(r"proofs/[A-Za-z0-9_.-]+\.md#[A-Za-z0-9_.-]+")


def scope_kind(scope: str) -> ScopeKind:
    """The kind of a scope name: ``"group 3"`` -> ``"group"``."""
    if re.fullmatch(r"group \d+", scope):
        return "group"
    if scope not in SCOPE_KINDS:
        raise ValueError(f"unknown scope {scope!r}")
    return scope  # type: ignore[return-value]


@dataclass(frozen=True, kw_only=True)
class CheckContext:
    """Everything a checker reads, built once per check (:func:`gfc_verify.claims.check_all`).

    Attributes
    ----------
    trace : Trace
    scenario : Scenario
    variant : Variant      the scenario's controller variant (``controller.variant``)
    laws : Laws            each agent's law, built once (:class:`~gfc_verify.claims.accuracy.Laws`)
    refiner : Refiner or None  tight re-solves and brackets when refining and certifying
    memo : dict            results shared by the claims of one scope (e.g. a group's chain),
                           filled by :meth:`shared`; the only mutable part
    """

    trace: Trace
    scenario: Scenario
    variant: Any
    laws: Laws
    refiner: Refiner | None = None
    memo: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def build(cls, trace: Trace, scenario: Scenario | None = None, *,
              refine: bool = False) -> CheckContext:
        """The context of one check: the variant, each law built once, a refiner if asked."""
        scenario = scenario or trace.scenario
        laws = Laws(trace, scenario)
        return cls(trace=trace, scenario=scenario, variant=get_variant(scenario.controller.variant),
                   laws=laws, refiner=Refiner(trace, scenario, laws) if refine else None)

    def ids(self, scope: str) -> np.ndarray:
        """The agents a scope's claims are about: the leaders, group m's followers, or all."""
        kind = scope_kind(scope)
        if kind == "leaders":
            return self.trace.agents_of("leader")
        if kind == "group":
            g = int(scope.split()[-1])
            return np.array([i for i in self.trace.agents_of(group=g)
                             if self.trace.law[self.trace.index(int(i))] != "leader"], dtype=int)
        return np.asarray(self.trace.agent_ids)

    def shared(self, key: tuple, build: Callable[[], Any]) -> Any:
        """``build()``, computed once per context and ``key`` (the claims of a scope share it)."""
        if key not in self.memo:
            self.memo[key] = build()
        return self.memo[key]


#: A certifier: (violated result, context) -> (certified True/False/None, how or why not).
Certifier = Callable[["ClaimResult", CheckContext], tuple["bool | None", str]]


@dataclass(frozen=True, kw_only=True)
class ClaimSpec:
    """One claim, declared once beside its checker.

    Attributes
    ----------
    name : str             the claim's name (:data:`CLAIM_NAME`)
    scopes : tuple         the scope kinds it is checked in (:data:`SCOPE_KINDS`)
    premise : str          the hypothesis a row needs to be evaluated, in words
                           (``proofs/premises.md``)
    unit : str             the unit of its margins: ``"m"``, ``"m/s"``, ``"cost"``, ``"1"``
                           (dimensionless), or ``"label"``: the deciding row's family's
    check : callable       ``check(ctx, scope) -> ClaimResult``
    certifier : callable or None  re-checks a violated result's deciding row
                           (:data:`Certifier`); None when it cannot be certified, and then
    uncertifiable : str    says why (the result's ``certified_by``, verbatim)
    proof : tuple of str   links ``proofs/<file>.md#<anchor>`` to the proof steps it
                           checks beyond the theorem walkthroughs' (whose steps name their
                           claims in :data:`gfc_verify.steps.STEPS`)
    needs : tuple of str   graph conditions its proof step needs
                           (:data:`gfc_verify.claims.graph.CONDITIONS`)
    importance : int or None  rank of a violation among the report's findings (0 first:
                           realised safety, then the conclusion, then premises); None ranks
                           after every ranked claim
    order : int or None    a paper claim's place in the report of each of its scopes
                           (ascending; None after every ordered claim, in discovery order:
                           :mod:`gfc_verify.claim_names`); a variant's claims follow its
                           ``adds``
    holds, violated : Case or None  the crafted cases its checker must decide ``"holds"``
                           and ``"violated"`` (:mod:`gfc_verify.claims.cases`; every
                           registered spec needs both, ``tests/test_claims_registry.py``)
    """

    name: str
    scopes: tuple[ScopeKind, ...]
    premise: str
    unit: str
    check: Callable[[CheckContext, str], ClaimResult]
    certifier: Certifier | None = None
    uncertifiable: str = ""
    proof: tuple[str, ...] = ()
    needs: tuple[str, ...] = ()
    importance: int | None = None
    order: int | None = None
    holds: Case | None = None
    violated: Case | None = None

    def __post_init__(self) -> None:
        problems = []
        if not CLAIM_NAME.fullmatch(self.name):
            problems.append("the name is not lower-case words joined by underscores")
        if not self.scopes or not set(self.scopes) <= set(SCOPE_KINDS):
            problems.append(f"scopes {self.scopes!r} not a non-empty subset of {SCOPE_KINDS}")
        if not self.premise.strip():
            problems.append("no premise (say 'none: ...' when every row counts)")
        if not self.unit.strip():
            problems.append("no margin unit")
        if (self.certifier is None) == (not self.uncertifiable.strip()):
            problems.append("exactly one of certifier and uncertifiable (the reason) is needed")
        problems += [f"proof link {p!r} is not proofs/<file>.md#<anchor>"
                     for p in self.proof if not PROOF_LINK.fullmatch(p)]
        if problems:
            raise ValueError(f"claim spec {self.name!r}: " + "; ".join(problems))

    def certify(self, result: ClaimResult, ctx: CheckContext) -> ClaimResult:
        """``result`` with its certificate, when violated and the context refines; else as is.

        A certifier that raises is reported as a failed certification, never a crash of the run.
        """
        if result.verdict != "violated" or ctx.refiner is None:
            return result
        if self.certifier is None:
            return dataclasses.replace(result, certified=None, certified_by=self.uncertifiable)
        try:  # the certifiers re-solve: their solver errors are data
            ok, by = self.certifier(result, ctx)
        except (ArithmeticError, LookupError, ValueError, np.linalg.LinAlgError,
                cp.error.SolverError) as err:
            ok, by = None, f"certification failed: {type(err).__name__}: {err}"
        return dataclasses.replace(result, certified=None if ok is None else bool(ok),
                                   certified_by=by)
