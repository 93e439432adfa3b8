"""Multi-claim hunt of a controller variant: every claim it makes, on the same drawn scenarios.

``gfc-verify hunt --variant NAME --claim C`` steers one search per claim.
This script draws scenarios from the hunt's own strategy
(:func:`gfc_verify.strategies.scenarios`), runs each once under the variant
(:func:`gfc_verify.hunt.evaluate`'s simulate + ``check_all``) and records
every claim's worst margin, with one Hypothesis ``target`` per claim, so a
budget of N scenarios is N examples for *each* claim the variant makes, at
the cost of one run per scenario.  It does not shrink: a violation found
here is then shrunk with ``gfc-verify hunt --variant NAME --claim C``.

Usage::

    python benchmarks/variant_hunts.py terminal-lqr leader 200 out/hunt-terminal-leader
    python benchmarks/variant_hunts.py follower-repair follower 200 out/hunt-repair-followers

Writes ``summary.json`` (per claim: examples checked, violated, closest
margin and where) and, per violated claim, the first violating scenario as
``<claim>.toml``; ``progress.log`` grows by one line per scenario.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
import warnings
from pathlib import Path

from hypothesis import HealthCheck, Phase, given, settings, target
from hypothesis import seed as hypothesis_seed

from gfc_verify.claims import check_all
from gfc_verify.dmpc import simulate
from gfc_verify.scenario.export import export_toml
from gfc_verify.strategies import DEFAULT_SPACE, FOLLOWER_SPACE, scenarios


def main(variant: str, which: str, n: int, out: Path, seed: int = 0) -> dict:
    space = FOLLOWER_SPACE if which == "follower" else DEFAULT_SPACE
    out.mkdir(parents=True, exist_ok=True)
    log = open(out / "progress.log", "w", buffering=1)
    stats: dict[str, dict] = {}
    start = time.perf_counter()
    count = [0]

    @settings(max_examples=n, deadline=None, database=None, derandomize=False,
              phases=(Phase.generate, Phase.target), suppress_health_check=list(HealthCheck))
    @hypothesis_seed(seed)
    @given(scenarios(space))
    def probe(scenario):
        count[0] += 1
        scenario = dataclasses.replace(
            scenario, controller=dataclasses.replace(scenario.controller, variant=variant))
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                trace = simulate(scenario)
                results = check_all(trace, scenario)
            except Exception as err:  # noqa: BLE001 - a crash is a finding, recorded
                stats.setdefault("_errors", {"n": 0, "last": ""})
                stats["_errors"]["n"] += 1
                stats["_errors"]["last"] = f"{type(err).__name__}: {err}"
                (out / "error.toml").write_text(export_toml(scenario))
                log.write(f"error {type(err).__name__}: {err}\n")
                return
        worst: dict[str, object] = {}
        for r in results:
            if r.verdict == "not_checked":
                continue
            w = worst.get(r.claim)
            if w is None or (r.verdict == "violated", -r.worst_margin) > (
                    w.verdict == "violated", -w.worst_margin):
                worst[r.claim] = r
        for claim, r in worst.items():
            s = stats.setdefault(claim, {"checked": 0, "violated": 0, "closest": math.inf,
                                         "closest_where": None, "closest_verdict": None})
            s["checked"] += 1
            if math.isfinite(r.worst_margin):
                target(-r.worst_margin, label=claim)
                if r.worst_margin < s["closest"]:
                    s.update(closest=r.worst_margin, closest_where=r.where,
                             closest_verdict=r.verdict, closest_scope=r.scope)
            if r.verdict == "violated":
                s["violated"] += 1
                path = out / f"{claim}.toml"
                if not path.exists():
                    path.write_text(export_toml(scenario))
        log.write(f"{count[0]} {time.perf_counter() - t0:.1f}s "
                  + " ".join(f"{c}={r.worst_margin:.3g}" for c, r in sorted(worst.items()))
                  + "\n")

    probe()
    summary = {"variant": variant, "space": which, "budget": n, "seed": seed,
               "wall_s": time.perf_counter() - start,
               "claims": {c: {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                              for k, v in s.items()} for c, s in stats.items()}}
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    return summary


if __name__ == "__main__":
    variant, which, n, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), Path(sys.argv[4])
    print(json.dumps(main(variant, which, n, out), indent=1, default=str))
