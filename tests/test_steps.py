"""Proof step ids agree between proofs/*.md, gfc_verify/steps.py, the tests and the lectures."""

from __future__ import annotations

import re
from pathlib import Path

from gfc_verify.claims import CLAIMS, FOLLOWER_CLAIMS, SWARM_CLAIMS
from gfc_verify.steps import ID_PATTERN, NOT_TAUGHT, STEPS

ROOT = Path(__file__).resolve().parents[1]
PROOFS = ROOT / "proofs"
LECTURES = ROOT / "lectures"
ANCHOR = re.compile(r'<a id="(T\d\.[A-Z]\d+)"></a>`(T\d\.[A-Z]\d+)`')


def _defined() -> dict[str, str]:
    """Ids defined by the "Step ids" sections of the walkthroughs: id -> file."""
    ids: dict[str, str] = {}
    for md in sorted(PROOFS.glob("theorem*.md")):
        text = md.read_text(encoding="utf-8")
        assert "\n## Step ids\n" in text, f"{md.name} has no Step ids section"
        for anchor, shown in ANCHOR.findall(text):
            assert anchor == shown and anchor not in ids, (md.name, anchor)
            ids[anchor] = md.name
    return ids


def _cited() -> dict[str, set[str]]:
    """Ids cited by each lecture source."""
    return {p.stem: set(ID_PATTERN.findall(p.read_text(encoding="utf-8")))
            for p in sorted(LECTURES.glob("L[0-9][0-9]_*.py"))}


def test_ids_in_proofs_and_in_steps_table_agree():
    defined = _defined()
    assert set(defined) == set(STEPS)
    for i, step in STEPS.items():
        assert defined[i] == step.proof, i
        assert i.startswith({"theorem1.md": "T1", "theorem2.md": "T2", "theorem3.md": "T3"}[
            step.proof])


def test_each_id_names_a_step_of_its_walkthrough_summary():
    for i, step in STEPS.items():
        label = i.split(".")[1]
        text = (PROOFS / step.proof).read_text(encoding="utf-8")
        assert re.search(rf"^\| {label} \|", text, re.M), f"{i}: no summary row {label}"


def test_steps_name_only_existing_claims():
    known = set(CLAIMS) | set(FOLLOWER_CLAIMS) | set(SWARM_CLAIMS)
    for i, step in STEPS.items():
        assert set(step.claims) <= known, (i, set(step.claims) - known)


def test_steps_name_only_existing_tests():
    for i, step in STEPS.items():
        for ref in step.tests:
            path, name = ref.split("::")
            text = (ROOT / path).read_text(encoding="utf-8")
            assert re.search(rf"^def {name}\(", text, re.M), f"{i}: {ref} does not exist"


def test_every_cited_id_exists():
    for lecture, ids in _cited().items():
        assert ids <= set(STEPS), (lecture, ids - set(STEPS))


def test_every_step_is_taught_or_listed_as_not_taught():
    taught = set().union(*_cited().values())
    assert set(NOT_TAUGHT) <= set(STEPS)
    both = taught & set(NOT_TAUGHT)
    assert not both, f"taught but listed as not taught: {sorted(both)}"
    missing = set(STEPS) - taught - set(NOT_TAUGHT)
    assert not missing, f"neither taught nor listed in steps.NOT_TAUGHT: {sorted(missing)}"
