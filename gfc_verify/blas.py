"""One BLAS thread in every command, and per worker process in hunts and sweeps.

Each agent's problem is tiny (a 6-state model, a horizon of a few steps), so
a BLAS call never has enough work for a second thread; OpenBLAS's default of
one thread per core makes idle threads spin and burns CPU a sweep's other
worker processes need.  The thread count is read once, when the BLAS library
is loaded (on numpy's import), so it must be in the environment before that:
:func:`single_threaded_blas` sets it for processes started inside it (the
sweep's spawned workers) and, when numpy is not imported yet, for this one.

Only the standard library is imported here, so the CLI can pin before numpy.
:func:`one_blas_thread` is the same limit for a process whose BLAS is loaded
already (``gfc_verify.cli.main`` called from Python, or any command once
numpy is in): threadpoolctl sets the loaded libraries to one thread and
restores their counts on exit.  Measured (a profile on 2 cores):
``scipy.linalg.expm`` of the 9x9 matrix of eq. (3) took 7.8 ms of CPU on
OpenBLAS's default two threads and 0.02 ms on one; whole runs took 0.90-0.95x
the CPU on one thread, with bitwise the same trace (tests/test_blas.py), and a
hunt 0.85x (benchmarks/RESULTS.md).  The environment alone is not enough for a
command's own process: its parser imports the command's module, and numpy
with it, before the command runs.
:func:`worker_init` is the other half of a worker process's set-up (sweeps and
ensembles): it dies with its parent; :func:`kill_workers` stops a pool's
workers at once (Ctrl-C), instead of letting them finish their tasks.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator

__all__ = ["BLAS_THREAD_VARIABLES", "single_threaded_blas", "one_blas_thread", "worker_init",
           "kill_workers"]

#: The variables OpenBLAS (numpy's and scipy's wheels), OpenMP and MKL read.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[dict[str, str]]:
    """Set each of :data:`BLAS_THREAD_VARIABLES` to 1 unless the user set it; restore on exit.

    A value already in the environment wins (a user may want more threads).
    Yields the variables in force inside the block.
    """
    added = [name for name in BLAS_THREAD_VARIABLES if name not in os.environ]
    for name in added:
        os.environ[name] = "1"
    try:
        yield {name: os.environ[name] for name in BLAS_THREAD_VARIABLES}
    finally:
        for name in added:
            os.environ.pop(name, None)


@contextlib.contextmanager
def one_blas_thread() -> Iterator[bool]:
    """Run the block with every loaded BLAS on one thread; restore the counts on exit.

    Loads numpy's and scipy's BLAS first (they are distinct libraries in the
    wheels), so that both are limited.  A BLAS variable set in the
    environment wins, as in :func:`single_threaded_blas`: the user then
    chose the count, and nothing is limited.  Yields whether it limited.
    """
    if any(name in os.environ for name in BLAS_THREAD_VARIABLES):
        yield False
        return
    import numpy  # noqa: F401 - loads numpy's BLAS, so that it is limited
    import scipy.linalg  # noqa: F401 - and scipy's
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield True


_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _watch_parent(parent: int) -> None:
    while True:
        if os.getppid() != parent:
            os._exit(1)
        time.sleep(1.0)


def worker_init(parent: int) -> None:
    """Set up a pool worker: it dies with the coordinating process and leaves Ctrl-C to it.

    A SIGKILLed coordinator cannot clean up, so each worker asks the kernel
    for SIGKILL when its parent dies (Linux ``prctl(PR_SET_PDEATHSIG)``) and,
    elsewhere or if that fails, polls its parent id once a second.  With the
    workers gone, the resource tracker sees its pipe close and exits too.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def kill_workers(pool) -> None:
    """Kill the processes of a ``concurrent.futures.ProcessPoolExecutor`` now."""
    # no public API before Python 3.14 (kill_workers); the mapping is stable since 3.2
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        if process.is_alive():
            process.kill()
