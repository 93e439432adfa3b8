"""Limits by resource (SCHEMA.md): rows, memory and work estimated before any work.

The memory estimate is checked against tracemalloc's measured peak of real
runs; the refusals go through the real command line.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tracemalloc
import warnings
from pathlib import Path

import pytest

import gfc_verify.dmpc as dmpc
import gfc_verify.scenario.load as load_module
from gfc_verify.cli import main
from gfc_verify.problems import compile_cache
from gfc_verify.scenario import ScenarioError, loads_scenario
from gfc_verify.scenario.resources import (
    RESOURCE_LIMITS,
    ResourceError,
    ResourceLimits,
    check_resources,
    estimate_resources,
    problem_rows,
)
from gfc_verify.trace import Trace

DATA = Path(__file__).parent / "data"

#: The estimate is within this factor of the measured peak, either way.
MEMORY_FACTOR = 2.0


def leaders(n: int, N: int, W: int, n_obs: int = 1, steps: int = 10) -> str:
    """n leaders 3 m apart on a complete graph, with n_obs obstacles off their path."""
    head = f"""version = 1
name = "leaders-{n}"
[model]
tau_v = 3.0
Ts = 0.2
v_max = [15.0, 15.0, 15.0]
u_max = [15.0, 15.0, 15.0]
[controller]
N = {N}
alpha = 1.0
rho = 0.1
P = [100, 100, 100, 20, 20, 20]
R = 0.5
vo_steps = {W}
[simulation]
steps = {steps}
[topology]
communication = "complete"
[reference]
kind = "fixed"
z = [50, 0, 3, 0, 0, 0]
"""
    agents = "".join(f'[[agents]]\nid = {i + 1}\nrole = "leader"\nz0 = [0, {3 * i}, 3, 0, 0, 0]\n'
                     f"offset = [0, {3 * i}, 0]\n" for i in range(n))
    obstacles = "".join(f'[[obstacles]]\nname = "o{s + 1}"\nx = {20 + 10 * s}\ny = -20\n'
                        "radius = 2.0\nh_min = 0.0\nh_max = 10.0\n" for s in range(n_obs))
    return head + agents + obstacles


def test_rows_count_every_family_of_problem_2():
    # one leader, no neighbours: dynamics 6 (N+1), boxes 12 N, one obstacle at N + 1 + W points
    assert problem_rows(5, 10, 0, 1) == 36 + 60 + 16
    # each neighbour adds a half-plane per point, and the cones (22.e), (14.a), (15.a) appear
    assert problem_rows(5, 10, 2, 1) - problem_rows(5, 10, 0, 1) == 2 * 16 + 4 * 16


def test_a_250_row_vo_window_on_one_uav_runs(tmp_path):
    # refused by the old per-field cap (vo_steps <= 100), though the problem is small
    out = tmp_path / "out"
    code = main(["run", str(DATA / "fast_past_obstacle.toml"), "--set", "controller.vo_steps=250",
                 "--steps", "3", "--out", str(out), "--quiet", "--no-plots", "--no-refine"])
    assert code == 0
    trace = Trace.load(out / "trace.npz")
    # the (32)-style ray record has one column per VO row; every step has a solver status
    assert trace.compat["b_ray"].shape[-1] == 250 and (trace.status != "").all()
    assert json.loads((out / "report.json").read_text())["claims"]


def test_an_oversized_swarm_is_refused_by_memory_before_any_work(tmp_path, capsys, monkeypatch):
    # every field within its documented limit; the first solve would allocate ~26.6 GiB
    path = tmp_path / "swarm.toml"
    path.write_text(leaders(200, 50, 100))

    def no_work(*args, **kwargs):
        raise AssertionError("a law was built: work started")

    monkeypatch.setattr(dmpc, "make_law", no_work)
    out = tmp_path / "out"
    code = main(["run", str(path), "--out", str(out), "--quiet", "--no-plots"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert "resource 'memory'" in err and "times the limit of 4 GiB" in err
    assert re.search(r"\(by \d+(\.\d+)? GiB", err)  # by how much: ~53 GiB over
    assert not out.exists()
    monkeypatch.setattr(load_module, "RESOURCE_LIMITS", ResourceLimits(memory_bytes=2**50))
    est = estimate_resources(loads_scenario(path.read_text(), "swarm.toml"))
    # the audit measured 26.6 GiB at the first solve (and 6.57 GiB for 100 agents): one
    # compile, whose transient the estimate models; the whole run needs at least that
    half = estimate_resources(loads_scenario(leaders(100, 50, 100), "half.toml"))
    for e, measured in ((est, 26.6), (half, 6.57)):
        assert measured / MEMORY_FACTOR < e.compile_bytes / 2**30 < measured * MEMORY_FACTOR
        assert e.memory_bytes / 2**30 > measured


def test_compare_refuses_before_running_the_first_scenario(tmp_path, capsys, monkeypatch):
    path = tmp_path / "swarm.toml"
    path.write_text(leaders(200, 50, 100))
    monkeypatch.setattr(dmpc, "make_law", lambda *a, **k: pytest.fail("work started"))
    code = main(["compare", str(DATA / "two_leaders.toml"), str(path), "--out",
                 str(tmp_path / "out"), "--quiet"])
    assert code == 2 and "resource 'memory'" in capsys.readouterr().err


def test_table2_refuses_a_run_length_beyond_the_limits(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(dmpc, "make_law", lambda *a, **k: pytest.fail("work started"))
    code = main(["table2", "--steps", "100000000", "--out", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err
    # refused before any run: the shared step cap answers first (the resource check
    # behind it is the one every simulating command shares)
    assert code == 2 and "option '--steps'" in err and "100000000" in err


def test_a_longer_run_asked_of_simulate_is_refused_before_any_work(monkeypatch):
    sc = loads_scenario(leaders(2, 5, 5), "two.toml")
    monkeypatch.setattr(dmpc, "make_law", lambda *a, **k: pytest.fail("work started"))
    steps = int(RESOURCE_LIMITS.work / estimate_resources(sc, 1).work) + 1
    with pytest.raises(ResourceError) as info:
        dmpc.simulate(sc, steps=steps)
    assert info.value.estimate > info.value.limit


def test_work_is_bounded_where_memory_is_not():
    # a small trace, many rows: 30 leaders with a long window, run long
    sc = loads_scenario(leaders(30, 5, 400, steps=10), "wide.toml")
    steps = int(RESOURCE_LIMITS.work / estimate_resources(sc, 1).work) + 1
    est = estimate_resources(sc, steps)
    assert est.memory_bytes < RESOURCE_LIMITS.memory_bytes or est.work > RESOURCE_LIMITS.work
    with pytest.raises(ResourceError) as info:
        check_resources(sc, steps, ResourceLimits(memory_bytes=2**60))
    assert info.value.resource == "work" and "h of CPU" in str(info.value)


def test_a_loader_refusal_names_rows_and_the_factor():
    with pytest.raises(ScenarioError) as info:
        loads_scenario(leaders(1, 5, 200_000), "long.toml")
    assert info.value.field == "controller.vo_steps"
    assert "rows per problem" in info.value.reason and "times the limit" in info.value.reason


def _peak(text: str, steps: int) -> int:
    """tracemalloc's peak over a cold simulation (as in a fresh ``gfc-verify run`` process)."""
    sc = loads_scenario(text, "measured.toml")
    compile_cache.clear()  # a structure compiled by an earlier test would lower the peak
    # The estimate is of the scenario's work, not of the libraries' fixed import cost
    # (cvxpy is imported lazily now, so a cold run would import it under the tracer).
    import cvxpy  # noqa: F401
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tracemalloc.start()
        try:
            dmpc.simulate(sc, steps=steps)
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()


#: A whole run in a fresh interpreter: the checking stage imports the checkers' modules
#: (part of a run's memory), which an earlier test of this session would already hold.
_WHOLE_RUN = """
import sys, tracemalloc, warnings
from gfc_verify.pipeline import run_scenario
from gfc_verify.scenario import loads_scenario
warnings.simplefilter("ignore")
sc = loads_scenario(sys.stdin.read(), "measured.toml")
import cvxpy  # the libraries' fixed import cost is not the scenario's
tracemalloc.start()
run_scenario(sc, steps=int(sys.argv[1]), plots=False)
print(tracemalloc.get_traced_memory()[1])
"""


def whole_run_peak(text: str, steps: int) -> int:
    """tracemalloc's peak over a whole cold run: simulate, check every claim (refined), report."""
    done = subprocess.run([sys.executable, "-c", _WHOLE_RUN, str(steps)], input=text,
                          capture_output=True, text=True, check=True)
    return int(done.stdout.split()[-1])


@pytest.mark.parametrize("text, steps", [
    (leaders(1, 5, 100), 4),  # a lone UAV with a long VO window
    (leaders(5, 10, 20, n_obs=2), 3),  # a small complete graph
    ((DATA / "small_group.toml").read_text(), 6),  # followers
    (leaders(1, 5, 10, steps=300), 300),  # a long run: the trace's share
    (leaders(5, 10, 20, n_obs=2, steps=120), 120),
])
def test_the_memory_estimate_is_within_a_stated_factor_of_the_measured_peak(text, steps,
                                                                            monkeypatch):
    # the estimate is of a cold run: no stored conic map spares the compile
    monkeypatch.setenv("GFC_VERIFY_CACHE_DIR", "")
    measured = _peak(text, steps)
    est = check_resources(loads_scenario(text, "measured.toml"), steps).simulate_bytes
    assert measured / MEMORY_FACTOR <= est <= measured * MEMORY_FACTOR, (est, measured)


@pytest.mark.parametrize("text, steps", [
    (leaders(1, 5, 5, n_obs=10, steps=100), 100),  # checking dominates: 5 MB over 1.9 MB
    (leaders(1, 5, 5, n_obs=25, steps=60), 60),  # a compile transient of 5 MB, obstacle rows
    (leaders(4, 3, 0, n_obs=0, steps=60), 60),  # pairs
])
def test_the_estimate_covers_the_checking_stage_of_a_whole_run(text, steps, monkeypatch):
    """The run's peak is the larger of simulating and checking; the estimate covers both."""
    monkeypatch.setenv("GFC_VERIFY_CACHE_DIR", "")  # a cold run, as estimated
    measured = whole_run_peak(text, steps)
    est = check_resources(loads_scenario(text, "measured.toml"), steps)
    assert est.memory_bytes == max(est.simulate_bytes, est.check_bytes)
    assert measured / MEMORY_FACTOR <= est.memory_bytes <= measured * MEMORY_FACTOR, (
        est, measured)
