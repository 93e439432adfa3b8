"""``gfc-verify bench``: per-solve and closed-loop timings of the solve paths.

Per solve (Problems 2 and 4, two sizes each), on the same recorded
instances and interleaved round-robin (the method order rotates from one
instance to the next so machine drift hits all alike):

``naive``     build the agent's problem anew, ``set_data``, solve through CVXPY;
``dpp``       the simulator's problem, ``set_data`` untimed, ``problem.solve``;
``compiled``  the same, solved by :mod:`gfc_verify.problems.compiled`;
``raw``       Clarabel's ``update()`` + ``solve()`` on the identical conic
              data (computed untimed), the floor.

Closed loop: ``simulate`` + checks + figures of ``paper-4.1-leader`` and of
the largest paper preset, ``paper-4.2-member``; ``solve_s`` is the sum of
the recorded per-solve times.  Nothing is asserted: the numbers depend on
the machine; only ratios within one run mean anything.
"""

from __future__ import annotations

import datetime
import gc
import json
import os
import tempfile
import time
import warnings
from pathlib import Path

import clarabel
import numpy as np

from gfc_verify.problems.compiled import clarabel_settings, raw_data
from gfc_verify.problems.solver import solve_status

__all__ = [
    "METHODS",
    "PER_SOLVE_CASES",
    "CLOSED_LOOP_PRESETS",
    "per_solve",
    "closed_loop",
    "run_bench",
    "format_table",
    "append_results",
    "run_bench_command",
    "add_bench_parser",
    "environment",
]

#: Methods of the per-solve benchmark, in report order.
METHODS = ("naive", "dpp", "compiled", "raw")

#: (problem, preset, agent id): the instances of the per-solve benchmark.
PER_SOLVE_CASES = (
    ("P2", "paper-4.1-leader", 4),
    ("P2", "paper-4.2-member", 1),
    ("P4", "paper-4.2-member", 4),
    ("P4", "paper-4.1", 1),
)

#: Scenarios of the closed-loop benchmark.
CLOSED_LOOP_PRESETS = ("paper-4.1-leader", "paper-4.2-member")

#: The repository's results file, where measurements worth keeping are appended
#: (with ``--results benchmarks/RESULTS.md``); nothing is written unless asked.
RESULTS_MD = Path("benchmarks") / "RESULTS.md"


def _stats(seconds: list[float]) -> tuple[float, float]:
    ms = 1e3 * np.asarray(seconds)
    return float(np.median(ms)), float(np.percentile(ms, 90))


def _case(preset: str, agent_id: int, steps: int):
    """The agent's law, a builder of fresh laws and the recorded data of ``steps`` steps."""
    from gfc_verify.dmpc import build_model, make_law, simulate
    from gfc_verify.scenario import load_preset

    scenario = load_preset(preset)
    model = build_model(scenario)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trace = simulate(scenario, steps=steps + 1)
    data = [trace.problem_data(k, agent_id) for k in range(1, steps + 1)]
    law = make_law(scenario, model, agent_id)
    return law, (lambda: make_law(scenario, model, agent_id)), data


def _time_one(method: str, j: int, case: dict) -> tuple[float, float]:
    """Seconds of one solve of instance ``j`` by ``method``, and the optimal value."""
    prob, data = case["prob"], case["data"]
    if method == "naive":
        start = time.perf_counter()
        p = case["fresh"]().problem
        p.set_data(data[j])
        solve_status(p.problem, method="dpp")
        return time.perf_counter() - start, p.problem.value
    if method == "raw":
        r, solver = case["raws"][j], case["solver"]
        start = time.perf_counter()
        solver.update(P=r["P"].data, q=r["q"], A=r["A"].data, b=r["b"])
        out = solver.solve()
        return time.perf_counter() - start, out.obj_val + r["offset"]
    prob.set_data(data[j])  # untimed: the data derivation is the same for every method
    start = time.perf_counter()
    solve_status(prob.problem, method=method)
    return time.perf_counter() - start, prob.problem.value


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
        ``{problem, size, method, median_ms, p90_ms}`` per case and method,
        plus ``max_rel_cost_diff`` (largest relative difference of a method's
        optimal value to ``dpp``'s over the instances).
    """
    rows = []
    for problem_name, preset, agent_id in PER_SOLVE_CASES:
        law, fresh, data = _case(preset, agent_id, steps)
        prob = law.problem
        size = f"{preset}#{agent_id}: {prob.n_nb} nb, {prob.n_obs} obs, N={prob.N}"
        raws = []
        for d in data:  # untimed: the conic data of each instance, and first solves
            prob.set_data(d)
            raws.append(raw_data(prob.problem))
            solve_status(prob.problem, method="dpp")
        solver = clarabel.DefaultSolver(
            raws[0]["P"], raws[0]["q"], raws[0]["A"], raws[0]["b"], raws[0]["cones"],
            clarabel_settings(),
        )

        case = {"prob": prob, "fresh": fresh, "data": data, "raws": raws, "solver": solver}
        times = {m: [] for m in METHODS}
        diff = {m: 0.0 for m in METHODS}
        for r in range(repeats):
            gc.collect()
            for j in range(len(data)):
                shift = (r + j) % len(METHODS)
                values = {}
                for method in METHODS[shift:] + METHODS[:shift]:
                    seconds, values[method] = _time_one(method, j, case)
                    times[method].append(seconds)
                for m in METHODS:
                    ref = values["dpp"]
                    if np.isfinite(ref):
                        diff[m] = max(diff[m], abs(values[m] - ref) / max(1.0, abs(ref)))
        for m in METHODS:
            median, p90 = _stats(times[m])
            rows.append({"problem": problem_name, "size": size, "method": m,
                         "median_ms": median, "p90_ms": p90, "max_rel_cost_diff": diff[m]})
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
        ``{scenario, steps, wall_s, simulate_s, solve_s, check_s, plot_s}``.
    """
    from gfc_verify.claims import check_all
    from gfc_verify.dmpc import build_model, simulate
    from gfc_verify.metrics import metrics_for
    from gfc_verify.plots import save_figures
    from gfc_verify.report import terminal_report
    from gfc_verify.scenario import load_preset

    rows = []
    for preset in CLOSED_LOOP_PRESETS:
        scenario = load_preset(preset)
        with warnings.catch_warnings(), tempfile.TemporaryDirectory() as out:
            warnings.simplefilter("ignore")
            t0 = time.perf_counter()
            trace = simulate(scenario, steps=steps)
            t1 = time.perf_counter()
            check_all(trace, scenario)
            metrics_for(trace, scenario)
            terminal_report(scenario, build_model(scenario))
            t2 = time.perf_counter()
            save_figures(trace, scenario, out)
            t3 = time.perf_counter()
        rows.append({
            "scenario": preset, "steps": int(trace.n_steps), "wall_s": t3 - t0,
            "simulate_s": t1 - t0, "solve_s": float(np.nansum(trace.solve_time)),
            "check_s": t2 - t1, "plot_s": t3 - t2,
        })
    return rows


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
        "gfc_verify": gfc_verify.__version__,
    }


def run_bench(repeats: int = 5, quick: bool = False) -> dict:
    """Both benchmarks and the environment.

    Parameters
    ----------
    repeats : int, optional
        Rounds of the per-solve benchmark.
    quick : bool, optional
        Two instances per case and 3 closed-loop steps (for tests; the
        numbers are then noise).

    Returns
    -------
    dict
        ``per_solve``, ``closed_loop``, ``environment``, ``date``, ``quick``.
    """
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    return {
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "quick": quick,
        "per_solve": per_solve(repeats, steps=2 if quick else 10),
        "closed_loop": closed_loop(steps=3 if quick else None),
        "environment": environment(),
    }


def _ratios(result: dict) -> list[str]:
    """compiled vs raw, dpp and naive (the issue's targets) per case."""
    med = {(r["problem"], r["size"], r["method"]): r["median_ms"] for r in result["per_solve"]}
    lines = []
    for problem, size in dict.fromkeys((r["problem"], r["size"]) for r in result["per_solve"]):
        c = med[(problem, size, "compiled")]
        lines.append(
            f"{problem} {size}: compiled/raw {c / med[(problem, size, 'raw')]:.2f} (<= 1.3), "
            f"dpp/compiled {med[(problem, size, 'dpp')] / c:.2f} (>= 3), "
            f"naive/compiled {med[(problem, size, 'naive')] / c:.1f} (>= 20)"
        )
    return lines


def format_table(result: dict) -> str:
    """The result of :func:`run_bench` as plain-text tables (Markdown-compatible)."""
    lines = ["| problem | size | method | median ms | p90 ms | max rel cost diff to dpp |",
             "|---|---|---|---:|---:|---:|"]
    for r in result["per_solve"]:
        lines.append(f"| {r['problem']} | {r['size']} | {r['method']} | {r['median_ms']:.3f} "
                     f"| {r['p90_ms']:.3f} | {r['max_rel_cost_diff']:.1e} |")
    lines += ["", *(f"- {line}" for line in _ratios(result)), "",
              "| scenario | steps | wall s | simulate s | solve s | check s | plot s |",
              "|---|---:|---:|---:|---:|---:|---:|"]
    for r in result["closed_loop"]:
        lines.append(f"| {r['scenario']} | {r['steps']} | {r['wall_s']:.2f} | "
                     f"{r['simulate_s']:.2f} | {r['solve_s']:.2f} | {r['check_s']:.2f} | "
                     f"{r['plot_s']:.2f} |")
    env = result["environment"]
    lines += ["", f"machine: {env['cpu']} ({env['cpu_count']} CPUs), {env['platform']}",
              "versions: " + ", ".join(f"{k} {env[k]}" for k in
                                       ("python", "numpy", "scipy", "cvxpy", "clarabel",
                                        "gfc_verify"))]
    return "\n".join(lines)


def append_results(result: dict, path: Path = RESULTS_MD) -> Path:
    """Append a dated section with :func:`format_table` to ``path`` (Markdown), atomically."""
    from gfc_verify.io import atomic_write_text

    mode = " (quick mode: noise)" if result["quick"] else ""
    path = Path(path)
    old = path.read_text(encoding="utf-8") if path.exists() else ""
    return atomic_write_text(path, old + f"\n## {result['date']}{mode}\n\n"
                             f"{format_table(result)}\n")


def _check_target(option: str, path: Path | None) -> None:
    """An output file option must name a writable file: checked before minutes of timing."""
    from gfc_verify.io import OutputError, writable_dir

    if path is None:
        return
    if path.is_dir():
        raise OutputError(f"option '{option} {path}': cannot write (is a directory); give "
                          "a file name.")
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputError(f"option '{option} {path}': the file is not writable.")
    writable_dir(path.parent, f"option '{option} {path}': directory")


def run_bench_command(args) -> int:
    """``gfc-verify bench``: run and print; append to ``--results``, write ``--json`` if given."""
    from gfc_verify.io import atomic_write_text

    _check_target("--results", args.results)
    _check_target("--json", args.json)
    result = run_bench(args.repeats, args.quick)
    print(format_table(result))
    if args.results is not None:
        path = append_results(result, args.results)
        print(f"\nappended to {path}")
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


def add_bench_parser(sub) -> None:
    """Register the ``bench`` subcommand on ``sub`` (argparse subparsers)."""
    p = sub.add_parser(
        "bench", help="time the solve paths per solve and in closed loop",
        description="Time Problem 2 solved four ways (naive rebuild, CVXPY DPP re-solve, the "
        "compiled conic map, raw Clarabel) per solve and over a closed-loop run, and print "
        "the ratios measured in this one run, and append them as a dated section to the "
        "results file (speed is measured, never asserted).",
    )
    p.add_argument("--json", type=Path, metavar="FILE", help="also write the figures as JSON")
    from gfc_verify.hunt import int_at_least

    p.add_argument("--repeats", type=int_at_least(1), default=5,
                   help="rounds over the instances (5)")
    p.add_argument("--quick", action="store_true", help="tiny run (for tests)")
    p.add_argument("--results", type=Path, metavar="FILE",
                   help=f"Markdown file to append a dated section to, e.g. {RESULTS_MD} in a "
                   "clone (default: print only)")
