"""A seeded sample of single-agent scenarios under ``terminal-lqr`` and the paper's law.

Before the terminal design refused what it cannot reach, a sample of 40
single-agent scenarios had 12 infeasible at every step under ``terminal-lqr``
(its X_f collapsed to a point) and solved under the paper's law.  This module
re-draws such a sample from the hunt's own strategy
(:func:`gfc_verify.strategies.sample_scenario`, :data:`SPACE`, seed
:data:`SEED`, indices 0 .. :data:`SIZE` - 1) and runs every scenario under
both laws (:func:`gfc_verify.dmpc.simulate`, no claims): refused at load
(with the field and reason of the refusal), the number of failed solves,
whether every step failed, whether the tracking error settles into its
band (:func:`gfc_verify.metrics.run.leader_metrics`), and which of the
variant's hypotheses the scenario does not meet.  The records are
committed in :data:`DATA_FILE`; ``proofs/variant-terminal-lqr.md`` quotes
them as a generated table (``<!--q:table terminal-lqr-sample-->``, checked by
:mod:`gfc_verify.quoted`).  Regenerate (a few minutes on a shared machine)::

    python -m gfc_verify.variants.single_agent_sample --write
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gfc_verify.strategies import REFERENCES, ScenarioSpace

__all__ = ["SPACE", "SEED", "SIZE", "LAWS", "DATA_FILE", "run_one", "summarise", "render",
           "load", "main"]

ROOT = Path(__file__).resolve().parents[2]
DATA_FILE = ROOT / "proofs" / "terminal_lqr_sample.json"

#: One leader, every reference kind of the generator (cruising at the bound and
#: input spikes among them), the default space's obstacles, modest run lengths.
SPACE = ScenarioSpace(agents=(1, 1), references=REFERENCES, steps=(20, 30))
SEED = 0
SIZE = 40
#: The laws compared: the variant, and the paper's scheme.
LAWS = ("terminal-lqr", "paper")


def run_one(index: int) -> dict:
    """Scenario ``index`` of the sample under each law of :data:`LAWS`."""
    from gfc_verify.dmpc import simulate
    from gfc_verify.metrics.run import leader_metrics
    from gfc_verify.problems.solver import SOLVED
    from gfc_verify.strategies import sample_scenario
    from gfc_verify.variants import get_variant
    from gfc_verify.variants.hypotheses import check_hypotheses

    base = sample_scenario(SPACE, SEED, index)
    record: dict = {"index": index, "steps": base.simulation.steps,
                    "obstacles": len(base.obstacles),
                    "reference_segments": len(getattr(base.reference, "segments", ()) or ())}
    for law in LAWS:
        sc = dataclasses.replace(base, controller=dataclasses.replace(base.controller,
                                                                      variant=law))
        refusal = get_variant(law).refusal(sc)
        if refusal is not None:
            record[law] = {"refused": True, "field": refusal[0], "reason": refusal[1]}
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            trace = simulate(sc)
        status = np.asarray(trace.status)
        # k = 0 under the "hold" rule is no solve
        solves = status != "initial_plan"
        failed = solves & ~np.isin(status, SOLVED)
        m = leader_metrics(trace, sc)
        record[law] = {"refused": False, "solves": int(solves.sum()),
                       "failed": int(failed.sum()),
                       "all_failed": bool(solves.any() and failed[solves].all()),
                       "settled": m.t_tracking is not None, "t_tracking": m.t_tracking,
                       "final_error": float(m.e_t[-1]),
                       "unmet_hypotheses": [h.name for h in check_hypotheses(sc) if not h.met]}
    return record


def summarise(records: Sequence[dict]) -> dict[str, dict[str, int]]:
    """Per law: scenarios, refused at load, with a failed solve, failed at every step, settled."""
    out = {}
    for law in LAWS:
        rs = [r[law] for r in records]
        ran = [r for r in rs if not r["refused"]]
        out[law] = {"scenarios": len(rs), "refused": len(rs) - len(ran),
                    "some_failed": sum(r["failed"] > 0 for r in ran),
                    "all_failed": sum(r["all_failed"] for r in ran),
                    "settled": sum(r["settled"] for r in ran)}
    return out


def render(data: dict) -> list[str]:
    """The proof file's table of the sample (table rows only: a quoted table)."""
    records = data["records"]
    counts = summarise(records)
    lines = ["| law | scenarios | refused at load (field) | with a failed solve | failed at "
             "every step | of those, NOT met | settled |", "|---|---|---|---|---|---|---|"]
    for law in LAWS:
        c = counts[law]
        fields = sorted({r[law]["field"] for r in records if r[law]["refused"]})
        stuck = [r[law] for r in records if not r[law]["refused"] and r[law]["all_failed"]]
        unmet = sorted({n for r in stuck for n in r["unmet_hypotheses"]})
        outside = (f"{sum(bool(r['unmet_hypotheses']) for r in stuck)} "
                   f"({', '.join(unmet)})" if unmet else str(0))
        lines.append(f"| `{law}` | {c['scenarios']} | {c['refused']}"
                     f"{' (' + ', '.join(fields) + ')' if fields else ''} | "
                     f"{c['some_failed']} | {c['all_failed']} | {outside} | {c['settled']} |")
    return lines


def load(path: Path = DATA_FILE) -> dict:
    """The committed records."""
    return json.loads(path.read_text(encoding="utf-8"))


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m gfc_verify.variants.single_agent_sample [--write]``."""
    p = argparse.ArgumentParser(prog="python -m gfc_verify.variants.single_agent_sample",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--write", action="store_true", help=f"run the sample, rewrite "
                   f"{DATA_FILE.name}")
    args = p.parse_args(argv)
    if args.write:
        data = {"generated_by": "python -m gfc_verify.variants.single_agent_sample --write",
                "seed": SEED, "size": SIZE, "laws": list(LAWS),
                "records": [run_one(i) for i in range(SIZE)]}
        DATA_FILE.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    print("\n".join(render(load())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
