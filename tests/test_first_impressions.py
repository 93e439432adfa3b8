"""Issue 14's first impressions outside the figures: --version, help texts, --html, the
progress bar over every stage, units and one obstacle convention in the JSON, the
report's summary, and ``scenarios export`` keeping the presets' comments."""

from __future__ import annotations

import contextlib
import io
import json
import tomllib
from pathlib import Path

import pytest

import gfc_verify
from gfc_verify.cli import build_parser, main
from gfc_verify.pipeline import STAGE_WEIGHTS, RunProgress
from gfc_verify.report import MARGIN_UNITS, format_table, report_summary
from gfc_verify.scenario import list_presets, load_preset, loads_scenario, preset_text
from gfc_verify.scenario.comments import merge_comments
from gfc_verify.scenario.export import export_toml

DATA = Path(__file__).parent / "data"


def _main(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's --version and --help
            code = exc.code
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def rammed(tmp_path_factory):
    """A short run with an obstacle, written with --html to a second path."""
    out = tmp_path_factory.mktemp("rammed")
    code, stdout, stderr = _main(["run", str(DATA / "rammed_leader.toml"), "--steps", "6",
                                  "--out", str(out), "--no-plots",
                                  "--html", str(out / "copy.html")])
    return code, out, stdout, json.loads((out / "report.json").read_text(encoding="utf-8"))


def test_version():
    code, out, _ = _main(["--version"])
    assert code == 0 and out.strip() == f"gfc-verify {gfc_verify.__version__}"


@pytest.mark.parametrize("command", ["demo", "bench"])
def test_demo_and_bench_have_descriptions(command):
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert len(sub.choices[command].description or "") > 60


def test_run_writes_report_html_and_the_html_copy(rammed):
    code, out, _, report = rammed
    assert code == 0
    page = (out / "report.html").read_text(encoding="utf-8")
    assert page == (out / "copy.html").read_text(encoding="utf-8")
    assert report["command"].startswith("gfc-verify run ") and "--steps 6" in report["command"]
    assert report["command"] in page


def test_every_margin_and_metric_carries_its_unit(rammed):
    report = rammed[3]
    for c in report["claims"]:
        assert c["margin_unit"] in ("m", "m/s", "cost")
        assert c["claim"] in MARGIN_UNITS
        assert report["units"]["margins"][f"{c['scope']}: {c['claim']}"] == c["margin_unit"]
    m = report["metrics"]
    for key in ("d_ij_min", "d_obs_min", "obs_clearance_min"):
        if m.get(key):
            assert m[key]["unit"] == "m"
    assert report["units"]["metrics"]["t_formation"] == "s"
    assert report["units"]["metrics"]["band_f"] == "m"


def test_obstacles_are_named_like_the_claims_and_numbered_from_1(rammed):
    report = rammed[3]
    where = report["metrics"]["d_obs_min"]["where"]
    names = [c["where"].get("obstacle") for c in report["claims"]
             if c["claim"] == "obstacle_safety" and c["where"]]
    assert where["obstacle"] == "ram" and where["obstacle_number"] == 1
    assert names == ["ram"]


def test_the_summary_counts_verdicts_and_names_the_worst_finding(rammed):
    report = rammed[3]
    s = report["summary"]
    assert sum(s["counts"].values()) == len(report["claims"])
    violated = [c for c in report["claims"] if c["verdict"] == "violated"]
    assert s["counts"]["violated"] == len(violated)
    if violated:
        assert s["headline"].split(" is violated")[0] in {c["claim"] for c in violated}
    assert s == report_summary(report)  # recomputed from the written dict alone
    assert "summary" in format_table(report).splitlines()[-2]


def test_summary_ranks_realised_safety_first():
    claims = [
        {"claim": "eta_nonpositive", "scope": "leaders", "verdict": "violated",
         "violations": 50, "n_checked": 50, "worst_margin": -1e3, "where": {"k": 1}},
        {"claim": "collision_safety", "scope": "leaders", "verdict": "violated",
         "violations": 1, "n_checked": 9, "worst_margin": -0.1, "where": {"k": 4}},
    ]
    s = report_summary({"claims": claims, "scenario": {"modified": True}})
    assert s["headline"].startswith("Modified run. collision_safety is violated")
    assert report_summary({"claims": []})["headline"] == "No claim is violated."


def test_progress_bar_covers_checking_plotting_and_writing():
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        bar = RunProgress(10)
        seen = []
        bar.bar.set_description = seen.append  # the stage names shown
        for k in range(10):
            bar.step(k)
        for stage in ("checking", "plotting", "writing"):
            bar.stage(stage)
        done = bar.bar.n
        bar.close()
    assert seen == ["checking", "plotting", "writing"]
    widths = {s: max(1, round(w * 10)) for s, w in STAGE_WEIGHTS.items()}
    assert bar.bar.total == 10 + sum(widths.values())
    assert done == 10 + widths["checking"] + widths["plotting"]  # writing is still running
    assert bar.bar.n == bar.bar.total


@pytest.mark.parametrize("name", list_presets())
def test_export_keeps_every_comment_of_the_preset(name):
    text = preset_text(name)
    _, out, _ = _main(["scenarios", "export", name])
    comments = [ln.strip() for ln in text.splitlines() if ln.strip().startswith("#")]
    exported = [ln.strip() for ln in out.splitlines()]
    assert comments and all(c in exported for c in comments)
    assert loads_scenario(out) == loads_scenario(export_toml(load_preset(name)))
    tomllib.loads(out)


def test_merge_comments_puts_each_block_before_its_line():
    commented = "# top\nversion = 1\n\n# the model\n[model]\n# Ts note\nTs = 0.2\n# orphan\n"
    plain = "version = 1\n[model]\ntau_v = 3.0\nTs = 0.2\n[simulation]\nsteps = 4\n"
    merged = merge_comments(commented, plain).splitlines()
    assert merged.index("# top") < merged.index("version = 1")
    assert merged.index("# the model") == merged.index("[model]") - 1
    assert merged.index("# Ts note") == merged.index("Ts = 0.2") - 1
    assert merged.index("# orphan") < merged.index("[simulation]")
