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
