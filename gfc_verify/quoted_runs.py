"""The runs whose numbers the documents quote, as ensembles (:mod:`gfc_verify.quoted`).

A closed loop's numbers depend on the solver's own accuracy
(:mod:`gfc_verify.ensemble`), so every run of :data:`RUNS` is an ensemble:
replica 0 as written and replicas 1.. with every initial position moved by
``simulation.perturbation`` (1e-9 m, seeded by ``simulation.perturbation_seed``),
exactly the replicas ``gfc-verify run --replicas N`` runs.  Each number is
extracted from every replica and quoted as a range (:func:`render`):

* one value when every replica gives the same text in the number's format
  (``0.84``), otherwise ``min–max`` joined by an en dash (``0.83–0.85``,
  ``-0.54–-0.50``; a magnitude quote ``abs`` orders the magnitudes);
* a claim's verdict word (``{scope}.{claim}.verdict``) is the replicas'
  common verdict, or ``fragile`` when they differ; ``.robustness`` is
  ``robust`` or ``fragile``, as ``gfc-verify run --replicas N`` reports it.

:data:`QUOTE_REPLICAS` replicas, or the CLI's default
(:data:`~gfc_verify.ensemble.DEFAULT_REPLICAS`) for a run whose listing a
document shows, so that the prose and the listing range over the same runs.
Numbers that are not a closed loop's (identities of one solve, counts of a
file, derivations) are single values of their own generators in
:mod:`gfc_verify.quoted`.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np

#: The checkout the runs' scenario files are read from (as quoted.ROOT).
_ROOT = Path(__file__).resolve().parents[1]

__all__ = [
    "QUOTE_REPLICAS",
    "RANGE_DASH",
    "Run",
    "RUNS",
    "render",
    "run_numbers",
    "table2_listing",
]

#: Replicas of a quoted ensemble (the variant table's too).
QUOTE_REPLICAS = 3
#: Joins the ends of a range: ``0.83–0.85``.
RANGE_DASH = "\u2013"
#: Verdict words a quote may show instead of a number.
VERDICT_WORDS = ("robust", "fragile", "holds", "violated", "within_precision", "not_checked")

@dataclass(frozen=True, kw_only=True)
class Run:
    """One ensemble of a preset and the numbers taken from it.

    ``extract(out, scenario)`` returns ``{quantity: (value, format)}`` for one
    replica's run; the key of a number is ``f"{name}.{quantity}"`` and its
    text the range over the replicas (:func:`render`).  ``listing`` stores
    the verdict table the CLI prints for the run under ``name`` (an ensemble
    of the CLI's :data:`~gfc_verify.ensemble.DEFAULT_REPLICAS`, which the
    numbers then range over too, so that prose and listing agree).
    """

    name: str
    preset: str
    overrides: tuple[str, ...] = ()
    listing: bool = False
    extract: Callable[..., dict[str, tuple[float | int, str]]]
    #: A scenario file (relative to the repository root) run instead of the preset.
    path: str | None = None
    #: Replicas of the ensemble the numbers are ranges over (replica 0 as written).
    replicas: int = QUOTE_REPLICAS

    @property
    def command(self) -> str:
        sets = (f"--set '{o}'" for o in self.overrides)
        return " ".join(("gfc-verify run", self.path or self.preset, *sets,
                         f"--replicas {self.n_replicas}"))

    @property
    def n_replicas(self) -> int:
        from gfc_verify.ensemble import DEFAULT_REPLICAS

        return DEFAULT_REPLICAS if self.listing else self.replicas


def _claims(report: dict) -> dict[tuple[str, str], dict]:
    return {(c["scope"], c["claim"]): c for c in report["claims"]}


def _rows(c: dict) -> tuple[int, int]:
    return int(c["violations"]), int(c["n_checked"])


def _paper_41(out, scenario) -> dict:
    rep, trace = out.report, out.trace
    c = _claims(rep)
    g = f"group {scenario.agent(1).group}"
    followers = [trace.index(int(i)) for i in scenario.follower_ids]
    fb = np.asarray(trace.fallback)[:, followers]
    per = fb.sum(axis=0)
    ks = np.flatnonzero(fb.any(axis=1))
    conv = c[(g, "convergence")]["extra"]
    return {
        "fallback_steps": (int(fb.sum()), "d"),
        "fallback_steps_per_follower_min": (int(per.min()), "d"),
        "fallback_steps_per_follower_max": (int(per.max()), "d"),
        "first_fallback_k": (int(ks[0]) if ks.size else -1, "d"),
        "last_fallback_k": (int(ks[-1]) if ks.size else -1, "d"),
        "candidate_rows_violated": (_rows(c[(g, "recursive_feasibility")])[0], "d"),
        "collision_violations": (_rows(c[(g, "collision_safety")])[0], "d"),
        "d_ij_min": (rep["metrics"]["d_ij_min"]["value"], ".2f"),
        "convergence_evaluated_from_k": (int(conv["evaluated_from_k"]), "d"),
        **_followers_error(rep),
        **_followers_path(trace, scenario, followers, fb),
    }


def _followers_path(trace, scenario, followers: list[int], fb: np.ndarray) -> dict:
    """Where the followers' flown paths turn back and end (the top-view figure's story).

    ``x_peak`` is the largest x a follower reaches, ``x_peak_k`` the step it
    does (min and max over the followers), ``slot_distance_final`` how far
    each ends from its slot z_r + d_ir (min and max), and
    ``first_fallback_k.uav<i>`` each follower's first fallback step.
    """
    z = np.asarray(trace.z)
    x = z[:, followers, 0]
    peak_k = x.argmax(axis=0)
    slots = np.array([np.asarray(trace.z_r)[-1, :3] + np.asarray(scenario.agent(int(
        trace.agent_ids[i])).offset) for i in followers])
    dist = np.linalg.norm(z[-1, followers, :3] - slots, axis=1)
    out = {
        "followers_x_peak_min": (float(x.max(axis=0).min()), ".0f"),
        "followers_x_peak_max": (float(x.max(axis=0).max()), ".0f"),
        "followers_x_peak_k_min": (int(peak_k.min()), "d"),
        "followers_x_peak_k_max": (int(peak_k.max()), "d"),
        "followers_slot_distance_final_min": (float(dist.min()), ".0f"),
        "followers_slot_distance_final_max": (float(dist.max()), ".0f"),
    }
    for col, i in enumerate(followers):
        ks = np.flatnonzero(fb[:, col])
        out[f"first_fallback_k.uav{int(trace.agent_ids[i])}"] = (
            int(ks[0]) if ks.size else -1, "d")
    return out


def _followers_error(rep: dict) -> dict:
    """The followers' tracking error at the end of the run (m), where the run has followers."""
    sw = rep["metrics"].get("swarm")
    if not sw:
        return {}
    return {"followers_tracking_error_final": (sw["final"]["e_t1_follower"], ".0f")}


def _distance_and_error(out, scenario) -> dict:
    rep = out.report
    return {
        "d_ij_min": (rep["metrics"]["d_ij_min"]["value"], ".2f"),
        **_followers_error(rep),
    }


def _settling(out, scenario) -> dict:
    m = out.report["metrics"]
    return {"t_formation": (m["t_formation"], ".1f"), "t_tracking": (m["t_tracking"], ".1f")}


def _leader_law(out, scenario) -> dict:
    v, n = _rows(_claims(out.report)[("leaders", "eta_nonpositive")])
    return {"eta_positive_rows": (v, "d"), "eta_rows": (n, "d"), **_sums(out.trace, out.report)}


def _sums(trace, report: dict) -> dict:
    """sum_i eta_i(k) over the agents solved at k (the steps where it exceeds the
    ``eta_nonpositive`` tolerance, its largest value) and J_Sigma*(k) at the first
    and the last step."""
    tol = _claims(report)[("leaders", "eta_nonpositive")]["tolerance"]
    solved_mask = np.asarray(trace.status) == "optimal"
    eta = np.where(solved_mask, np.asarray(trace.eta, dtype=float), 0.0)
    solved = solved_mask.any(axis=1)
    eta_sum = np.where(solved, eta.sum(axis=1), np.nan)
    positive = np.flatnonzero(eta_sum > tol)
    j = np.nansum(np.asarray(trace.cost, dtype=float), axis=1)
    has_j = np.flatnonzero(solved)
    out = {"eta_sum_positive_steps": (int(positive.size), "d"),
           "eta_sum_steps": (int(solved.sum()), "d")}
    if positive.size:
        out["eta_sum_max"] = (float(np.nanmax(eta_sum)), ".0f")
        out["eta_sum_first_positive_k"] = (int(positive[0]), "d")
    if has_j.size:
        out["J_sum_first"] = (float(j[has_j[0]]), ".2g")
        out["J_sum_last"] = (float(j[has_j[-1]]), ".2g")
    return out


def _paper_42_group(out, scenario) -> dict:
    rep = out.report
    c = _claims(rep)
    sw = rep["metrics"]["swarm"]
    res: dict[str, tuple[float | int, str]] = {
        "solves": (int(rep["solver"]["n_solves"]), "d"),
        "followers_tracking_error_final": (sw["final"]["e_t1_follower"], ".0f"),
        "d_ij_min": (rep["metrics"]["d_ij_min"]["value"], ".1f"),
        "obstacle_clearance_followers": (sw["obs_clearance_min_followers"]["value"], ".2f"),
        "obstacle_distance_followers": (sw["d_obs_min_followers"]["value"], ".2f"),
        "obstacle_closest_follower": (int(sw["d_obs_min_followers"]["where"]["agent"]), "d"),
        "obstacle_closest_k": (int(sw["d_obs_min_followers"]["where"]["k"]), "d"),
    }
    for name in ("swarm_lyapunov_bound", "swarm_lyapunov_decrease"):
        v, n = _rows(c[("swarm", name)])
        res[f"{name}.violations"], res[f"{name}.rows"] = (v, "d"), (n, "d")
    groups = sorted(int(s.split()[-1]) for s, _ in c if s.startswith("group "))
    per_agent = []
    for m in groups:
        s = f"group {m}"
        for name in ("eta_nonpositive", "lyapunov_decrease", "formation_term_leader"):
            v, n = _rows(c[(s, name)])
            res[f"g{m}.{name}.violations"], res[f"g{m}.{name}.rows"] = (v, "d"), (n, "d")
        res[f"g{m}.exchange_identity.rows"] = (_rows(c[(s, "exchange_identity")])[1], "d")
        for name, fmt in (("formation_bound", ".0f"), ("lyapunov_bound", ".0f"),
                          ("terminal_formation", ".1f"), ("formation_term_leader", ".1f")):
            res[f"g{m}.{name}.worst"] = (c[(s, name)]["worst_margin"], fmt)
        for name in ("lyapunov_bound", "formation_bound"):
            res[f"g{m}.{name}.worst_1"] = (c[(s, name)]["worst_margin"], ".1f")
        lhs = c[(s, "formation_bound")]["extra"]["lhs_by_role"]
        res[f"g{m}.formation_bound.leader_term"] = (lhs["leader"], ".1f")
        per_agent.append(c[(s, "terminal_formation_per_agent")])
    worst = min(per_agent, key=lambda r: r["worst_margin"])
    res["terminal_formation_per_agent.worst"] = (worst["worst_margin"], ".1f")
    res["terminal_formation_per_agent.agent"] = (int(worst["where"]["agent"]), "d")
    fb = min((c[(f"group {m}", "formation_bound_per_agent")] for m in groups),
             key=lambda r: r["worst_margin"])
    res["formation_bound_per_agent.worst"] = (fb["worst_margin"], ".0f")
    return res


#: Every run whose numbers a document quotes.
RUNS = (
    Run(name="paper-4.1", preset="paper-4.1", listing=True, extract=_paper_41),
    Run(name="paper-4.1-vo1", preset="paper-4.1", overrides=("controller.vo_steps=1",),
        extract=_distance_and_error),
    Run(name="paper-4.1-vo0-drop-30-32", preset="paper-4.1",
        overrides=("controller.vo_steps=0", 'controller.drop=["(30)", "(31)", "(32)"]'),
        extract=_settling),
    Run(name="paper-4.1-leader", preset="paper-4.1-leader", extract=_leader_law),
    Run(name="paper-4.2-group", preset="paper-4.2-group", listing=True,
        extract=_paper_42_group),
    Run(name="paper-4.2-member", preset="paper-4.2-member", replicas=5,
        extract=_distance_and_error),
    # the other solve paths, each its own ensemble (the README's solve-path comparison)
    *(Run(name=f"paper-4.2-group-{method}", preset="paper-4.2-group",
          overrides=(f"controller.solve_method={method}",), extract=_distance_and_error)
      for method in ("condensed", "condensed-qoco", "dpp")),
    Run(name="paper-4.1-followers", preset="paper-4.1-followers",
        extract=_distance_and_error),
    # the fixtures proofs/theorem1.md quotes (F2, F4) and its F3 run without (15)
    Run(name="fast-commands", preset="", path="tests/data/fast_commands.toml",
        extract=_leader_law),
    Run(name="rammed-leader", preset="", path="tests/data/rammed_leader.toml",
        extract=_leader_law),
    *(Run(name=f"paper-4.1-leader-vo{w}", preset="paper-4.1-leader",
          overrides=(f"controller.vo_steps={w}",), extract=_leader_law) for w in (0, 1, 25)),
    # a leader and its own member-level follower that swap places (errata E14)
    Run(name="swap-exact-vo", preset="", path="tests/data/leader_follower_swap.toml",
        overrides=("controller.variant=exact-vo",), extract=_distance_and_error),
    Run(name="swap-separation", preset="", path="tests/data/leader_follower_swap.toml",
        overrides=("controller.variant=separation",), extract=_distance_and_error),
)


def _slug(scope: str) -> str:
    return "g" + scope.split()[-1] if scope.startswith("group ") else scope


def _claim_numbers(report: dict) -> dict[str, tuple[float | int, str]]:
    """Every claim's counts and worst margin: ``{scope}.{claim}.{field}`` (scope g<m>).

    With the solver's counts (``solver.infeasible``, ``solver.solves``, added by
    :func:`_run`), these are the keys every run provides.
    """
    out: dict[str, tuple[float | int, str]] = {}
    for c in report["claims"]:
        base = f"{_slug(c['scope'])}.{c['claim']}"
        out[f"{base}.violations"] = (int(c["violations"]), "d")
        out[f"{base}.rows"] = (int(c["n_checked"]), "d")
        out[f"{base}.unmet"] = (int(c.get("n_premise_unmet") or 0), "d")
        if c["worst_margin"] is not None and math.isfinite(c["worst_margin"]):
            out[f"{base}.worst"] = (float(c["worst_margin"]), ".4g")
        for field in ("k", "agent"):
            v = (c.get("where") or {}).get(field)
            if isinstance(v, int):
                out[f"{base}.where.{field}"] = (v, "d")
        if c["scope"].startswith("group "):  # the followers of every group together
            for field, key in (("violations", "violations"), ("n_checked", "rows")):
                name = f"groups.{c['claim']}.{key}"
                out[name] = (out.get(name, (0, "d"))[0] + int(c[field]), "d")
    return out



def _format(value, fmt: str) -> str:
    if value is None:
        return "-"
    if isinstance(value, str):
        return value
    text = format(value, fmt)
    return "0" if fmt.endswith("f") and float(text) == 0 else text  # no "-0"


def render(values: Sequence, fmt: str, magnitude: bool = False) -> str:
    """The text of a quoted number over the replicas (see the module docstring).

    ``values`` holds one value per replica (None where a replica has none);
    words (verdicts) render as the common word, else ``fragile``.
    """
    defined = [v for v in values if v is not None]
    if not defined:
        return "-"
    if any(isinstance(v, str) for v in defined):
        return defined[0] if len(set(defined)) == 1 else "fragile"
    if magnitude:
        defined = [abs(v) for v in defined]
    texts = {_format(v, fmt) for v in defined}
    if len(texts) == 1:
        return texts.pop()
    return f"{_format(min(defined), fmt)}{RANGE_DASH}{_format(max(defined), fmt)}"


def _claim_words(per_replica: Sequence[dict]) -> dict[str, tuple[list[str], str]]:
    """Each claim's verdict and robustness over the replicas' reports."""
    keys = [(c["scope"], c["claim"]) for c in per_replica[0]["claims"]]
    index = [{(c["scope"], c["claim"]): c["verdict"] for c in rep["claims"]}
             for rep in per_replica]
    out = {}
    for scope, claim in keys:
        verdicts = [ix.get((scope, claim), "absent") for ix in index]
        base = f"{_slug(scope)}.{claim}"
        out[f"{base}.verdict"] = (verdicts, "s")
        same = len(set(verdicts)) == 1
        out[f"{base}.robustness"] = (["robust" if same else "fragile"] * len(verdicts), "s")
    return out


def _indexed(value):
    """``value`` with every list turned into a dict keyed by position (``P.0.3``)."""
    if isinstance(value, dict):
        return {k: _indexed(v) for k, v in value.items()}
    if isinstance(value, list):
        return {str(i): _indexed(v) for i, v in enumerate(value)}
    return value


def _metric_numbers(report: dict) -> dict[str, tuple[float | int, str]]:
    """Every numeric leaf of the report's metrics (``metrics.<path>``), of its terminal
    analysis (``terminal.<path>``, eq. (20) and (33): lists indexed by position) and the
    solver's status counts and fallbacks (``solver.status.<status>``, ``solver.fallbacks``)."""
    out: dict[str, tuple[float | int, str]] = {}

    def walk(d: dict, path: str) -> None:
        for k, v in d.items():
            if isinstance(v, dict):
                walk(v, f"{path}{k}.")
            elif isinstance(v, bool) or not isinstance(v, int | float):
                continue
            elif isinstance(v, int):
                out[f"{path}{k}"] = (v, "d")
            elif math.isfinite(v):
                out[f"{path}{k}"] = (float(v), ".4g")

    walk(report.get("metrics") or {}, "metrics.")
    terminal = report.get("terminal") or {}
    walk(_indexed(terminal), "terminal.")
    solver = report["solver"]
    for status, n in (solver.get("status_counts") or {}).items():
        out[f"solver.status.{status}"] = (int(n), "d")
    out["solver.fallbacks"] = (int(solver.get("fallbacks") or 0), "d")
    return out


def _ensemble_counts(words: dict[str, tuple[list[str], str]]) -> dict[str, tuple[int, str]]:
    """Counts over the replicas: claims fragile and in all (``claims.fragile``,
    ``claims.total``), and per claim the replicas of each verdict
    (``{scope}.{claim}.replicas.{verdict}``, the split ``violated 4 / holds 1``)."""
    out: dict[str, tuple[int, str]] = {}
    verdicts = {k.removesuffix(".verdict"): v for k, (v, _) in words.items()
                if k.endswith(".verdict")}
    out["claims.total"] = (len(verdicts), "d")
    out["claims.fragile"] = (sum(len(set(v)) > 1 for v in verdicts.values()), "d")
    out["replicas"] = (len(next(iter(verdicts.values()), [])), "d")
    for base, v in verdicts.items():
        for word in set(v):
            out[f"{base}.replicas.{word}"] = (v.count(word), "d")
    return out


def _scenario(r: Run):
    from gfc_verify.scenario import load_preset, load_scenario

    if r.path is not None:
        return load_scenario(_ROOT / r.path, overrides=r.overrides)
    return load_preset(r.preset, r.overrides)


def _replica(r: Run, index: int) -> tuple[dict, dict, object]:
    """Replica ``index`` of run ``r``: its numbers, its report, its run output (workers: None)."""
    from gfc_verify.ensemble import replica_scenario, replica_specs, replica_summary
    from gfc_verify.pipeline import run_scenario

    scenario = _scenario(r)
    spec = replica_specs(scenario, r.n_replicas)[index]
    out = run_scenario(replica_scenario(scenario, spec), plots=False)
    counts = out.report["solver"]["status_counts"]
    found = {**_claim_numbers(out.report),
             "solver.infeasible": (int(counts.get("infeasible", 0)), "d"),
             "solver.solves": (int(out.report["solver"]["n_solves"]), "d"),
             **_metric_numbers(out.report),
             "failed_solves": (int(replica_summary(out.report)["failed_solves"]), "d"),
             **r.extract(out, scenario)}
    return found, out.report, (out if index == 0 else None)


def _listing(r: Run, run0, reports: Sequence[dict]) -> list[str]:
    """What ``gfc-verify run ... --replicas N`` prints: replica 0's report with the ensemble's."""
    from gfc_verify.ensemble import (
        EnsembleResult,
        Replica,
        aggregate_claims,
        aggregate_metrics,
        replica_specs,
        replica_summary,
    )
    from gfc_verify.report import format_table

    scenario = _scenario(r)
    specs = replica_specs(scenario, r.n_replicas)
    claims = [run0.claims, *(_claim_results(rep) for rep in reports[1:])]
    done = tuple(Replica(spec=s, claims=c, metrics=replica_summary(rep))
                 for s, c, rep in zip(specs, claims, reports, strict=True))
    result = EnsembleResult(run=run0, replicas=done,
                            claims=aggregate_claims([d.claims for d in done]),
                            metrics=aggregate_metrics([d.metrics for d in done]),
                            perturbation=scenario.simulation.perturbation,
                            seed=scenario.simulation.perturbation_seed)
    from gfc_verify.ensemble import annotate_report

    annotate_report(run0.report, result)
    return format_table(run0.report).splitlines()


def _claim_results(report: dict) -> tuple:
    """A report's claims as the light objects :func:`aggregate_claims` reads."""
    from types import SimpleNamespace

    return tuple(SimpleNamespace(scope=c["scope"], claim=c["claim"], verdict=c["verdict"],
                                 worst_margin=c["worst_margin"], violations=c["violations"],
                                 n_checked=c["n_checked"]) for c in report["claims"])


def _strip(report: dict) -> dict:
    """What the parent needs of a worker's report (claims and the solver's counts)."""
    keep = ("claims", "solver", "metrics")
    return {k: report[k] for k in keep if k in report}


def _worker_replica(r: Run, index: int) -> tuple[dict, dict]:
    found, report, _ = _replica(r, index)
    return found, _strip(report)


def run_numbers(r: Run, cache: Path | None = None) -> tuple[dict, list[str] | None]:
    """Run ``r``'s ensemble: every number it yields (ranges) and its listing.

    Replica 0 runs in this process, the others in up to two spawned workers
    (one BLAS thread each), as :func:`gfc_verify.ensemble.run_ensemble`
    does.  With ``cache`` (a directory), a run stored there by an earlier
    call is read instead of re-run (delete the file to re-run it): the
    documents may then quote new keys of a run without running it again.
    """
    stored = None if cache is None else cache / f"{r.name}.json"
    if stored is not None and stored.exists():
        data = json.loads(stored.read_text(encoding="utf-8"))
        return data["numbers"], data["listing"]
    from gfc_verify.blas import kill_workers, single_threaded_blas, worker_init

    found0, report0, run0 = _replica(r, 0)
    results = [(found0, report0)]
    n = r.n_replicas
    if n > 1:
        with single_threaded_blas():
            pool = ProcessPoolExecutor(max_workers=min(2, n - 1, os.cpu_count() or 1),
                                       mp_context=get_context("spawn"),
                                       initializer=worker_init, initargs=(os.getpid(),))
            try:
                futures = [pool.submit(_worker_replica, r, i) for i in range(1, n)]
                results += [f.result() for f in futures]
            except BaseException:
                kill_workers(pool)
                pool.shutdown(wait=False, cancel_futures=True)
                raise
            pool.shutdown(wait=True)
    reports = [rep for _, rep in results]
    per = [f for f, _ in results]
    words = _claim_words(reports)
    keys = dict.fromkeys(k for f in per for k in f)
    numbers = {}
    for q in keys:
        fmt = next(f[q][1] for f in per if q in f)
        values = [f[q][0] if q in f else None for f in per]
        numbers[f"{r.name}.{q}"] = _entry(values, fmt, r.command)
    for q, (values, fmt) in words.items():
        numbers[f"{r.name}.{q}"] = _entry(values, fmt, r.command)
    for q, (value, fmt) in _ensemble_counts(words).items():
        numbers[f"{r.name}.{q}"] = _entry([value], fmt, r.command)
    for q in keys:  # replica 0 alone: the run as written, for prose that compares with it
        if q in per[0]:
            numbers[f"{r.name}.as_written.{q}"] = _entry([per[0][q][0]], per[0][q][1],
                                                          f"{r.command} (replica 0)")
    listing = _listing(r, run0, reports) if r.listing else None
    if stored is not None:
        stored.parent.mkdir(parents=True, exist_ok=True)
        stored.write_text(json.dumps({"numbers": numbers, "listing": listing}, indent=1),
                          encoding="utf-8")
    return numbers, listing


def _entry(values: list, fmt: str, source: str) -> dict:
    clean = [None if isinstance(v, float) and not math.isfinite(v) else v for v in values]
    clean = [v.item() if isinstance(v, np.generic) else v for v in clean]
    return {"value": clean[0], "values": clean, "format": fmt,
            "text": render(clean, fmt), "source": source}


def table2_listing() -> list[str]:
    """What ``gfc-verify table2 --no-plots`` prints (one run of each law: the command has
    no ensemble; its closed-loop rows are quoted as ranges from :data:`RUNS` elsewhere)."""
    from gfc_verify.table2 import format_table2, run_table2

    return format_table2(run_table2()).splitlines()


