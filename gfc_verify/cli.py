"""Command-line interface: ``gfc-verify``.

Exit status: 0 when the run completed, whatever the claims say (a failing
claim is a finding); 1 with ``--strict`` when any claim is violated; 2 on bad
input (scenario file, ``--set`` override, output path), with a one-paragraph
message and no traceback: every such error is a
:class:`gfc_verify.errors.UserInputError`, caught once, in :func:`main`.

Start-up is kept short by importing on demand: this module imports only the
standard library; a subcommand's module (and cvxpy, matplotlib, ...) is
imported when that subcommand runs, and the subcommands defined in other
modules (:data:`LAZY_COMMANDS`) register their full parser only when named
on the command line (``tests/test_cli_lazy.py`` checks what ``--help`` and
``scenarios list`` import).
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from gfc_verify.cli_parsers import replica_options
from gfc_verify.errors import UserInputError
from gfc_verify.guards import integer

__all__ = ["main", "build_parser", "LAZY_COMMANDS"]

DEMO_PRESET = "paper-4.1"
DEFAULT_OUT = Path("gfc-verify-out")

#: Subcommands whose runner lives in its own module:
#: name -> (module, "module:function" adding the parser, function running it, one-line
#: help).  The parsers live in light modules (gfc_verify/cli_parsers.py), so that
#: ``gfc-verify COMMAND --help`` imports neither the command's module nor numpy.
#: The help is repeated here so that ``gfc-verify --help`` lists every command
#: without importing its module (a test keeps it equal to the module's own).
LAZY_COMMANDS: dict[str, tuple[str, str, str, str]] = {
    "compare": ("gfc_verify.compare", "gfc_verify.cli_parsers:add_compare_parser",
                "run_compare",
                "run several scenarios and compare them side by side (Figs. 7-10)"),
    "table2": ("gfc_verify.table2", "gfc_verify.cli_parsers:add_table2_parser",
               "run_table2_command",
               "Table 2: APF, consensus and DMPC on the Section 4.1 scenario"),
    "hunt": ("gfc_verify.hunt", "gfc_verify.cli_parsers:add_hunt_parser", "run_hunt",
             "search a scenario space for a counterexample to one claim and shrink it"),
    "sweep": ("gfc_verify.sweep.command", "gfc_verify.cli_parsers:add_sweep_parser", "run_sweep",
              "run a random sample of a scenario space into SQLite, or report on one"),
    "bench": ("gfc_verify.bench", "gfc_verify.cli_parsers:add_bench_parser",
              "run_bench_command", "time the solve paths per solve and in closed loop"),
    "lectures": ("gfc_verify.lectures", "gfc_verify.lectures:add_lectures_parser",
                 "run_lectures_command", "build the lecture notebooks and their HTML site"),
}


class _UsageError(UserInputError):
    """Bad input that is not a scenario file (e.g. an option out of range)."""


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors capped like every other message (it quotes the value)."""

    def error(self, message: str):
        from gfc_verify.guards import cap_message, escape

        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {cap_message(escape(message))}\n")


def _named_command(argv: Sequence[str] | None) -> str | None:
    """The subcommand on the command line: the first argument that is not an option.

    The top-level options (``-h``, ``--version``) take no value, so this is
    what argparse will dispatch on.
    """
    args = sys.argv[1:] if argv is None else argv
    return next((a for a in args if not a.startswith("-")), None)


def build_parser(argv: Sequence[str] | None = None, *, full: bool = True
                 ) -> argparse.ArgumentParser:
    """The ``gfc-verify`` parser.

    Parameters
    ----------
    argv : sequence of str, optional
        The command line about to be parsed; with ``full=False`` only the
        subcommand it names (if any) of :data:`LAZY_COMMANDS` gets its full
        parser, the others a placeholder that carries their help line.
    full : bool
        Register every subcommand's full parser (imports their modules).
    """
    from gfc_verify.guards import out_dir_arg
    from gfc_verify.variants.registry import variant_names

    parser = _Parser(
        prog="gfc-verify",
        description="Simulate the synchronous-DMPC UAV swarm of the paper and check its "
        "stability claims numerically.",
        epilog="controller variants (select with --set controller.variant=NAME; "
        "'gfc-verify scenarios list' describes them): " + ", ".join(variant_names()),
    )
    from gfc_verify import __version__

    parser.add_argument("--version", action="version", version=f"gfc-verify {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    def run_options(p: argparse.ArgumentParser) -> None:
        p.add_argument("--steps", type=integer,
                       help="number of sampling periods to simulate (1..10000)")
        p.add_argument("--out", type=out_dir_arg, help="directory for report.json, trace.npz, "
                       "figures (default: gfc-verify-out/<scenario name>)")
        p.add_argument("--json", type=Path, metavar="FILE",
                       help="also write the JSON report to this file ('-': stdout, and no "
                       "table)")
        p.add_argument("--html", type=Path, metavar="FILE",
                       help="also write the self-contained HTML report to this file ('-': "
                       "stdout, and no table; report.html is always written to the output "
                       "directory)")
        p.add_argument("--strict", action="store_true",
                       help="exit 1 if any claim is violated")
        p.add_argument("--quiet", action="store_true", help="no progress bar, no table")
        p.add_argument("--no-plots", action="store_true", help="skip the figures")
        p.add_argument("--compress-trace", action="store_true",
                       help="write trace.npz compressed (smaller, more CPU; default: "
                       "uncompressed)")
        p.add_argument("--set", dest="overrides", action="append", default=[],
                       metavar="KEY=VALUE",
                       help="override a scenario field, e.g. --set controller.vo_steps=25 "
                       "(validated like the file; recorded in the report)")
        p.add_argument("--drop", dest="drop", action="append", default=[], metavar="FAMILY",
                       help='diagnosis: leave a constraint family out, e.g. --drop "(30)"; '
                       "the run is marked as a modified scenario")
        p.add_argument("--no-refine", action="store_true",
                       help="skip the tight re-solves of deciding and within-precision rows "
                       "and the certification of violations (faster; bounds are kept)")
        p.add_argument("--tight", action="store_true",
                       help="solve every problem of the simulation at the tight settings "
                       "(TIGHT_SOLVER_SETTINGS in gfc_verify/tolerances.py)")
        replica_options(p)

    demo = sub.add_parser(
        "demo", help=f"run the paper's Section 4.1 scenario ({DEMO_PRESET})",
        description=f"Run preset {DEMO_PRESET}: the paper's Section 4.1 swarm (UAV 4 the "
        "leader, six member-level followers, five obstacles, two of them moving), check "
        "every claim of Theorems 1 and 2, and write report.json, report.html, trace.npz and "
        "the figures. The same as 'gfc-verify run paper-4.1'.",
    )
    run_options(demo)
    run = sub.add_parser("run", help="run a scenario file or a built-in preset")
    run.add_argument("scenario", help="path to a scenario .toml file, or a preset name")
    run_options(run)

    sc = sub.add_parser("scenarios", help="list, show or export built-in presets")
    sc_sub = sc.add_subparsers(dest="action", required=True)
    sc_sub.add_parser("list", help="list preset names and controller variants")
    show = sc_sub.add_parser("show", help="print a preset's TOML")
    show.add_argument("name", help="a preset name ('gfc-verify scenarios list' lists them)")
    export = sc_sub.add_parser("export", help="write a preset as a scenario file on stdout")
    export.add_argument("name", help="a preset name ('gfc-verify scenarios list' lists them); "
                        "every field is written, with the preset's comments")
    gen = sc_sub.add_parser("generate", help="write a grouped swarm (Section 4.2 scaled up) "
                            "as a scenario file on stdout")
    gen.add_argument("--uavs", type=integer, required=True, help="number of UAVs (1..200)")
    gen.add_argument("--steps", type=integer, default=100,
                     help="simulation.steps (default 100)")
    gen.add_argument("--strategy", choices=("member", "group"), default="member")
    gen.add_argument("--prune", choices=("implied", "off"), default="implied",
                     help="controller.prune (proofs/pruning.md; default implied)")

    named = _named_command(argv)
    for name, (_, adder, _, help_line) in LAZY_COMMANDS.items():
        if full or name == named:
            module, _, function = adder.partition(":")
            getattr(importlib.import_module(module), function)(sub)
        else:  # never parsed: a command named on the line gets its real parser
            sub.add_parser(name, help=help_line)
    return parser


def replica_settings(args, scenario=None) -> tuple[int, tuple[str, ...]]:
    """The replica count and extra solve paths of a command line, validated (exit 2).

    The count is ``--replicas``, else the scenario's ``simulation.replicas``
    (none without a scenario), else the default.
    """
    from gfc_verify.ensemble import DEFAULT_REPLICAS, parse_solve_methods, resolve_replicas
    from gfc_verify.scenario.schema import LIMITS

    option = getattr(args, "replicas", None)
    n = (resolve_replicas(option, scenario) if scenario is not None
         else DEFAULT_REPLICAS if option is None else option)
    if not 1 <= n <= LIMITS.replicas:
        raise _UsageError(f"option '--replicas': must be an integer between 1 and "
                          f"{LIMITS.replicas} (SCHEMA.md, Limits), got {n}.")
    try:
        methods = parse_solve_methods(
            getattr(args, "replica_solve_methods", None),
            None if scenario is None else scenario.controller.solve_method)
    except ValueError as err:
        raise _UsageError(f"option '--replica-solve-methods': {err}.") from None
    return n, methods


def run_overrides(args) -> tuple[str, ...]:
    """``--set`` overrides plus ``--drop`` as the override ``controller.drop=[...]``."""
    drop = getattr(args, "drop", [])
    extra = (f"controller.drop={json.dumps(list(drop))}",) if drop else ()
    return tuple(args.overrides) + extra


def _out_dir(args, name: str) -> Path:
    from gfc_verify.guards import default_out
    from gfc_verify.io import safe_slug, writable_dir

    # the loader admits only safe names; a Scenario built in Python is slugged too,
    # so the default output never leaves gfc-verify-out/ (nor follows a link planted there)
    out = args.out if args.out is not None else default_out(DEFAULT_OUT / safe_slug(name))
    return writable_dir(out)


#: What a run writes into its output directory besides figures: name -> what it is.
_RUN_FILES = {"report.json": "the run's own report.json", "report.html": "the run's own "
              "report.html", "trace.npz": "the run's own trace"}


def _file_target(path: Path | None, option: str, target: str, out: Path,
                 own: str, other: tuple[Path, str] | None = None) -> Path | None:
    """``--json FILE`` / ``--html FILE``: checked before the run, not after.

    The file must be new or a regular file that is neither the input scenario
    nor another file of the run (``own`` is the one it duplicates anyway);
    None when absent or ``-`` (stdout).
    """
    if path is None:
        return None
    from gfc_verify.guards import check_output_file

    reserved = [(out / name, what) for name, what in _RUN_FILES.items() if name != own]
    reserved += [(png, "one of the run's figures") for png in sorted(out.glob("*.png"))]
    if Path(target).is_file():
        reserved.append((Path(target), "the input scenario"))
    if other is not None:  # the other output option's file
        reserved.append(other)
    return check_output_file(path, option, reserved=reserved)


def _check_model(scenario, target: str) -> None:
    """Last resort: the model of eq. (3) must build from values the loader accepted."""
    import numpy as np

    from gfc_verify.laws.common import build_model
    from gfc_verify.scenario import ScenarioError

    try:
        model = build_model(scenario)
        ok = bool(np.isfinite(model.G).all() and np.isfinite(model.H).all())
    except Exception as err:  # noqa: BLE001 - turned into a one-paragraph exit 2
        raise ScenarioError(target, "model", "the discrete model G, H of eq. (3) cannot be "
                            f"built from tau_v and Ts ({type(err).__name__}: {err})") from None
    if not ok:
        raise ScenarioError(target, "model", "the discrete model G, H of eq. (3) is not "
                            "finite for these tau_v and Ts")


def _run(args, target: str) -> int:
    from gfc_verify.ensemble import run_ensemble
    from gfc_verify.pipeline import RunProgress, reproduce_command, write_run
    from gfc_verify.scenario import ScenarioError, resolve_scenario
    from gfc_verify.scenario.run_length import check_steps

    check_steps(args.steps)
    scenario = resolve_scenario(target, overrides=run_overrides(args))
    if args.steps is not None and args.steps > scenario.simulation.steps:
        # The file's expressions were checked on its own run length only: validate
        # the longer run too (the result is discarded, so it is not marked modified).
        try:
            resolve_scenario(
                target, overrides=(*run_overrides(args), f"simulation.steps={args.steps}")
            )
        except ScenarioError as err:
            raise ScenarioError(
                err.file, err.field, f"{err.reason.rstrip('.')} (with --steps {args.steps})"
            ) from None
    _check_model(scenario, target)
    replicas, methods = replica_settings(args, scenario)
    out = _out_dir(args, scenario.name)  # fail before the run, not after
    json_file = _file_target(args.json, "--json", target, out, "report.json")
    html_arg = getattr(args, "html", None)
    html_file = _file_target(html_arg, "--html", target, out, "report.html",
                             (json_file, "the --json file") if json_file else None)
    to_stdout = [opt for opt, arg in (("--json", args.json), ("--html", html_arg))
                 if arg is not None and str(arg) == "-"]
    if len(to_stdout) > 1:
        raise _UsageError("options '--json -' and '--html -': only one output can go to "
                          "stdout.")
    steps = args.steps or scenario.simulation.steps

    bar = RunProgress(steps, quiet=args.quiet)
    command = reproduce_command(target, args.steps, args.overrides, getattr(args, "drop", ()))
    try:
        run = run_ensemble(scenario, replicas=replicas, solve_methods=methods, steps=steps,
                           progress=bar.step, out=out, plots=not args.no_plots,
                           stage=bar.stage, refine=not args.no_refine, tight=args.tight,
                           compress_trace=args.compress_trace).run
        report, claims = run.report, run.claims
        write_run(run, out, command=command, html_copy=html_file, stage=bar.stage,
                  progress=bar.step)
    # an output that fails during the run (the disk filled up) raises
    # gfc_verify.io.OutputWriteError, a UserInputError naming the file that
    # main() prints; any other OSError is not the output's fault and keeps its
    # traceback (a missing solver library, a worker pool that died, ...)
    finally:
        bar.close()
    from gfc_verify.report import format_table, write_report

    if json_file is not None:
        try:
            write_report(report, json_file)
        except OSError as err:
            msg = f"option '--json {json_file}': cannot write ({err.strerror})."
            raise _UsageError(msg) from None
    if to_stdout == ["--json"]:
        from gfc_verify.report import report_json

        sys.stdout.write(report_json(report))
    elif to_stdout == ["--html"]:
        from gfc_verify.html_report import render_html

        sys.stdout.write(render_html(report, run.figures))
    elif not args.quiet:
        print(format_table(report))
        print(f"report, trace{'' if args.no_plots else ' and figures'} in {out}/")
    violated = any(not cl.holds for cl in claims)
    return 1 if (args.strict and violated) else 0


def _scenarios(args) -> int:
    from gfc_verify.scenario import list_presets, preset_text

    if args.action == "list":
        from gfc_verify.scenario import load_preset

        for name in list_presets():
            print(f"{name:24s} {load_preset(name).description}")
        from gfc_verify.variants.registry import available_variants

        print("\ncontroller variants (controller.variant = NAME):")
        for v in available_variants():
            print(f"{v.name:24s} {v.summary or v.target} ({v.source})")
        return 0
    if args.action == "show":
        # The preset exactly as shipped, with its comments citing the paper.
        sys.stdout.write(preset_text(args.name))
        return 0
    if args.action == "generate":
        from gfc_verify.scenario import ScenarioError
        from gfc_verify.scenario.generate import swarm_toml
        from gfc_verify.scenario.run_length import check_steps
        from gfc_verify.scenario.schema import LIMITS

        check_steps(args.steps)  # the file it writes must load
        if not 1 <= args.uavs <= LIMITS.agents:
            raise ScenarioError(None, "--uavs", f"must be 1..{LIMITS.agents}, got {args.uavs}")
        sys.stdout.write(swarm_toml(args.uavs, steps=args.steps, strategy=args.strategy,
                                    prune=args.prune))
        return 0
    from gfc_verify.scenario import export_toml, load_preset
    from gfc_verify.scenario.comments import merge_comments

    # Every field, in the canonical layout, with the preset's comments citing the paper.
    sys.stdout.write(merge_comments(preset_text(args.name), export_toml(load_preset(args.name))))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``gfc-verify`` console script."""
    args = build_parser(argv, full=False).parse_args(argv)
    # after parsing: --help and --version need neither (nor numpy)
    from gfc_verify.guards import print_error

    try:
        if args.command == "scenarios":  # no numeric work: loads no BLAS
            return _scenarios(args)
        from gfc_verify.blas import one_blas_thread, single_threaded_blas

        # one BLAS thread for the command's work, restored after it (gfc_verify/blas.py
        # says why); the environment's for the workers that replicas, sweeps and hunts
        # spawn, set after this process's BLAS is loaded so that its own count is restored
        with one_blas_thread(), single_threaded_blas():
            if args.command in LAZY_COMMANDS:
                module, _, runner, _ = LAZY_COMMANDS[args.command]
                return getattr(importlib.import_module(module), runner)(args)
            return _run(args, DEMO_PRESET if args.command == "demo" else args.scenario)
    except UserInputError as err:
        # the one place bad input (every subclass, from every command) becomes exit 2
        print_error(err)
        return 2
    except KeyboardInterrupt:
        print("gfc-verify: interrupted", file=sys.stderr)
        return 130
    except RuntimeError as err:
        # a stale stored map outside a run (which repeats itself from CVXPY): a cache
        # fault, not bad input; looked up in sys.modules so that no command imports
        # the store (and numpy) only to name this error
        store = sys.modules.get("gfc_verify.problems.map_store")
        if store is None or not isinstance(err, store.StaleMapError):
            raise
        print(f"gfc-verify: {err}; run the command again: the map is rebuilt from CVXPY",
              file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
