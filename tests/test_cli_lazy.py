"""Start-up imports only what a command needs.

The tests assert on the modules imported, in a fresh interpreter, never on
time (benchmarks/cli_startup.py measures the time).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys

import pytest

import gfc_verify
from gfc_verify.cli import LAZY_COMMANDS, build_parser

#: Heavy packages no start-up path may import before it needs them.
HEAVY = ("cvxpy", "clarabel", "matplotlib", "control", "scipy", "hypothesis", "dask")

# Run the CLI in a fresh interpreter and print the top-level packages and the
# gfc_verify modules it imported (at exit, or at the first simulated step).
_PROBE = r"""
import json, os, sys
def report():
    mods = sorted(sys.modules)
    print("MODULES " + json.dumps(mods))
    sys.stdout.flush()
if sys.argv[1] == "first-step":
    import gfc_verify.pipeline as pipeline
    def step(self, k=0):
        report()
        os._exit(0)
    pipeline.RunProgress.step = step
from gfc_verify.cli import main
try:
    code = main(sys.argv[2:])
except SystemExit as exit:
    code = exit.code
report()
sys.exit(code)
"""


def _imported(mode: str, *argv: str) -> tuple[set[str], set[str]]:
    done = subprocess.run([sys.executable, "-c", _PROBE, mode, *argv], capture_output=True,
                          text=True, timeout=300)
    line = next(ln for ln in done.stdout.splitlines() if ln.startswith("MODULES "))
    modules = set(json.loads(line[len("MODULES "):]))
    return {m.split(".")[0] for m in modules}, {m for m in modules if m.startswith("gfc_verify")}


@pytest.mark.parametrize("argv", [("--help",), ("--version",), ("scenarios", "list"),
                                  ("scenarios", "show", "paper-4.1")])
def test_help_and_scenarios_import_nothing_heavy(argv):
    packages, ours = _imported("exit", *argv)
    assert not packages & set(HEAVY), packages & set(HEAVY)
    # no subcommand module, no problem, no claim
    assert not {m for m in ours if m.partition(".")[2] in LAZY_COMMANDS
                or m.startswith(("gfc_verify.problems", "gfc_verify.claims", "gfc_verify.dmpc"))}


def test_top_level_help_imports_not_even_numpy():
    packages, _ = _imported("exit", "--help")
    assert "numpy" not in packages


def test_a_run_reaches_its_first_step_without_plots_or_claims(tmp_path):
    packages, ours = _imported("first-step", "run", "paper-4.1", "--steps", "2", "--quiet",
                               "--out", str(tmp_path))
    # the problems are built: the probe did reach the loop (CVXPY itself is imported only
    # for a structure with no stored map: tests/test_map_store.py)
    assert "gfc_verify.problems.p2_leader" in ours
    # plots are on for this run, yet matplotlib waits for the plotting stage
    assert not packages & {"matplotlib", "control", "hypothesis", "dask"}
    assert not ours & {"gfc_verify.claims", "gfc_verify.certify", "gfc_verify.plots",
                       "gfc_verify.report", "gfc_verify.metrics", "gfc_verify.terminal"}


def test_a_whole_run_without_plots_never_imports_matplotlib(tmp_path):
    # the report's terminal analysis needs python-control's dare only when called,
    # and importing python-control pulls in matplotlib
    packages, ours = _imported("exit", "run", "paper-4.1-leader", "--steps", "3", "--quiet",
                               "--no-plots", "--no-refine", "--out", str(tmp_path))
    assert "gfc_verify.report" in ours  # the run did report
    assert not packages & {"matplotlib", "hypothesis", "dask"}


#: Every subcommand, and an option only its full parser has (the placeholder has none).
SUBCOMMAND_HELP = {
    ("demo",): "--no-refine", ("run",): "--no-refine", ("compare",): "[N:]KEY=VALUE",
    ("table2",): "--steps", ("hunt",): "--shrink-time", ("sweep",): "--scheduler",
    ("bench",): "--baseline", ("lectures",): "build", ("lectures", "build"): "--jobs",
    ("scenarios",): "generate", ("scenarios", "list"): "-h", ("scenarios", "show"): "name",
    ("scenarios", "export"): "name", ("scenarios", "generate"): "--uavs",
}


@pytest.mark.parametrize("argv", sorted(SUBCOMMAND_HELP), ids=" ".join)
def test_every_subcommands_help_is_its_full_parser_and_imports_nothing_heavy(argv):
    # the parsers live in light modules (gfc_verify/cli_parsers.py): neither the
    # command's module nor numpy is imported to print its help
    done = subprocess.run([sys.executable, "-c", _PROBE, "exit", *argv, "--help"],
                          capture_output=True, text=True, timeout=300)
    assert SUBCOMMAND_HELP[argv] in done.stdout, done.stdout
    line = next(ln for ln in done.stdout.splitlines() if ln.startswith("MODULES "))
    modules = set(json.loads(line[len("MODULES "):]))
    packages = {m.split(".")[0] for m in modules}
    assert not packages & {*HEAVY, "numpy"}, packages & {*HEAVY, "numpy"}
    commands = {f"gfc_verify.{n}" for n in LAZY_COMMANDS if n != "lectures"}
    assert not modules & commands, modules & commands


def test_every_subcommands_help_takes_under_0_3_s_of_cpu():
    # CPU time of the child, not wall time: a loaded machine delays it, it hardly
    # inflates it; the imports above are why it is small
    slow = {}
    for argv in SUBCOMMAND_HELP:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run([sys.executable, "-m", "gfc_verify.cli", *argv, "--help"],
                       capture_output=True, timeout=300, check=True)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        if cpu >= 0.3:
            slow[" ".join(argv)] = round(cpu, 3)
    assert not slow, slow


def test_every_positional_argument_has_help():
    parser = build_parser(full=True)
    missing = []

    def walk(p, name):
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                for sub_name, sub in action.choices.items():
                    walk(sub, f"{name} {sub_name}")
            elif not action.option_strings and not action.help:
                missing.append(f"{name} {action.dest}")

    walk(parser, "gfc-verify")
    assert not missing, missing


def test_placeholder_help_lines_equal_the_modules_own():
    def helps(parser):
        sub = next(a for a in parser._actions if a.dest == "command")
        return {a.dest: a.help for a in sub._choices_actions}

    full, lazy = helps(build_parser()), helps(build_parser([], full=False))
    assert full == lazy
    assert set(LAZY_COMMANDS) <= set(full)


def test_import_gfc_verify_does_not_import_cvxpy():
    code = ("import sys, gfc_verify; assert 'cvxpy' not in sys.modules; "
            "assert set(gfc_verify.__all__) <= set(dir(gfc_verify)); "
            "gfc_verify.Trace; assert 'gfc_verify.trace' in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)


def test_public_api_resolves_lazily():
    for name in gfc_verify.__all__:
        assert getattr(gfc_verify, name) is not None
    from gfc_verify.claims import check_all
    from gfc_verify.dmpc import simulate

    assert gfc_verify.check_all is check_all and gfc_verify.simulate is simulate
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        gfc_verify.nonsense  # noqa: B018
