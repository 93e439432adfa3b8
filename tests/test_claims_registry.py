"""The claim registry, walked spec by spec (as scikit-learn's ``parametrize_with_checks``).

Every :class:`~gfc_verify.claims.spec.ClaimSpec` of the paper and of every
registered variant is checked: it states a premise and a margin unit, a
certifier or the reason it has none, proof links that resolve to an anchor of
an existing file under ``proofs/`` (a variant's into its own proof), and its
checker decides a crafted case that holds and a crafted case that is
violated.  The cases are declared beside each spec (``ClaimSpec.holds`` and
``.violated``, :mod:`gfc_verify.claims.cases`): short runs of a fixture of
``tests/data``, each violated case the same run with one recorded quantity
corrupted the way a wrong law would.  The paper's specs are discovered
(:mod:`gfc_verify.claim_names`), so a claim added without its cases fails
:func:`test_every_spec_declares_its_crafted_cases` and both case tests.
"""

from __future__ import annotations

import dataclasses
import re
import warnings
from functools import cache
from pathlib import Path

import pytest

from gfc_verify.claims import registry
from gfc_verify.claims.spec import SCOPE_KINDS, CheckContext, scope_kind
from gfc_verify.dmpc import simulate
from gfc_verify.html_report import render_html
from gfc_verify.proof_excerpts import PROOF_STEPS
from gfc_verify.steps import STEPS
from gfc_verify.variants import get_variant
from tests.helpers import scenario

ROOT = Path(__file__).resolve().parents[1]
UNITS = {"m", "m/s", "cost", "1", "label"}
SPECS = registry.registered_specs()
IDS = [f"{owner}:{s.name}" for owner, s in SPECS]


@cache
def _run(name: str, variant: str):
    """A run of fixture ``name`` under ``variant``: 10 steps, the deadlock its own 40."""
    steps = () if name == "deadlock_leaders" else ("simulation.steps=10",)
    s = scenario(name, f"controller.variant={variant}", *steps)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate(s), s


def _slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    return re.sub(r"[^a-z0-9 -]", "", heading.strip().lower()).replace(" ", "-")


def _resolves(link: str) -> bool:
    file, _, anchor = link.partition("#")
    path = ROOT / file
    if not path.is_file():
        return False
    text = path.read_text(encoding="utf-8")
    headings = {_slug(h) for h in re.findall(r"^#+ (.+)$", text, re.M)}
    return f'id="{anchor}"' in text or anchor in headings


# ---------------------------------------------------------------- declaration
@pytest.mark.parametrize(("owner", "spec"), SPECS, ids=IDS)
def test_spec_declares_premise_unit_and_certificate(owner, spec):
    assert spec.premise.strip() and spec.unit in UNITS
    assert callable(spec.certifier) or spec.uncertifiable.strip()
    assert set(spec.scopes) <= set(SCOPE_KINDS)
    assert set(spec.needs) <= {"symmetric", "constrained", "within_group", "communication"}


@pytest.mark.parametrize(("owner", "spec"), SPECS, ids=IDS)
def test_spec_proof_links_resolve(owner, spec):
    """Each link opens an anchor of an existing proof; a variant's claim links into its proof."""
    if owner == "paper":  # the walkthrough of every scope it is checked in names it
        named = {st.proof for st in STEPS.values() if spec.name in st.claims}
        links = [f"proofs/{st.proof}#{i}" for i, st in STEPS.items() if spec.name in st.claims]
        walkthroughs = {"leaders": "theorem1.md", "group": "theorem2.md", "swarm": "theorem2.md"}
        missing = sorted({walkthroughs[k] for k in spec.scopes} - named)
        assert not missing, (
            f"paper claim {spec.name!r} (scopes {spec.scopes}) has no proof step in "
            f"{', '.join(f'proofs/{m}' for m in missing)}: add its name to the claims of "
            "that proof's step in gfc_verify.steps.STEPS")
    else:
        links = list(spec.proof)
        assert any(link.startswith(get_variant(owner).proof + "#") for link in links), (
            f"{spec.name} of {owner} links nowhere into {get_variant(owner).proof}")
    for link in [*links, *spec.proof]:
        assert _resolves(link), link


def test_the_old_tables_are_views_of_the_specs():
    """Graph needs and the HTML step map come from the specs and STEPS (units and premises
    are read from each variant's specs, by ``registry.unit`` and ``registry.spec``)."""
    assert not hasattr(registry, "PREMISES")  # paper-only views: gone, not half-complete
    needs = registry.link_needs()
    assert needs == {n: registry.PAPER[n].needs for n in needs}
    assert set(needs) == {n for n, s in registry.PAPER.items() if s.needs}
    for theorem, steps in PROOF_STEPS.items():
        for claim, step in steps.items():
            assert claim in STEPS[f"T{theorem[-1]}.{step}"].claims


def test_a_variants_claim_reports_unit_proof_link_and_certificate(tmp_path):
    """``terminal_invariance`` in a report: its unit, a link into its proof, its certifier."""
    from gfc_verify.claims import check_all
    from gfc_verify.report import build_report

    trace, s = _run("small_group", "terminal-lqr")
    claims = check_all(trace, s)
    report = build_report(s, trace, claims, {}, {}, {})
    added = [c for c in report["claims"] if c["claim"] == "terminal_invariance"]
    assert [c["scope"] for c in added] == ["leaders", "group 1"]
    for c in added:
        assert c["margin_unit"] == "1"
        assert c["proof"][0] == "proofs/variant-terminal-lqr.md#TL.F3"
        assert c["certifier"] == ("gfc_verify.claims.terminal_invariance."
                                  "certify_terminal_invariance") and c["uncertifiable"] == ""
    page = render_html(report)
    # the verdict row links the variant's step, whose table row is embedded
    assert page.count('href="#proof-variant-terminal-lqr-tl-f3"') == 2
    assert 'id="proof-variant-terminal-lqr-tl-f3"' in page and "A_cl dz in X_f" in page


# ---------------------------------------------------------------- crafted cases
def test_every_spec_declares_its_crafted_cases():
    """Beside its spec (``holds`` and ``violated``, :mod:`gfc_verify.claims.cases`)."""
    missing = [f"{owner}:{s.name}" for owner, s in SPECS if s.holds is None or s.violated is None]
    assert not missing, f"specs without a crafted holds and violated case: {missing}"


def _decide(owner, spec, case):
    assert case is not None, f"{spec.name} declares no such crafted case"
    trace, s = _run(case.fixture, "paper" if owner == "paper" else owner)
    crafted = case.craft(trace, s)
    ctx = CheckContext.build(crafted, s)
    assert scope_kind(case.scope) in spec.scopes
    result = spec.check(ctx, case.scope)
    assert result.claim == spec.name and result.scope == case.scope
    assert result.premise == spec.premise
    return result


@pytest.mark.parametrize(("owner", "spec"), SPECS, ids=IDS)
def test_spec_holds_on_its_crafted_case(owner, spec):
    r = _decide(owner, spec, spec.holds)
    assert r.verdict == "holds", (r.verdict, r.worst_margin, r.where)


@pytest.mark.parametrize(("owner", "spec"), SPECS, ids=IDS)
def test_spec_is_violated_on_its_crafted_case(owner, spec):
    r = _decide(owner, spec, spec.violated)
    assert r.verdict == "violated", (r.verdict, r.worst_margin, r.where)


# ---------------------------------------------------------------- variant certificates
#: The variants' claims with an exact certifier: (claim, owner variant).
VARIANT_CERTIFIED = [
    ("terminal_invariance", "terminal-lqr"), ("terminal_invariance", "terminal-repair"),
    ("ray_clearance", "exact-vo"),
    ("formation_bound", "follower-repair"), ("formation_bound_per_agent", "follower-repair"),
    ("formation_bound", "terminal-repair"), ("formation_bound_per_agent", "terminal-repair"),
]
#: The paper's claims certified by an exact evaluation of recorded data, which must beat
#: the row's bound the same way.
PAPER_EXACT = [("formation_bound", "paper"), ("formation_bound_per_agent", "paper")]


def _spec(owner: str, name: str):
    return next(s for o, s in SPECS if o == owner and s.name == name)


def _violated_with_context(owner, name):
    spec = _spec(owner, name)
    case = spec.violated
    trace, s = _run(case.fixture, owner)
    ctx = CheckContext.build(case.craft(trace, s), s, refine=True)
    result = spec.check(ctx, case.scope)
    assert result.verdict == "violated"
    return spec, ctx, result


@pytest.mark.parametrize(("name", "owner"), VARIANT_CERTIFIED + PAPER_EXACT)
def test_a_variants_violation_is_certified_exactly(name, owner):
    """The crafted violation is certified by the claim's own exact certifier."""
    spec, ctx, result = _violated_with_context(owner, name)
    assert spec.certifier is not None and not spec.uncertifiable
    got = spec.certify(result, ctx)
    assert got.certified is True, got.certified_by
    assert got.certified_by.startswith("exact")


@pytest.mark.parametrize(("name", "owner"), VARIANT_CERTIFIED + PAPER_EXACT)
def test_a_variants_certificate_is_refused_within_the_rows_bound(name, owner):
    """The same deciding row with an error bound past its violation: not certified.

    The bound is set just past the row's float margin, so the certificate
    must see the exact value inside it (an independent truth: the float
    margin, far from the new threshold's rounding).
    """
    spec, ctx, result = _violated_with_context(owner, name)
    inside = dataclasses.replace(result, error_bound=-result.worst_margin * (1 + 1e-6))
    ok, how = spec.certifier(inside, ctx)
    assert ok is False, how
    beyond = dataclasses.replace(result, error_bound=-result.worst_margin * (1 - 1e-6))
    ok, how = spec.certifier(beyond, ctx)
    assert ok is True, how


def test_a_variants_uncertifiable_claim_keeps_its_reason():
    """``nu_root_identity`` of follower-repair: an identity of float roots, refused with why."""
    spec, ctx, result = _violated_with_context("follower-repair", "nu_root_identity")
    got = spec.certify(result, ctx)
    assert got.certified is None and got.certified_by == spec.uncertifiable
