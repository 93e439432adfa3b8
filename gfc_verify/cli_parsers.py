"""The parsers of the subcommands whose work lives in heavy modules, importable light.

``gfc-verify compare|table2|hunt|sweep|bench --help`` builds the full
parser of the command from here, with the standard library alone; the
command's own module (CVXPY, Hypothesis, matplotlib, ...) is imported only
when the command runs (``gfc_verify.cli.LAZY_COMMANDS``,
``tests/test_cli_lazy.py``).  Each module re-exports its ``add_*_parser``.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
from pathlib import Path

import gfc_verify.claim_names as claim_names
from gfc_verify.guards import MAX_EXAMPLES, MAX_WORKERS, int_at_least, integer, out_dir_arg

__all__ = [
    "DEFAULT_SHRINK_SECONDS",
    "RESULTS_MD",
    "TABLE2_OUT",
    "add_bench_parser",
    "add_compare_parser",
    "add_hunt_parser",
    "add_sweep_parser",
    "add_table2_parser",
    "replica_options",
]

#: Default seconds of shrinking after the first violation; Hypothesis's own
#: cap is 300 s, and a 200-example hunt should fit in 10 minutes.
DEFAULT_SHRINK_SECONDS = 240.0
#: The repository's results file, where measurements worth keeping are appended
#: (with ``--results benchmarks/RESULTS.md``); nothing is written unless asked.
RESULTS_MD = Path("benchmarks") / "RESULTS.md"
#: ``gfc-verify table2``'s default output directory.
TABLE2_OUT = Path("gfc-verify-out") / "table2"
_REPO = Path(__file__).resolve().parent.parent


def replica_options(p: argparse.ArgumentParser,
                    default: str = "simulation.replicas, else 5") -> None:
    """``--replicas`` and ``--replica-solve-methods`` (run, demo, compare, hunt, sweep)."""
    p.add_argument("--replicas", type=integer, metavar="N",
                   help="ensemble verdicts: N runs, replica 0 as written, the others with "
                   "every initial position moved by simulation.perturbation (default 1e-9 m); "
                   f"a claim is robust only when all agree (default: {default}; "
                   "1 = a single run)")
    p.add_argument("--replica-solve-methods", metavar="LIST",
                   help="also one unperturbed replica per other solve path, e.g. "
                   "condensed,condensed-qoco, or all")


def add_compare_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``compare`` subcommand to ``gfc-verify``'s subparsers.

    Parameters
    ----------
    subparsers
        The object returned by ``ArgumentParser.add_subparsers``.

    Returns
    -------
    argparse.ArgumentParser
        The new subparser (``gfc_verify.compare.add_compare_parser`` also sets
        ``run_compare`` as its ``func`` default).
    """
    p = subparsers.add_parser(
        "compare", help="run several scenarios and compare them side by side (Figs. 7-10)",
        description="Run each scenario (simulate, check every claim, compute the metrics), "
        "print one table with a column per scenario and write overlaid error and distance "
        "figures and compare.json.",
    )
    p.add_argument("scenarios", nargs="+", metavar="SCENARIO",
                   help="two or more presets or scenario .toml files")
    p.add_argument("--steps", type=integer, help="number of sampling periods per run "
                   "(1..10000; default: each scenario's own)")
    p.add_argument("--out", type=out_dir_arg, help="directory for compare.json and the figures "
                   "(default: gfc-verify-out/compare-<A>-vs-<B>...)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="[N:]KEY=VALUE",
                   help="override a scenario field in every scenario, or with an 'N:' prefix "
                   "only in the N-th (1-based), e.g. --set 2:controller.strategy=group")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--quiet", action="store_true", help="no progress bars, no table")
    replica_options(p)
    return p


def add_table2_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``table2`` to ``gfc-verify``'s subcommands."""
    p = subparsers.add_parser(
        "table2", help="Table 2: APF, consensus and DMPC on the Section 4.1 scenario",
        description="Run the paper's Section 4.1 scenario under the APF law [10], the "
        "consensus + APF law [15] (each at its best tuning over a small gain grid), the "
        "proposed DMPC follower law (paper-4.1) and leader law (paper-4.1-leader); print "
        "Table 2 paper vs measured with d_ij_min and d_obs_min, check the paper's claim that "
        "the proposed algorithm forms the formation faster and tracks better, and write "
        "table2.json, report.html and Figs. 2(a), 2(c), 2(d) and 4.",
    )
    p.add_argument("--steps", type=integer,
                   help="sampling periods per run (1..10000, default 100)")
    p.add_argument("--out", type=out_dir_arg, help=f"output directory (default {TABLE2_OUT})")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    p.add_argument("--variant", dest="variants", action="append", metavar="NAME", default=[],
                   help="also run paper-4.1 under this controller variant (repeatable): its "
                   "row, its comparative claim and the verdicts of every claim it makes")
    return p


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text!r}") from None
    if not value >= 0 or not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


def add_hunt_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``gfc-verify hunt`` to the subcommands of the main parser."""
    p = sub.add_parser(
        "hunt", help="search a scenario space for a counterexample to one claim and shrink it",
        description="Search a scenario space with Hypothesis for a scenario on which CLAIM is "
        "violated, shrink it, and write it as a scenario file with its report and figures.",
    )
    p.add_argument("--claim", required=True, type=_claim_name, metavar="CLAIM",
                   help="the claim to hunt: one of " + ", ".join(claim_names.HUNTABLE_CLAIMS)
                   + ", or one a controller variant adds")
    p.add_argument("--variant", default="paper", type=_variant_name, metavar="NAME",
                   help="controller variant the scenarios run (controller.variant; default "
                   "paper; 'gfc-verify scenarios list' lists them)")
    p.add_argument("--law", dest="laws", action="append", choices=claim_names.SUPPORTED_LAWS,
                   help="control law of the scenarios: leader, or follower groups under "
                   "member or group; repeat for several (default: the space's laws; a "
                   "follower-only claim drops leader)")
    p.add_argument("--space", type=Path, help="scenario-space TOML file (default: "
                   "gfc_verify.strategies.DEFAULT_SPACE, or FOLLOWER_SPACE when a follower "
                   "law or a follower-only claim is asked for)")
    p.add_argument("--max-examples", type=int_at_least(1, MAX_EXAMPLES), default=200,
                   help=f"search budget in scenarios, 1..{MAX_EXAMPLES} (default 200); "
                   "shrinking comes on top")
    p.add_argument("--within-hypotheses", action="store_true",
                   help="skip drawn scenarios on which a hypothesis of the variant's theorem "
                   "that the claim needs is unmet (a hunt for counterexamples to the theorem "
                   "as stated)")
    p.add_argument("--seed", type=int_at_least(0), default=0, help="Hypothesis seed (default 0)")
    p.add_argument("--shrink-time", type=_seconds, default=DEFAULT_SHRINK_SECONDS,
                   help=f"seconds of shrinking at most (default {DEFAULT_SHRINK_SECONDS:g})")
    p.add_argument("--out", type=out_dir_arg, help="output directory (default "
                   "gfc-verify-out/hunt-<claim>)")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    replica_options(p)  # for the counterexample's replay only: the search runs once each
    return p


def _claim_name(text: str) -> str:
    """``--claim``: a claim of the paper's, or one some registered variant adds."""
    if text in claim_names.HUNTABLE_CLAIMS:
        return text
    from gfc_verify.variants import get_variant
    from gfc_verify.variants.registry import VariantError, variant_names

    added: list[str] = []
    for name in variant_names():
        try:
            added += [s.name for s in get_variant(name).adds]
        except VariantError:
            continue  # a broken plug-in adds nothing here; naming it reports why
    if text in added:
        return text
    known = claim_names.HUNTABLE_CLAIMS + tuple(added)
    raise argparse.ArgumentTypeError(f"invalid choice: {text!r} (choose from {', '.join(known)})")


def _variant_name(text: str) -> str:
    """``--variant``: a registered controller variant, loaded here so a broken one exits 2."""
    from gfc_verify.variants import get_variant
    from gfc_verify.variants.registry import VariantError

    try:
        return get_variant(text).name
    except VariantError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def add_sweep_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``gfc-verify sweep`` (and ``gfc-verify sweep report DB``) to the main parser."""
    p = sub.add_parser(
        "sweep", help="run a random sample of a scenario space into SQLite, or report on one",
        description="Run scenarios 0..N-1 of a seeded random sample of a scenario space, check "
        "every claim, and store one row per scenario in an SQLite file (resumable). "
        "'gfc-verify sweep report DB' prints each claim's failure rate with Wilson confidence "
        "intervals and writes margin histograms.",
    )
    p.add_argument("action", nargs="?", choices=("report",), help="'report': summarise DB")
    p.add_argument("report_db", nargs="?", type=Path, metavar="DB",
                   help="the database to report on (with 'report')")
    p.add_argument("--n", type=int_at_least(1), help="number of scenarios in the sample "
                   f"(at most {MAX_EXAMPLES})")
    p.add_argument("--seed", type=int_at_least(0), default=0, help="sample seed (default 0)")
    p.add_argument("--space", type=Path, help="scenario-space TOML file (default: built-in)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int_at_least(1, MAX_WORKERS),
                       help=f"local worker processes, 1..{MAX_WORKERS} (default: the number "
                       "of CPUs)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on the Dask scheduler at ADDRESS, e.g. tcp://host:8786")
    p.add_argument("--db", type=Path, help="SQLite results file (created if missing)")
    p.add_argument("--out", type=out_dir_arg, help="with 'report': directory for the histograms "
                   "(default: <DB stem>-report next to DB)")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    replica_options(p, default="1: a sample of a space; replicas multiply its cost")
    return p


def _baseline_spec(spec: str) -> str:
    """argparse type of ``--baseline``: a python, a venv, or a revision git knows here."""
    path = Path(spec)
    if (path.is_dir() and (path / "bin" / "python").exists()) or (
            path.is_file() and os.access(path, os.X_OK)):
        return spec
    ok = shutil.which("git") is not None and subprocess.run(
        ["git", "-C", str(_REPO), "rev-parse", "--verify", "--quiet", f"{spec}^{{commit}}"],
        capture_output=True).returncode == 0
    if not ok:
        raise argparse.ArgumentTypeError(
            f"{spec!r} is neither a python executable, a venv directory, nor a git revision "
            f"of {_REPO}")
    return spec


def add_bench_parser(sub) -> None:
    """Register the ``bench`` subcommand on ``sub`` (argparse subparsers)."""
    p = sub.add_parser(
        "bench", help="time the solve paths per solve and in closed loop",
        description="Time Problems 2 and 4 per solve (naive one-shot CVXPY, DPP re-solve, the "
        "compiled map, the condensed form with Clarabel and QOCO, their raw-solver floors, "
        "and a whole agent-step), a closed-loop run, the compile cache in a hunt, and "
        "optionally this version against --baseline; print the ratios measured in this one "
        "run, the machine load, and each target as met, missed or not measured (speed is "
        "measured, never asserted).  Nothing is written without --results or --json.",
    )
    p.add_argument("--json", type=Path, metavar="FILE",
                   help="also write the figures as JSON ('-': stdout, the table to stderr)")
    p.add_argument("--repeats", type=int_at_least(1), default=5,
                   help="rounds over the instances (5)")
    p.add_argument("--quick", action="store_true", help="tiny run (for tests)")
    p.add_argument("--baseline", metavar="PATH|REV", type=_baseline_spec,
                   help="comparison version for the end-to-end and hunt/sweep targets: a python "
                   "executable or venv directory, or a git revision of this repository "
                   "(extracted to a temporary directory); without it those targets are "
                   "reported as not measured")
    p.add_argument("--results", type=Path, metavar="FILE",
                   help=f"Markdown file to append a dated section to, e.g. {RESULTS_MD} in a "
                   "clone (default: print only)")
