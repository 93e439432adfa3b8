"""benchmarks/bench_problem2.py runs end to end on a tiny configuration.

Only the shape of the result is checked: both methods are timed and printed
and the ratio is a finite positive number.  No timing is asserted; speed
depends on the machine.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "benchmarks" / "bench_problem2.py"
TINY = ["--repeats", "2", "--steps", "4", "--stride", "2", "--agents", "1", "4"]


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_problem2", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    # dataclasses look the defining module up in sys.modules while the class is built
    sys.modules[spec.name] = module
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.modules.pop(spec.name, None)


@pytest.fixture(scope="module")
def tiny_run(bench, tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "bench.json"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        result = bench.main([*TINY, "--json", str(out)])
    return result, buf.getvalue(), out


def test_both_methods_are_timed_on_every_instance(bench, tiny_run):
    result, _, _ = tiny_run
    setup = result["setup"]
    assert setup["agents"] == [1, 4]
    assert setup["instance_steps"] == [1, 3]
    assert setup["instances"] == 4
    assert set(result["methods"]) == set(bench.METHODS)
    for method in bench.METHODS:
        stats = result["methods"][method]
        assert stats["n"] == setup["instances"] * setup["repeats"]
        assert sum(stats["status"].values()) == stats["n"]
        for key in ("median_ms", "p90_ms", "min_ms", "mean_ms"):
            assert math.isfinite(stats[key]) and stats[key] > 0
        assert stats["p90_ms"] >= stats["median_ms"] >= stats["min_ms"]


def test_ratio_is_finite(tiny_run):
    result, _, _ = tiny_run
    for key in ("median", "p90"):
        assert math.isfinite(result["ratio"][key]) and result["ratio"][key] > 0


def test_both_methods_solve_the_same_problem(tiny_run):
    # Correctness, not speed: the two paths must reach the same optimum.
    result, _, _ = tiny_run
    assert result["agreement"]["compared"] > 0
    assert result["agreement"]["max_rel_cost_diff"] < 1e-5


def test_table_names_both_methods_the_ratio_and_the_machine(tiny_run):
    _, printed, _ = tiny_run
    for text in ("naive rebuild", "DPP re-solve", "ratio naive/DPP", "median ms", "p90 ms",
                 "machine:", "versions:", "cvxpy", "clarabel"):
        assert text in printed


def test_json_file_matches_the_returned_result(tiny_run):
    result, _, out = tiny_run
    written = json.loads(out.read_text(encoding="utf-8"))
    assert written["ratio"] == pytest.approx(result["ratio"])
    assert written["environment"] == result["environment"]


def test_bad_arguments_are_refused(bench):
    with pytest.raises(ValueError, match="repeats"):
        bench.run_benchmark(repeats=0, steps=4)
    with pytest.raises(ValueError, match="unknown agent"):
        bench.record_instances(steps=2, agents=[99])


def test_script_runs_as_a_program():
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), "--help"], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    assert "--repeats" in proc.stdout and "--json" in proc.stdout


def test_rebuild_reproduces_the_simulators_problem(bench):
    # The naive path must time the same problem the DPP path (and the simulator) solves.
    from gfc_verify.dmpc import build_model
    from gfc_verify.scenario import load_preset

    scenario = load_preset(bench.PRESET)
    model = build_model(scenario)
    template = bench.simulator_problems(scenario, model, [4])[4]
    fresh = bench.rebuild(template)
    assert fresh is not template

    def shapes(problem):
        return sorted((p.name(), p.shape) for p in problem.problem.parameters())

    assert shapes(fresh) == shapes(template)
    assert list(fresh.constraints) == list(template.constraints)
    assert fresh.problem.is_dcp(dpp=True)
