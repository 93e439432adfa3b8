"""Unit tests of gfc_verify.report: the verdict table, strict JSON, the solver summary."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from gfc_verify.claims import CLAIMS, check_theorem1
from gfc_verify.problems.p2_leader import LABEL_UNITS
from gfc_verify.report import (
    REQUIRED_KEYS,
    build_report,
    format_table,
    solver_summary,
    write_report,
)
from tests.helpers import run, scenario

NEEDS_TEXT = re.compile(r"^\(\d+\.[a-z]\) needs [0-9.e+-]+ m(/s)?$")


def _no_constant(name: str):
    raise ValueError(f"non-strict JSON constant {name}")


def strict_loads(text: str):
    return json.loads(text, parse_constant=_no_constant)


def _claim(name: str, verdict: str, margin, where: dict | None = None) -> dict:
    return {
        "claim": name, "scope": "leaders", "holds": verdict != "violated", "verdict": verdict,
        "worst_margin": margin, "where": where or {}, "violations": int(verdict == "violated"),
        "tolerance": 1e-5, "n_checked": 12,
    }


def minimal_report(modified: bool = False, n_diagnoses: int = 0) -> dict:
    """The smallest report dict format_table accepts, written by hand."""
    return {
        "scenario": {
            "name": "hand-made",
            "modified": modified,
            "overrides": ["controller.vo_steps=2", "controller.N=7"] if modified else [],
        },
        "claims": [
            _claim("obstacle_safety", "violated", -1.5, {"k": 10, "agent": 1, "obstacle": "ram"}),
            _claim("collision_safety", "not_checked", None),
        ],
        "metrics": {
            "d_ij_min": None,  # one UAV: no pair
            "d_obs_min": {"value": 0.25, "where": {"k": 3, "agent": 1, "obstacle": 0}},
            "t_formation": None,
            "band_f": 0.0,
            "t_tracking": 1.2,
            "band_t": 1.0,
        },
        "solver": {
            "status_counts": {"infeasible": 2, "optimal": 9},
            "p1_status_counts": {"optimal": 11},
            "median_solve_ms": 1.234,
            "diagnoses": [
                {"k": k, "agent": 1, "status": "infeasible",
                 "needs": [{"text": "(15.c) needs 0.412 m"}] if k % 2 else []}
                for k in range(1, n_diagnoses + 1)
            ],
        },
        "wall_s": 0.5,
    }


# --- format_table ------------------------------------------------------------------


def test_format_table_on_a_minimal_report():
    table = format_table(minimal_report())
    lines = table.splitlines()
    assert lines[0] == "scenario: hand-made"
    header = lines[2].split()
    assert header[:3] == ["scope", "claim", "verdict"]
    assert set(lines[3].replace(" ", "")) == {"-"}  # the rule under the header
    obstacle = next(line for line in lines if " obstacle_safety " in line)
    assert "violated" in obstacle
    assert "-1.5 m " in obstacle  # the margin with the unit the claim reports
    assert "1.0e-05" in obstacle
    assert "1/12" in obstacle
    assert "k=10, agent=1, obstacle=ram" in obstacle
    collision = next(line for line in lines if " collision_safety " in line)
    assert collision.split()[:4] == ["leaders", "collision_safety", "not_checked", "-"]
    metric = {line.split()[0]: line for line in lines[6:] if line.strip()}
    assert metric["d_ij_min"].split()[-1] == "-"
    assert "0.25 m" in metric["d_obs_min"] and "k=3" in metric["d_obs_min"]
    assert metric["t_formation"].split()[1:3] == ["not", "settled"]  # as report.html says
    assert "1.2 s" in metric["t_tracking"]
    assert "infeasible: 2, optimal: 9" in metric["solver"]
    assert "1.23 ms" in metric["solver"]
    assert "optimal: 11" in metric["eta"] and "(Problems 1, 3)" in metric["eta"]
    assert "0.5 s" in metric["wall"]
    assert "MODIFIED" not in table


def test_format_table_columns_are_aligned():
    lines = format_table(minimal_report()).splitlines()
    header, rows = lines[2], lines[4:6]
    start = header.index("verdict")
    for row in rows:
        assert row[start - 2:start] == "  " and row[start] != " "


def test_format_table_marks_a_modified_scenario():
    head = format_table(minimal_report(modified=True)).splitlines()[0]
    assert head == "scenario: hand-made  [MODIFIED: controller.vo_steps=2; controller.N=7]"


def test_format_table_lists_at_most_five_diagnoses():
    table = format_table(minimal_report(n_diagnoses=7))
    shown = [line for line in table.splitlines() if line.startswith("  k=")]
    assert len(shown) == 5
    assert shown[0] == "  k=1 agent 1 infeasible: (15.c) needs 0.412 m"
    assert shown[1] == "  k=2 agent 1 infeasible: elastic re-solve found no slack"
    assert "... 2 more failed steps in the report" in table


def test_format_table_reads_a_report_after_a_json_round_trip(tmp_path):
    report = minimal_report(modified=True, n_diagnoses=2)
    report["solver"]["median_solve_ms"] = float("nan")
    path = write_report(report, tmp_path / "r.json")
    back = strict_loads(path.read_text(encoding="utf-8"))
    assert back["solver"]["median_solve_ms"] is None
    assert "median solve -" in format_table(back)


# --- write_report ------------------------------------------------------------------


def test_write_report_writes_non_finite_numbers_as_null(tmp_path):
    report = {
        "nan": float("nan"),
        "inf": float("inf"),
        "np_ninf": np.float64(-np.inf),
        "np32_nan": np.float32("nan"),
        "nested": {"list": [1.0, float("nan"), {"deep": float("inf")}],
                   "tuple": (float("-inf"), 2.5)},
        "array": np.array([[1.0, np.nan], [np.inf, -2.0]]),
        "finite": np.float64(0.125),
        "int": np.int64(3),
        "bool": np.bool_(True),
        "text": "NaN",
        "none": None,
    }
    path = write_report(report, tmp_path / "report.json")
    assert path == tmp_path / "report.json"
    text = path.read_text(encoding="utf-8")
    assert "NaN" not in text.replace('"NaN"', "")
    assert "Infinity" not in text
    back = strict_loads(text)
    assert back == {
        "nan": None,
        "inf": None,
        "np_ninf": None,
        "np32_nan": None,
        "nested": {"list": [1.0, None, {"deep": None}], "tuple": [None, 2.5]},
        "array": [[1.0, None], [None, -2.0]],
        "finite": 0.125,
        "int": 3,
        "bool": True,
        "text": "NaN",
        "none": None,
    }


def test_write_report_does_not_modify_its_argument(tmp_path):
    report = {"x": [float("nan")]}
    write_report(report, tmp_path / "r.json")
    assert np.isnan(report["x"][0])


def test_write_report_refuses_unserialisable_objects(tmp_path):
    with pytest.raises(TypeError, match="not JSON serialisable"):
        write_report({"x": object()}, tmp_path / "r.json")


# --- solver_summary and build_report on a run with infeasible steps ------------------


@pytest.fixture(scope="module")
def rammed():
    return run("rammed_leader")


def test_solver_summary_counts_infeasible_steps(rammed):
    s = solver_summary(rammed)
    n_infeasible = int(np.sum(rammed.status == "infeasible"))
    assert n_infeasible > 0
    assert s["status_counts"]["infeasible"] == n_infeasible
    assert sum(s["status_counts"].values()) == rammed.status.size
    assert sum(s["p1_status_counts"].values()) == rammed.p1_status.size
    assert s["n_solves"] == int(np.sum(rammed.status != "initial_plan"))
    assert s["fallbacks"] == int(rammed.fallback.sum())
    assert 0 < s["median_solve_ms"] <= s["p90_solve_ms"]
    assert s["total_solve_s"] > 0


def test_solver_summary_diagnoses_each_failed_step(rammed):
    s = solver_summary(rammed)
    diagnoses = s["diagnoses"]
    assert len(diagnoses) == s["fallbacks"] > 0
    assert any(n["text"].startswith("(15.c) needs 0.41") for d in diagnoses for n in d["needs"])
    for d in diagnoses:
        assert rammed.status[d["k"], rammed.index(d["agent"])] == d["status"] == "infeasible"
        assert rammed.fallback[d["k"], rammed.index(d["agent"])]
        assert d["needs"], d
        slacks = [n["slack"] for n in d["needs"]]
        assert slacks == sorted(slacks, reverse=True)
        for n in d["needs"]:
            assert NEEDS_TEXT.match(n["text"]), n["text"]
            assert n["text"].startswith(n["label"] + " needs ")
            assert n["unit"] == LABEL_UNITS[n["label"]]
            assert n["text"].endswith(" " + n["unit"])
            assert n["slack"] > 0


def test_build_report_of_a_run_is_complete_and_strict_json(rammed, tmp_path):
    sc = scenario("rammed_leader")
    claims = check_theorem1(rammed, sc)
    timings = {"simulate_s": 1.0, "check_s": 0.25, "plot_s": 0.0}
    report = build_report(sc, rammed, claims, {"d_ij_min": None}, {}, timings)
    assert set(REQUIRED_KEYS) <= set(report)
    assert [c["claim"] for c in report["claims"]] == list(CLAIMS)
    assert report["wall_s"] == pytest.approx(1.25)
    assert report["scenario"]["modified"] is False
    back = strict_loads(write_report(report, tmp_path / "r.json").read_text(encoding="utf-8"))
    assert back["solver"]["status_counts"]["infeasible"] > 0
    assert {c["claim"]: c["verdict"] for c in back["claims"]}["obstacle_safety"] == "violated"


def test_the_table_shows_each_margin_in_the_unit_its_claim_reports_and_no_minus_zero():
    rep = minimal_report()
    rep["claims"] += [
        {**_claim("recursive_feasibility", "violated", -0.7411, {"k": 2, "label": "(22.c)"}),
         "margin_unit": "m/s", "certified": True},
        {**_claim("exchange_identity", "holds", -0.0, {"k": 1}), "margin_unit": "m"},
    ]
    lines = format_table(rep).splitlines()
    box = next(line for line in lines if " recursive_feasibility " in line)
    assert "violated*" in box and "-0.7411 m/s" in box
    ident = next(line for line in lines if " exchange_identity " in line)
    assert " 0 m " in ident and " -0 " not in ident
    # without a recorded unit, the claim's own rule decides (the label's family)
    del rep["claims"][-2]["margin_unit"]
    box = next(line for line in format_table(rep).splitlines()
               if " recursive_feasibility " in line)
    assert "-0.7411 m/s" in box
