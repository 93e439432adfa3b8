"""The claim registry: every :class:`~gfc_verify.claims.spec.ClaimSpec` of the paper and variants.

The paper's specs are declared beside their checkers, in the ``PAPER_SPECS``
of the claim modules :mod:`gfc_verify.claim_names` discovers (every module of
``gfc_verify/claims/`` assigning one: ``claim_names.PAPER_MODULES``); a
variant's are its ``Variant.adds``.  The report order per scope is
:mod:`gfc_verify.claim_names`' (read from the source, light, for the command
line); this module imports the discovered modules, checks on import that their
specs are exactly those read there, and answers every lookup the report, the
HTML page, the graph conditions and the tests make: :func:`spec`,
:func:`unit`, :func:`importance`, :func:`proof_links` (a claim's premise is
its spec's ``premise``: ``spec(name, variant).premise``).

:func:`check_all` walks it: the paper's claims scope by scope (leaders,
each follower group, the swarm), less the variant's ``retires``, then the
variant's own claims scope by scope, each result certified by its spec when
refining.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable

import gfc_verify.claim_names as claim_names
from gfc_verify.claims import chain
from gfc_verify.claims.spec import CheckContext, ClaimSpec, scope_kind
from gfc_verify.claims.verdict import ClaimResult
from gfc_verify.scenario.schema import Scenario
from gfc_verify.steps import STEPS
from gfc_verify.trace import Trace
from gfc_verify.variants import get_variant, variant_names
from gfc_verify.variants.hypotheses import annotate_claims, check_hypotheses

__all__ = [
    "ORDER",
    "PAPER",
    "certify_result",
    "link_needs",
    "check_all",
    "check_followers",
    "check_group",
    "check_scope",
    "check_scopes",
    "check_swarm",
    "check_theorem1",
    "proof_links",
    "registered_specs",
    "scopes_of",
    "spec",
    "theorem_of",
    "unit",
    "importance",
]

def _discovered() -> tuple[ClaimSpec, ...]:
    """The specs of every discovered claim module, in discovery order, checked against the
    source reading the command line uses (:data:`gfc_verify.claim_names.DECLARED`)."""
    where: dict[str, list[str]] = {}
    for d in claim_names.DECLARED:
        where.setdefault(d.name, []).append(f"gfc_verify.claims.{d.module}")
    twice = {name: modules for name, modules in where.items() if len(modules) > 1}
    if twice:
        raise RuntimeError("; ".join(f"the paper claim {name!r} is declared "
                                     f"{len(modules)} times, in " + " and ".join(modules)
                                     for name, modules in twice.items()))
    specs = tuple(s for m in claim_names.PAPER_MODULES
                  for s in importlib.import_module(f"gfc_verify.claims.{m}").PAPER_SPECS)
    read = [(d.name, d.scopes, d.order) for d in claim_names.DECLARED]
    made = [(s.name, s.scopes, s.order) for s in specs]
    if made != read:
        raise RuntimeError(f"the claim modules' PAPER_SPECS {made} differ from their source "
                           f"as gfc_verify.claim_names reads it {read}")
    return specs


_DISCOVERED = _discovered()

#: Report order of the paper's claims per scope kind.
ORDER: dict[str, tuple[str, ...]] = {"leaders": claim_names.CLAIMS,
                                     "group": claim_names.FOLLOWER_CLAIMS,
                                     "swarm": claim_names.SWARM_CLAIMS}

#: The paper's claims: name -> spec, in report order (the leaders', the groups', the swarm's).
PAPER: dict[str, ClaimSpec] = {s.name: s for _, s in sorted(
    enumerate(_DISCOVERED), key=lambda p: (p[1].order is None, p[1].order or 0, p[0]))}


def registered_specs() -> tuple[tuple[str, ClaimSpec], ...]:
    """(owner, spec) for every spec: ``"paper"``'s, then each registered variant's ``adds``."""
    out = [("paper", s) for s in PAPER.values()]
    for name in variant_names():
        out += [(name, s) for s in get_variant(name).adds]
    return tuple(out)


def spec(name: str, variant: str | None = None) -> ClaimSpec:
    """The spec of claim ``name`` in ``variant``'s claim set: its ``adds`` first, else the paper's.

    Raises KeyError for a claim neither makes.
    """
    if variant is not None:
        for s in get_variant(variant).adds:
            if s.name == name:
                return s
    return PAPER[name]


def _lookup(name: str | None, variant: str | None) -> ClaimSpec | None:
    from gfc_verify.variants import VariantError

    try:
        return spec(str(name), variant)
    except (KeyError, VariantError):  # a report of a claim or variant this install lacks
        return None


def unit(name: str, variant: str | None = None) -> str:
    """The unit of ``name``'s margins (``"label"``: the deciding row's family's); "" if unknown."""
    s = _lookup(name, variant)
    return s.unit if s is not None else ""


def importance(name: str, variant: str | None = None) -> float:
    """Rank of a violation of ``name`` among the findings (smaller first; unranked last)."""
    s = _lookup(name, variant)
    return float("inf") if s is None or s.importance is None else float(s.importance)


def theorem_of(scope: str, scenario: Scenario) -> str:
    """The walkthrough a scope's paper claims belong to: ``theorem1``, ``2`` or ``3``."""
    if scope_kind(scope) == "leaders":
        return "theorem1"
    return "theorem3" if scenario.controller.strategy == "group" else "theorem2"


def proof_links(name: str, scope: str, scenario: Scenario) -> tuple[str, ...]:
    """``proofs/<file>.md#<anchor>`` of every proof step the claim checks in ``scope``.

    A variant's own claim links into its proof (its spec's ``proof``); a
    paper's claim to the steps of the scope's walkthrough that name it
    (:data:`gfc_verify.steps.STEPS`), then its spec's further links.
    """
    variant = scenario.controller.variant
    s = _lookup(name, variant)
    if s is None:
        return ()
    if s is not PAPER.get(name):
        return s.proof
    file = theorem_of(scope, scenario) + ".md"
    steps = tuple(f"proofs/{file}#{i}" for i, st in STEPS.items()
                  if st.proof == file and name in st.claims)
    return steps + s.proof


def scopes_of(trace: Trace, scenario: Scenario) -> tuple[str, ...]:
    """The paper's scopes of a run: the leaders, each follower group, the swarm (with followers)."""
    groups = tuple(f"group {g}" for g, _ in trace.follower_groups())
    return ("leaders", *groups, *(("swarm",) if scenario.follower_ids else ()))


def check_scope(ctx: CheckContext, scope: str,
                specs: tuple[ClaimSpec, ...] | None = None) -> tuple[ClaimResult, ...]:
    """Every claim of ``scope`` (the paper's, in report order, unless ``specs``), each certified."""
    kind = scope_kind(scope)
    if specs is None:
        specs = tuple(PAPER[n] for n in ORDER[kind])
    return tuple(s.certify(s.check(ctx, scope), ctx) for s in specs if kind in s.scopes)


def _variant_claims(ctx: CheckContext, results: tuple[ClaimResult, ...]) -> tuple:
    """The paper's results less the variant's ``retires``, then its own claims, scope by scope.

    Each result whose proof needs a hypothesis of the variant the scenario
    does not meet is marked (:func:`gfc_verify.variants.hypotheses.annotate_claims`).
    """
    variant = ctx.variant
    kept = tuple(r for r in results if r.claim not in variant.retires)
    scopes = (*scopes_of(ctx.trace, ctx.scenario), "all agents")
    added = tuple(r for scope in scopes for r in check_scope(ctx, scope, variant.adds))
    return annotate_claims(kept + added, check_hypotheses(ctx.scenario))


def check_scopes(trace: Trace) -> tuple[str, ...]:
    """The parts :func:`check_all` checks in turn, in order (one progress tick each)."""
    return ("leaders", *(f"group {g}" for g, _ in trace.follower_groups()), "swarm", "variant")


def check_all(trace: Trace, scenario: Scenario | None = None, *, refine: bool = False,
              progress: Callable[[int], None] | None = None) -> tuple[ClaimResult, ...]:
    """Theorem 1 for the leaders, Theorem 2 or 3 for every follower group, the swarm, the variant's.

    The claim set is the scenario's controller variant's
    (``controller.variant``): the paper's claims less those it retires,
    plus those it adds (:class:`gfc_verify.variants.base.Variant`).

    Every margin carries an error bound (:mod:`gfc_verify.claims.accuracy`).
    With ``refine`` (``gfc-verify run``'s default), the deciding and
    within-precision rows of the cost claims are re-solved at tight
    tolerances and every violated claim's deciding row is certified by its
    spec (:mod:`gfc_verify.claims.refine`); every result then has
    ``extra["refined"]`` and ``extra["changed_class"]``.

    ``progress`` is called with the number of parts done after each part of
    :func:`check_scopes` (a progress bar's tick).
    """
    ctx = CheckContext.build(trace, scenario, refine=refine)
    results: tuple[ClaimResult, ...] = ()
    for done, part in enumerate(check_scopes(trace), start=1):
        if part == "variant":
            results = _variant_claims(ctx, results)
        elif part != "swarm" or ctx.scenario.follower_ids:
            results += check_scope(ctx, part)
        if progress is not None:
            progress(done)
    if refine:  # claims without a solve quantity refine nothing
        results = tuple(dataclasses.replace(r, extra={"refined": 0, "changed_class": 0, **r.extra})
                        for r in results)
    return results


def _context(trace: Trace, scenario: Scenario | None, laws, refiner) -> CheckContext:
    scenario = scenario or trace.scenario
    ctx = CheckContext.build(trace, scenario)
    laws = laws or (refiner.laws if refiner else ctx.laws)
    return dataclasses.replace(ctx, laws=laws, refiner=refiner)


def check_theorem1(trace: Trace, scenario: Scenario | None = None, *, laws=None,
                   refiner=None) -> tuple[ClaimResult, ...]:
    """Every Theorem 1 claim on one trace (the leaders), in report order, certified if refining."""
    return check_scope(_context(trace, scenario, laws, refiner), "leaders")


def check_group(trace: Trace, scenario: Scenario, group: int, *, laws=None,
                refiner=None) -> tuple[ClaimResult, ...]:
    """Every follower claim of group ``group`` (Theorem 2 or 3), in report order."""
    return check_scope(_context(trace, scenario, laws, refiner), f"group {group}")


def check_followers(trace: Trace, scenario: Scenario | None = None, *, laws=None,
                    refiner=None) -> tuple[ClaimResult, ...]:
    """Theorem 2 (member-level) or 3 (group-level) claims for every group with followers."""
    ctx = _context(trace, scenario, laws, refiner)
    return tuple(r for g, _ in trace.follower_groups() for r in check_scope(ctx, f"group {g}"))


def check_swarm(trace: Trace, scenario: Scenario | None = None, *, laws=None,
                refiner=None) -> tuple[ClaimResult, ...]:
    """The swarm's two claims (:mod:`gfc_verify.claims.chain`); none without followers."""
    ctx = _context(trace, scenario, laws, refiner)
    return check_scope(ctx, "swarm") if ctx.scenario.follower_ids else ()


def certify_result(result: ClaimResult, trace: Trace, scenario: Scenario,
                   refiner) -> ClaimResult:
    """``result`` certified by its claim's spec (the scenario's variant's or the paper's)."""
    ctx = dataclasses.replace(CheckContext.build(trace, scenario), refiner=refiner)
    return spec(result.claim, scenario.controller.variant).certify(result, ctx)


def link_needs(variant: str | None = None) -> dict[str, tuple[str, ...]]:
    """Claim -> the conditions its step of the proof needs, the claims in the proof's order.

    Read from the specs of ``variant``'s claim set (``ClaimSpec.needs``; every
    link evaluates the formation term on the neighbours' assumed plans, so
    every link needs ``communication``); claims needing none are left out.
    """
    names = [n for n in chain.PROOF_ORDER] + [n for n in PAPER if n not in chain.PROOF_ORDER]
    out = {n: spec(n, variant).needs for n in names}
    return {n: needs for n, needs in out.items() if needs}
