"""Per-step cost of grouped swarms against the number of UAVs, with and without pruning.

Usage::

    python benchmarks/bench_swarm.py [--sizes 20 50 100] [--steps 12] [--out benchmarks/swarm]
                                     [--dense]

For each size n (``gfc_verify.scenario.generate.grouped_swarm``) and each
``controller.prune`` rule it simulates ``--steps`` steps and times every step
with the process's CPU clock (``time.process_time``, robust to other load on
the machine) and the wall clock.  Steps 0 and 1 are reported apart: step 0
applies the hold plan without solving and step 1 pays each agent's first
solve, which includes CVXPY's compilation.  The per-step figure is the median
of steps 2.. (solves only).  Writes ``swarm.json``, ``swarm.md`` and
``swarm.png`` into ``--out`` and prints the table.  Interleaves the rules per
size, so a change in machine load hits both alike; the load average is
recorded.  ``--dense`` replaces the generator's local topology by the complete
collision graph (complete communication, ``collision_set = "communication"``:
every UAV avoids every other), where the unpruned problem grows with n.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
import warnings
from pathlib import Path

import numpy as np

from gfc_verify.dmpc import simulate
from gfc_verify.scenario.generate import grouped_swarm
from gfc_verify.scenario.schema import TopologySpec


def time_run(n: int, steps: int, prune: str, dense: bool = False) -> dict:
    scenario = grouped_swarm(n, steps=steps, prune=prune)
    if dense:
        ids = scenario.agent_ids
        scenario = dataclasses.replace(
            scenario,
            topology=TopologySpec(tuple((a, b) for a in ids for b in ids if a < b),
                                  scenario.topology.neighbours_edges),
            controller=dataclasses.replace(scenario.controller, collision_set="communication"))
    cpu, wall = [time.process_time()], [time.perf_counter()]

    def tick(_k: int) -> None:
        cpu.append(time.process_time())
        wall.append(time.perf_counter())

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trace = simulate(scenario, progress=tick)
    dc, dw = np.diff(cpu), np.diff(wall)
    statuses, counts = np.unique(trace.status, return_counts=True)
    return {
        "n": n, "prune": prune, "steps": steps, "dense": dense,
        "first_solve_step_cpu_s": float(dc[1]),
        "step_cpu_s": float(np.median(dc[2:])), "step_wall_s": float(np.median(dw[2:])),
        "cpu_per_agent_step_ms": 1e3 * float(np.median(dc[2:])) / n,
        "rows_pruned_per_step": float(trace.pruning["rows"][2:].sum(axis=1).mean()),
        "binding_mean": float(trace.pruning["binding"][2:].mean()),
        "neighbours_mean": float(np.mean([len(v) for v in trace.neighbours.values()])),
        "statuses": {str(s): int(c) for s, c in zip(statuses, counts, strict=True)},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[20, 50, 100])
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--out", type=Path, default=Path("benchmarks/swarm"))
    ap.add_argument("--dense", action="store_true", help="complete collision graph")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    load = [os.getloadavg()[0]]
    for n in args.sizes:
        for prune in ("off", "implied"):
            rows.append(time_run(n, args.steps, prune, args.dense))
            r = rows[-1]
            print(f"n={n:4d} prune={prune:8s} step {r['step_cpu_s'] * 1e3:8.1f} ms CPU "
                  f"({r['cpu_per_agent_step_ms']:.2f} ms/agent), first-solve step "
                  f"{r['first_solve_step_cpu_s']:.2f} s CPU", flush=True)
            load.append(os.getloadavg()[0])
    result = {"rows": rows, "load_average": load, "cpus": os.cpu_count()}
    (args.out / "swarm.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    lines = ["| UAVs | prune | step CPU ms | ms per agent-step | first-solve step CPU s "
             "| collision rows left out per step | neighbours | could bind |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['n']} | {r['prune']} | {r['step_cpu_s'] * 1e3:.0f} | "
                     f"{r['cpu_per_agent_step_ms']:.2f} | {r['first_solve_step_cpu_s']:.1f} | "
                     f"{r['rows_pruned_per_step']:.0f} | {r['neighbours_mean']:.1f} | "
                     f"{r['binding_mean']:.2f} |")
    lines.append(f"\nLoad average during the run: {', '.join(f'{x:.1f}' for x in load)} "
                 f"on {os.cpu_count()} CPUs.")
    (args.out / "swarm.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.5))
    for prune, marker in (("off", "o"), ("implied", "s")):
        sel = [r for r in rows if r["prune"] == prune]
        ax.plot([r["n"] for r in sel], [r["step_cpu_s"] * 1e3 for r in sel], marker=marker,
                label=f"prune = {prune}")
    ax.set_xlabel("UAVs")
    ax.set_ylabel("CPU per closed-loop step (ms)")
    ax.set_title("Grouped swarms" + (", complete collision graph" if args.dense else "")
                 + ": cost per step")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out / "swarm.png", dpi=120)


if __name__ == "__main__":
    main()
