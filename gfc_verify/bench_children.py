"""gfc-verify bench's measurements in child processes: a baseline checkout's runs, the first step.

:func:`baseline_comparison` runs the same commands under a baseline
checkout (a temporary git worktree of a commit) and this one, and
:func:`first_step` the CPU from the command to the end of a run's first
solving step, with and without stored conic maps
(:mod:`gfc_verify.problems.map_store`).  Both measure CPU of child
processes (user + system, ``resource.getrusage``), so a loaded machine
changes their wall time, not their ratios.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

__all__ = ["baseline_comparison", "FIRST_STEP_COMMAND", "FIRST_STEP_TARGET",
           "FIRST_STEP_CHILD", "first_step"]


# ------------------------------------------------------------- baseline
_CHILD = (
    "import sys, warnings, dataclasses, tempfile, pathlib\n"
    "from gfc_verify.warning_filters import ignore_solver_chatter\n"
    "ignore_solver_chatter()\n"
    "what = sys.argv[1]\n"
    "if what == 'run':\n"
    "    import gfc_verify.cli\n"
    "    # one run, not an ensemble, in a version that has them (its own files say)\n"
    "    cli = pathlib.Path(gfc_verify.cli.__file__).parent\n"
    "    one = any('--replicas' in f.read_text() for f in cli.glob('cli*.py'))\n"
    "    argv = ['run', sys.argv[2], '--no-plots', '--out', sys.argv[3]]\n"
    "    sys.exit(gfc_verify.cli.main(argv + (['--replicas', '1'] if one else [])))\n"
    "from gfc_verify.strategies import DEFAULT_SPACE\n"
    "space = dataclasses.replace(DEFAULT_SPACE, obstacles=(0, 0))\n"
    "n = int(sys.argv[2])\n"
    "if what == 'hunt':\n"
    "    from gfc_verify.hunt import hunt\n"
    "    hunt('obstacle_safety', space, max_examples=n, seed=0, progress=False)\n"
    "else:\n"
    "    from gfc_verify.sweep.executor import sweep\n"
    "    sweep(n, 0, pathlib.Path(sys.argv[3]) / 'b.sqlite', space, workers=1,"
    " progress=False)\n"
)


def _child_cpu(python: str, pythonpath: str, args: list[str]) -> dict:
    """CPU and wall seconds of one child process running :data:`_CHILD` with ``args``."""
    env = {**os.environ, "PYTHONPATH": pythonpath, "CI": "true"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        argv = [a.replace("{tmp}", tmp) for a in args]
        proc = subprocess.run([python, "-c", _CHILD, *argv], cwd=tmp, env=env,
                              capture_output=True, text=True, timeout=3600)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"cpu_s": cpu, "wall_s": wall, "returncode": proc.returncode,
            "stderr": proc.stderr[-500:] if proc.returncode not in (0, 1) else ""}


def _repo() -> Path:
    return Path(__file__).resolve().parent.parent


def _resolve_baseline(spec: str, workdir: Path) -> tuple[str, str]:
    """(python, PYTHONPATH) of the comparison version: a python, a venv, or a git revision."""
    path = Path(spec)
    if path.is_dir() and (path / "bin" / "python").exists():
        return str(path / "bin" / "python"), ""
    if path.is_file() and os.access(path, os.X_OK):
        return str(path), ""
    archive = subprocess.run(["git", "-C", str(_repo()), "archive", spec], capture_output=True)
    if archive.returncode != 0:
        raise ValueError(f"--baseline {spec}: not a python, a venv, or a git revision "
                         f"({archive.stderr.decode(errors='replace').strip()})")
    subprocess.run(["tar", "-x", "-C", str(workdir)], input=archive.stdout, check=True)
    # the revision's package on the current interpreter (same dependencies)
    return sys.executable, str(workdir)


def baseline_comparison(baseline: str | None, quick: bool = False) -> dict:
    """End-to-end CPU and hunt/sweep throughput per CPU second, this version vs ``baseline``.

    The run is one run (``--replicas 1`` where the version has ensembles), so
    both versions do the same work; the current version's children use the
    map store as a user's runs do (warm after the first).

    Parameters
    ----------
    baseline : str or None
        A python executable or venv of the comparison version, or a git
        revision of this repository (extracted to a temporary directory and
        run on the current interpreter).  None: nothing is measured.
    quick : bool, optional
        Tiny hunts and sweeps (for tests).

    Returns
    -------
    dict
        ``{"measured": False, "reason": ...}``, or per measurement
        (``run``, ``hunt``, ``sweep``) the ``current`` and ``baseline`` child
        runs and ``ratio`` (baseline CPU / current CPU: > 1 is faster now).
    """
    if baseline is None:
        return {"measured": False, "reason": "no --baseline given"}
    here = str(_repo())
    jobs = {"run": ["run", "paper-4.1-leader", "{tmp}"],
            "hunt": ["hunt", "2" if quick else "12"],
            "sweep": ["sweep", "2" if quick else "12", "{tmp}"]}
    out: dict = {"measured": True, "baseline": baseline}
    with tempfile.TemporaryDirectory() as work:
        python, path = _resolve_baseline(baseline, Path(work))
        for name, args in jobs.items():
            # interleaved: baseline, current, baseline, current; best of two each
            runs = {"baseline": [], "current": []}
            for _ in range(1 if quick else 2):
                runs["baseline"].append(_child_cpu(python, path, args))
                runs["current"].append(_child_cpu(sys.executable, here, args))
            best = {k: min(v, key=lambda r: r["cpu_s"]) for k, v in runs.items()}
            out[name] = {**best, "ratio": best["baseline"]["cpu_s"] / best["current"]["cpu_s"]}
    return out


# ----------------------------------------------------------- first step
#: The command :func:`first_step` times, cut at the end of its first solving step.
FIRST_STEP_COMMAND = ("run", "paper-4.1-leader", "--steps", "2", "--no-plots", "--quiet",
                      "--replicas", "1")

#: CPU seconds from the command to the end of its first step, structures stored.
FIRST_STEP_TARGET = 0.3

#: A child running ``gfc-verify ARGV`` that prints, at the end of the first round
#: of solving steps (every agent's ``law.step`` with a solve), ``FIRST_STEP``, the
#: CPU seconds since the process started and whether CVXPY was imported, and exits.
FIRST_STEP_CHILD = (
    "import os, sys, time\n"
    "import gfc_verify.dmpc as dmpc\n"
    "import gfc_verify.laws.paper as paper\n"
    "laws, calls = [], []\n"
    "make = dmpc.make_law\n"
    "def make_law(*a, **k):\n"
    "    laws.append(make(*a, **k))\n"
    "    return laws[-1]\n"
    "dmpc.make_law = make_law\n"
    "step = paper.LeaderLaw.step\n"
    "def first_step(self, *a, **k):\n"
    "    out = step(self, *a, **k)\n"
    "    if a[3] and len(calls) < len(laws):\n"
    "        calls.append(0)\n"
    "        if len(calls) == len(laws):\n"
    "            print('FIRST_STEP', time.process_time(), 'cvxpy' in sys.modules, flush=True)\n"
    "            os._exit(0)\n"
    "    return out\n"
    "paper.LeaderLaw.step = first_step\n"
    "from gfc_verify.cli import main\n"
    "main(sys.argv[1:])\n"
)


def _first_step_child(store: str, out: str, argv=FIRST_STEP_COMMAND) -> dict:
    env = {**os.environ, "GFC_VERIFY_CACHE_DIR": store}
    proc = subprocess.run([sys.executable, "-c", FIRST_STEP_CHILD, *argv, "--out", out],
                          env=env, capture_output=True, text=True, timeout=600)
    line = next((x for x in proc.stdout.splitlines() if x.startswith("FIRST_STEP")), None)
    if line is None:
        return {"cpu_s": None, "cvxpy_imported": None, "returncode": proc.returncode,
                "stderr": proc.stderr[-500:]}
    _, cpu, imported = line.split()
    return {"cpu_s": float(cpu), "cvxpy_imported": imported == "True",
            "returncode": proc.returncode}


def first_step(repeats: int = 3) -> dict:
    """CPU from the command to the end of its first solving step, maps stored or not.

    :data:`FIRST_STEP_COMMAND` in child processes (:data:`FIRST_STEP_CHILD`):
    ``uncached`` with an empty map store each time (CVXPY builds and compiles
    every structure), ``cached`` with a store warmed by one untimed run
    (:mod:`gfc_verify.problems.map_store`), interleaved; the median of each.

    Returns
    -------
    dict
        ``command``, ``uncached`` and ``cached``: ``cpu_s`` (median),
        ``cpu_runs`` and ``cvxpy_imported`` (whether CVXPY was imported by
        the end of the first step, in every run).
    """
    runs: dict[str, list] = {"uncached": [], "cached": []}
    with tempfile.TemporaryDirectory() as store, tempfile.TemporaryDirectory() as out:
        _first_step_child(store, out)
        for _ in range(repeats):
            with tempfile.TemporaryDirectory() as empty:
                runs["uncached"].append(_first_step_child(empty, out))
            runs["cached"].append(_first_step_child(store, out))
    result: dict = {"command": "gfc-verify " + " ".join(FIRST_STEP_COMMAND)}
    for name, rows in runs.items():
        cpu = [r["cpu_s"] for r in rows if r["cpu_s"] is not None]
        result[name] = {"cpu_s": float(np.median(cpu)) if cpu else None, "cpu_runs": cpu,
                        "cvxpy_imported": [r["cvxpy_imported"] for r in rows],
                        "failed": [r for r in rows if r["cpu_s"] is None]}
    return result
