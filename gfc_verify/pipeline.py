"""One run of a scenario as ``gfc-verify run`` does it: simulate, check, measure, report.

The command line, ``compare`` and ``hunt`` all produce their reports here, so a
counterexample file replayed with ``gfc-verify run`` gives the same report, and
:func:`write_run` writes every run's ``report.json`` and ``report.html`` alike.
:class:`RunProgress` is the one progress bar of a run: simulating (a tick per
step), then checking, plotting and writing.  An ensemble
(:func:`gfc_verify.ensemble.run_ensemble`, what the command line runs) calls
:func:`run_scenario` once per replica and aggregates their verdicts.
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

from gfc_verify.dmpc import build_model, simulate
from gfc_verify.scenario.schema import Scenario
from gfc_verify.tolerances import tight_solves
from gfc_verify.trace import Trace

if TYPE_CHECKING:
    from gfc_verify.claims.verdict import ClaimResult

__all__ = ["RunOutput", "RunProgress", "STAGE_WEIGHTS", "run_scenario", "write_run",
           "reproduce_command"]

#: Width of each stage after the simulation on the progress bar, in simulated
#: steps per step (measured on ``gfc-verify demo``: simulate 7.8 s, check
#: 1.5 s, plot 4.5 s for 100 steps), so the bar moves at roughly even speed.
STAGE_WEIGHTS = {"checking": 0.2, "plotting": 0.6, "writing": 0.05}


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
    stage: Callable[[str], None] | None = None,
    refine: bool = True,
    tight: bool = False,
    compress_trace: bool = False,
) -> RunOutput:
    """Simulate ``scenario``, check every claim, and build its report.

    With ``out``, the trace (``trace.npz``) and, if ``plots``, the figures are
    written there and listed under the report's ``files``; the report itself
    is left to the caller to extend and write (:func:`write_run`).
    ``progress`` is called after each simulated step, ``stage`` with
    ``"checking"`` and ``"plotting"`` as those stages begin.  ``refine``
    (default) re-solves deciding and within-precision rows tightly and
    certifies violations (:func:`gfc_verify.claims.check_all`); ``tight``
    runs every solve of the simulation at ``TIGHT_SOLVER_SETTINGS`` (a fully
    tight run).  ``compress_trace`` deflates ``trace.npz`` (:meth:`Trace.save`).
    """
    def begin(name: str) -> None:
        if stage is not None:
            stage(name)

    timings: dict[str, float] = {}
    start = time.perf_counter()
    with warnings.catch_warnings():
        # Solver chatter is recorded in the trace's statuses.
        warnings.simplefilter("ignore")
        with tight_solves(tight):
            trace = simulate(scenario, steps=steps, progress=progress)
        timings["simulate_s"] = time.perf_counter() - start
        begin("checking")
        # imported here, not at the top, so that the first step comes sooner
        # (and matplotlib only when plotting)
        from gfc_verify.claims import check_all
        from gfc_verify.metrics import metrics_for
        from gfc_verify.report import build_report, terminal_report

        start = time.perf_counter()
        claims = tuple(check_all(trace, scenario, refine=refine))
        metrics = metrics_for(trace, scenario)
        terminal = terminal_report(scenario, build_model(scenario))
    timings["check_s"] = time.perf_counter() - start

    start = time.perf_counter()
    figures: list[Path] = []
    if out is not None and plots:
        begin("plotting")
        from gfc_verify.plots import save_figures

        figures = save_figures(trace, scenario, out, modified=bool(scenario.overrides))
    timings["plot_s"] = time.perf_counter() - start

    report = build_report(scenario, trace, claims, metrics, terminal, timings)
    report["solver"]["settings"] = "tight" if tight else "default"
    report["solver"]["refine"] = bool(refine)
    if out is not None:
        report["files"] = {
            "trace": str(trace.save(out / "trace.npz", compress=compress_trace)),
            "figures": [str(f) for f in figures],
        }
    return RunOutput(trace, claims, report, tuple(figures))


def write_run(run: RunOutput, out: Path, *, command: str | None = None,
              extra: dict | None = None, html_copy: Path | None = None,
              stage: Callable[[str], None] | None = None) -> list[Path]:
    """Write a run's ``report.json`` and ``report.html`` into ``out``.

    ``command`` (the command line that reproduces the run) and ``extra``
    (e.g. a hunt's record) are added to the report first; ``html_copy`` is a
    second path for the HTML page (``--html FILE``).  Returns the paths written.
    """
    from gfc_verify.html_report import HTML_NAME, write_html
    from gfc_verify.report import write_report

    if stage is not None:
        stage("writing")
    report = run.report
    if command is not None:
        report["command"] = command
    report.update(extra or {})
    written = [write_report(report, out / "report.json"),
               write_html(report, out / HTML_NAME, run.figures)]
    if html_copy is not None:
        written.append(write_html(report, html_copy, run.figures))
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
    """One tqdm bar on stderr over a whole run.

    A tick per simulated step (:meth:`step`, pass it as ``progress``), then
    checking, plotting and writing (:meth:`stage`, pass it as ``stage``), each
    as wide as :data:`STAGE_WEIGHTS` says and named in the bar's description.
    """

    def __init__(self, steps: int, *, plots: bool = True, quiet: bool = False,
                 desc: str = "simulating") -> None:
        from tqdm import tqdm

        self._width = {name: max(1, round(w * steps)) for name, w in STAGE_WEIGHTS.items()
                       if plots or name != "plotting"}
        self._current: str | None = None
        self.bar = tqdm(total=steps + sum(self._width.values()), desc=desc, unit="step",
                        file=sys.stderr, disable=quiet, leave=False, dynamic_ncols=True)

    def step(self, k: int = 0) -> None:
        self.bar.update(1)

    def _finish(self) -> None:
        if self._current is not None:
            self.bar.update(self._width.get(self._current, 0))
            self._current = None

    def stage(self, name: str) -> None:
        self._finish()
        self._current = name
        self.bar.set_description(name)
        self.bar.refresh()

    def close(self) -> None:
        self._finish()
        self.bar.close()
