"""``gfc-verify bench --quick``: the JSON schema of the figures (no timing assertions)."""

from __future__ import annotations

import json

from gfc_verify.bench import CLOSED_LOOP_PRESETS, METHODS, targets
from gfc_verify.bench_children import _resolve_baseline
from gfc_verify.cli import main
from gfc_verify.problems.condensed import qoco_available

TARGET_STATUSES = {"met", "missed", "not measured"}


def test_bench_quick_writes_the_documented_json(tmp_path, capsys):
    out, results = tmp_path / "bench.json", tmp_path / "RESULTS.md"
    assert main(["bench", "--quick", "--repeats", "1", "--json", str(out),
                 "--results", str(results)]) == 0
    data = json.loads(out.read_text())
    per_solve = data["per_solve"]
    assert {r["problem"] for r in per_solve} == {"P2", "P4"}
    expected = set(METHODS) - (set() if qoco_available() else {"condensed-qoco", "raw-qoco"})
    assert {r["method"] for r in per_solve} == expected
    assert len({(r["problem"], r["size"]) for r in per_solve}) == 4  # two sizes each
    for r in per_solve:
        assert {"problem", "size", "method", "median_ms", "p90_ms"} <= r.keys()
        assert 0 < r["median_ms"] <= r["p90_ms"]
        # Every method solves the same instances to the same optimum.
        assert r["max_rel_cost_diff"] <= 1e-6
    assert [r["scenario"] for r in data["closed_loop"]] == list(CLOSED_LOOP_PRESETS)
    for r in data["closed_loop"]:
        assert {"scenario", "wall_s", "solve_s", "compile_s", "check_s", "plot_s",
                "cpu_share"} <= r.keys()
        assert min(r["wall_s"], r["solve_s"], r["compile_s"], r["check_s"], r["plot_s"]) >= 0
        assert r["compile_s"] > 0  # the cache is emptied first: compiles are counted apart
    load = data["load"]
    assert load["starved"] == (load["cpu_share"] < 0.8) and load["load_start"] >= 0
    cache = data["compile_cache"]
    assert cache["cached"]["misses"] < cache["uncached"]["misses"]
    assert cache["uncached"]["hits"] == 0 and cache["cached"]["hits"] > 0
    # every target is printed, and those needing --baseline or a swarm preset say why not
    assert {t["status"] for t in data["targets"]} <= TARGET_STATUSES
    assert sum("baseline" in t["target"] for t in data["targets"]) == 3
    for t in data["targets"]:
        if "baseline" in t["target"]:
            assert t["status"] == "not measured" and "--baseline" in t["detail"]
    first = data["first_step"]
    assert first["command"].startswith("gfc-verify run")
    assert all(first[k]["cpu_s"] > 0 and not first[k]["failed"] for k in ("cached", "uncached"))
    # with every structure stored the first step needs no CVXPY; with none it does
    assert first["cached"]["cvxpy_imported"] == [False]
    assert first["uncached"]["cvxpy_imported"] == [True]
    assert any(t["target"].startswith("first step") and t["status"] in ("met", "missed")
               for t in data["targets"])
    section = results.read_text()
    assert section.startswith("\n## ") and "clarabel" in section
    out = capsys.readouterr().out
    assert "compiled/raw" in out and "targets:" in out and "CPU share" in out


def test_bench_refuses_bad_targets_before_running(tmp_path, capsys, monkeypatch):
    import gfc_verify.bench as bench

    def never(*args, **kwargs):  # the check must come before any timing
        raise AssertionError("bench ran despite a bad target")

    monkeypatch.setattr(bench, "run_bench", never)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for argv in (["--results", str(tmp_path)], ["--json", str(tmp_path)],
                 ["--results", str(blocker / "R.md")], ["--json", str(blocker / "b.json")]):
        assert main(["bench", "--quick", *argv]) == 2
        err = capsys.readouterr().err
        assert err.startswith("gfc-verify: error: option '--") and "Traceback" not in err
    for repeats in ("0", "-3", "x"):
        try:
            main(["bench", "--repeats", repeats])
        except SystemExit as exc:
            assert exc.code == 2
        else:
            raise AssertionError("--repeats accepted")
        assert "--repeats" in capsys.readouterr().err


def test_bench_without_results_writes_nothing(tmp_path, monkeypatch, capsys):
    import gfc_verify.bench as bench

    monkeypatch.chdir(tmp_path)
    fake = {"date": "2026-01-01T00:00:00+00:00", "quick": True, "per_solve": [],
            "closed_loop": [], "environment": bench.environment()}
    monkeypatch.setattr(bench, "run_bench", lambda repeats, quick, baseline: fake)
    assert main(["bench", "--quick"]) == 0
    assert list(tmp_path.iterdir()) == []
    assert "appended" not in capsys.readouterr().out


def test_bench_refuses_a_bad_baseline_before_running(capsys):
    try:
        main(["bench", "--quick", "--baseline", "no-such-rev-or-python"])
    except SystemExit as exc:
        assert exc.code == 2
    else:
        raise AssertionError("a bad --baseline was accepted")
    assert "--baseline" in capsys.readouterr().err


def test_a_git_revision_baseline_is_extracted_and_run_on_this_interpreter(tmp_path):
    import sys

    python, path = _resolve_baseline("HEAD", tmp_path)
    assert python == sys.executable and path == str(tmp_path)
    assert (tmp_path / "gfc_verify" / "bench.py").exists()


def test_targets_are_met_missed_or_not_measured():
    rows = [{"problem": "P2", "size": "s", "method": m, "median_ms": v}
            for m, v in (("agent-step", 1.2), ("raw-qoco", 1.0))]
    base = {"measured": True}
    for key, ratio in (("run", 2.5), ("hunt", 1.5), ("sweep", 2.0)):
        base[key] = {"ratio": ratio, "current": {"returncode": 0},
                     "baseline": {"returncode": 0}}
    got = {t["target"].split(" (")[0]: t["status"] for t in targets(
        {"per_solve": rows, "baseline": base,
         "swarm_100": {"measured": False, "reason": "no preset"}})}
    assert got == {
        "agent-step <= 1.3x QOCO solve-only": "met",
        "paper-4.1-leader --no-plots CPU <= 0.5x baseline": "met",
        "hunt throughput per core >= 2x baseline": "missed",
        "sweep throughput per core >= 2x baseline": "met",
        "100-UAV swarm, 100 steps, all claims, < 60 s wall": "not measured",
        "100-UAV swarm, checking CPU < 1.0x its simulation's": "not measured",
        "first step within 0.3 s CPU from the command, structures cached": "not measured",
    }
    rows[0]["median_ms"] = 1.4
    assert targets({"per_solve": rows})[0]["status"] == "missed"
    for check_cpu, status in ((9.0, "met"), (11.0, "missed")):
        swarm = {"measured": True, "scenario": "swarm-100", "wall_s": 50.0,
                 "simulate": {"cpu_s": 10.0}, "check": {"cpu_s": check_cpu},
                 "check_ratio": check_cpu / 10.0}
        got = {t["target"]: t["status"] for t in targets({"per_solve": rows, "swarm_100": swarm})}
        assert got["100-UAV swarm, checking CPU < 1.0x its simulation's"] == status
    no_qoco = [r for r in rows if r["method"] != "raw-qoco"]
    assert targets({"per_solve": no_qoco})[0]["status"] == "not measured"
