"""One run of a scenario as ``gfc-verify run`` does it: simulate, check, measure, report.

The command line, ``compare`` and ``hunt`` all produce their reports here, so a
counterexample file replayed with ``gfc-verify run`` gives the same report, and
:func:`write_run` writes every run's ``report.json`` and ``report.html`` alike.
:class:`RunProgress` is the one progress bar of a run: simulating (a tick per
step), then checking claims (a tick per scope), plotting (per figure) and
writing (per file), each counted in its own unit and run to 100 %.  An
ensemble (:func:`gfc_verify.ensemble.run_ensemble`, what the command line
runs) calls :func:`run_scenario` once per replica and aggregates their verdicts.
"""

from __future__ import annotations

import shlex
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from gfc_verify.dmpc import simulate
from gfc_verify.laws.common import build_model
from gfc_verify.problems import compile_cache, map_store
from gfc_verify.scenario.schema import Scenario
from gfc_verify.tolerances import tight_solves
from gfc_verify.trace import Trace
from gfc_verify.warning_filters import ignore_solver_chatter

if TYPE_CHECKING:
    from gfc_verify.claims.verdict import ClaimResult

__all__ = ["RunOutput", "RunProgress", "STAGE_UNITS", "run_scenario", "write_run",
           "reproduce_command"]

#: The unit each stage of a run counts on the progress bar.
STAGE_UNITS = {"simulating": "step", "checking claims": "scope", "plotting": "figure",
               "replicas": "replica", "writing": "file"}


@dataclass(frozen=True)
class RunOutput:
    """A finished run: its trace, every claim's result, and the (unwritten) JSON report."""

    trace: Trace
    claims: tuple[ClaimResult, ...]
    report: dict
    figures: tuple[Path, ...]


def run_scenario(
    scenario: Scenario,
    steps: int | None = None,
    progress: Callable[[int], None] | None = None,
    out: Path | None = None,
    plots: bool = True,
    stage: Callable[[str, int], None] | None = None,
    refine: bool = True,
    tight: bool = False,
    compress_trace: bool = False,
) -> RunOutput:
    """Simulate ``scenario``, check every claim, and build its report.

    With ``out``, the trace (``trace.npz``) and, if ``plots``, the figures are
    written there and listed under the report's ``files``; the report itself
    is left to the caller to extend and write (:func:`write_run`).
    ``progress`` is called after each simulated step and each unit of the
    later stages, ``stage`` with the stage's name (``"checking claims"``,
    ``"plotting"``, keys of :data:`STAGE_UNITS`) and its number of units as
    that stage begins.  ``refine``
    (default) re-solves deciding and within-precision rows tightly and
    certifies violations (:func:`gfc_verify.claims.check_all`); ``tight``
    runs every solve of the simulation at ``TIGHT_SOLVER_SETTINGS`` (a fully
    tight run).  ``compress_trace`` deflates ``trace.npz`` (:meth:`Trace.save`).
    """
    def begin(name: str, total: int) -> None:
        if stage is not None:
            stage(name, total)

    timings: dict[str, float] = {}
    try:
        trace, claims, metrics, terminal = _simulate_and_check(
            scenario, steps, progress, begin, refine, tight, timings)
    except map_store.StaleMapError as err:
        # A stored map that is not its model's structure (a change its key did
        # not see): every map this process read from the store is suspect and
        # the run so far was solved on them.  They are deleted (the next run
        # stores them anew from CVXPY) and the run is repeated from CVXPY alone.
        dropped = map_store.discard_loaded()
        compile_cache.clear()
        warnings.warn(f"{err}; the {len(dropped)} other stored map(s) this run read deleted "
                      "too; the run is repeated from CVXPY, without the store",
                      RuntimeWarning, stacklevel=2)
        with map_store.empty_store(enabled=False):
            trace, claims, metrics, terminal = _simulate_and_check(
                scenario, steps, progress, begin, refine, tight, timings)

    start = time.perf_counter()
    figures: list[Path] = []
    if out is not None and plots:
        from gfc_verify.plots.save import figure_names, save_figures

        begin("plotting", len(figure_names(scenario)))
        figures = save_figures(trace, scenario, out, modified=bool(scenario.overrides),
                               progress=progress)
    timings["plot_s"] = time.perf_counter() - start

    from gfc_verify.report import build_report

    report = build_report(scenario, trace, claims, metrics, terminal, timings,
                          solver_settings={"settings": "tight" if tight else "default",
                                           "refine": bool(refine)})
    if out is not None:
        report["files"] = {
            "trace": str(trace.save(out / "trace.npz", compress=compress_trace)),
            "figures": [str(f) for f in figures],
        }
    return RunOutput(trace, claims, report, tuple(figures))


def _simulate_and_check(scenario, steps, progress, begin, refine, tight, timings):
    """The simulation and the claim checks of :func:`run_scenario` (timed into ``timings``)."""
    start = time.perf_counter()
    with warnings.catch_warnings():
        # Solver chatter is recorded in the trace's statuses; any other warning
        # (numpy's while checking claims among them) is shown.
        ignore_solver_chatter()
        with tight_solves(tight):
            trace = simulate(scenario, steps=steps, progress=progress)
        timings["simulate_s"] = time.perf_counter() - start
        # imported here, not at the top, so that the first step comes sooner
        # (and matplotlib only when plotting)
        from gfc_verify.claims import check_all, check_scopes
        from gfc_verify.metrics.swarm import metrics_for
        from gfc_verify.report import terminal_report

        begin("checking claims", len(check_scopes(trace)))
        start = time.perf_counter()
        claims = tuple(check_all(trace, scenario, refine=refine, progress=progress))
        metrics = metrics_for(trace, scenario)
        terminal = terminal_report(scenario, build_model(scenario))
    timings["check_s"] = time.perf_counter() - start
    return trace, claims, metrics, terminal


def write_run(run: RunOutput, out: Path, *, command: str | None = None,
              extra: dict | None = None, html_copy: Path | None = None,
              stage: Callable[[str, int], None] | None = None,
              progress: Callable[[int], None] | None = None) -> list[Path]:
    """Write a run's ``report.json`` and ``report.html`` into ``out``.

    ``command`` (the command line that reproduces the run) and ``extra``
    (e.g. a hunt's record) are added to the report first; ``html_copy`` is a
    second path for the HTML page (``--html FILE``).  ``stage`` and
    ``progress`` as for :func:`run_scenario` (stage ``"writing"``, a tick
    per file).  Returns the paths written.
    """
    from gfc_verify.html_report import HTML_NAME, write_html
    from gfc_verify.report import write_report

    if stage is not None:
        stage("writing", 2 + (html_copy is not None))
    report = run.report
    if command is not None:
        report["command"] = command
    report.update(extra or {})
    writers = [lambda: write_report(report, out / "report.json"),
               lambda: write_html(report, out / HTML_NAME, run.figures)]
    if html_copy is not None:
        writers.append(lambda: write_html(report, html_copy, run.figures))
    written = []
    for write in writers:
        written.append(write())
        if progress is not None:
            progress(len(written))
    return written


def reproduce_command(target: str, steps: int | None = None, overrides=(), drop=()) -> str:
    """The ``gfc-verify run`` command line that reproduces a run, shell-quoted."""
    argv = ["gfc-verify", "run", str(target)]
    if steps is not None:
        argv += ["--steps", str(steps)]
    for o in overrides:
        argv += ["--set", o]
    for d in drop:
        argv += ["--drop", d]
    return shlex.join(argv)


class RunProgress:
    """One tqdm bar on stderr over a whole run, each stage counted in its own unit.

    The bar starts on ``simulating 0/steps step``; :meth:`step` (pass it as
    ``progress``) ticks the current stage; :meth:`stage` (pass it as
    ``stage``) first runs the current stage to 100 % (a stage that ends
    early, e.g. a simulation cut short, still shows as done), then restarts
    the bar on the new stage's name, total and unit (:data:`STAGE_UNITS`).
    ``desc``, e.g. a compared run's label, prefixes every stage's name.
    """

    def __init__(self, steps: int, *, quiet: bool = False, desc: str = "",
                 file=None) -> None:
        from tqdm import tqdm

        self._prefix = f"{desc}: " if desc else ""
        self.stages: list[str] = ["simulating"]
        self.bar = tqdm(total=steps, desc=f"{self._prefix}simulating",
                        unit=STAGE_UNITS["simulating"], file=file or sys.stderr,
                        disable=quiet, leave=False, dynamic_ncols=True)

    def step(self, k: int = 0) -> None:
        self.bar.update(1)

    def _finish(self) -> None:
        if self.bar.total is not None and self.bar.n != self.bar.total:
            self.bar.n = self.bar.total
        self.bar.refresh()

    def stage(self, name: str, total: int) -> None:
        self._finish()
        self.stages.append(name)
        self.bar.unit = STAGE_UNITS.get(name, "it")
        self.bar.set_description(f"{self._prefix}{name}", refresh=False)
        self.bar.reset(total=total)

    def close(self) -> None:
        self._finish()
        self.bar.close()
