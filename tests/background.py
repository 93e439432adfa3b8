"""The suite's long subprocess builds, started when collection ends and read when needed.

The lecture build (every notebook executed under a kernel), the two Sphinx
builds, the wheel of this checkout and the downstream project's venv run are
child processes that the tests only read the output of.  Started
in a background thread as soon as pytest knows a collected test needs one
(``tests/conftest.py``: :func:`start_needed`), they run on the machine's other
core while the in-process tests run on this one; the fixture that needs the
result waits for it (:func:`result`).  Nothing is checked differently: the
same commands run, and the tests read the same files.  A job no collected
test needs is never started; one still running when the session ends is
killed with its process group.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

__all__ = ["Child", "environment", "job", "result", "run_child", "start_needed", "stop_all",
           "wheel_build"]

_JOBS: dict[str, tuple[frozenset[str], Callable[[Path], object]]] = {}
_STARTED: dict[str, Future] = {}
_DIRS: list[Path] = []
_PROCS: set[subprocess.Popen] = set()
_LOCK = threading.Lock()
_POOL: list[ThreadPoolExecutor] = []
_STOPPING = threading.Event()  # the session is ending: no job starts another process
# the environment as collection ended: a job's child starts while other tests run, and
# must not inherit what one of them set for itself (monkeypatch.setenv, BLAS pinning)
_ENVIRONMENT: dict[str, str] = {}


@dataclasses.dataclass(frozen=True, kw_only=True)
class Child:
    """A finished child process: its exit status, output and CPU seconds (user + system)."""

    args: list[str]
    returncode: int
    stdout: str
    stderr: str
    cpu: float


def job(*fixtures: str):
    """Register ``fn(directory)`` as a background job for the fixtures named ``fixtures``."""
    def register(fn):
        _JOBS[fn.__name__] = (frozenset(fixtures), fn)
        return fn
    return register


def _workdir(name: str) -> Path:
    d = Path(tempfile.mkdtemp(prefix=f"gfc-tests-{name}-"))
    _DIRS.append(d)
    return d


def environment(**extra: str) -> dict[str, str]:
    """The environment for a job's child: the session's as collection ended, plus ``extra``."""
    return {**(_ENVIRONMENT or os.environ), **extra}


def start_needed(fixturenames: set[str]) -> None:
    """Start every registered job whose fixtures a collected test uses."""
    _ENVIRONMENT.update(os.environ)
    for name, (fixtures, fn) in _JOBS.items():
        if name not in _STARTED and fixtures & fixturenames:
            if not _POOL:
                _POOL.append(ThreadPoolExecutor(max_workers=len(_JOBS),
                                                thread_name_prefix="gfc-tests-background"))
            _STARTED[name] = _POOL[0].submit(fn, _workdir(name))


def result(fn: Callable[[Path], object]):
    """The job's result: waited for when it was started, run here and now when not."""
    future = _STARTED.get(fn.__name__)
    return future.result() if future is not None else fn(_workdir(fn.__name__))


def run_child(argv: list[str], **popen) -> Child:
    """Run ``argv`` in its own process group to the end; its CPU seconds come from the
    kernel's accounting of that one child (and the descendants it waited for), so that
    other work running at the same time is not counted."""
    # the child's temporary files (a kernel's connection file among them) go to a
    # directory of the session's, removed with the others even when stop_all kills the
    # child before it could remove them itself
    popen["env"] = {**(popen.get("env") or environment()), "TMPDIR": str(_workdir("tmp"))}
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        with _LOCK:
            if _STOPPING.is_set():
                raise RuntimeError(f"the test session ended before {argv[:4]} could start")
            proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=out, stderr=err,
                                    start_new_session=True, **popen)
            _PROCS.add(proc)
        try:
            _, status, usage = os.wait4(proc.pid, 0)
        finally:
            with _LOCK:
                _PROCS.discard(proc)
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        return Child(args=list(argv), returncode=proc.returncode,
                     stdout=out.read().decode("utf-8", errors="replace"),
                     stderr=err.read().decode("utf-8", errors="replace"),
                     cpu=usage.ru_utime + usage.ru_stime)


def stop_all() -> None:
    """Kill the jobs still running (with their process groups) and remove their directories."""
    with _LOCK:
        _STOPPING.set()
        procs = list(_PROCS)
    for proc in procs:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    for pool in _POOL:
        pool.shutdown(wait=True)
    for d in _DIRS:
        shutil.rmtree(d, ignore_errors=True)


@job("gfc_wheel")
def wheel_build(tmp: Path) -> tuple[Child, Path]:
    """``pip wheel`` of a copy of this checkout (no network, no build isolation), as
    ``pip wheel .`` builds it: the package and, through setup.py, the course; (the
    finished process, the directory the wheel is written to)."""
    root = Path(__file__).resolve().parent.parent
    src = tmp / "src"  # a copy: building writes build/ and *.egg-info
    src.mkdir()
    for name in ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md"):
        shutil.copy(root / name, src / name)
    for name in ("gfc_verify", "lectures", "proofs"):
        shutil.copytree(root / name, src / name,
                        ignore=shutil.ignore_patterns("__pycache__", "course"))
    env = {k: v for k, v in environment().items() if k != "PYTHONPATH"}
    env["PIP_NO_INDEX"] = "1"  # nothing may be downloaded
    return run_child([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                      "-q", "-w", str(tmp / "dist"), str(src)], env=env, cwd=tmp), tmp / "dist"
