"""Problem 2 solve time: naive rebuild versus DPP re-solve, on recorded instances.

Usage::

    python benchmarks/bench_problem2.py [--repeats N] [--json FILE]
                                        [--steps S] [--stride D] [--agents ID ...]

A short closed-loop run of the preset ``paper-4.1-leader`` (``--steps``,
default 15) records the Problem 2 data of every agent at every step.  The
instances are the :class:`~gfc_verify.problems.p2_leader.LeaderData` of the
chosen agents (default: all seven) at steps ``1, 1 + D, 1 + 2D, ...``
(``--stride``, default 3), taken from the trace with ``trace.leader_data``.
Step 0 is skipped: under the preset's ``initial_plan = "hold"`` it is not
solved in the run.

Two ways of solving the same instances are timed:

naive rebuild
    construct a new :class:`~gfc_verify.problems.p2_leader.LeaderProblem`
    (same arguments as the simulator's), ``set_data``, ``solve()``: CVXPY
    canonicalises the problem from scratch on every solve.
DPP re-solve
    one ``LeaderProblem`` per agent, the one :class:`~gfc_verify.dmpc.LeaderLaw`
    builds, solved once (untimed) before timing; each timed solve is
    ``set_data`` + ``solve()``, so CVXPY only maps the new Parameter values
    into the cached canonical form.  This is what :mod:`gfc_verify.dmpc`
    does every step.

The two methods are interleaved round-robin: within each repeat every
instance is solved by both methods back to back, the order alternating
from one instance (and repeat) to the next, so that drifts of the machine
(frequency scaling, other load) hit both alike.  Times are wall-clock
(``time.perf_counter``) per solve, reported as median and 90th percentile in
milliseconds and as the ratio naive/DPP measured in this one run.  Nothing
about speed is asserted: the numbers depend on the machine.  As a sanity
check the optimal costs of the two methods are compared (they solve the
same problem and should agree to solver precision).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gfc_verify.dmpc import LeaderLaw, build_model, simulate
from gfc_verify.model import LinearModel
from gfc_verify.problems.p2_leader import LeaderData, LeaderProblem, LeaderSolution
from gfc_verify.problems.solver import SOLVED
from gfc_verify.scenario import Scenario, load_preset

__all__ = [
    "PRESET",
    "METHODS",
    "Instance",
    "record_instances",
    "simulator_problems",
    "rebuild",
    "time_naive",
    "time_dpp",
    "run_benchmark",
    "environment",
    "format_table",
    "main",
]

#: The scenario whose recorded steps are the benchmark instances.
PRESET = "paper-4.1-leader"

#: Method keys, in report order.
METHODS = ("naive_rebuild", "dpp_resolve")

_METHOD_NAMES = {"naive_rebuild": "naive rebuild", "dpp_resolve": "DPP re-solve"}


@dataclass(frozen=True)
class Instance:
    """One recorded Problem 2 instance.

    Attributes
    ----------
    agent_id : int
        The leader whose problem this is.
    k : int
        Step of the recorded run.
    data : LeaderData
        The data solved at that step, from ``trace.leader_data(k, agent_id)``.
    """

    agent_id: int
    k: int
    data: LeaderData


def record_instances(
    steps: int = 15,
    stride: int = 3,
    agents: Sequence[int] | None = None,
    preset: str = PRESET,
) -> tuple[Scenario, LinearModel, list[Instance]]:
    """Simulate ``preset`` for ``steps`` steps and collect the instances.

    Parameters
    ----------
    steps : int, optional
        Length of the recorded run, >= 2.
    stride : int, optional
        Instances are taken at steps ``1, 1 + stride, ...`` below ``steps``.
    agents : sequence of int, optional
        Agent ids to take instances from; all agents when None.
    preset : str, optional
        Built-in scenario name.

    Returns
    -------
    scenario : Scenario
    model : LinearModel
        The discrete model (3) of ``scenario``.
    instances : list of Instance
        Ordered by step, then agent.

    Raises
    ------
    ValueError
        For ``steps < 2``, ``stride < 1`` or an unknown agent id.
    """
    if steps < 2:
        raise ValueError(f"steps must be >= 2 (step 0 is not solved), got {steps}")
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    scenario = load_preset(preset)
    ids = list(scenario.agent_ids) if agents is None else [int(i) for i in agents]
    unknown = sorted(set(ids) - set(scenario.agent_ids))
    if unknown:
        raise ValueError(f"unknown agent ids {unknown}; {preset} has {list(scenario.agent_ids)}")
    trace = simulate(scenario, steps=steps)
    instances = [
        Instance(agent_id=i, k=k, data=trace.leader_data(k, i))
        for k in range(1, steps, stride)
        for i in ids
    ]
    return scenario, build_model(scenario), instances


def simulator_problems(
    scenario: Scenario, model: LinearModel, agent_ids: Sequence[int]
) -> dict[int, LeaderProblem]:
    """Problem 2 of each agent exactly as the simulator builds it (``LeaderLaw(...).problem``).

    Parameters
    ----------
    scenario : Scenario
    model : LinearModel
    agent_ids : sequence of int

    Returns
    -------
    dict of int to LeaderProblem
    """
    return {int(i): LeaderLaw(scenario, model, int(i)).problem for i in agent_ids}


def rebuild(problem: LeaderProblem) -> LeaderProblem:
    """A new ``LeaderProblem`` with the constructor arguments of ``problem``.

    The arguments are read back from the public attributes the constructor
    stores, so the rebuilt problem is the simulator's problem, whatever
    radii or options :class:`~gfc_verify.dmpc.LeaderLaw` chose.

    Parameters
    ----------
    problem : LeaderProblem

    Returns
    -------
    LeaderProblem
    """
    p = problem
    options = {"drop": p.drop} if hasattr(p, "drop") else {}
    return LeaderProblem(
        p.G, p.H, p.N, p.alpha, p.rho, p.P, p.R, p.v_max, p.u_max, p.vo_steps, p.Ts,
        p.n_nb, p.obstacle_radii, **options,
    )


def time_naive(template: LeaderProblem, instance: Instance) -> tuple[float, float, LeaderSolution]:
    """Build a new problem, set the data and solve; time all of it.

    Parameters
    ----------
    template : LeaderProblem
        The agent's problem whose constructor arguments are reused
        (see :func:`rebuild`); it is not modified.
    instance : Instance

    Returns
    -------
    seconds : float
        Wall time of construction + ``set_data`` + ``solve``.
    build_seconds : float
        The part spent in the ``LeaderProblem`` constructor.
    solution : LeaderSolution
    """
    start = time.perf_counter()
    problem = rebuild(template)
    built = time.perf_counter()
    problem.set_data(instance.data)
    solution = problem.solve()
    end = time.perf_counter()
    return end - start, built - start, solution


def time_dpp(problem: LeaderProblem, instance: Instance) -> tuple[float, LeaderSolution]:
    """Re-solve an existing problem with new data; time ``set_data`` + ``solve``.

    Parameters
    ----------
    problem : LeaderProblem
        Built for ``instance.agent_id`` and already solved once.
    instance : Instance

    Returns
    -------
    seconds : float
    solution : LeaderSolution
    """
    start = time.perf_counter()
    problem.set_data(instance.data)
    solution = problem.solve()
    return time.perf_counter() - start, solution


def _stats_ms(seconds: list[float]) -> dict[str, float | int]:
    ms = 1e3 * np.asarray(seconds, dtype=float)
    return {
        "n": int(ms.size),
        "median_ms": float(np.median(ms)),
        "p90_ms": float(np.percentile(ms, 90)),
        "min_ms": float(ms.min()),
        "mean_ms": float(ms.mean()),
    }


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def environment() -> dict[str, str | int | None]:
    """Machine, platform and package versions the numbers were measured with.

    Returns
    -------
    dict
        ``platform``, ``machine``, ``cpu``, ``cpu_count``, ``python`` and
        the versions of numpy, scipy, cvxpy, clarabel and gfc_verify.
    """
    import clarabel
    import cvxpy
    import scipy

    import gfc_verify

    return {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "cvxpy": cvxpy.__version__,
        "clarabel": getattr(clarabel, "__version__", "unknown"),
        "gfc_verify": gfc_verify.__version__,
    }


def run_benchmark(
    repeats: int = 5,
    steps: int = 15,
    stride: int = 3,
    agents: Sequence[int] | None = None,
) -> dict:
    """Record the instances and time both methods on them, interleaved.

    Parameters
    ----------
    repeats : int, optional
        Rounds over all instances; each round solves every instance once
        with each method.
    steps, stride, agents
        As for :func:`record_instances`.

    Returns
    -------
    dict
        JSON-ready: ``setup`` (what was run), ``methods`` (per method the
        statistics of :func:`_stats_ms` and the solver status counts),
        ``naive_build_ms`` (median time in the constructor alone),
        ``ratio`` (naive/DPP of the medians and of the p90s),
        ``agreement`` (largest relative difference of the two methods'
        optimal costs) and ``environment``.
    """
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    record_start = time.perf_counter()
    scenario, model, instances = record_instances(steps, stride, agents)
    record_s = time.perf_counter() - record_start

    # One problem per agent for the DPP path, compiled by an untimed first
    # solve; one untimed naive solve warms imports and caches the same way.
    problems = simulator_problems(scenario, model, sorted({inst.agent_id for inst in instances}))
    for agent_id, problem in problems.items():
        first = next(inst for inst in instances if inst.agent_id == agent_id)
        time_dpp(problem, first)
    time_naive(problems[instances[0].agent_id], instances[0])

    times: dict[str, list[float]] = {m: [] for m in METHODS}
    build: list[float] = []
    statuses: dict[str, dict[str, int]] = {m: {} for m in METHODS}
    rel_diff: list[float] = []
    for r in range(repeats):
        gc.collect()
        for j, inst in enumerate(instances):
            order = METHODS if (r + j) % 2 == 0 else METHODS[::-1]
            sols: dict[str, LeaderSolution] = {}
            for method in order:
                if method == "naive_rebuild":
                    seconds, build_s, sols[method] = time_naive(problems[inst.agent_id], inst)
                    build.append(build_s)
                else:
                    seconds, sols[method] = time_dpp(problems[inst.agent_id], inst)
                times[method].append(seconds)
                counts = statuses[method]
                counts[sols[method].status] = counts.get(sols[method].status, 0) + 1
            a, b = (sols[m] for m in METHODS)
            if a.status in SOLVED and b.status in SOLVED:
                rel_diff.append(abs(a.cost - b.cost) / max(1.0, abs(a.cost)))

    methods = {m: {**_stats_ms(times[m]), "status": statuses[m]} for m in METHODS}
    naive, dpp = methods["naive_rebuild"], methods["dpp_resolve"]
    steps_used = sorted({inst.k for inst in instances})
    agents_used = sorted({inst.agent_id for inst in instances})
    return {
        "setup": {
            "preset": PRESET,
            "recorded_steps": steps,
            "instance_steps": steps_used,
            "agents": agents_used,
            "instances": len(instances),
            "repeats": repeats,
            "record_s": record_s,
            "interleaving": "round-robin per instance, order alternating",
        },
        "methods": methods,
        "naive_build_ms": float(1e3 * np.median(build)),
        "ratio": {
            "median": naive["median_ms"] / dpp["median_ms"],
            "p90": naive["p90_ms"] / dpp["p90_ms"],
        },
        "agreement": {
            "compared": len(rel_diff),
            "max_rel_cost_diff": float(max(rel_diff)) if rel_diff else None,
        },
        "environment": environment(),
    }


def _fmt_diff(agreement: dict) -> str:
    value = agreement["max_rel_cost_diff"]
    return "-" if value is None else f"{value:.1e}"


def format_table(result: dict) -> str:
    """The result of :func:`run_benchmark` as a small plain-text table.

    Parameters
    ----------
    result : dict

    Returns
    -------
    str
    """
    s = result["setup"]
    lines = [
        f"Problem 2 solve time on {s['preset']}: {s['instances']} recorded instances "
        f"(agents {s['agents']}, steps {s['instance_steps']}) x {s['repeats']} repeats, "
        "interleaved",
        "",
        f"{'method':16s} {'solves':>6s} {'median ms':>10s} {'p90 ms':>9s}  status",
    ]
    for m in METHODS:
        r = result["methods"][m]
        status = ", ".join(f"{k}: {v}" for k, v in sorted(r["status"].items()))
        lines.append(
            f"{_METHOD_NAMES[m]:16s} {r['n']:6d} {r['median_ms']:10.2f} {r['p90_ms']:9.2f}"
            f"  {status}"
        )
    ratio = result["ratio"]
    lines += [
        f"{'ratio naive/DPP':16s} {'':6s} {ratio['median']:10.2f} {ratio['p90']:9.2f}",
        "",
        f"naive rebuild: median {result['naive_build_ms']:.2f} ms of it in the LeaderProblem "
        "constructor (the rest is set_data + canonicalisation + solve)",
        f"cost agreement: max relative difference {_fmt_diff(result['agreement'])} "
        f"over {result['agreement']['compared']} instance pairs",
    ]
    env = result["environment"]
    lines += [
        "",
        f"machine: {env['cpu']} ({env['cpu_count']} CPUs), {env['platform']}",
        "versions: " + ", ".join(
            f"{k} {env[k]}" for k in ("python", "numpy", "scipy", "cvxpy", "clarabel", "gfc_verify")
        ),
    ]
    return "\n".join(lines)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="bench_problem2.py",
        description="Time Problem 2 on recorded instances: naive rebuild vs DPP re-solve.",
    )
    p.add_argument("--repeats", type=int, default=5, help="rounds over all instances (default 5)")
    p.add_argument("--json", type=Path, metavar="FILE", help="also write the result as JSON")
    p.add_argument("--steps", type=int, default=15,
                   help=f"length of the recorded {PRESET} run (default 15)")
    p.add_argument("--stride", type=int, default=3,
                   help="take instances every STRIDE steps from step 1 (default 3)")
    p.add_argument("--agents", type=int, nargs="+", metavar="ID",
                   help="agent ids to take instances from (default: all)")
    return p


def main(argv: Sequence[str] | None = None) -> dict:
    """Run the benchmark, print the table, optionally write JSON; return the result.

    Parameters
    ----------
    argv : sequence of str, optional
        Command-line arguments without the program name; ``sys.argv[1:]``
        when None.

    Returns
    -------
    dict
        As :func:`run_benchmark`.
    """
    args = _parser().parse_args(argv)
    result = run_benchmark(args.repeats, args.steps, args.stride, args.agents)
    print(format_table(result))
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
        print(f"\nwrote {args.json}")
    return result


if __name__ == "__main__":
    main()
