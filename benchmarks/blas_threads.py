"""CPU of a short sweep and hunt with BLAS pinned to one thread against OpenBLAS's default.

Usage: ``python benchmarks/blas_threads.py [--n 4] [--workers 2] [--examples 6] [--rounds 2]``.

Runs ``gfc-verify sweep --n N --workers W`` into a fresh database and
``gfc-verify hunt --claim obstacle_safety --max-examples E`` in the default
space without obstacles (the claim is never checked, so the hunt runs
exactly E scenarios and never shrinks), alternately with the default (the CLI
pins BLAS to one thread, ``gfc_verify/blas.py``) and with every BLAS variable
set to the number of CPUs (OpenBLAS's own default, what they did before the
pinning), ``--rounds`` times each, interleaved so that both see the same
machine load.  CPU is user + system of the whole process tree
(``RUSAGE_CHILDREN``); the ratio is of the sums over rounds.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from gfc_verify.blas import BLAS_THREAD_VARIABLES
from gfc_verify.strategies import DEFAULT_SPACE, space_toml


def _cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def run_once(command: list[str], threads: int | None) -> tuple[float, float]:
    env = {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_VARIABLES}
    if threads is not None:
        env.update(dict.fromkeys(BLAS_THREAD_VARIABLES, str(threads)))
    c0, t0 = _cpu(), time.perf_counter()
    subprocess.run([sys.executable, "-m", "gfc_verify.cli", *command], check=True, env=env,
                   stdout=subprocess.DEVNULL)
    return _cpu() - c0, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=4)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--examples", type=int, default=6)
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    modes = (("default", cores), ("pinned", None))  # None: the CLI's own pinning
    total = {(job, mode): [0.0, 0.0] for job in ("sweep", "hunt") for mode, _ in modes}
    with tempfile.TemporaryDirectory() as tmp:
        space = Path(tmp) / "space.toml"
        space.write_text(space_toml(replace(DEFAULT_SPACE, obstacles=(0, 0))), encoding="utf-8")
        for r in range(args.rounds):
            for mode, threads in modes:
                jobs = {
                    "sweep": ["sweep", "--n", str(args.n), "--workers", str(args.workers),
                              "--db", f"{tmp}/{r}-{mode}.sqlite", "--quiet"],
                    "hunt": ["hunt", "--claim", "obstacle_safety", "--space", str(space),
                             "--max-examples", str(args.examples), "--seed", str(r),
                             "--no-plots", "--quiet", "--out", f"{tmp}/hunt-{r}-{mode}"],
                }
                for job, command in jobs.items():
                    cpu, wall = run_once(command, threads)
                    total[job, mode][0] += cpu
                    total[job, mode][1] += wall
                    print(f"round {r}: {job:5s} {mode:7s} ({threads or 1} BLAS threads) "
                          f"CPU {cpu:7.2f} s  wall {wall:7.2f} s", flush=True)
    for job in ("sweep", "hunt"):
        (cpu_p, wall_p), (cpu_d, wall_d) = total[job, "pinned"], total[job, "default"]
        print(f"{job}: pinned / default CPU {cpu_p / cpu_d:.2f}, wall {wall_p / wall_d:.2f}")
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
