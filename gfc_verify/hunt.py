"""Counterexample hunting: search a scenario space for a violation of one claim.

:func:`hunt` drives Hypothesis from Python.  Its inner test simulates a
scenario drawn by :func:`gfc_verify.strategies.scenarios`, checks the claims
(those of ``gfc-verify run``) and fails when the hunted claim is *violated* (some margin below
``-tolerance``, see :mod:`gfc_verify.claims.verdict`).  Every example reports
``target(-worst_margin)``, so the search is steered towards smaller margins;
once a violation is found, Hypothesis shrinks it towards fewer agents, fewer
obstacles, fewer steps, a shorter horizon and the paper's round parameter
values.  The shrinker revisits the same few problem constructions again and
again, so the examples reuse the problems built for earlier ones
(:mod:`gfc_verify.problems.reuse`; the same results, tests/test_reuse.py).

:func:`write_hunt` saves the result: the minimal counterexample as a
scenario file, re-read and re-run from that file (so the JSON report,
the trace and the figures are those of ``gfc-verify run`` on it), and a
``hunt.json`` stating the budget spent.  When nothing is found the summary
says so and the scenario with the smallest margin seen is kept as
``closest.toml``.

Claim names.  :data:`HUNTABLE_CLAIMS` are Theorem 1's (checked for the
leaders and, under the same names, for each follower group) and the follower
groups' own (:data:`FOLLOWER_ONLY_CLAIMS`, e.g. ``formation_bound``).  A
shared name is judged by its worst scope; a follower-only claim is hunted on
follower scenarios only (:func:`space_for_claim`).

The paper's claims are hunted, never asserted: finding a counterexample is
a result about the paper (or about the toolkit's reading of it), not an
error of the hunt.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import shlex
import sys
import tempfile
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from hypothesis import HealthCheck, Phase, Verbosity, assume, given, settings, target
from hypothesis import seed as hypothesis_seed
from hypothesis.errors import Unsatisfiable
from tqdm import tqdm

import gfc_verify.claim_names as claim_names
from gfc_verify.claims import check_all
from gfc_verify.claims.verdict import ClaimResult
from gfc_verify.cli_parsers import DEFAULT_SHRINK_SECONDS, add_hunt_parser
from gfc_verify.dmpc import simulate
from gfc_verify.ensemble import EnsembleResult, resolve_replicas, run_ensemble
from gfc_verify.guards import (
    MAX_EXAMPLES,
    default_out,
    hypothesis_home,
    int_at_least,
)
from gfc_verify.io import atomic_write_text, writable_dir
from gfc_verify.pipeline import reproduce_command, write_run
from gfc_verify.problems.reuse import active_pool, reusing_problems
from gfc_verify.scenario.export import export_toml
from gfc_verify.scenario.load import loads_scenario
from gfc_verify.scenario.schema import Scenario
from gfc_verify.strategies.draw import scenarios
from gfc_verify.strategies.space import (
    DEFAULT_SPACE,
    FOLLOWER_LAWS,
    FOLLOWER_SPACE,
    ScenarioSpace,
    load_space,
    space_toml,
)
from gfc_verify.variants import get_variant
from gfc_verify.warning_filters import ignore_solver_chatter

__all__ = [
    "COUNTEREXAMPLE_FILE",
    "CLOSEST_FILE",
    "SUMMARY_FILE",
    "DEFAULT_SHRINK_SECONDS",
    "FOLLOWER_ONLY_CLAIMS",
    "HUNTABLE_CLAIMS",
    "scenario_law",
    "space_for_claim",
    "Probe",
    "HuntResult",
    "HuntOutput",
    "worst_of",
    "evaluate",
    "hunt",
    "write_hunt",
    "hunted_robustness",
    "int_at_least",
    "add_hunt_parser",
    "run_hunt",
]

COUNTEREXAMPLE_FILE = "counterexample.toml"
CLOSEST_FILE = "closest.toml"
SUMMARY_FILE = "hunt.json"


#: Claims that only follower groups have, and every claim a hunt or a sweep knows
#: (gfc_verify/claim_names.py, where ``hunt --help`` reads them without numpy).
FOLLOWER_ONLY_CLAIMS = claim_names.FOLLOWER_ONLY_CLAIMS
HUNTABLE_CLAIMS = claim_names.HUNTABLE_CLAIMS


def scenario_law(scenario: Scenario) -> str:
    """``"leader"`` without followers, else the followers' ``controller.strategy``."""
    return scenario.controller.strategy if scenario.follower_ids else "leader"


def space_for_claim(claim: str, space: ScenarioSpace) -> ScenarioSpace:
    """The space a hunt of ``claim`` searches: ``space``, without the leader law for a
    follower-only claim (both follower laws if ``space`` has neither), since a
    leader-only scenario has nothing to check for it."""
    if claim not in FOLLOWER_ONLY_CLAIMS:
        return space
    laws = tuple(law for law in space.laws if law != "leader") or FOLLOWER_LAWS
    return dataclasses.replace(space, laws=laws)


@dataclass(frozen=True)
class Probe:
    """One evaluated scenario: the scenario and the hunted claim's result on it."""

    scenario: Scenario
    result: ClaimResult

    @property
    def size(self) -> dict[str, int]:
        """Agents (and how many are followers), obstacles (and how many move), steps, horizon."""
        s = self.scenario
        return {
            "agents": len(s.agents), "followers": len(s.follower_ids),
            "obstacles": len(s.obstacles), "moving_obstacles": sum(o.moving for o in s.obstacles),
            "steps": s.simulation.steps, "N": s.controller.N,
        }


@dataclass(frozen=True)
class HuntResult:
    """What a hunt found and what it spent.

    Attributes
    ----------
    claim : str
        The hunted claim, one of :data:`HUNTABLE_CLAIMS`.
    space : ScenarioSpace
        The space searched (:func:`space_for_claim` of the one asked for).
    seed : int or None
        Hypothesis seed; the same seed and space repeat the same hunt.  None
        for a property test (:func:`gfc_verify.testing.claim_property`),
        whose seed comes from the Hypothesis settings in force.
    max_examples : int
        The search budget (Hypothesis ``max_examples``).
    examples : int
        Scenarios simulated in total, searching and shrinking.
    search_examples : int
        Scenarios simulated up to and including the first violation (all of
        them when none was found).
    wall_s : float
        Wall-clock seconds.
    counterexample : Probe or None
        The smallest violation reached (the fully shrunk one unless
        ``shrink_complete`` is False).
    closest : Probe or None
        The scenario with the smallest finite margin seen.
    shrink_complete : bool
        False when shrinking was cut short by the time budget or Ctrl-C
        (Hypothesis's own caps, 500 shrinks and 300 s, end it silently).
    interrupted : bool
        True when Ctrl-C stopped the hunt.
    variant : str
        The controller variant every scenario ran (``controller.variant``).
    refused : int
        Drawn scenarios the variant refused at load (not simulated, not
        counted in ``examples``); all of them when ``examples`` is 0.
    outside : int
        With ``within_hypotheses``: drawn scenarios skipped because a
        hypothesis of the variant's theorem that the claim needs is unmet
        (not simulated, not counted in ``examples``).
    within_hypotheses : bool
        Whether the search was restricted to scenarios meeting them.
    """

    claim: str
    space: ScenarioSpace
    seed: int | None
    max_examples: int
    examples: int
    search_examples: int
    wall_s: float
    counterexample: Probe | None
    closest: Probe | None
    shrink_complete: bool
    interrupted: bool
    variant: str = "paper"
    refused: int = 0
    outside: int = 0
    within_hypotheses: bool = False

    @property
    def found(self) -> bool:
        return self.counterexample is not None


class _Violation(AssertionError):
    """The inner test's failure: the hunted claim is violated on this scenario."""


class _ShrinkBudgetSpent(BaseException):
    """Raised inside the inner test to stop shrinking at the time budget.

    A BaseException that is not an Exception: Hypothesis re-raises it
    without treating it as a failure, as it does KeyboardInterrupt.
    """


def worst_of(results: Sequence[ClaimResult], claim: str) -> ClaimResult:
    """The result of ``claim`` with the smallest margin over every scope that checked it.

    A claim name can occur once per scope (the leaders, and each follower
    group once followers exist); a scenario violates the claim if any scope
    does.  All-``not_checked`` gives the first such result.
    """
    named = [r for r in results if r.claim == claim]
    if not named:
        raise ValueError(f"no result for claim {claim!r}")
    checked = [r for r in named if r.verdict != "not_checked"]
    if not checked:
        return named[0]
    return min(checked, key=lambda r: (r.verdict != "violated",
                                       r.worst_margin if math.isfinite(r.worst_margin)
                                       else -math.inf))


def evaluate(scenario: Scenario, claim: str) -> ClaimResult:
    """Simulate ``scenario``, check every claim, and return :func:`worst_of` for ``claim``.

    The checks are those of ``gfc-verify run``
    (:func:`gfc_verify.claims.check_all`).  Solver warnings are silenced: a
    solver status is data in the trace.  Inside
    :func:`~gfc_verify.problems.reuse.reusing_problems` (a hunt), the
    simulation and the checks are two examples of its pool: the checks take
    back the problems of the simulation's laws, which end with it (the trace
    holds only data).
    """
    pool = active_pool()
    simulating = pool.example() if pool is not None else contextlib.nullcontext()
    checking = pool.example() if pool is not None else contextlib.nullcontext()
    with warnings.catch_warnings():
        ignore_solver_chatter()
        with simulating:
            trace = simulate(scenario)
        with checking:
            results = check_all(trace, scenario)
    return worst_of(results, claim)


class _Bookkeeper:
    """Mutable record of a running hunt, updated from inside the inner test.

    Its bar shows what the hunt's summary will print: while searching, the
    smallest margin seen (the summary's "smallest margin seen" when nothing
    is found); once a violation is found, the current counterexample's worst
    margin (the summary's "worst margin"), which shrinking may raise towards
    the tolerance: a smaller scenario usually violates by less.
    """

    def __init__(self, claim: str, max_examples: int, shrink_seconds: float, show: bool) -> None:
        self.claim, self.shrink_seconds = claim, shrink_seconds
        self.examples = 0
        self.search_examples = 0
        self.found_at: float | None = None
        self.counterexample: Probe | None = None
        self.closest: Probe | None = None
        self._show = show
        self.bar = tqdm(total=max_examples, desc=f"hunting {claim}", unit="scenario",
                        file=sys.stderr, disable=not show, leave=False, dynamic_ncols=True)

    def before(self) -> None:
        if self.found_at is not None and time.perf_counter() - self.found_at > self.shrink_seconds:
            raise _ShrinkBudgetSpent

    def _end_search(self) -> None:
        # the search ends here (found, or Hypothesis stopped before the budget):
        # the bar says so at 100 % of what it did rather than stopping short
        self.bar.total = self.bar.n
        self.bar.refresh()
        self.bar.close()

    def record(self, scenario: Scenario, result: ClaimResult) -> None:
        self.examples += 1
        probe = Probe(scenario, result)
        margin = result.worst_margin
        if math.isfinite(margin) and (
            self.closest is None or margin < self.closest.result.worst_margin
        ):
            self.closest = probe
        if result.verdict == "violated":
            # the shrinker only runs candidates smaller than its current best, so the
            # latest violation is the smallest reached so far
            self.counterexample = probe
            if self.found_at is None:
                self.found_at = time.perf_counter()
                self.search_examples = self.examples
                self.bar.set_postfix_str(f"violated, worst margin {margin:.4g}", refresh=False)
                self.bar.update(1)
                self._end_search()
                self.bar = tqdm(desc=f"shrinking {self.claim}", unit="scenario",
                                file=sys.stderr, disable=not self._show, leave=False,
                                dynamic_ncols=True)
                self.bar.set_postfix_str(f"worst margin {margin:.4g}")
                return
        if self.counterexample is not None:
            best = f"worst margin {self.counterexample.result.worst_margin:.4g}"
        else:
            best = ("smallest margin seen "
                    f"{self.closest.result.worst_margin if self.closest else float('nan'):.4g}")
        self.bar.set_postfix_str(best, refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        if self.found_at is None:
            self._end_search()
        else:
            self.bar.close()


def hunt(
    claim: str,
    space: ScenarioSpace = DEFAULT_SPACE,
    *,
    max_examples: int = 200,
    seed: int = 0,
    shrink_seconds: float = DEFAULT_SHRINK_SECONDS,
    progress: bool = True,
    variant: str = "paper",
    within_hypotheses: bool = False,
) -> HuntResult:
    """Search ``space`` for a scenario on which ``claim`` is violated, and shrink it.

    Parameters
    ----------
    claim : str
        One of :data:`HUNTABLE_CLAIMS`, e.g. ``"eta_nonpositive"``
        (eq. (21), (35)), ``"lyapunov_decrease"`` (Theorems 1-2) or
        ``"formation_bound"`` ((40), followers only).
    space : ScenarioSpace, optional
        Where to search; for a follower-only claim, its follower laws only
        (:func:`space_for_claim`).
    max_examples : int, optional
        Hypothesis's search budget; shrinking comes on top of it.
    seed : int, optional
        Hypothesis seed: the same seed, space and budget repeat the hunt.
    shrink_seconds : float, optional
        Stop shrinking this long after the first violation and keep the
        smallest violation reached.
    progress : bool, optional
        Show a progress bar on stderr.
    variant : str, optional
        Controller variant (:mod:`gfc_verify.variants`) every drawn scenario
        runs; ``claim`` may then also be one the variant adds.
    within_hypotheses : bool, optional
        Skip every drawn scenario on which a hypothesis of the variant's
        theorem that ``claim`` needs is unmet
        (:func:`gfc_verify.variants.hypotheses.check_hypotheses`): a search for
        counterexamples to the theorem as stated, not to the measured claim.

    Returns
    -------
    HuntResult
        ``interrupted`` is True if Ctrl-C stopped the hunt; what was found
        until then is kept.

    Raises
    ------
    ValueError
        For an unknown claim or a budget below 1.
    """
    made = get_variant(variant).claim_names(HUNTABLE_CLAIMS)
    if claim not in made:
        raise ValueError(f"unknown claim {claim!r}; claims of variant {variant!r} are "
                         f"{', '.join(made)}")
    if not 1 <= max_examples <= MAX_EXAMPLES:
        raise ValueError(f"max_examples must be between 1 and {MAX_EXAMPLES}, got "
                         f"{max_examples}")
    space = space_for_claim(claim, space)
    book = _Bookkeeper(claim, max_examples, shrink_seconds, progress)
    refused = outside = 0

    @hypothesis_seed(seed)
    @settings(
        max_examples=max_examples, deadline=None, database=None, derandomize=False,
        # explain re-runs examples to describe them: simulations are too dear for that
        phases=(Phase.explicit, Phase.generate, Phase.target, Phase.shrink),
        report_multiple_bugs=False, print_blob=False, verbosity=Verbosity.quiet,
        # a space the variant refuses wholesale is a result (refused, 0 examples), not a crash
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                               HealthCheck.filter_too_much],
    )
    @given(scenarios(space))
    def probe(scenario: Scenario) -> None:
        nonlocal refused, outside
        book.before()
        if variant != scenario.controller.variant:
            scenario = dataclasses.replace(scenario, controller=dataclasses.replace(
                scenario.controller, variant=variant))
        if within_hypotheses:  # before the refusal: the checks are cheaper than a design
            from gfc_verify.variants.hypotheses import check_hypotheses

            unmet = [h for h in check_hypotheses(scenario)
                     if not h.met and claim in h.needed_by]
            outside += bool(unmet)
            assume(not unmet)
        if variant != "paper":
            # a scenario the variant refuses at load is not one it claims anything for
            refusal = get_variant(variant).refusal(scenario)
            refused += refusal is not None
            assume(refusal is None)
        result = evaluate(scenario, claim)
        book.record(scenario, result)
        if math.isfinite(result.worst_margin):
            target(-result.worst_margin, label=claim)
        if result.verdict == "violated":
            raise _Violation(f"{claim} violated, margin {result.worst_margin!r}")

    start = time.perf_counter()
    shrink_complete, interrupted = True, False
    try:
        # Hypothesis' caches go to a temporary directory, not ./.hypothesis; one
        # build per problem construction across the examples (problems.reuse)
        with hypothesis_home(None), reusing_problems():
            probe()
    except _Violation:
        pass  # the shrunk counterexample was the last violation recorded
    except _ShrinkBudgetSpent:
        shrink_complete = False
    except Unsatisfiable:
        pass  # every drawn scenario was refused: examples stays 0, refused says how many
    except KeyboardInterrupt:
        shrink_complete, interrupted = False, True
    finally:
        book.close()
    return HuntResult(
        claim=claim, space=space, seed=seed, max_examples=max_examples,
        examples=book.examples,
        search_examples=book.search_examples if book.found_at is not None else book.examples,
        wall_s=time.perf_counter() - start, counterexample=book.counterexample,
        closest=book.closest, shrink_complete=shrink_complete and book.found_at is not None,
        interrupted=interrupted, variant=variant, refused=refused, outside=outside,
        within_hypotheses=within_hypotheses,
    )


def _claim_summary(result: ClaimResult) -> dict:
    return {
        "scope": result.scope, "verdict": result.verdict, "worst_margin": result.worst_margin,
        "tolerance": result.tolerance, "error_bound": result.error_bound,
        "where": result.where, "violations": result.violations, "n_checked": result.n_checked,
        "n_premise_unmet": result.n_premise_unmet,
        "certified": result.certified, "certified_by": result.certified_by,
    }


def _header(result: HuntResult, probe: Probe, what: str, command: str) -> str:
    r = probe.result
    where = ", ".join(f"{k}={v}" for k, v in r.where.items()) or "-"
    return (
        f"# {what} for claim {result.claim}, found by:\n#   {command}\n"
        f"# verdict {r.verdict}, worst margin {r.worst_margin!r} (tolerance "
        f"{r.tolerance:.1e}) at {where}\n"
        f"# replay: gfc-verify run <this file>\n"
    )


def hunted_robustness(ensemble: EnsembleResult, claim: str) -> dict:
    """Whether the hunted claim is violated in every replica (its worst scope in each).

    ``robust``: violated in all of them, the counterexample is the
    scenario's; ``fragile``: not in all, the numerics decided it;
    ``untested``: one replica.
    """
    verdicts = [worst_of(r.claims, claim).verdict for r in ensemble.replicas]
    n_violated = verdicts.count("violated")
    robustness = ("untested" if len(verdicts) == 1 else
                  "robust" if n_violated == len(verdicts) else "fragile")
    split = " / ".join(f"{v} {verdicts.count(v)}" for v in dict.fromkeys(
        sorted(verdicts, key=lambda v: -verdicts.count(v))))
    return {"robustness": robustness, "replicas": len(verdicts), "violated": n_violated,
            "split": split, "verdicts": verdicts, "perturbation_m": ensemble.perturbation}


def _run_outputs(text: str, path: Path, out: Path, claim: str, plots: bool, hunt_info: dict,
                 replicas: int | None, solve_methods: Sequence[str]
                 ) -> tuple[ClaimResult, list[Path], dict]:
    """Re-read the written file and run it as ``gfc-verify run`` would: report, trace, figures.

    The run is an ensemble (:func:`gfc_verify.ensemble.run_ensemble`); the
    third value is :func:`hunted_robustness`.
    """
    scenario = loads_scenario(text, source_name=str(path))
    ensemble = run_ensemble(scenario, replicas=resolve_replicas(replicas, scenario),
                            solve_methods=solve_methods, out=out, plots=plots)
    run = ensemble.run
    robust = hunted_robustness(ensemble, claim)
    hunt_info["robustness"] = robust
    written = [Path(run.report["files"]["trace"]), *run.figures]
    written[:0] = write_run(run, out, command=reproduce_command(path),
                            extra={"hunt": hunt_info})
    return worst_of(run.claims, claim), written, robust


@dataclass(frozen=True)
class HuntOutput:
    """What :func:`write_hunt` wrote: the ``hunt.json`` content and the file paths."""

    summary: dict
    files: tuple[Path, ...]


def write_hunt(result: HuntResult, out_dir: str | Path, *, command: str = "gfc-verify hunt",
               plots: bool = True, replicas: int | None = None,
               solve_methods: Sequence[str] = ()) -> HuntOutput:
    """Write a hunt's files into ``out_dir``.

    Written files:

    * ``hunt.json``: claim, budget spent (examples, wall time, seed), the
      space, and for the counterexample (or, if none was found, the closest
      scenario) its size, verdict and margin; for a counterexample also the
      verdict and margin of re-running the written file (``replay``);
    * ``counterexample.toml`` (if found): the shrunk scenario, with a
      header comment saying how it was found and how to replay it, and
      ``report.json``, ``trace.npz`` and the figures of running that file
      exactly as ``gfc-verify run`` does, as an ensemble of ``replicas``:
      the counterexample is pinned as robust only when the claim is violated
      in every replica, and otherwise pinned marked FRAGILE (a header line
      of the file, ``robustness`` in ``hunt.json``);
    * ``closest.toml`` (if nothing was found): the scenario with the smallest
      margin seen.

    Parameters
    ----------
    result : HuntResult
    out_dir : str or Path
        Created if missing.
    command : str, optional
        The command line recorded in the files.
    plots : bool, optional
        Write the figures of the counterexample.
    replicas : int, optional
        Replicas of the counterexample's replay (default
        :data:`gfc_verify.ensemble.DEFAULT_REPLICAS`).
    solve_methods : sequence of str, optional
        Further replicas, one per other solve path.

    Returns
    -------
    HuntOutput
        ``files[0]`` is ``hunt.json``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = {
        "claim": result.claim, "found": result.found, "interrupted": result.interrupted,
        "shrink_complete": result.shrink_complete, "examples": result.examples,
        "search_examples": result.search_examples,
        "shrink_examples": result.examples - result.search_examples,
        "max_examples": result.max_examples, "seed": result.seed, "wall_s": result.wall_s,
        "refused": result.refused, "outside_hypotheses": result.outside,
        "within_hypotheses": result.within_hypotheses,
        "command": command, "space": space_toml(result.space), "variant": result.variant,
    }
    written: list[Path] = []
    probe = result.counterexample or result.closest
    if probe is not None:
        key = "counterexample" if result.found else "closest"
        if result.found:
            name, what = f"hunt-{result.claim}", "Minimal counterexample"
            description = (f"counterexample to {result.claim} found by {_by(result)} "
                           f"({result.examples} scenarios tried)")
        else:
            name, what = f"hunt-{result.claim}-closest", "Closest scenario (no counterexample)"
            description = (f"smallest {result.claim} margin seen by {_by(result)}; not a "
                           "counterexample")
        scenario = dataclasses.replace(probe.scenario, name=name, description=description)
        header, body = _header(result, probe, what, command), export_toml(scenario)
        text = header + body
        path = atomic_write_text(out / (COUNTEREXAMPLE_FILE if result.found else CLOSEST_FILE),
                                 text)
        written.append(path)
        summary[key] = {"file": str(path), "size": probe.size,
                        "law": scenario_law(probe.scenario), **_claim_summary(probe.result)}
        if result.found:
            replayed, files, robust = _run_outputs(text, path, out, result.claim, plots,
                                                   summary, replicas, solve_methods)
            summary[key]["replay"] = _claim_summary(replayed)
            summary[key]["robustness"] = robust
            if robust["robustness"] != "robust":  # the pin says what it was not tested for
                mark = (f"# FRAGILE: violated in {robust['violated']} of {robust['replicas']} "
                        f"replicas ({robust['split']}; initial positions moved "
                        f"{robust['perturbation_m']:g} m): the numerics, not the scenario, "
                        "decided it\n" if robust["robustness"] == "fragile" else
                        "# not tested for robustness (one replica)\n")
                atomic_write_text(path, header + mark + body)
            # the hunt's search skips refinement; the replay (gfc-verify run) certifies
            summary[key]["certified"] = replayed.certified
            summary[key]["certified_by"] = replayed.certified_by
            written += files
    summary = _json_safe(summary)
    summary_path = atomic_write_text(out / SUMMARY_FILE, json.dumps(summary, indent=2) + "\n")
    return HuntOutput(summary, (summary_path, *written))


def _by(result: HuntResult) -> str:
    """Who found it: a seeded hunt, or a property test (whose seed Hypothesis chose)."""
    return ("a property test" if result.seed is None
            else f"gfc-verify hunt (seed {result.seed})")


def _json_safe(obj):
    """Non-finite floats become None, tuples lists: the summary is strict JSON."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json_safe(v) for v in obj]
    return obj


# --- command line --------------------------------------------------------------


def _command_line(args: argparse.Namespace, out: Path) -> str:
    """The command that repeats this hunt: every option that changes its result, and --out."""
    parts = ["gfc-verify hunt", f"--claim {args.claim}"]
    if getattr(args, "variant", "paper") != "paper":
        parts.append(f"--variant {args.variant}")
    parts += [f"--law {law}" for law in args.laws or ()]
    if getattr(args, "within_hypotheses", False):
        parts.append("--within-hypotheses")
    if args.space is not None:
        parts.append(f"--space {shlex.quote(str(args.space))}")
    parts += [f"--max-examples {args.max_examples}", f"--seed {args.seed}",
              f"--shrink-time {args.shrink_time:g}", f"--out {shlex.quote(str(out))}"]
    # one line: a path with a newline must not break the header comment of the file
    return " ".join(parts).replace("\n", "\\n").replace("\r", "\\r")


def _scenarios(n: int) -> str:
    return f"{n} scenario{'s' * (n != 1)}"


def _print_summary(result: HuntResult, output: HuntOutput, out: Path) -> None:
    budget = (f"{_scenarios(result.examples)} in {result.wall_s:.1f} s "
              f"(budget {result.max_examples}, seed {result.seed})")
    if result.within_hypotheses:
        budget += f"; {_scenarios(result.outside)} skipped outside the theorem's hypotheses"
    if result.counterexample is None:
        print(f"hunt {result.claim}: no counterexample found; spent {budget}")
        if result.closest is not None:
            r = result.closest.result
            print(f"  smallest margin seen {r.worst_margin:.4g} ({r.verdict}, tolerance "
                  f"{r.tolerance:.1e}), kept in {out / CLOSEST_FILE}")
    else:
        r, s = result.counterexample.result, result.counterexample.size
        shrink = "shrunk" if result.shrink_complete else "partly shrunk (time budget or Ctrl-C)"
        print(f"hunt {result.claim}: counterexample after {_scenarios(result.search_examples)}, "
              f"{shrink} in {result.examples - result.search_examples} more; spent {budget}")
        law = scenario_law(result.counterexample.scenario)
        followers = (f" ({s['followers']} {law}-level followers)" if s["followers"] else "")
        print(f"  minimal: {s['agents']} agents{followers}, {s['obstacles']} obstacles "
              f"({s['moving_obstacles']} moving), {s['steps']} steps, N = {s['N']}")
        where = ", ".join(f"{k}={v}" for k, v in r.where.items()) or "-"
        print(f"  verdict {r.verdict}, worst margin {r.worst_margin:.6g} (tolerance "
              f"{r.tolerance:.1e}) at {where}")
        low = result.closest
        if low is not None and low.result.worst_margin < r.worst_margin:
            # the search bar showed this one: say why it is not the counterexample's
            print(f"  smallest margin seen while searching {low.result.worst_margin:.4g}, on a "
                  "larger scenario; shrinking keeps the smallest scenario that still violates")
        replay = output.summary["counterexample"]["replay"]
        print(f"  replayed from the file: {replay['verdict']}, worst margin "
              f"{replay['worst_margin']:.6g}")
        robust = output.summary["counterexample"]["robustness"]
        if robust["robustness"] == "robust":
            print(f"  robust: violated in all {robust['replicas']} replicas (initial positions "
                  f"moved {robust['perturbation_m']:g} m)")
        elif robust["robustness"] == "fragile":
            print(f"  FRAGILE: violated in {robust['violated']} of {robust['replicas']} "
                  f"replicas ({robust['split']}); pinned marked fragile")
        else:
            print("  not tested for robustness (--replicas 1)")
        if replay.get("certified") is not None:
            word = "certified" if replay["certified"] else "NOT certified"
            print(f"  {word}: {replay['certified_by']}")
        print(f"  files in {out}/; replay with: gfc-verify run {out / COUNTEREXAMPLE_FILE}")
    if result.interrupted:
        print("  (interrupted by Ctrl-C; what was found so far is kept)")


def run_hunt(args: argparse.Namespace) -> int:
    """Execute ``gfc-verify hunt``.

    Without ``--space``, the space is ``DEFAULT_SPACE``, or ``FOLLOWER_SPACE``
    (8-20 steps, at most 6 UAVs) when ``--law`` names a follower law or the
    claim is follower-only; ``--law`` then replaces the space's laws.

    Returns
    -------
    int
        0 when the hunt completed (found or not), 130 after Ctrl-C (the files
        are written first), 2 when the files could not be written where asked
        (they are then written to a fresh temporary directory, named on stderr).

    Raises
    ------
    gfc_verify.errors.UserInputError
        For a bad ``--space`` file (:class:`~gfc_verify.strategies.SpaceError`),
        an output directory that cannot be created, bad replica options, or a
        claim the laws or the variant do not make (``--law leader`` alone with a
        follower-only claim); :func:`gfc_verify.cli.main` turns it into exit 2.
    """
    from gfc_verify.cli import _UsageError, replica_settings

    laws = tuple(dict.fromkeys(args.laws or ()))
    if laws == ("leader",) and args.claim in FOLLOWER_ONLY_CLAIMS:
        raise _UsageError(f"claim '{args.claim}' is checked for follower groups only; "
                          "use '--law member' or '--law group'.")
    if args.space is not None:
        space = load_space(args.space)
    elif set(laws) & set(FOLLOWER_LAWS) or args.claim in FOLLOWER_ONLY_CLAIMS:
        space = FOLLOWER_SPACE
    else:
        space = DEFAULT_SPACE
    if laws:
        space = dataclasses.replace(space, laws=laws)
    out = (args.out if args.out is not None
           else default_out(Path("gfc-verify-out") / f"hunt-{args.claim}"))
    writable_dir(out)  # before the search, not after it
    replicas, methods = replica_settings(args)
    if args.claim not in get_variant(args.variant).claim_names(HUNTABLE_CLAIMS):
        raise _UsageError(f"claim '{args.claim}' is not made by controller variant "
                          f"'{args.variant}'.")
    result = hunt(args.claim, space, max_examples=args.max_examples, seed=args.seed,
                  shrink_seconds=args.shrink_time, progress=not args.quiet,
                  variant=args.variant, within_hypotheses=args.within_hypotheses)
    command = _command_line(args, out)
    try:
        output = write_hunt(result, out, command=command, plots=not args.no_plots,
                            replicas=replicas, solve_methods=methods)
    except OSError as err:
        # the directory passed the probe but failed since (disk full, remounted...):
        # the hunt's result is too dear to lose, so it goes to a fresh directory
        fallback = Path(tempfile.mkdtemp(prefix=f"gfc-verify-hunt-{args.claim}-"))
        output = write_hunt(result, fallback, command=command, plots=not args.no_plots,
                            replicas=replicas, solve_methods=methods)
        print(f"gfc-verify: error: output directory '{out}': cannot write "
              f"({err.strerror or err}); the hunt's files are in {fallback}/ instead.",
              file=sys.stderr)
        if not args.quiet:
            _print_summary(result, output, fallback)
        return 2
    if not args.quiet:
        _print_summary(result, output, out)
    return 130 if result.interrupted else 0
