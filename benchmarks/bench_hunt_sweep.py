"""Hunt and sweep throughput, in scenarios per minute, on 1 and on 2 workers.

Usage::

    python benchmarks/bench_hunt_sweep.py [--n N] [--examples E] [--seed S]
                                          [--space FILE] [--json FILE]

Sweep
    ``gfc_verify.sweep.sweep`` of scenarios ``0 .. N-1`` (``--n``, default 24)
    of the seed into a fresh SQLite file, once with a local pool of 1 worker
    and once with 2.  The wall time includes starting the worker processes,
    as a user's sweep does.
Hunt
    Hypothesis runs one example after another, so a hunt uses one core; a
    hunt is spread over a machine as independent hunts with different seeds.
    Two hunts (seeds S and S+1) run on a process pool of 1 worker (one after
    the other) and of 2 (side by side): the same work both times.  To measure
    searching and not the luck of finding, every hunt is of
    ``obstacle_safety`` in the space with no obstacles: the claim is never
    checked, so each hunt simulates and checks exactly ``--examples``
    scenarios (default 40) and never shrinks.  Each example still runs the
    whole pipeline (draw, simulate, check every claim).

Throughput is scenarios completed divided by wall time, and the ratio
2-worker/1-worker is measured within this one run.  Nothing is asserted:
speed depends on the machine (a 2-core machine cannot exceed 2).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import tempfile
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from gfc_verify.hunt import hunt
from gfc_verify.strategies import DEFAULT_SPACE, ScenarioSpace, load_space
from gfc_verify.sweep import sweep

__all__ = ["measure_sweep", "measure_hunt", "run_benchmark", "format_table", "main"]

#: Worker counts compared, in report order.
WORKERS = (1, 2)

#: Independent hunts per measurement, one per worker at most.
HUNTS = 2


def measure_sweep(space: ScenarioSpace, n: int, seed: int, workers: int) -> dict:
    """One sweep of ``n`` scenarios into a fresh database: wall time and throughput."""
    with tempfile.TemporaryDirectory() as tmp:
        run = sweep(n, seed, Path(tmp) / "bench.sqlite", space, workers=workers,
                    progress=False)
    return {"workers": workers, "scenarios": run.ran, "errors": run.errors,
            "wall_s": run.wall_s, "per_minute": run.per_minute}


def _one_hunt(space: ScenarioSpace, examples: int, seed: int) -> int:
    result = hunt("obstacle_safety", space, max_examples=examples, seed=seed, progress=False)
    return result.examples


def measure_hunt(space: ScenarioSpace, examples: int, seed: int, workers: int) -> dict:
    """Two hunts (seeds S and S+1) on a pool of ``workers`` processes: scenarios per minute.

    The same two hunts run on 1 worker (one after the other) and on 2 (side
    by side), so the work is identical and both pay for starting processes.
    """
    no_obstacles = dataclasses.replace(space, obstacles=(0, 0))
    start = time.perf_counter()
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
        done = list(pool.map(_one_hunt, [no_obstacles] * HUNTS, [examples] * HUNTS,
                             [seed + h for h in range(HUNTS)]))
    wall = time.perf_counter() - start
    return {"workers": workers, "scenarios": sum(done), "wall_s": wall,
            "per_minute": 60.0 * sum(done) / wall}


def environment() -> dict:
    """Machine and versions the numbers were measured with."""
    import cvxpy
    import hypothesis

    import gfc_verify

    return {"platform": platform.platform(), "cpu_count": os.cpu_count(),
            "python": platform.python_version(), "cvxpy": cvxpy.__version__,
            "hypothesis": hypothesis.__version__, "gfc_verify": gfc_verify.__version__}


def run_benchmark(space: ScenarioSpace, n: int, examples: int, seed: int) -> dict:
    """Both measurements on 1 and 2 workers, and the 2/1 ratios."""
    result: dict = {"setup": {"n": n, "examples": examples, "seed": seed}}
    for kind, measure, size in (("sweep", measure_sweep, n), ("hunt", measure_hunt, examples)):
        rows = [measure(space, size, seed, w) for w in WORKERS]
        result[kind] = {"runs": rows, "ratio": rows[1]["per_minute"] / rows[0]["per_minute"]}
    result["environment"] = environment()
    return result


def format_table(result: dict) -> str:
    """The printed table: throughput per kind and worker count, and the ratio."""
    lines = [f"{'':6s} {'workers':>7s} {'scenarios':>9s} {'wall s':>8s} {'per minute':>10s}"]
    for kind in ("sweep", "hunt"):
        for row in result[kind]["runs"]:
            lines.append(f"{kind:6s} {row['workers']:7d} {row['scenarios']:9d} "
                         f"{row['wall_s']:8.1f} {row['per_minute']:10.1f}")
        lines.append(f"{kind:6s} ratio 2/1 workers: {result[kind]['ratio']:.2f}")
    env = result["environment"]
    lines.append(f"({env['cpu_count']} CPUs, {env['platform']}, Python {env['python']}, "
                 f"cvxpy {env['cvxpy']}, hypothesis {env['hypothesis']})")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> dict:
    """Run the benchmark, print the table, optionally write JSON; returns the result."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=24, help="scenarios per sweep (default 24)")
    parser.add_argument("--examples", type=int, default=40,
                        help="scenarios per hunt (default 40)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--space", type=Path, help="scenario-space TOML file (default: built-in)")
    parser.add_argument("--json", type=Path, help="also write the result here")
    args = parser.parse_args(argv)
    space = load_space(args.space) if args.space is not None else DEFAULT_SPACE
    result = run_benchmark(space, args.n, args.examples, args.seed)
    print(format_table(result))
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    return result


if __name__ == "__main__":
    main()
