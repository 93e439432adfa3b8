"""``gfc-verify bench --quick``: the JSON schema of the figures (no timing assertions)."""

from __future__ import annotations

import json

from gfc_verify.bench import CLOSED_LOOP_PRESETS, METHODS
from gfc_verify.cli import main


def test_bench_quick_writes_the_documented_json(tmp_path, capsys):
    out, results = tmp_path / "bench.json", tmp_path / "RESULTS.md"
    assert main(["bench", "--quick", "--repeats", "1", "--json", str(out),
                 "--results", str(results)]) == 0
    data = json.loads(out.read_text())
    per_solve = data["per_solve"]
    assert {r["problem"] for r in per_solve} == {"P2", "P4"}
    assert {r["method"] for r in per_solve} == set(METHODS)
    assert len({(r["problem"], r["size"]) for r in per_solve}) == 4  # two sizes each
    for r in per_solve:
        assert {"problem", "size", "method", "median_ms", "p90_ms"} <= r.keys()
        assert 0 < r["median_ms"] <= r["p90_ms"]
        # Every method solves the same instances to the same optimum.
        assert r["max_rel_cost_diff"] <= 1e-6
    assert [r["scenario"] for r in data["closed_loop"]] == list(CLOSED_LOOP_PRESETS)
    for r in data["closed_loop"]:
        assert {"scenario", "wall_s", "solve_s", "check_s", "plot_s"} <= r.keys()
        assert min(r["wall_s"], r["solve_s"], r["check_s"], r["plot_s"]) >= 0
    section = results.read_text()
    assert section.startswith("\n## ") and "clarabel" in section
    assert "compiled/raw" in capsys.readouterr().out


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
    monkeypatch.setattr(bench, "run_bench", lambda repeats, quick: fake)
    assert main(["bench", "--quick"]) == 0
    assert list(tmp_path.iterdir()) == []
    assert "appended" not in capsys.readouterr().out
