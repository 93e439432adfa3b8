"""The adversary's hunts of a variant's claims, recorded for its proof file.

Each entry of :data:`HUNTS` is one ``gfc-verify hunt --variant NAME --claim
CLAIM --space FILE`` (the command itself, through :func:`gfc_verify.cli.main`,
not a side script) over one of the adversary spaces in
``tests/data/spaces/adversary_*.toml``: agents at rest with k = 0 solved,
small and large Ts with N from 2 to 15, a reference cruising at the bounds,
tightly packed follower groups with random communication graphs,
("deaf") random graphs only, outside the separation variant's coverage, and
the generator's adversary features (:data:`FEATURE_SPACES`: head-on swaps,
corridors, reference spikes and cruising at the bound, cross-group edges).
A found counterexample's replay is an ensemble of :data:`REPLICAS` runs, so
the pinned file is robust or marked FRAGILE (:func:`gfc_verify.hunt.write_hunt`);
a variant that refuses every drawn scenario at load gives a record of 0
scenarios and the refusals, not a crash.  The hunt's
``hunt.json`` is reduced to the scenarios tried, whether a counterexample was
found, its (or the closest) margin and where, whether it was certified and robust;
the records are committed in :data:`DATA_FILE`, and each proof file quotes
them as a generated table (``<!--q:table hunts-NAME-->``, checked by
:mod:`gfc_verify.quoted`).  Regenerate (small budgets: a shared machine)::

    python -m gfc_verify.variants.hunts --write [--variant NAME] [--space NAME] [--missing] \
        [--max-examples 8] [--within]

``--within`` runs :data:`WITHIN_HUNTS` with ``gfc-verify hunt --within-hypotheses``
(default budget :data:`WITHIN_MAX_EXAMPLES`): drawn scenarios outside the variant's
hypotheses are skipped and counted, so what is found is a counterexample to the
theorem as stated.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

__all__ = ["HUNTS", "WITHIN_HUNTS", "SPACES", "FEATURE_SPACES", "REPLICAS", "DATA_FILE",
           "PINS", "MAX_EXAMPLES", "WITHIN_MAX_EXAMPLES", "hunt", "unmet_hypotheses",
           "refresh_unmet", "write_index", "render", "load", "main"]

ROOT = Path(__file__).resolve().parents[2]
DATA_FILE = ROOT / "proofs" / "hunts.json"
#: Where found counterexamples are pinned, one directory per variant (apart from the
#: curated indexes of tests/counterexamples/, which write_index must never overwrite).
PINS = ROOT / "tests" / "counterexamples" / "hunts"

#: The adversary spaces, by short name (files under tests/data/spaces/).
SPACES = {
    "rest": "tests/data/spaces/adversary_rest.toml",
    "sampling": "tests/data/spaces/adversary_sampling.toml",
    "bounds": "tests/data/spaces/adversary_bounds.toml",
    "crowd": "tests/data/spaces/adversary_crowd.toml",
    "deaf": "tests/data/spaces/adversary_deaf.toml",
    "swap": "tests/data/spaces/adversary_swap.toml",
    "corridor": "tests/data/spaces/adversary_corridor.toml",
    "spike": "tests/data/spaces/adversary_spike.toml",
    "cross": "tests/data/spaces/adversary_cross.toml",
}

#: The spaces built on the generator's adversary features (head-on swaps,
#: corridors, reference spikes and cruising at the bound, cross-group edges),
#: hunted on every variant.
FEATURE_SPACES = ("swap", "corridor", "spike", "cross")

#: Replicas of a found counterexample's replay: it is pinned as robust only if
#: violated in all of them, otherwise pinned marked FRAGILE (gfc_verify.hunt).
REPLICAS = 3

#: Scenarios per hunt (the search; shrinking comes on top, at most 30 s).
MAX_EXAMPLES = 8

#: (variant, claim, space): the claims of each variant's theorem on every space.
HUNTS: tuple[tuple[str, str, str], ...] = (
    *(("separation", claim, space)
      for claim in ("collision_safety", "recursive_feasibility", "ray_clearance")
      for space in ("rest", "sampling", "bounds", "crowd")),
    # outside (Cov) by construction: the hunt must be able to find what the theorem excludes
    ("separation", "collision_safety", "deaf"),
    # the same adversary against the variants separation repairs (E14: no follower-leader row)
    *((v, "collision_safety", space) for v in ("exact-vo", "terminal-repair")
      for space in ("rest", "crowd")),
    # terminal-lqr: Theorem TL's feasibility and terminal invariance, its safety
    *(("terminal-lqr", claim, space)
      for claim in ("recursive_feasibility", "terminal_invariance", "collision_safety")
      for space in ("rest", "sampling", "bounds")),
    # follower-repair: the repaired (40) and the follower-leader separation it lacks
    *(("follower-repair", claim, space) for claim in ("formation_bound", "collision_safety")
      for space in ("crowd", "rest")),
    # the generator's adversary features on every variant, each on the claim it attacks
    *((v, claim, space) for v, claims in (
        ("separation", ("collision_safety",)), ("exact-vo", ("collision_safety",)),
        ("terminal-repair", ("collision_safety",)),
        ("terminal-lqr", ("recursive_feasibility", "terminal_invariance")),
        ("follower-repair", ("formation_bound",)))
      for claim in claims for space in FEATURE_SPACES
      # (40) is a follower claim; the swap space has leaders only
      if (claim, space) != ("formation_bound", "swap")),
    ("follower-repair", "collision_safety", "swap"),
)

#: (variant, claim, space) hunted again with ``--within-hypotheses``: only drawn
#: scenarios meeting every hypothesis the claim needs are simulated, so a
#: counterexample found is one to the theorem as stated.  The classes whose plain
#: hunt found a counterexample outside a hypothesis (head-on swaps: clear_approach;
#: corridors and cross-group followers: clear_slots) and the follower-leader pair
#: (collision_set_coverage), at a larger budget.
WITHIN_HUNTS: tuple[tuple[str, str, str], ...] = (
    *(("terminal-lqr", "recursive_feasibility", space)
      for space in ("swap", "corridor", "cross", "rest")),
    *(("terminal-repair", "collision_safety", space) for space in ("swap", "rest", "crowd")),
    ("follower-repair", "collision_safety", "swap"),
)

#: Scenarios per within-hypotheses hunt (simulated ones; skipped draws come on top).
WITHIN_MAX_EXAMPLES = 20


def _key(r: dict) -> tuple[str, str, str, bool]:
    """A record's identity: a plain and a within-hypotheses hunt of one triple differ."""
    return r["variant"], r["claim"], r["space"], bool(r.get("within_hypotheses", False))


def hunt(variant: str, claim: str, space: str, max_examples: int = MAX_EXAMPLES,
         seed: int = 0, within: bool = False) -> dict:
    """Run one hunt through the command line and reduce its ``hunt.json``.

    ``within``: ``--within-hypotheses`` (skip drawn scenarios outside the theorem).
    """
    from gfc_verify.cli import main as cli

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "hunt"
        code = cli(["hunt", "--variant", variant, "--claim", claim, "--space",
                    str(ROOT / SPACES[space]), "--max-examples", str(max_examples),
                    "--seed", str(seed), "--shrink-time", "30", "--out", str(out),
                    "--quiet", "--no-plots", "--replicas", str(REPLICAS)]
                   + ["--within-hypotheses"] * within)
        if code != 0:
            return {"variant": variant, "claim": claim, "space": space, "exit": code,
                    "within_hypotheses": within}
        s = json.loads((out / "hunt.json").read_text(encoding="utf-8"))
        pinned = None
        if s["found"]:  # pinned: the scenario file the hunt wrote, replayed by the suite
            pinned = PINS / variant / f"{claim}-{space}{'-within' * within}.toml"
            pinned.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(s["counterexample"]["file"], pinned)
    probe = s.get("counterexample") or s.get("closest") or {}
    robust = probe.get("robustness") or {}
    replay = probe.get("replay") or probe
    return {"variant": variant, "claim": claim, "space": space, "seed": seed,
            "max_examples": max_examples, "found": bool(s["found"]),
            "search_examples": int(s["search_examples"]), "examples": int(s["examples"]),
            "refused": int(s.get("refused", 0)), "within_hypotheses": within,
            "outside": int(s.get("outside_hypotheses", 0)),
            "verdict": probe.get("verdict"), "worst_margin": probe.get("worst_margin"),
            "where": probe.get("where") or {}, "scope": probe.get("scope"),
            "tolerance": probe.get("tolerance"),
            "certified": replay.get("certified"), "certified_by": replay.get("certified_by"),
            "replay_verdict": replay.get("verdict"),
            "replay_margin": replay.get("worst_margin"), "size": probe.get("size"),
            "robustness": robust.get("robustness"), "replicas_violated": robust.get("split"),
            "unmet_hypotheses": None if pinned is None else unmet_hypotheses(pinned, claim),
            "pinned": None if pinned is None else pinned.name}


def unmet_hypotheses(path: Path, claim: str) -> list[str]:
    """The variant's hypotheses that ``claim`` needs and the scenario at ``path`` does not meet.

    Checked on the scenario at load (:func:`gfc_verify.variants.hypotheses.check_hypotheses`),
    as a run reports them: a counterexample with one is outside the variant's theorem.
    """
    from gfc_verify.scenario import load_scenario
    from gfc_verify.variants.hypotheses import check_hypotheses

    return [h.name for h in check_hypotheses(load_scenario(path))
            if not h.met and claim in h.needed_by]


def refresh_unmet(data: dict) -> dict:
    """The records, each pinned one's ``unmet_hypotheses`` re-checked on its pinned file.

    The hypotheses are checked at load on the scenario; when a variant declares a new
    one, a committed pin may leave it unmet without being re-hunted.
    """
    from gfc_verify.scenario import ScenarioError

    records = []
    for r in data["records"]:
        if r.get("pinned"):
            try:
                unmet = unmet_hypotheses(PINS / r["variant"] / r["pinned"], r["claim"])
            except ScenarioError as err:  # refused at load since: said, and re-hunt it
                raise SystemExit(f"{r['pinned']} of {r['variant']}: {err}; re-run its hunt "
                                 f"(--write --variant {r['variant']} --space {r['space']})"
                                 ) from None
            r = {**r, "unmet_hypotheses": unmet}
        records.append(r)
    return {**data, "records": records}


def write_index(data: dict, variant: str) -> Path | None:
    """``tests/counterexamples/VARIANT/index.toml`` from the records' pinned counterexamples.

    Each entry expects the verdict, margin and certification the hunt's own
    replay of the file gave; the pytest plugin replays every entry.
    """
    pins = [r for r in data["records"] if r["variant"] == variant and r.get("pinned")]
    if not pins:
        return None
    out = [f"# Counterexamples of the {variant} variant found by python -m "
           "gfc_verify.variants.hunts --write\n# (gfc-verify hunt --variant, small budgets; "
           "written by gfc_verify.variants.hunts.write_index).\n"]
    for r in pins:
        where = ", ".join(f"{k}={v}" for k, v in r["where"].items())
        out.append("\n[[counterexample]]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in (
            ("file", r["pinned"]), ("claim", r["claim"]), ("scope", r["scope"]),
            ("verdict", r["replay_verdict"]),
            ("worst_margin", r["replay_margin"]), ("tolerance", r["tolerance"]),
            ("where", where), ("certified", bool(r["certified"])),
            ("certified_by", r["certified_by"] or ""),
            ("robustness", r.get("robustness") or "untested"),
            ("found_by", f"gfc-verify hunt --variant {variant} --claim {r['claim']} --space "
                         f"{SPACES[r['space']]} --max-examples {r['max_examples']} --seed "
                         f"{r['seed']} --shrink-time 30 --replicas {REPLICAS}"
                         + " --within-hypotheses" * bool(r.get("within_hypotheses"))))))
    path = PINS / variant / "index.toml"
    path.write_text("".join(out), encoding="utf-8")
    return path


def _where(w: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in w.items() if k in ("k", "agent", "other", "label",
                                                                "obstacle")) or "-"


def render(data: dict, variant: str) -> list[str]:
    """The proof file's table of ``variant``'s hunts."""
    lines = ["| claim | space | scenarios tried | result | margin | where |",
             "|---|---|---|---|---|---|"]
    have = {_key(r): r for r in data["records"]}
    declared = ([(*h, False) for h in HUNTS if h[0] == variant]
                + [(*h, True) for h in WITHIN_HUNTS if h[0] == variant])
    for key in declared + sorted(k for k in have if k[0] == variant and k not in declared):
        r = have.get(key)
        space = key[2] + (", hypotheses met" if key[3] else "")
        if r is None:  # declared, not yet run: said, not hidden
            lines.append(f"| `{key[1]}` | {space} | - | not run | - | - |")
            continue
        if "exit" in r:
            lines.append(f"| `{r['claim']}` | {space} | - | hunt exited {r['exit']} "
                         "| - | - |")
            continue
        skipped = (f"; {r.get('outside', 0)} drawn outside the hypotheses skipped"
                   if key[3] and r["examples"] else "")
        m = r["worst_margin"]
        margin = "-" if m is None else f"{m + 0.0:.3g}"
        if r["found"]:
            cert = {True: ", certified", False: ", not certified"}.get(r["certified"], "")
            robust = r.get("robustness") or "untested"
            unmet = r.get("unmet_hypotheses")
            outside = ("" if unmet is None else
                       f"; outside the theorem: {', '.join(unmet)} NOT met" if unmet else
                       "; every hypothesis it needs met")
            result = (f"**counterexample** after {r['search_examples']} "
                      f"({r['verdict']}{cert}, {robust}), pinned `{r['pinned']}`{outside}")
        elif r["examples"] == 0 and key[3]:  # every draw refused or outside the hypotheses
            result = (f"no drawn scenario inside the hypotheses ({r.get('outside', 0)} "
                      f"outside, {r.get('refused', 0)} refused at load)")
        elif r["examples"] == 0:  # the variant refused every drawn scenario at load
            result = f"every drawn scenario refused at load ({r.get('refused', 0)} drawn)"
        else:
            result = f"none in {r['search_examples']} (closest: {r['verdict'] or '-'})"
        lines.append(f"| `{r['claim']}` | {space} | {r['examples']} | {result}{skipped} | "
                     f"{margin} | {_where(r['where'])} |")
    return lines


def load(path: Path = DATA_FILE) -> dict:
    """The committed records."""
    return json.loads(path.read_text(encoding="utf-8"))


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m gfc_verify.variants.hunts [--write] [--variant NAME] [--max-examples N]``."""
    p = argparse.ArgumentParser(prog="python -m gfc_verify.variants.hunts",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--write", action="store_true", help=f"run the hunts, rewrite {DATA_FILE.name}")
    p.add_argument("--variant", action="append", metavar="NAME",
                   help="with --write: only this variant's hunts (repeatable), keep the others")
    p.add_argument("--space", action="append", metavar="NAME", choices=sorted(SPACES),
                   help="with --write: only the hunts over this space (repeatable)")
    p.add_argument("--missing", action="store_true",
                   help="with --write: run only the hunts the records do not have yet")
    p.add_argument("--max-examples", type=int, default=None,
                   help=f"scenarios per hunt (default {MAX_EXAMPLES}, with --within "
                   f"{WITHIN_MAX_EXAMPLES})")
    p.add_argument("--within", action="store_true",
                   help="with --write: run the within-hypotheses hunts (WITHIN_HUNTS) instead")
    p.add_argument("--refresh", action="store_true",
                   help="re-check every pinned record's unmet hypotheses on its file, rewrite "
                   f"{DATA_FILE.name} (no hunt is run)")
    args = p.parse_args(argv)
    names = sorted({v for v, _, _ in HUNTS})
    if args.refresh:
        DATA_FILE.write_text(json.dumps(refresh_unmet(load()), indent=1) + "\n",
                             encoding="utf-8")
    if args.write:
        data = load() if DATA_FILE.exists() else {"records": []}
        within = args.within
        budget = args.max_examples or (WITHIN_MAX_EXAMPLES if within else MAX_EXAMPLES)
        todo = [(*h, within) for h in (WITHIN_HUNTS if within else HUNTS)
                if (not args.variant or h[0] in args.variant)
                and (not args.space or h[2] in args.space)]
        if args.missing:
            have = {_key(r) for r in data["records"]}
            todo = [h for h in todo if h not in have]
        keep = [r for r in data["records"] if _key(r) not in set(todo)]
        data = {"generated_by": "python -m gfc_verify.variants.hunts --write", "records": keep}
        for v, c, s, w in todo:
            data["records"].append(hunt(v, c, s, budget, within=w))
            DATA_FILE.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
        for v in {v for v, _, _, _ in todo}:
            write_index(data, v)
    for v in names:
        print("\n".join(render(load(), v)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
