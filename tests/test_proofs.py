"""The proofs/ walkthroughs name only claims that exist, and every claim is walked through."""

from __future__ import annotations

import re
from pathlib import Path

from gfc_verify.claims import CLAIMS, FOLLOWER_CLAIMS, SWARM_CLAIMS

PROOFS = Path(__file__).resolve().parents[1] / "proofs"


def _summary_claims(text: str) -> set[str]:
    names = set()
    for line in text.splitlines():
        cells = [c.strip() for c in line.split("|")]
        if len(cells) > 4 and re.fullmatch(r"[A-Z]\d+", cells[1]):
            names |= set(re.findall(r"`([a-z_0-9]+)`", cells[3]))
    return names


def test_theorem1_names_only_existing_claims():
    text = (PROOFS / "theorem1.md").read_text(encoding="utf-8")
    named = _summary_claims(text)
    assert named, "the summary table lists no claim"
    assert named <= set(CLAIMS), named - set(CLAIMS)


def test_every_theorem1_claim_is_walked_through():
    text = (PROOFS / "theorem1.md").read_text(encoding="utf-8")
    assert set(CLAIMS) <= _summary_claims(text)


def test_errata_record_the_22g_erratum():
    text = (PROOFS / "errata.md").read_text(encoding="utf-8")
    assert "(22.g)" in text and "(13)" in text


def test_follower_walkthroughs_name_only_existing_claims():
    for name in ("theorem2.md", "theorem3.md"):
        named = _summary_claims((PROOFS / name).read_text(encoding="utf-8"))
        known = set(FOLLOWER_CLAIMS) | set(SWARM_CLAIMS)
        assert named and named <= known, (name, named - known)


def test_every_follower_claim_is_walked_through_in_theorem2():
    named = _summary_claims((PROOFS / "theorem2.md").read_text(encoding="utf-8"))
    assert set(FOLLOWER_CLAIMS) | set(SWARM_CLAIMS) <= named, set(FOLLOWER_CLAIMS) - named
