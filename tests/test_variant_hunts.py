"""gfc_verify.variants.hunts: hunt records, their generated proof table and pinned files."""

from __future__ import annotations

import shutil

import pytest

from gfc_verify import quoted
from gfc_verify.testing.pinned import load_index
from gfc_verify.variants import hunts

RECORD = {"variant": "separation", "claim": "collision_safety", "space": "crowd", "seed": 0,
          "max_examples": 8, "found": True, "search_examples": 3, "examples": 9,
          "verdict": "violated", "worst_margin": -0.25, "where": {"k": 4, "agent": 2, "other": 3},
          "scope": "group 1", "tolerance": 1e-05, "certified": True,
          "certified_by": "exact: realised ||p_i - p_j||^2 < (2R)^2 in rationals",
          "replay_verdict": "violated", "replay_margin": -0.25, "size": {},
          "pinned": "collision_safety-crowd.toml"}


@pytest.mark.parametrize("variant", sorted({v for v, _, _ in hunts.HUNTS}))
def test_every_declared_hunt_has_a_row_and_the_proof_quotes_the_table(variant):
    rows = hunts.render(hunts.load(), variant)
    assert len(rows) == 2 + sum(v == variant for v, _, _ in hunts.HUNTS + hunts.WITHIN_HUNTS)
    proof = (quoted.ROOT / "proofs" / f"variant-{variant}.md").read_text(encoding="utf-8")
    tables = {name: lines for name, lines, _ in quoted._tables(proof)}
    assert tables[f"hunts-{variant}"] == rows


def test_every_feature_space_is_hunted_on_every_variant():
    variants = {v for v, _, _ in hunts.HUNTS}
    for space in hunts.FEATURE_SPACES:
        assert {v for v, _, s in hunts.HUNTS if s == space} == variants, space


def test_a_robust_pin_and_a_wholesale_refusal_are_said_in_the_table():
    robust = {**RECORD, "robustness": "robust"}
    refused = {**RECORD, "space": "spike", "found": False, "examples": 0,
               "search_examples": 0, "refused": 30, "worst_margin": None, "where": {}}
    rows = hunts.render({"records": [robust, refused]}, "separation")
    assert any("(violated, certified, robust), pinned" in r for r in rows)
    assert any("| spike | 0 | every drawn scenario refused at load (30 drawn) |" in r
               for r in rows)


def test_a_missing_hunt_says_not_run_and_a_found_one_names_its_pin():
    rows = hunts.render({"records": [RECORD]}, "separation")
    assert any("| `collision_safety` | crowd | 9 | **counterexample** after 3 (violated, "
               "certified, untested), pinned `collision_safety-crowd.toml` | -0.25 |" in r
               for r in rows)
    assert sum("not run" in r for r in rows) == len(rows) - 3


def test_write_index_pins_what_the_hunt_replayed(tmp_path, monkeypatch):
    monkeypatch.setattr(hunts, "PINS", tmp_path)
    (tmp_path / "separation").mkdir()
    shutil.copy(quoted.ROOT / "tests" / "data" / "leader_follower_swap.toml",
                tmp_path / "separation" / RECORD["pinned"])
    path = hunts.write_index({"records": [RECORD]}, "separation")
    (pinned,) = load_index(path)
    assert (pinned.claim, pinned.verdict, pinned.worst_margin) == (
        "collision_safety", "violated", -0.25)
    assert pinned.certified is True and pinned.file.name == RECORD["pinned"]
    assert pinned.scope == "group 1"  # the worst scope the replay decides on
    assert hunts.write_index({"records": []}, "separation") is None


def test_a_pin_outside_the_theorem_says_which_hypothesis_it_leaves_unmet():
    """The spike pin's reference leaves U_i (reported unmet); the swap pin's pair must pass
    each other (clear_approach); the corridor pin found inside the hypotheses meets every one."""
    pins = hunts.PINS / "terminal-lqr"
    assert hunts.unmet_hypotheses(pins / "recursive_feasibility-spike.toml",
                                  "recursive_feasibility") == ["reference_admissible"]
    assert hunts.unmet_hypotheses(pins / "recursive_feasibility-swap.toml",
                                  "recursive_feasibility") == ["clear_approach"]
    assert hunts.unmet_hypotheses(pins / "recursive_feasibility-corridor-within.toml",
                                  "recursive_feasibility") == []
    # a claim the hypothesis is not needed by is not marked
    assert hunts.unmet_hypotheses(pins / "recursive_feasibility-spike.toml",
                                  "eta_nonpositive") == []
    rows = hunts.render({"records": [{**RECORD, "unmet_hypotheses": ["within_group"]}]},
                        "separation")
    assert any("; outside the theorem: within_group NOT met |" in r for r in rows)


def test_a_within_hypotheses_record_says_what_it_skipped():
    within = {**RECORD, "variant": "terminal-lqr", "claim": "recursive_feasibility",
              "space": "swap", "within_hypotheses": True, "found": False, "examples": 0,
              "search_examples": 0, "outside": 456, "refused": 0, "worst_margin": None,
              "where": {}, "pinned": None}
    rows = hunts.render({"records": [within]}, "terminal-lqr")
    assert any("| swap, hypotheses met | 0 | no drawn scenario inside the hypotheses (456 "
               "outside, 0 refused at load)" in r for r in rows)
    plain = [r for r in rows if "| swap |" in r and "recursive_feasibility" in r]
    assert plain and "not run" in plain[0]  # the plain hunt of the same triple is apart


@pytest.mark.slow  # about 15 s of CPU: a few hundred draws, each checked at load
def test_a_hunt_within_the_hypotheses_skips_every_head_on_swap():
    """Every drawn swap breaks clear_approach: nothing is simulated, the skips are counted."""
    from gfc_verify.hunt import hunt
    from gfc_verify.strategies import load_space

    space = load_space(quoted.ROOT / hunts.SPACES["swap"])
    result = hunt("recursive_feasibility", space, max_examples=1, progress=False,
                  variant="terminal-lqr", within_hypotheses=True)
    assert result.examples == 0 and result.outside > 0 and result.within_hypotheses
    assert not result.found
