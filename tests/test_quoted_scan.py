"""gfc_verify.quoted_scan: every result number of the documents is generated or listed.

The fast tests read the documents and the allow-list only (no run).
"""

from __future__ import annotations

import pytest

from gfc_verify import quoted_scan
from gfc_verify.quoted_scan import Allow, load_allow, numbers, unquoted

#: Results the allow-list still names as typed by hand ([[pending]]): may only go down
#: (raised once, by the variant proofs' class-status rewrite merged beside the scanner;
#: raised again by the stricter scan, 1906 + 52 - 20 = 1938: +22 numbers it newly finds,
#: +30 hand-typed timings moved from [[allow]] (a timing is a measurement), -20 entries it
#: made stale: 12 ratios cut at their point (``0`` of ``0.67x``, now ``0.67``, counted in
#: the 22) and 8 primed labels ``(32')`` that were never results).
PENDING_CEILING = 1934


def _typed(text: str, allow=()) -> list[str]:
    (tmp := _typed.root).joinpath("doc.md").write_text(text, encoding="utf-8")
    typed, _, _ = unquoted(tmp, ["doc.md"], list(allow))
    return [f"{u.document}:{u.line}: {u.number}" for u in typed]


@pytest.fixture(autouse=True)
def _root(tmp_path):
    _typed.root = tmp_path


def test_no_document_quotes_a_result_number_typed_by_hand():
    typed, pending, stale = unquoted()
    assert not typed, (
        "typed by hand (generate it, or add an entry to proofs/quoted_allow.toml):\n"
        + "\n".join(f"{u.document}:{u.line}: {u.number}  | {u.text.strip()[:100]}" for u in typed))
    assert not stale, "stale allow-list entries: " + "; ".join(
        f"{e.document}: {e.number} in {e.context!r}" for e in stale)
    assert len(pending) <= PENDING_CEILING, (
        f"{len(pending)} pending results typed by hand, more than {PENDING_CEILING}")


def test_a_typed_result_fails_naming_file_line_and_number():
    doc = "# Results\n\nThe demo keeps\nd_ij_min at 0.2301 m over 156 failed solves.\n"
    assert _typed(doc) == ["doc.md:4: 0.2301", "doc.md:4: 156"]


def test_a_generated_number_and_the_rule_s_non_results_pass():
    doc = "\n".join([
        "stays 0.84<!--q:paper-4.2-group.obstacle_clearance_followers--> m clear,",
        "a range 0.83–0.85<!--q:x.y--> and a verdict robust<!--q:x.z-->;",
        "Section 4.1, Theorems 1 and 2, Problems 3-4, UAV 3, group 4, Table 2;",
        "rows (22.g), (14.c+), (X15.b), eq. (9); baselines [10], [15]; Python 3.11, 2026-12-24;",
        "names paper-4.1, E15, C2, g8, 2R, 3x6; formulas k+1, N-1, ||x||^2, eta > 0, k = 0;",
        "code `--steps 30` and $\\alpha = 0.1$ and [a link](proofs/x2.md).",
        "",
        "1. an ordered list item",
        "",
        "    J(k+1) - J(k) <= -42 (an indented derivation)",
        "",
        "```sh",
        "gfc-verify run paper-4.1 --steps 30",
        "```",
    ])
    assert _typed(doc) == []


def test_an_untagged_block_is_output_and_its_command_lines_are_code():
    doc = "```\n$ gfc-verify run x --steps 30\nverdict violated, worst margin -1.27445\n```\n"
    assert _typed(doc) == ["doc.md:3: -1.27445"]


def test_an_allow_entry_covers_its_number_in_its_context_only():
    entry = Allow(document="*", number="5", context="N = 5", reason="the paper's horizon",
                  kind="allow")
    doc = "horizon N = 5, and 5 failed solves\n"
    assert _typed(doc, [entry]) == ["doc.md:1: 5"]  # the second 5 is a result


def test_a_stale_entry_is_reported(tmp_path):
    (tmp_path / "doc.md").write_text("no numbers\n", encoding="utf-8")
    entry = Allow(document="doc.md", number="5", context="N = 5", reason="r", kind="allow")
    assert unquoted(tmp_path, ["doc.md"], [entry])[2] == [entry]


def test_a_pending_entry_is_counted_apart(tmp_path):
    (tmp_path / "doc.md").write_text("it fails by 621 in group 1\n", encoding="utf-8")
    entry = Allow(document="doc.md", number="621", context="fails by 621", reason="r",
                  kind="pending")
    typed, pending, stale = unquoted(tmp_path, ["doc.md"], [entry])
    assert typed == [] and stale == [] and [u.number for u, _ in pending] == ["621"]


def test_every_allow_entry_has_a_reason_and_its_context_holds_its_number():
    for e in load_allow():
        assert e.reason.strip() and e.number in e.context, e


def test_a_bad_entry_is_refused(tmp_path):
    path = tmp_path / "allow.toml"
    path.write_text('[[allow]]\ndocument = "*"\nnumber = "5"\ncontext = "N = 6"\n'
                    'reason = "r"\n', encoding="utf-8")
    with pytest.raises(ValueError, match="does not contain"):
        load_allow(path)
    path.write_text('[[allow]]\ndocument = "*"\nnumber = "5"\ncontext = "N = 5"\n',
                    encoding="utf-8")
    with pytest.raises(ValueError, match="lacks reason"):
        load_allow(path)


def test_numbers_sees_a_range_as_one_number():
    assert [u.number for u in numbers("margins 0.83-0.85 m\n")] == ["0.83-0.85"]


def test_the_command_line_fails_on_a_typed_number(monkeypatch, tmp_path, capsys):
    (tmp_path / "doc.md").write_text("it fails by 621\n", encoding="utf-8")
    from gfc_verify import quoted

    monkeypatch.setattr(quoted, "ROOT", tmp_path)
    monkeypatch.setattr(quoted, "DOCUMENTS", ("doc.md",))
    monkeypatch.setattr(quoted_scan, "load_allow", lambda path=None: [])
    assert quoted_scan.main([]) == 1
    assert "doc.md:1: 621 is typed by hand" in capsys.readouterr().out


# --- one crafted document per escape the stricter rule closes ----------------------------


def test_a_result_after_a_reference_and_a_comma_is_typed():
    doc = ("the worst pair is UAV 4, 0.079 m inside; agents 2 and 5, 0.3 m apart; Table 2, 0.25;\n"
           "Theorems 1, 2 and 3, Sections 4.1 and 4.2, Problems 3-4 and Theorem 1.\n")
    assert _typed(doc) == ["doc.md:1: 0.079", "doc.md:1: 0.3", "doc.md:1: 0.25"]


def test_a_number_glued_to_a_unit_is_typed_and_one_glued_to_a_name_is_not():
    doc = "15x the CPU, 2x, 5m, 12s, 12ms, 1E-3, 0.67x, 1.56-2.05x, 12k; names 2R, 3K, E15, 4.1a\n"
    assert [t.split(": ")[1] for t in _typed(doc)] == [
        "15", "2", "5", "12", "12", "1E-3", "0.67", "1.56-2.05", "12"]


def test_a_number_in_parentheses_is_a_label_only_as_an_equation_reference():
    labels = ("eq. (12), of (5), (22.g), (14.c+), (X15.b), (T3.S2), (32'), rows (30)-(32),\n"
              "satisfy (14); z(0), p_i(1), J*(0)\n")
    assert _typed(labels) == []
    results = "gap (3.5), margin (0.079), failed solves (12), agents (60), `eta_nonpositive` (19)\n"
    assert [t.split(": ")[1] for t in _typed(results)] == ["3.5", "0.079", "12", "60", "19"]


def test_an_sh_block_with_a_prompt_shows_output():
    doc = ("```sh\n$ gfc-verify run x \\\n    --steps 30\n# a comment 7\n"
           "collision_safety  violated  -0.079 m\n```\n\n```sh\ngfc-verify run x --steps 30\n```\n")
    assert _typed(doc) == ["doc.md:5: -0.079"]
