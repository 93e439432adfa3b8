"""``gfc-verify bench``: per-solve and closed-loop timings of the solve paths, and the targets.

Per solve (Problems 2 and 4, two sizes each), on the same recorded
instances and interleaved round-robin (the method order rotates from one
instance to the next so machine drift hits all alike):

``naive``           build the agent's problem anew, ``set_data``, and solve it
                    once through CVXPY *without* DPP (``ignore_dpp=True``: the
                    parameters are constants, what a one-shot solve pays);
``dpp``             the simulator's problem, ``set_data`` untimed, ``problem.solve``;
``compiled``        the same, solved by the compiled map (:mod:`.problems.compiled`);
``condensed``       the condensed form, Clarabel (:mod:`.problems.condensed`);
``condensed-qoco``  the condensed form, QOCO (a core dependency);
``raw``             Clarabel ``update()`` + ``solve()`` on the full conic data
                    (computed untimed): the floor of ``compiled``;
``raw-condensed``   the same on the condensed data: the floor of ``condensed``;
``raw-qoco``        QOCO's update + solve on the condensed data: the floor of
                    ``condensed-qoco``;
``agent-step``      ``set_data`` + solve (default method) + the solution's
                    write-back and copies: what one agent-step costs a user.

Every method's first solve (with its compile) is done untimed before the
rounds.  Each solve's wall and CPU time are recorded; ratios and targets are
taken of CPU-time medians, which do not count time spent waiting for a busy
CPU (a loaded machine still inflates them a little, through caches).
Closed loop: ``simulate`` + checks + figures of ``paper-4.1-leader`` and
``paper-4.2-member``; ``solve_s`` is the recorded per-solve time *minus*
the compilation inside the first solves, which is reported as
``compile_s``.  A compile-cache section runs one small hunt with the
structure cache and one without.  First step: the CPU from the command to
the end of a run's first solving step, with and without stored conic maps
(:func:`first_step`).

The machine's load average and the process's CPU share (CPU time over wall
time; one thread is busy, so a share below :data:`MIN_CPU_SHARE` means the
run waited for the CPU) are recorded and a starved run is flagged.  Each
speed target (:func:`targets`) is printed as met, missed, or not measured
with the reason (those comparing with another version need ``--baseline``).
Nothing is asserted: the numbers depend on the machine; only ratios within
one run mean anything.
"""

from __future__ import annotations

import dataclasses
import datetime
import gc
import json
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import clarabel
import numpy as np

from gfc_verify.bench_children import (
    FIRST_STEP_CHILD,
    FIRST_STEP_COMMAND,
    FIRST_STEP_TARGET,
    baseline_comparison,
    first_step,
)
from gfc_verify.cli_parsers import RESULTS_MD, add_bench_parser
from gfc_verify.problems import map_store
from gfc_verify.problems.compile_cache import compiled, raw_data
from gfc_verify.problems.compiled import clarabel_settings
from gfc_verify.problems.condensed import qoco_available, qoco_settings
from gfc_verify.problems.solver import DEFAULT_METHOD, solve_status
from gfc_verify.solve_methods import METHODS as SOLVE_REGISTRY
from gfc_verify.solve_methods import NAMES as SOLVE_METHOD_NAMES
from gfc_verify.tolerances import SOLVER_SETTINGS
from gfc_verify.warning_filters import ignore_solver_chatter

__all__ = [
    "METHODS",
    "PER_SOLVE_CASES",
    "CLOSED_LOOP_PRESETS",
    "MIN_CPU_SHARE",
    "AGENT_STEP_TARGET",
    "CHECK_RATIO_TARGET",
    "per_solve",
    "closed_loop",
    "compile_cache_hunt",
    "baseline_comparison",
    "FIRST_STEP_COMMAND",
    "FIRST_STEP_TARGET",
    "FIRST_STEP_CHILD",
    "first_step",
    "targets",
    "run_bench",
    "format_table",
    "append_results",
    "read_results",
    "run_bench_command",
    "add_bench_parser",
    "environment",
]

#: Methods of the per-solve benchmark, in report order.
#: "naive" (a fresh problem, no DPP), the registered solve methods
#: (:data:`gfc_verify.solve_methods.METHODS`, "dpp" first: the reference
#: of every value), the raw solver floors and the whole agent step.
METHODS = ("naive", "dpp", *(name for name in SOLVE_METHOD_NAMES if name != "dpp"),
           "raw", "raw-condensed", "raw-qoco", "agent-step")

#: Methods that need QOCO.
_QOCO_METHODS = (*(m.name for m in SOLVE_REGISTRY.values() if m.qoco), "raw-qoco")

#: (problem, preset, agent id): the instances of the per-solve benchmark.
PER_SOLVE_CASES = (
    ("P2", "paper-4.1-leader", 4),
    ("P2", "paper-4.2-member", 1),
    ("P4", "paper-4.2-member", 4),
    ("P4", "paper-4.1", 1),
)

#: Scenarios of the closed-loop benchmark.
CLOSED_LOOP_PRESETS = ("paper-4.1-leader", "paper-4.2-member")

#: Swarm-100's checking (claims, refinement, certification) over its simulation, in CPU time.
CHECK_RATIO_TARGET = 1.0

#: CPU share (CPU time / wall time) below which a run is flagged as starved.
MIN_CPU_SHARE = 0.8

#: The per-solve target: agent-step <= this x QOCO's solve-only time.
AGENT_STEP_TARGET = 1.3

#: Largest results file appended to (the repository's is about 11 kB).
RESULTS_MAX_BYTES = 10_000_000


def _stats(seconds: list[float]) -> tuple[float, float]:
    ms = 1e3 * np.asarray(seconds)
    return float(np.median(ms)), float(np.percentile(ms, 90))


class _Meter:
    """Wall and CPU time of a block, and the load average at its start and end."""

    def __enter__(self):
        self.load_start = os.getloadavg()[0]
        self.wall, self.cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self.wall
        self.cpu = time.process_time() - self.cpu
        self.load_end = os.getloadavg()[0]

    def record(self) -> dict:
        share = self.cpu / self.wall if self.wall > 0 else float("nan")
        return {"wall_s": self.wall, "cpu_s": self.cpu, "cpu_share": share,
                "load_start": self.load_start, "load_end": self.load_end,
                "starved": bool(share < MIN_CPU_SHARE)}


def _case(preset: str, agent_id: int, steps: int):
    """The agent's law, a builder of fresh laws and the recorded data of ``steps`` steps."""
    from gfc_verify.dmpc import make_law, simulate
    from gfc_verify.laws.common import build_model
    from gfc_verify.scenario import load_preset

    scenario = load_preset(preset)
    model = build_model(scenario)
    with warnings.catch_warnings():
        ignore_solver_chatter()
        trace = simulate(scenario, steps=steps + 1)
    data = [trace.problem_data(k, agent_id) for k in range(1, steps + 1)]
    law = make_law(scenario, model, agent_id)
    return law, (lambda: make_law(scenario, model, agent_id)), data


def _condensed_raw(prob) -> dict:
    """The condensed data of ``prob``'s current parameters (what both condensed solvers get)."""
    comp = compiled(prob.problem)
    cond = comp.map.condensation()
    theta = comp.map.theta(comp._params)
    q_c, A_c, b_c, d_c, _ = cond.data(cond.q_tensor @ theta, theta)
    return {"q": q_c, "A": A_c, "b": b_c, "offset": d_c}


def _qoco_solver(cond, r: dict):
    import qoco

    from gfc_verify.problems.condensed import _int32

    socs = [c.dim for c in cond.cones if isinstance(c, clarabel.SecondOrderConeT)]
    solver = qoco.QOCO()
    solver.setup(cond.k, cond.m_c, 0, _int32(cond.P_c, cond.P_c.data), r["q"], None, None,
                 _int32(cond.A_c_pattern, r["A"]), r["b"], cond.m_c - sum(socs), len(socs),
                 np.array(socs, dtype=np.int32), **qoco_settings(SOLVER_SETTINGS))
    return solver


def _start() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def _since(start: tuple[float, float]) -> tuple[float, float]:
    """Wall and CPU seconds since :func:`_start`.  CPU time does not count the
    time the process waited for a busy CPU, so its ratios survive a loaded machine."""
    return time.perf_counter() - start[0], time.process_time() - start[1]


def _time_one(method: str, j: int, case: dict) -> tuple[tuple[float, float], float]:
    """(wall, CPU) seconds of one solve of instance ``j`` by ``method``, and the optimal value."""
    prob, data = case["prob"], case["data"]
    if method == "naive":
        import cvxpy as cp

        start = _start()
        p = case["fresh"]().problem
        p.set_data(data[j])
        try:
            p.problem.solve(solver=cp.CLARABEL, ignore_dpp=True, **SOLVER_SETTINGS)
        except cp.error.SolverError:
            return _since(start), float("nan")
        return _since(start), p.problem.value
    if method == "raw":
        r, solver = case["raws"][j], case["solver"]
        start = _start()
        solver.update(P=r["P"].data, q=r["q"], A=r["A"].data, b=r["b"])
        out = solver.solve()
        return _since(start), out.obj_val + r["offset"]
    if method == "raw-condensed":
        r, solver = case["cond_raws"][j], case["cond_solver"]
        start = _start()
        solver.update(q=r["q"], A=r["A"], b=r["b"])
        out = solver.solve()
        return _since(start), out.obj_val + r["offset"]
    if method == "raw-qoco":
        r, solver = case["cond_raws"][j], case["qoco_solver"]
        start = _start()
        solver.update_vector_data(c=r["q"], h=r["b"])
        solver.update_matrix_data(G=r["A"])
        out = solver.solve()
        return _since(start), out.obj + r["offset"]
    if method == "agent-step":
        start = _start()
        prob.set_data(data[j])
        sol = prob.solve()
        return _since(start), sol.cost
    prob.set_data(data[j])  # untimed: the data derivation is the same for every method
    start = _start()
    solve_status(prob.problem, method=method)
    return _since(start), prob.problem.value


def per_solve(repeats: int = 5, steps: int = 10) -> list[dict]:
    """Median and p90 per solve of every method on every case of :data:`PER_SOLVE_CASES`.

    Parameters
    ----------
    repeats : int, optional
        Rounds over the instances.
    steps : int, optional
        Recorded steps per case (the instances are steps 1..steps).

    Returns
    -------
    list of dict
        ``{problem, size, method, median_ms, p90_ms, cpu_median_ms,
        max_rel_cost_diff}`` per case and method (wall-time median and p90,
        CPU-time median; ``max_rel_cost_diff``: largest relative difference of
        the method's optimal value to ``dpp``'s over the instances).  The QOCO
        methods are left out where QOCO is not installed.
    """
    methods = tuple(m for m in METHODS if qoco_available() or m not in _QOCO_METHODS)
    rows = []
    for problem_name, preset, agent_id in PER_SOLVE_CASES:
        law, fresh, data = _case(preset, agent_id, steps)
        prob = law.problem
        size = f"{preset}#{agent_id}: {prob.n_nb} nb, {prob.n_obs} obs, N={prob.N}"
        raws, cond_raws = [], []
        for d in data:  # untimed: the conic data of each instance, and first solves
            prob.set_data(d)
            raws.append(raw_data(prob.problem))
            cond_raws.append(_condensed_raw(prob))
        solver = clarabel.DefaultSolver(
            raws[0]["P"], raws[0]["q"], raws[0]["A"], raws[0]["b"], raws[0]["cones"],
            clarabel_settings(),
        )
        cond = compiled(prob.problem).map.condensation()
        A0 = cond.A_c_pattern.copy()
        A0.data = cond_raws[0]["A"]
        cond_solver = clarabel.DefaultSolver(cond.P_c, cond_raws[0]["q"], A0, cond_raws[0]["b"],
                                             cond.cones, clarabel_settings())
        case = {"prob": prob, "fresh": fresh, "data": data, "raws": raws, "solver": solver,
                "cond_raws": cond_raws, "cond_solver": cond_solver}
        if qoco_available():
            case["qoco_solver"] = _qoco_solver(cond, cond_raws[0])
        for method in methods:  # untimed: every method's first solve (and compile)
            _time_one(method, 0, case)
        times = {m: [] for m in methods}
        cpu = {m: [] for m in methods}
        diff = {m: 0.0 for m in methods}
        for r in range(repeats):
            gc.collect()
            for j in range(len(data)):
                shift = (r + j) % len(methods)
                values = {}
                for method in methods[shift:] + methods[:shift]:
                    (wall, used), values[method] = _time_one(method, j, case)
                    times[method].append(wall)
                    cpu[method].append(used)
                for m in methods:
                    ref = values["dpp"]
                    if np.isfinite(ref) and np.isfinite(values[m]):
                        diff[m] = max(diff[m], abs(values[m] - ref) / max(1.0, abs(ref)))
        for m in methods:
            median, p90 = _stats(times[m])
            rows.append({"problem": problem_name, "size": size, "method": m,
                         "median_ms": median, "p90_ms": p90,
                         "cpu_median_ms": _stats(cpu[m])[0], "max_rel_cost_diff": diff[m]})
    return rows


def closed_loop(steps: int | None = None) -> list[dict]:
    """Wall time of simulate + checks + figures for each of :data:`CLOSED_LOOP_PRESETS`.

    Parameters
    ----------
    steps : int, optional
        Simulated steps; each preset's own run length when None.

    Returns
    -------
    list of dict
        ``{scenario, steps, wall_s, cpu_s, cpu_share, simulate_s, solve_s,
        compile_s, check_s, plot_s}``; ``solve_s`` excludes ``compile_s``,
        the compilation done inside the first solves (the structure cache is
        emptied first and the maps stored on disk are not read, so every
        compile is counted).
    """
    from gfc_verify.claims import check_all
    from gfc_verify.dmpc import simulate
    from gfc_verify.laws.common import build_model
    from gfc_verify.metrics.swarm import metrics_for
    from gfc_verify.plots.save import save_figures
    from gfc_verify.problems import compile_cache
    from gfc_verify.report import terminal_report
    from gfc_verify.scenario import load_preset

    rows = []
    for preset in CLOSED_LOOP_PRESETS:
        scenario = load_preset(preset)
        compile_cache.clear()
        with warnings.catch_warnings(), tempfile.TemporaryDirectory() as out, \
                map_store.empty_store(), _Meter() as meter:
            ignore_solver_chatter()
            t0 = time.perf_counter()
            trace = simulate(scenario, steps=steps)
            t1 = time.perf_counter()
            compile_s = compile_cache.cache_info()["compile_s"]
            check_all(trace, scenario)
            metrics_for(trace, scenario)
            terminal_report(scenario, build_model(scenario))
            t2 = time.perf_counter()
            save_figures(trace, scenario, out)
            t3 = time.perf_counter()
        load = meter.record()
        rows.append({
            "scenario": preset, "steps": int(trace.n_steps), "wall_s": t3 - t0,
            "cpu_s": load["cpu_s"], "cpu_share": load["cpu_share"],
            "simulate_s": t1 - t0,
            "solve_s": max(float(np.nansum(trace.solve_time)) - compile_s, 0.0),
            "compile_s": compile_s, "check_s": t2 - t1, "plot_s": t3 - t2,
        })
    return rows


def compile_cache_hunt(examples: int = 4, seed: int = 0) -> dict:
    """One small hunt with the structure cache and one without: compile time saved.

    Parameters
    ----------
    examples : int, optional
        Hunt examples (each a whole pipeline run).
    seed : int, optional

    Returns
    -------
    dict
        ``{examples, cached: {...}, uncached: {...}, saved_compile_s}``, each
        run with ``compile_s``, ``hits``, ``misses``, ``wall_s``, ``cpu_s``.
    """
    from gfc_verify.hunt import hunt
    from gfc_verify.problems import compile_cache
    from gfc_verify.strategies.space import DEFAULT_SPACE

    space = dataclasses.replace(DEFAULT_SPACE, obstacles=(0, 0))
    out: dict = {"examples": examples}
    size = compile_cache.MAX_ENTRIES
    try:
        for label, entries in (("uncached", 0), ("cached", size)):
            compile_cache.MAX_ENTRIES = entries
            compile_cache.clear()
            # the in-memory cache alone: no map stored on disk stands in for a compile
            with warnings.catch_warnings(), map_store.empty_store(enabled=False), \
                    _Meter() as meter:
                ignore_solver_chatter()
                hunt("obstacle_safety", space, max_examples=examples, seed=seed, progress=False)
            info = compile_cache.cache_info()
            out[label] = {"compile_s": info["compile_s"], "hits": info["hits"],
                          "misses": info["misses"], **meter.record()}
    finally:
        compile_cache.MAX_ENTRIES = size
        compile_cache.clear()
    out["saved_compile_s"] = out["uncached"]["compile_s"] - out["cached"]["compile_s"]
    return out



def _swarm_100(quick: bool) -> dict:
    """A 100-UAV grouped swarm, 100 steps, every claim checked, refined and certified.

    As ``gfc-verify run`` checks it (``check_all(..., refine=True)``); the
    simulation and the checking are metered apart, so that ``check_ratio``
    (checking CPU over simulation CPU, :data:`CHECK_RATIO_TARGET`) means
    something on a loaded machine too.
    """
    from gfc_verify.scenario import presets

    names = [n for n in presets.list_presets() if "100" in n]
    if not names:
        return {"measured": False,
                "reason": "no 100-UAV preset in this version"}
    if quick:
        return {"measured": False, "reason": "quick mode"}
    from gfc_verify.blas import one_blas_thread
    from gfc_verify.claims import check_all
    from gfc_verify.dmpc import simulate

    scenario = presets.load_preset(names[0])
    with warnings.catch_warnings(), one_blas_thread(), _Meter() as meter:
        ignore_solver_chatter()
        with _Meter() as sim:
            trace = simulate(scenario, steps=100)
        with _Meter() as check:
            check_all(trace, scenario, refine=True)
    return {"measured": True, "scenario": names[0], **meter.record(),
            "simulate": sim.record(), "check": check.record(),
            "check_ratio": check.cpu / sim.cpu if sim.cpu > 0 else float("nan")}


def _per_solve_ms(row: dict) -> float:
    """The figure ratios are taken of: the CPU-time median (wall time where absent)."""
    return row.get("cpu_median_ms", row["median_ms"])


def targets(result: dict) -> list[dict]:
    """The speed targets, each ``{target, status, value, detail}``: met, missed or not measured.

    Parameters
    ----------
    result : dict
        From :func:`run_bench`.

    Returns
    -------
    list of dict
    """
    out = []
    med = {(r["problem"], r["size"], r["method"]): _per_solve_ms(r) for r in result["per_solve"]}
    cases = list(dict.fromkeys((r["problem"], r["size"]) for r in result["per_solve"]))
    for problem, size in cases:
        name = f"agent-step <= {AGENT_STEP_TARGET}x QOCO solve-only ({problem} {size})"
        if (problem, size, "raw-qoco") not in med:
            out.append({"target": name, "status": "not measured", "value": None,
                        "detail": "QOCO not installed (pip install qoco)"})
            continue
        ratio = med[(problem, size, "agent-step")] / med[(problem, size, "raw-qoco")]
        out.append({"target": name, "status": "met" if ratio <= AGENT_STEP_TARGET else "missed",
                    "value": ratio, "detail": f"ratio {ratio:.2f}"})
    base = result.get("baseline", {"measured": False, "reason": "not run"})
    for key, name, need in (("run", "paper-4.1-leader --no-plots CPU <= 0.5x baseline", 2.0),
                            ("hunt", "hunt throughput per core >= 2x baseline", 2.0),
                            ("sweep", "sweep throughput per core >= 2x baseline", 2.0)):
        if not base.get("measured"):
            out.append({"target": name, "status": "not measured", "value": None,
                        "detail": base.get("reason", "")})
            continue
        ratio = base[key]["ratio"]
        failed = any(base[key][v]["returncode"] not in (0, 1) for v in ("current", "baseline"))
        out.append({"target": name, "value": ratio,
                    "status": "not measured" if failed else
                    ("met" if ratio >= need else "missed"),
                    "detail": "a child run failed" if failed else
                    f"baseline/current CPU {ratio:.2f}"})
    first = result.get("first_step")
    name = f"first step within {FIRST_STEP_TARGET} s CPU from the command, structures cached"
    if first and first["cached"]["cpu_s"] is not None:
        cpu = first["cached"]["cpu_s"]
        out.append({"target": name, "value": cpu,
                    "status": "met" if cpu <= FIRST_STEP_TARGET else "missed",
                    "detail": f"{cpu:.2f} s cached (CVXPY imported: "
                              f"{any(first['cached']['cvxpy_imported'])}), "
                              f"{first['uncached']['cpu_s']:.2f} s uncached"})
    else:
        out.append({"target": name, "status": "not measured", "value": None,
                    "detail": "not run" if not first else "the child run failed"})
    swarm = result.get("swarm_100", {"measured": False, "reason": "not run"})
    name = "100-UAV swarm, 100 steps, all claims, < 60 s wall"
    if swarm.get("measured"):
        out.append({"target": name, "value": swarm["wall_s"],
                    "status": "met" if swarm["wall_s"] < 60 else "missed",
                    "detail": f"{swarm['wall_s']:.1f} s ({swarm['scenario']})"})
    else:
        out.append({"target": name, "status": "not measured", "value": None,
                    "detail": swarm["reason"]})
    name = f"100-UAV swarm, checking CPU < {CHECK_RATIO_TARGET}x its simulation's"
    if swarm.get("measured") and "check_ratio" in swarm:
        ratio = swarm["check_ratio"]
        out.append({"target": name, "value": ratio,
                    "status": "met" if ratio < CHECK_RATIO_TARGET else "missed",
                    "detail": f"check/simulate CPU {ratio:.2f} ({swarm['check']['cpu_s']:.1f} s "
                              f"/ {swarm['simulate']['cpu_s']:.1f} s)"})
    else:
        out.append({"target": name, "status": "not measured", "value": None,
                    "detail": swarm.get("reason", "measured before the ratio was recorded")})
    return out


def environment() -> dict:
    """Machine, platform and package versions the numbers were measured with."""
    import platform

    import cvxpy
    import scipy

    import gfc_verify

    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            cpu = next(line.split(":", 1)[1].strip() for line in fh
                       if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {
        "platform": platform.platform(), "cpu": cpu, "cpu_count": os.cpu_count(),
        "python": platform.python_version(), "numpy": np.__version__,
        "scipy": scipy.__version__, "cvxpy": cvxpy.__version__,
        "clarabel": getattr(clarabel, "__version__", "unknown"),
        "qoco": _version("qoco"), "default_method": DEFAULT_METHOD,
        "gfc_verify": gfc_verify.__version__,
    }


def _version(dist: str) -> str:
    from importlib import metadata

    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def run_bench(repeats: int = 5, quick: bool = False, baseline: str | None = None) -> dict:
    """Every benchmark, the targets and the environment.

    Parameters
    ----------
    repeats : int, optional
        Rounds of the per-solve benchmark.
    quick : bool, optional
        Two instances per case, 3 closed-loop steps, a 2-example hunt (for
        tests; the numbers are then noise).
    baseline : str, optional
        The comparison version of :func:`baseline_comparison`.

    Returns
    -------
    dict
        ``per_solve``, ``closed_loop``, ``compile_cache``, ``baseline``,
        ``first_step``, ``swarm_100``, ``load`` (of the per-solve section), ``targets``,
        ``environment``, ``date``, ``quick``.
    """
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    result: dict = {
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "quick": quick,
    }
    # the per-solve laws are built after the recording run stored their maps: what a
    # user's runs solve from once a structure has been seen
    with _Meter() as meter, map_store.empty_store():
        result["per_solve"] = per_solve(repeats, steps=2 if quick else 10)
    result["load"] = meter.record()
    result["closed_loop"] = closed_loop(steps=3 if quick else None)
    result["compile_cache"] = compile_cache_hunt(examples=2 if quick else 6)
    result["baseline"] = baseline_comparison(baseline, quick)
    result["first_step"] = first_step(1 if quick else 3)
    result["swarm_100"] = _swarm_100(quick)
    result["targets"] = targets(result)
    result["environment"] = environment()
    return result


def _ratios(result: dict) -> list[str]:
    """Per case: agent-step and the solve paths against their floors and against dpp."""
    med = {(r["problem"], r["size"], r["method"]): _per_solve_ms(r) for r in result["per_solve"]}
    lines = []
    for problem, size in dict.fromkeys((r["problem"], r["size"]) for r in result["per_solve"]):
        m = {k[2]: v for k, v in med.items() if k[:2] == (problem, size)}
        parts = [f"compiled/raw {m['compiled'] / m['raw']:.2f}",
                 f"condensed/raw-condensed {m['condensed'] / m['raw-condensed']:.2f}",
                 f"dpp/{DEFAULT_METHOD} {m['dpp'] / m[DEFAULT_METHOD]:.2f}",
                 f"naive/{DEFAULT_METHOD} {m['naive'] / m[DEFAULT_METHOD]:.1f}",
                 f"compiled/condensed {m['compiled'] / m['condensed']:.2f}"]
        if "raw-qoco" in m:
            parts += [f"raw-condensed/raw-qoco {m['raw-condensed'] / m['raw-qoco']:.2f}",
                      f"agent-step/raw-qoco {m['agent-step'] / m['raw-qoco']:.2f}"]
        lines.append(f"{problem} {size}: " + ", ".join(parts))
    return lines


def format_table(result: dict) -> str:
    """The result of :func:`run_bench` as plain-text tables (Markdown-compatible)."""
    lines = ["| problem | size | method | median ms | p90 ms | CPU median ms "
             "| max rel cost diff to dpp |", "|---|---|---|---:|---:|---:|---:|"]
    for r in result["per_solve"]:
        lines.append(f"| {r['problem']} | {r['size']} | {r['method']} | {r['median_ms']:.3f} "
                     f"| {r['p90_ms']:.3f} | {r.get('cpu_median_ms', float('nan')):.3f} "
                     f"| {r['max_rel_cost_diff']:.1e} |")
    lines += ["", "ratios of CPU-time medians:", *(f"- {line}" for line in _ratios(result))]
    load = result.get("load")
    if load:
        flag = " **STARVED: ratios unreliable**" if load["starved"] else ""
        lines += ["", f"per-solve section: CPU share {100 * load['cpu_share']:.0f} % "
                  f"(flagged below {100 * MIN_CPU_SHARE:.0f} %), load average "
                  f"{load['load_start']:.2f} -> {load['load_end']:.2f}{flag}"]
    lines += ["", "| scenario | steps | wall s | CPU share | simulate s | solve s | compile s "
              "| check s | plot s |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in result["closed_loop"]:
        lines.append(f"| {r['scenario']} | {r['steps']} | {r['wall_s']:.2f} | "
                     f"{100 * r.get('cpu_share', float('nan')):.0f} % | "
                     f"{r['simulate_s']:.2f} | {r['solve_s']:.2f} | {r.get('compile_s', 0):.2f} "
                     f"| {r['check_s']:.2f} | {r['plot_s']:.2f} |")
    cc = result.get("compile_cache")
    if cc:
        lines += ["", f"compile cache, hunt of {cc['examples']} examples: compile "
                  f"{cc['uncached']['compile_s']:.2f} s without the cache "
                  f"({cc['uncached']['misses']} compiles), {cc['cached']['compile_s']:.2f} s with "
                  f"it ({cc['cached']['misses']} compiles, {cc['cached']['hits']} hits): "
                  f"{cc['saved_compile_s']:.2f} s saved; hunt CPU "
                  f"{cc['uncached']['cpu_s']:.2f} -> {cc['cached']['cpu_s']:.2f} s"]
    first = result.get("first_step")
    if first and first["cached"]["cpu_s"] is not None and first["uncached"]["cpu_s"] is not None:
        lines += ["", f"first step of `{first['command']}`: {first['uncached']['cpu_s']:.2f} s "
                  f"CPU from the command with no stored map, {first['cached']['cpu_s']:.2f} s "
                  "with the maps stored (CVXPY imported by then: "
                  f"{any(first['cached']['cvxpy_imported'])})"]
    if result.get("targets"):
        lines += ["", "targets:"]
        lines += [f"- {t['target']}: **{t['status']}** ({t['detail']})" for t in result["targets"]]
    env = result["environment"]
    lines += ["", f"machine: {env['cpu']} ({env['cpu_count']} CPUs), {env['platform']}",
              f"default solve method: {env.get('default_method', '?')}",
              "versions: " + ", ".join(f"{k} {env[k]}" for k in
                                       ("python", "numpy", "scipy", "cvxpy", "clarabel", "qoco",
                                        "gfc_verify") if k in env)]
    return "\n".join(lines)


def read_results(path: Path, option: str = "--results") -> str:
    """The current text of a results file ("" if it does not exist yet), read before the
    benchmark: a regular UTF-8 file of at most :data:`RESULTS_MAX_BYTES`.

    Raises
    ------
    gfc_verify.io.OutputError
        Naming the option, the file and the reason.
    """
    from gfc_verify.guards import InputFileError, read_bounded
    from gfc_verify.io import OutputError

    path = Path(path)
    if not os.path.lexists(path):
        return ""
    try:
        data = read_bounded(path, RESULTS_MAX_BYTES)
        return data.decode("utf-8")
    except InputFileError as err:
        raise OutputError(f"option '{option} {path}': {err}.") from None
    except UnicodeDecodeError as err:
        raise OutputError(f"option '{option} {path}': is not valid UTF-8 (byte "
                          f"0x{data[err.start]:02x} at byte offset {err.start}); the results "
                          "file is Markdown text.") from None


def append_results(result: dict, path: Path = RESULTS_MD, old: str | None = None) -> Path:
    """Append a dated section with :func:`format_table` to ``path`` (Markdown), atomically.

    ``old`` is the file's text read earlier by :func:`read_results` (read now if None).
    """
    from gfc_verify.io import atomic_write_text

    mode = " (quick mode: noise)" if result["quick"] else ""
    path = Path(path)
    old = read_results(path) if old is None else old
    return atomic_write_text(path, old + f"\n## {result['date']}{mode}\n\n"
                             f"{format_table(result)}\n")


def _check_target(option: str, path: Path | None, stdout_ok: bool,
                  reserved=()) -> Path | None:
    """An output file option must name a writable file: checked before minutes of timing."""
    from gfc_verify.guards import check_output_file
    from gfc_verify.io import OutputError

    if path is None:
        return None
    if path.exists() and path.is_file() and not os.access(path, os.W_OK):
        raise OutputError(f"option '{option} {path}': the file is not writable.")
    return check_output_file(path, option, stdout_ok=stdout_ok, reserved=reserved)


def run_bench_command(args) -> int:
    """``gfc-verify bench``: run and print; append to ``--results``, write ``--json`` if given.

    Both files are checked, and the results file read, before the benchmark;
    ``--json -`` writes the JSON to stdout (the table then goes to stderr).
    """
    from gfc_verify.io import atomic_write_text

    results = _check_target("--results", args.results, stdout_ok=False)
    old = read_results(results) if results is not None else None
    reserved = [(results, "the --results file")] if results is not None else []
    json_file = _check_target("--json", args.json, stdout_ok=True, reserved=reserved)
    json_stdout = args.json is not None and json_file is None
    result = run_bench(args.repeats, args.quick, args.baseline)
    table_to = sys.stderr if json_stdout else sys.stdout
    print(format_table(result), file=table_to)
    if results is not None:
        path = append_results(result, results, old=old)
        print(f"\nappended to {path}", file=table_to)
    text = json.dumps(result, indent=2) + "\n"
    if json_stdout:
        sys.stdout.write(text)
    elif json_file is not None:
        atomic_write_text(json_file, text)
        print(f"wrote {json_file}")
    return 0


