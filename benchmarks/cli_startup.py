"""CPU and wall time of gfc-verify's start: ``--help``, ``scenarios list``, a run's first step.

Usage: ``python benchmarks/cli_startup.py [--repeat 10]``.  Each command runs
in a fresh interpreter ``--repeat`` times; CPU is the child's user + system
time (``resource.getrusage(RUSAGE_CHILDREN)``), wall from spawn to exit.  For
a run, the child stops at the first simulated step (the progress callback)
and reports its CPU and the wall time since spawn.  On a shared machine, read
the medians, not the minima, and compare within one invocation.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time

# A child that runs the CLI and exits at the first step of the simulation.
_FIRST_STEP = r"""
import json, os, resource, sys, time
import gfc_verify.pipeline as pipeline
spawned = float(sys.argv[1])
def step(self, k=0):
    ru = resource.getrusage(resource.RUSAGE_SELF)
    print(json.dumps({"cpu": ru.ru_utime + ru.ru_stime, "wall": time.time() - spawned}))
    sys.stdout.flush()
    os._exit(0)
pipeline.RunProgress.step = step
from gfc_verify.cli import main
main(sys.argv[2:])
"""

COMMANDS = {
    "--help": ["-m", "gfc_verify.cli", "--help"],
    "scenarios list": ["-m", "gfc_verify.cli", "scenarios", "list"],
}
RUN = ["run", "paper-4.1", "--steps", "2", "--no-plots", "--quiet", "--out"]


def _child_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def measure(repeat: int, out: str) -> dict[str, dict[str, float]]:
    results: dict[str, dict[str, float]] = {}
    for name, argv in COMMANDS.items():
        cpu, wall = [], []
        for _ in range(repeat):
            c0, t0 = _child_cpu(), time.perf_counter()
            subprocess.run([sys.executable, *argv], check=True, stdout=subprocess.DEVNULL)
            wall.append(time.perf_counter() - t0)
            cpu.append(_child_cpu() - c0)
        results[name] = {"cpu_median_s": statistics.median(cpu), "cpu_max_s": max(cpu),
                         "wall_median_s": statistics.median(wall)}
    cpu, wall = [], []
    for _ in range(repeat):
        done = subprocess.run(
            [sys.executable, "-c", _FIRST_STEP, repr(time.time()), *RUN, out],
            check=True, capture_output=True, text=True,
        )
        row = json.loads(done.stdout.strip().splitlines()[-1])
        cpu.append(row["cpu"])
        wall.append(row["wall"])
    results["run paper-4.1: first step"] = {
        "cpu_median_s": statistics.median(cpu), "cpu_max_s": max(cpu),
        "wall_median_s": statistics.median(wall)}
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=10)
    parser.add_argument("--out", default="/tmp/gfc-verify-startup-bench")
    args = parser.parse_args()
    for name, row in measure(args.repeat, args.out).items():
        print(f"{name:28s} CPU median {row['cpu_median_s']:.3f} s (max {row['cpu_max_s']:.3f}), "
              f"wall median {row['wall_median_s']:.3f} s")


if __name__ == "__main__":
    main()
