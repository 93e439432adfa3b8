"""One BLAS thread per worker process in hunts and sweeps (issue 12, item 2).

Each agent's problem is tiny (a 6-state model, a horizon of a few steps), so
a BLAS call never has enough work for a second thread; OpenBLAS's default of
one thread per core makes idle threads spin and burns CPU a sweep's other
worker processes need.  The thread count is read once, when the BLAS library
is loaded (on numpy's import), so it must be in the environment before that:
:func:`single_threaded_blas` sets it for processes started inside it (the
sweep's spawned workers) and, when numpy is not imported yet, for this one.

Only the standard library is imported here, so the CLI can pin before numpy.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

__all__ = ["BLAS_THREAD_VARIABLES", "single_threaded_blas"]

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
