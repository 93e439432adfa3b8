"""gfc_verify.quoted_scan: every result number of the documents is generated or listed.

The fast tests read the documents and the allow-list only (no run).
"""

from __future__ import annotations

import pytest

from gfc_verify import quoted_scan
from gfc_verify.quoted_scan import Allow, load_allow, numbers, unquoted

#: Results the allow-list still names as typed by hand ([[pending]]): may only go down
#: (raised once, by the variant proofs' class-status rewrite merged beside the scanner).
PENDING_CEILING = 1906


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
        "Section 4.1, Theorems 1 and 2, Problems 3-4, UAV 3, group 4, Table 2, issue 9;",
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
