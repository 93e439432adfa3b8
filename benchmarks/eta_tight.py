"""Acceptance check (b) of issue 9: eta classes of a default run against a fully tight run.

    python benchmarks/eta_tight.py DEFAULT/trace.npz TIGHT/trace.npz

Both traces come from ``gfc-verify run paper-4.1-leader`` (the second with
``--tight``).  Each solved agent-step (k, i) of each run is classified as
``eta_nonpositive`` classifies it (margin -eta, error bound from the solve,
cost tolerance as floor); the script prints the counts of both runs and
every row whose class differs, with its margins and bounds.  The two runs
are two closed loops, so a row can differ because the state differs.
"""

from __future__ import annotations

import sys
import warnings

import numpy as np

from gfc_verify.claims.accuracy import Laws, eta_bounds
from gfc_verify.claims.premises import solved
from gfc_verify.claims.verdict import classify
from gfc_verify.tolerances import COST_ATOL, COST_RTOL
from gfc_verify.trace import Trace


def classes(trace: Trace):
    scenario = trace.scenario
    ids = trace.agents_of("leader")
    cols = [trace.index(int(i)) for i in ids]
    margin = -trace.eta[:, cols]
    tol = COST_ATOL + COST_RTOL * np.abs(trace.cost[:, cols])
    bound = np.fmax(tol, eta_bounds(trace, scenario, ids, Laws(trace, scenario)))
    ok = solved(trace)[:, cols]
    cls = np.full(margin.shape, "", dtype=object)
    for k, c in np.argwhere(ok):
        cls[k, c] = classify(margin[k, c], bound[k, c])
    return ids, margin, bound, cls


def main(default_path: str, tight_path: str) -> None:
    warnings.simplefilter("ignore")
    ids, m0, b0, c0 = classes(Trace.load(default_path))
    _, m1, b1, c1 = classes(Trace.load(tight_path))
    for name, c in (("default", c0), ("tight", c1)):
        vals, counts = np.unique(c[c != ""], return_counts=True)
        print(name, dict(zip(vals.tolist(), counts.tolist(), strict=True)))
    diff = np.argwhere((c0 != c1) & (c0 != "") & (c1 != ""))
    print(f"{len(diff)} rows changed class")
    for k, c in diff:
        print(f"  k={k} agent={ids[c]}: default {c0[k, c]} (margin {m0[k, c]:.6g}, bound "
              f"{b0[k, c]:.3g}); tight {c1[k, c]} (margin {m1[k, c]:.6g}, bound {b1[k, c]:.3g})")


if __name__ == "__main__":
    main(*sys.argv[1:3])
