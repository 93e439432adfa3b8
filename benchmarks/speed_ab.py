"""CPU of whole commands on several source trees, interleaved: ratios, not seconds.

Usage::

    python benchmarks/speed_ab.py --tree base=/path/to/old --tree new=. [--repeats 3]
        [--json out.json]

Each tree is a checkout of gfc_verify (its root put first on ``PYTHONPATH``).
Every round runs each command once on every tree, the trees' order rotated
from round to round, so that all see the same machine load; CPU is user +
system of the child process (``RUSAGE_CHILDREN``).  Reported: for each
command and tree, the CPU summed over rounds, and its ratio to the first
tree's and to the previous tree's (sums over rounds, and the range of the
per-round ratios).  The commands:

* ``run``: ``gfc-verify run paper-4.1-leader --no-plots --replicas 1``
  (100 steps, every claim);
* ``hunt``: ``gfc-verify hunt --claim eta_nonpositive --max-examples 4
  --no-plots --replicas 1`` (seed 0: 2 examples to a counterexample, then
  shrinking, about 50 in all; the number of examples is printed so that a
  tree doing other work shows).

Then, in this process, the CPU of writing the run's trace compressed and
uncompressed (``Trace.save``), interleaved, with both file sizes (only when
the last tree's ``Trace.save`` takes ``compress``).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

COMMANDS = {
    "run": ["run", "paper-4.1-leader", "--no-plots", "--replicas", "1", "--quiet"],
    "hunt": ["hunt", "--claim", "eta_nonpositive", "--max-examples", "4", "--no-plots",
             "--replicas", "1", "--quiet"],
}


def _cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def run_once(tree: Path, command: list[str], out: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env.pop(name, None)  # each tree's own threading, as a user gets it
    c0, t0 = _cpu(), time.perf_counter()
    subprocess.run([sys.executable, "-m", "gfc_verify.cli", *command, "--out", str(out)],
                   check=True, env=env, cwd=tree, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    result = {"cpu_s": _cpu() - c0, "wall_s": time.perf_counter() - t0}
    summary = out / "hunt.json"
    if summary.exists():
        result["examples"] = json.loads(summary.read_text())["examples"]
    return result


def save_cpu(trace_path: Path, repeats: int) -> dict:
    from gfc_verify.trace import Trace

    trace = Trace.load(trace_path)
    cpu = {"compressed": 0.0, "uncompressed": 0.0}
    size = {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeats):
            for label in (("compressed", "uncompressed") if r % 2 else
                          ("uncompressed", "compressed")):
                c0 = time.process_time()
                path = trace.save(Path(tmp) / f"{label}.npz", compress=label == "compressed")
                cpu[label] += time.process_time() - c0
                size[label] = path.stat().st_size
    return {"repeats": repeats, "cpu_s": cpu, "bytes": size,
            "ratio_uncompressed_over_compressed": cpu["uncompressed"] / cpu["compressed"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tree", action="append", required=True, metavar="NAME=PATH")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--commands", default="run,hunt")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    trees = [(n, Path(p).resolve()) for n, p in (t.split("=", 1) for t in args.tree)]
    commands = args.commands.split(",")
    load = [os.getloadavg()[0]]
    rows: dict[str, dict[str, list[dict]]] = {c: {n: [] for n, _ in trees} for c in commands}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            order = trees[r % len(trees):] + trees[:r % len(trees)]
            for command in commands:
                for name, path in order:
                    out = Path(tmp) / f"{command}-{name}-{r}"
                    rows[command][name].append(run_once(path, COMMANDS[command], out))
                    print(f"round {r} {command} {name}: {rows[command][name][-1]}", flush=True)
            load.append(os.getloadavg()[0])
        last = Path(tmp) / f"run-{trees[-1][0]}-0" / "trace.npz"
        sys.path.insert(0, str(trees[-1][1]))
        saving = save_cpu(last, 10) if "run" in commands and last.exists() else None
    report = {"load_average": load, "repeats": args.repeats, "commands": {}}
    names = [n for n, _ in trees]
    for command in commands:
        res = {}
        for i, name in enumerate(names):
            cpu = [x["cpu_s"] for x in rows[command][name]]
            entry = {"cpu_s": cpu, "cpu_sum_s": sum(cpu)}
            for ref_label, ref in (("vs_first", names[0]), ("vs_previous", names[max(i - 1, 0)])):
                ref_cpu = [x["cpu_s"] for x in rows[command][ref]]
                per = [a / b for a, b in zip(cpu, ref_cpu, strict=True)]
                entry[ref_label] = {"ratio": sum(cpu) / sum(ref_cpu), "min": min(per),
                                    "max": max(per)}
            if "examples" in rows[command][name][0]:
                entry["examples"] = [x["examples"] for x in rows[command][name]]
            res[name] = entry
        report["commands"][command] = res
    report["trace_save"] = saving
    print(json.dumps(report, indent=2))
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
