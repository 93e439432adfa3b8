"""gfc_verify.quoted: every quoted number of the documents equals the generated data file.

The fast tests compare the documents with the committed ``proofs/quoted.json``
only (no run); ``-m slow`` regenerates the file from the presets' runs and
compares it with the committed one, so a stale data file fails there.
"""

from __future__ import annotations

import re
import shutil

import pytest

from gfc_verify import quoted, quoted_runs
from gfc_verify.quoted import DATA_FILE, DOCUMENTS, ROOT, check_documents, compare, load, scan
from gfc_verify.quoted_runs import RANGE_DASH, render


def test_every_quoted_number_and_listing_matches_the_data_file():
    assert check_documents(load()) == []


def test_the_documents_quote_numbers_and_listings():
    quotes, listings = [], []
    for doc in DOCUMENTS:
        q, b = scan((ROOT / doc).read_text(encoding="utf-8"), doc)
        quotes += q
        listings += b
    docs = {q.document for q in quotes}
    assert {"README.md", "proofs/theorem3.md", "proofs/certification.md"} <= docs
    assert {b.name for b in listings} == set(load()["listings"])
    # every number of the data file is quoted somewhere: no dead entries
    assert {q.key for q in quotes} == set(load()["numbers"])


def _copy(tmp_path):
    for doc in DOCUMENTS:
        (tmp_path / doc).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / doc, tmp_path / doc)
    return tmp_path


def test_a_changed_number_fails(tmp_path):
    root = _copy(tmp_path)
    path = root / "proofs" / "theorem3.md"
    text = path.read_text(encoding="utf-8")
    key = "paper-4.2-group.obstacle_clearance_followers"
    want = load()["numbers"][key]["text"]
    marked = f"{want}<!--q:{key}-->"
    assert marked in text
    wrong = "0.01" if want != "0.01" else "0.02"  # any text but the generated one
    path.write_text(text.replace(marked, f"{wrong}<!--q:{key}-->", 1), encoding="utf-8")
    problems = check_documents(load(), root)
    assert len(problems) == 1 and key in problems[0] and f"quotes {wrong}" in problems[0]


def test_a_changed_listing_row_fails_and_an_abridged_one_passes(tmp_path):
    root = _copy(tmp_path)
    path = root / "README.md"
    text = path.read_text(encoding="utf-8")
    stored = load()["listings"]["paper-4.1"]
    row = next(line for line in stored if "nu_root_identity" in line)
    assert row in text
    path.write_text(text.replace(row + "\n", "", 1), encoding="utf-8")  # abridged: fine
    assert check_documents(load(), root) == []
    path.write_text(text.replace(row, row.replace("holds", "violated", 1), 1), encoding="utf-8")
    problems = check_documents(load(), root)
    assert len(problems) == 1 and "nu_root_identity" in problems[0]


def test_a_solve_time_in_a_listing_is_not_a_result(tmp_path):
    root = _copy(tmp_path)
    path = root / "README.md"
    text = path.read_text(encoding="utf-8")
    line = next(line for line in text.splitlines() if "median solve" in line)
    changed = quoted._TIMINGS[0].sub(r"\g<1>99.99\g<2>", line)
    path.write_text(text.replace(line, changed, 1), encoding="utf-8")
    assert check_documents(load(), root) == []


def test_a_marker_after_no_number_and_an_unknown_key_are_errors(tmp_path):
    with pytest.raises(ValueError, match="does not follow a number"):
        scan("clear by about<!--q:x.y--> m", "doc.md")
    (tmp_path / "doc.md").write_text("it is 3<!--q:no.such.key--> m", encoding="utf-8")
    problems = check_documents(load(), tmp_path, ["doc.md"])
    assert problems == ["doc.md:1: no.such.key is not in quoted.json"]


def test_a_magnitude_quote_drops_the_sign():
    (q,) = scan("fails by 621<!--q:k abs--> in group 1", "d.md")[0]
    assert q.text == "621" and q.magnitude


def test_compare_names_a_stale_number_and_a_changed_listing():
    data = load()
    key = next(iter(data["numbers"]))
    fresh = {"numbers": {**data["numbers"], key: {**data["numbers"][key], "text": "12345"}},
             "listings": {n: [*v, "extra"] for n, v in data["listings"].items()}}
    diff = compare(fresh, data)
    assert any(key in d and "12345" in d for d in diff)
    assert sum(d.startswith("listing ") for d in diff) == len(data["listings"])
    assert compare(data, data) == []


@pytest.mark.slow
def test_the_data_file_matches_fresh_runs():
    """Regenerate every quoted number from the presets (minutes of CPU) and compare."""
    assert compare(quoted.generate(), load()) == [], (
        f"regenerate with python -m gfc_verify.quoted --write ({DATA_FILE.name} is stale)")


def test_a_partial_regeneration_keeps_the_other_runs(monkeypatch):
    # --write --only RUN: the named run's entries are replaced, every other one is kept
    # (run names hold dots: paper-4.1 must not take paper-4.1-leader's entries with it)
    data = load()
    run = next(r for r in quoted.RUNS if r.name == "paper-4.1")
    fake = {f"paper-4.1.{k.removeprefix('paper-4.1.')}": {"value": 1, "text": "1", "source": "x"}
            for k in data["numbers"] if k.startswith("paper-4.1.")}
    monkeypatch.setattr(quoted, "run_numbers", lambda r, cache=None: (fake, ["line"]))
    out = quoted.generate([run], tests=False, keys=set(data["numbers"]), previous=data,
                          table2=False)
    for k, v in data["numbers"].items():
        assert out["numbers"][k] == (fake[k] if k.startswith("paper-4.1.") else v), k
    assert out["listings"]["paper-4.1"] == ["line"]
    assert out["listings"]["paper-4.2-group"] == data["listings"]["paper-4.2-group"]


def test_the_markers_do_not_reach_the_html_report():
    # report.html embeds proof-step rows as escaped text: a marker would show as text
    from gfc_verify.proof_excerpts import proof_step

    row = proof_step("theorem3", "C2")
    key = "paper-4.2-group.obstacle_clearance_followers"
    assert "<!--" not in row["numbers"]
    assert f"stays {load()['numbers'][key]['text']} m clear" in row["numbers"]


# ------------------------------------------------------------ ensemble ranges


def test_a_range_is_one_value_when_the_replicas_agree_to_the_printed_digits():
    assert render([0.8401, 0.8399, 0.84], ".2f") == "0.84"
    assert render([0.83, 0.851, 0.84], ".2f") == f"0.83{RANGE_DASH}0.85"
    assert render([3, 3, 3], "d") == "3"
    assert render([None, 2, 5], "d") == f"2{RANGE_DASH}5"  # a replica without the number
    assert render([None, None], "d") == "-"


def test_a_magnitude_range_orders_the_magnitudes():
    assert render([-0.85, -0.40, -0.6], ".2f", magnitude=True) == f"0.40{RANGE_DASH}0.85"
    assert render([-0.85, -0.40], ".2f") == f"-0.85{RANGE_DASH}-0.40"


def test_a_verdict_word_is_the_common_one_or_fragile():
    assert render(["violated"] * 3, "s") == "violated"
    assert render(["violated", "holds", "violated"], "s") == "fragile"


def test_an_ensemble_entry_is_quoted_as_its_range_in_any_format():
    entry = quoted_runs._entry([-0.8512, -0.4011, -0.6], ".4g", "x")
    assert entry["text"] == f"-0.8512{RANGE_DASH}-0.4011" and entry["value"] == -0.8512
    assert quoted._expected(entry, ".2f", False) == f"-0.85{RANGE_DASH}-0.40"
    assert quoted._expected(entry, None, True) == f"0.4011{RANGE_DASH}0.8512"


def test_a_range_and_a_word_are_quotes(tmp_path):
    text = (f"clear by 0.83{RANGE_DASH}0.85<!--q:r.a .2f--> m, "
            "fragile<!--q:r.b--> and -0.85–-0.40<!--q:r.c-->")
    quotes = scan(text, "d.md")[0]
    assert [(q.text, q.key) for q in quotes] == [
        (f"0.83{RANGE_DASH}0.85", "r.a"), ("fragile", "r.b"), ("-0.85–-0.40", "r.c")]
    data = {"numbers": {"r.a": quoted_runs._entry([0.83, 0.851], ".4g", "x"),
                        "r.b": quoted_runs._entry(["holds", "violated"], "s", "x"),
                        "r.c": quoted_runs._entry([-0.85, -0.4], ".2f", "x")},
            "listings": {}}
    (tmp_path / "d.md").write_text(text, encoding="utf-8")
    assert check_documents(data, tmp_path, ["d.md"]) == []
    data["numbers"]["r.b"] = quoted_runs._entry(["holds", "holds"], "s", "x")
    assert check_documents(data, tmp_path, ["d.md"]) == [
        "d.md:1: r.b quotes fragile, the runs give holds (x)"]


def test_the_ensemble_counts_split_the_verdicts():
    words = quoted_runs._claim_words([
        {"claims": [{"scope": "group 1", "claim": "c", "verdict": "violated"},
                    {"scope": "leaders", "claim": "d", "verdict": "holds"}]},
        {"claims": [{"scope": "group 1", "claim": "c", "verdict": "holds"},
                    {"scope": "leaders", "claim": "d", "verdict": "holds"}]}])
    assert render(*words["g1.c.verdict"]) == "fragile"
    assert render(*words["g1.c.robustness"]) == "fragile"
    assert render(*words["leaders.d.robustness"]) == "robust"
    counts = quoted_runs._ensemble_counts(words)
    assert counts["claims.fragile"] == (1, "d") and counts["claims.total"] == (2, "d")
    assert counts["g1.c.replicas.violated"] == (1, "d") and counts["replicas"] == (2, "d")


def test_every_quoted_closed_loop_number_is_an_ensemble_s():
    # a number of a run of RUNS carries its replicas' values (a range), never one run's;
    # counts over the ensemble itself (fragile claims, replicas per verdict) are single
    runs = tuple(r.name for r in quoted.RUNS)
    aggregate = re.compile(r"\.(claims\.(total|fragile)|replicas(\.\w+)?)$")
    for key, entry in load()["numbers"].items():
        if (key.startswith(tuple(f"{r}." for r in runs)) and ".as_written." not in key
                and not aggregate.search(key)):
            assert len(entry.get("values", ())) >= quoted_runs.QUOTE_REPLICAS, key
