"""Checkers for Theorem 1 (leader layer): each takes a Trace and returns a ClaimResult.

The claims and the proof steps they test, by step id (see ``proofs/theorem1.md``
and :mod:`gfc_verify.steps`):

* ``recursive_feasibility`` (steps T1.F1-T1.F5) -- proof part (i): the shifted candidate (24)-(25)
  built from the plan at k satisfies every constraint of the k+1 problem,
  evaluated with the k+1 data.  Whether the solver found a solution is
  reported separately (``extra["solver_status"]``, with ``extra["recovered_from"]`` where
  the iterated convexification recovered steps after a failed first solve); it is not the
  check.
* ``eta_nonpositive`` (T1.S3) -- eta_i*(k) <= 0, the premise taken from (21).
* ``lyapunov_bound`` (T1.S1) -- J_Sigma*(k+1) - J_Sigma*(k) <= sum_i eta_i*(k), eq. (26).
* ``lyapunov_decrease`` (T1.S5) -- J_Sigma*(k+1) <= J_Sigma*(k), the conclusion.
* ``position_compatibility`` (T1.C1) -- (11) on the optimal plans, and the chain (12)
  (planned positions of every pair at least 2R apart).
* ``collision_safety`` / ``obstacle_safety`` (T1.C1, T1.C2) -- the realised trajectory against
  the true, non-convex geometry: ||p_i - p_j|| >= 2R, and distance to each
  obstacle's axis segment >= R + r_s.
* ``intersample_collision_safety`` / ``intersample_obstacle_safety`` -- the same
  inequalities over every instant of the flown path between samples
  (:mod:`gfc_verify.claims.intersample`, ``proofs/intersample.md``); not a step of
  the paper's proof, which speaks of the sampling instants only.
* ``convergence`` (T1.S6) -- the conclusion, "asymptotically stable", as far as a
  finite run shows it (:mod:`gfc_verify.claims.convergence`).

Each claim is evaluated only where its premise holds
(:mod:`gfc_verify.claims.premises`); rows outside it are counted in
``n_premise_unmet``, never as violations.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from gfc_verify.claims import refine
from gfc_verify.claims.accuracy import (
    Laws,
    cost_bounds,
    eta_bounds,
    plan_residuals,
    rounding,
    row_residual_factor,
)
from gfc_verify.claims.cases import Case, collide, into_obstacle, plans, small_group
from gfc_verify.claims.intersample import obstacle_note
from gfc_verify.claims.premises import (
    CANDIDATE,
    REALISED,
    SOLVED_AT_K,
    TRANSITION,
    after_fallback,
    candidate_premise,
    solved,
    transition_premise,
)
from gfc_verify.claims.refine import Refiner, refine_rows
from gfc_verify.claims.spec import CheckContext, ClaimSpec
from gfc_verify.claims.verdict import ClaimResult, summarise
from gfc_verify.dmpc import step_candidate
from gfc_verify.metrics.run import obstacle_distances
from gfc_verify.paper_rows import paper_rows_batch
from gfc_verify.problems.p2_leader import LABELS
from gfc_verify.problems.p4_follower_member import FOLLOWER_LABELS
from gfc_verify.scenario.schema import Scenario
from gfc_verify.tolerances import COST_ATOL, COST_RTOL, GEOMETRY_ATOL
from gfc_verify.trace import Trace
from gfc_verify.variants import get_variant

__all__ = [
    "PAPER_SPECS",
    "CandidateCheck",
    "shifted_candidates",
    "recursive_feasibility",
    "eta_nonpositive",
    "lyapunov_bound",
    "lyapunov_decrease",
    "position_compatibility",
    "collision_safety",
    "obstacle_safety",
]

SCOPE = "leaders"
POSITION_PREMISE = "(11): the agent solved at k; (12): both agents of the pair solved at k"
EQUALITY_LABELS = ("(22.a)", "(22.b)")


@dataclass(frozen=True)
class CandidateCheck:
    """The shifted candidate of every agent at every k+1, evaluated on the k+1 problem.

    ``margins[label]`` has shape (K-1, n): the smallest row margin of that
    family on the paper's own inequality (:func:`gfc_verify.paper_rows.paper_margins`:
    distances, not half-planes; nan where the agent's problem has no such
    family); ``as_solved[label]`` the same for the convexified rows the
    solver received (a diagnostic); ``cost`` is J_i of the candidate under
    the k+1 data, shape (K-1, n).
    ``amplification[label]`` (same shape, families whose problem reports one
    through ``margin_amplification()``, e.g. the exact VO window's): how many
    times the plan's residual a candidate row's margin can be off by.
    """

    margins: dict[str, np.ndarray]
    cost: np.ndarray
    amplification: dict[str, np.ndarray] = field(default_factory=dict)
    as_solved: dict[str, np.ndarray] = field(default_factory=dict)


def _columns(trace: Trace, ids) -> np.ndarray:
    return np.array([trace.index(int(i)) for i in ids], dtype=int)


def shifted_candidates(
    trace: Trace, scenario: Scenario | None = None, agent_ids=None, laws: Laws | None = None,
    variant=None,
) -> CandidateCheck:
    """Build (24)-(25) from each plan at k and evaluate it on the k+1 problem.

    The candidate and the problem are the scenario's controller variant's
    (:meth:`~gfc_verify.variants.base.Variant.candidate`, :func:`~gfc_verify.dmpc.make_law`).

    ``agent_ids`` defaults to the leaders; columns of the result follow it.
    ``laws`` (shared with the error bounds) saves building each problem again;
    ``variant`` is the scenario's (:attr:`CheckContext.variant`), looked up when not given.
    """
    scenario = scenario or trace.scenario
    laws = laws if laws is not None else Laws(trace, scenario)
    variant = variant if variant is not None else get_variant(scenario.controller.variant)
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    K, n = trace.n_steps, len(ids)
    shape = (max(K - 1, 0), n)
    labels = (*LABELS, *FOLLOWER_LABELS, *variant.labels)
    margins = {label: np.full(shape, np.nan) for label in labels}
    as_solved = {label: np.full(shape, np.nan) for label in labels}
    cost = np.full(shape, np.nan)
    amplification: dict[str, np.ndarray] = {}
    for a, i in enumerate(ids.tolist()):
        law = laws.law(i)
        amplify = getattr(law.problem, "margin_amplification", None)
        candidates = [step_candidate(variant, law, *trace.plan(k, i), trace.problem_data(k, i),
                                     laws.u_r_N(k, i)) for k in range(K - 1)]
        z_cand = [c[1] for c in candidates]
        # the rows as solved read the k+1 data: for every k at once where the problem
        # evaluates a batch (its amplification, where it has one, reads its Parameters)
        batch = getattr(law.problem, "evaluate_batch", None)
        batched = (batch(trace.problem_data(slice(1, K), i), np.stack([c[0] for c in candidates]),
                         np.stack(z_cand))
                   if candidates and batch is not None and amplify is None else None)
        if batched is not None:
            cost[:, a], solved = batched
            for label, m in solved.items():
                margins.setdefault(label, np.full(shape, np.nan))[:, a] = m.min(axis=-1)
                as_solved.setdefault(label, np.full(shape, np.nan))[:, a] = m.min(axis=-1)
        for k, candidate in enumerate(candidates if batched is None else ()):
            law.problem.set_data(trace.problem_data(k + 1, i))
            cost[k, a], solved = law.problem.evaluate(*candidate)
            for label, m in solved.items():
                margins.setdefault(label, np.full(shape, np.nan))[k, a] = m.min()
                as_solved.setdefault(label, np.full(shape, np.nan))[k, a] = m.min()
            for label, f in (amplify() if amplify is not None else {}).items():
                amplification.setdefault(label, np.ones(shape))[k, a] = f.max()
        if z_cand:
            # the paper's rows, for every step at once, from the data alone
            paper = paper_rows_batch(law.problem, trace.problem_data(slice(1, K), i),
                                     np.stack(z_cand), solved)
            for label, m in paper.items():
                margins[label][:, a] = m.min(axis=-1)
    return CandidateCheck(margins, cost, amplification, as_solved)


def _status_counts(trace: Trace, cols: np.ndarray) -> dict[str, int]:
    values, counts = np.unique(trace.status[:, cols], return_counts=True)
    return {str(v): int(c) for v, c in zip(values, counts, strict=True)}


def _recovered_counts(trace: Trace, ids) -> dict[str, dict[str, int]]:
    """``{"recovered_from": {first status: n}}`` for the scope's recovered steps, else ``{}``.

    A recovered step's recorded status is its last re-solve's
    (:mod:`gfc_verify.scp`): this says how many of ``solver_status`` were
    not solved at the first attempt.
    """
    wanted = {int(i) for i in ids}
    counts: dict[str, int] = {}
    for r in trace.recoveries:
        if r.agent in wanted:
            counts[r.failed_status] = counts.get(r.failed_status, 0) + 1
    return {"recovered_from": counts} if counts else {}


def recursive_feasibility(
    trace: Trace, scenario: Scenario | None = None, candidates: CandidateCheck | None = None,
    agent_ids=None, scope: str = SCOPE, laws: Laws | None = None, variant=None,
) -> ClaimResult:
    """Proof part (i) of Theorems 1-3, checked on the shifted candidate at every k+1.

    Premise (:func:`~gfc_verify.claims.premises.candidate_premise`): the
    agent and every agent whose plan enters its k+1 problem solved at k, so
    the candidate is built from optimal plans as the proof assumes.
    """
    scenario = scenario or trace.scenario
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    cand = candidates or shifted_candidates(trace, scenario, ids, laws, variant)
    labels = [lbl for lbl, m in cand.margins.items() if np.isfinite(m).any()]
    K1 = max(trace.n_steps - 1, 0)
    stack = (np.stack([cand.margins[lbl] for lbl in labels], axis=-1) if labels
             else np.empty((K1, len(ids), 0)))  # (K-1, n, L)
    valid = np.isfinite(stack)
    # An equality cannot hold "with margin": its rows count only when the
    # residual exceeds the tolerance, i.e. when they are violated.
    for j, lbl in enumerate(labels):
        if lbl in EQUALITY_LABELS:
            valid[..., j] &= stack[..., j] < -GEOMETRY_ATOL
    idx = np.argwhere(valid)
    premise = np.broadcast_to(candidate_premise(trace, scenario, ids)[..., None], stack.shape)
    premise_all = np.broadcast_to(
        candidate_premise(trace, scenario, ids, with_startup=True)[..., None], stack.shape)

    def where(r: int) -> dict:
        k, a, j = idx[r]
        return {"k": int(k) + 1, "agent": int(ids[a]), "label": labels[j]}

    met = premise & np.isfinite(stack)
    per_label = {lbl: (float(np.min(stack[..., j][met[..., j]])) if met[..., j].any() else None)
                 for j, lbl in enumerate(labels)}
    unmet = ~premise & np.isfinite(stack)
    # The candidate is the plan at k shifted: it inherits that plan's primal residual.
    residual = np.broadcast_to(plan_residuals(trace, ids)[:-1, :, None], stack.shape)
    if cand.amplification:
        residual = residual * np.stack([cand.amplification.get(lbl, np.ones(stack.shape[:2]))
                                        for lbl in labels], axis=-1)
    bound = np.nan_to_num(residual, nan=0.0) + rounding(stack)
    solved_per_label = {}
    for lbl in labels:
        m_solved = cand.as_solved.get(lbl)
        ok = met[..., labels.index(lbl)] & np.isfinite(m_solved) if m_solved is not None else None
        solved_per_label[lbl] = float(np.min(m_solved[ok])) if ok is not None and ok.any() \
            else None
    return summarise(
        "recursive_feasibility", scope, stack[valid], GEOMETRY_ATOL, where,
        note="shifted candidate (24)-(25) from the plan at k, every constraint row of the "
        "k+1 problem with the k+1 data, on the paper's own inequality (distances against "
        "2R + mu and R + r_s, not the half-planes solved: those are in extra, 'as solved'); "
        "margins in the deciding row's unit (m, m/s for boxes); "
        "equality rows (22.a)-(22.b) count only if their residual exceeds the tolerance",
        extra={"worst_margin_per_label": per_label,
               "worst_margin_as_solved_per_label": solved_per_label,
               "worst_margin_premise_unmet": (float(np.min(stack[unmet])) if unmet.any()
                                              else None),
               "solver_status": _status_counts(trace, _columns(trace, ids)),
               **_recovered_counts(trace, ids)},
        premise=premise[valid], premise_text=CANDIDATE,
        error_bound=bound[valid], startup=(premise_all & ~premise)[valid],
    )


def _cost_tol(*scales: np.ndarray) -> np.ndarray:
    return COST_ATOL + COST_RTOL * np.max(np.abs(np.stack(scales)), axis=0)


def _refined_extra(info: dict, where) -> dict:
    rows = [{**where(r.pop("row")), **r} for r in info["rows"]]
    return {"refined": info["refined"], "changed_class": info["changed_class"],
            "refine_failed": info["refine_failed"], "refined_rows": rows}


def eta_nonpositive(
    trace: Trace, agent_ids=None, scope: str = SCOPE, scenario: Scenario | None = None,
    laws: Laws | None = None, refiner: Refiner | None = None,
) -> ClaimResult:
    """eta_i*(k) <= 0 for every agent and k: (21) for leaders, (35) for followers.

    Premise: the agent solved at k.  eta of the k = 0 hold plan or of a
    fallback plan is the value at a plan nobody optimised; it is counted in
    ``n_premise_unmet`` and its largest value reported in ``extra``.  Each
    row's error bound comes from its solve's s'z + |z'r|
    (:func:`~gfc_verify.claims.accuracy.eta_bounds`); with ``refiner``, the
    deciding and within-precision rows are re-solved tightly.
    """
    scenario = scenario or trace.scenario
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    cols = _columns(trace, ids)
    n = len(ids)
    eta = trace.eta[:, cols]
    ok = solved(trace)[:, cols]
    margins, tol = -eta, _cost_tol(trace.cost[:, cols])
    bound = eta_bounds(trace, scenario, ids, laws or (refiner.laws if refiner else None))

    def where(r: int) -> dict:
        return {"k": int(r) // n, "agent": int(ids[int(r) % n])}

    extra = {"eta_max": float(np.max(eta[ok])) if ok.any() else None,
             "eta_max_premise_unmet": float(np.max(eta[~ok])) if (~ok).any() else None,
             "p1_status": _p1_counts(trace, cols)}
    if refiner is not None:
        def resolve(r: int):
            t = refiner.tight(int(r) // n, int(ids[int(r) % n]))
            return None if t is None else (-t.eta, t.eta_bound)

        margins, bound, info = refine_rows(margins, tol, bound, ok, resolve, refiner.limit)
        extra.update(_refined_extra(info, where))
    return summarise(
        "eta_nonpositive", scope, margins, tol, where,
        note="margin = -eta_i(k); eta from (21)/(35) with the terminal law (17), which fixes "
        "Lambda's value for every feasible K (Problems 1 and 3 are degenerate)",
        extra=extra, premise=ok, premise_text=SOLVED_AT_K, error_bound=bound,
        startup=solved(trace, with_startup=True)[:, cols] & ~ok,
    )


def _p1_counts(trace: Trace, cols: np.ndarray) -> dict[str, int]:
    values, counts = np.unique(trace.p1_status[:, cols], return_counts=True)
    return {str(v): int(c) for v, c in zip(values, counts, strict=True)}


def _transitions(trace: Trace, scenario: Scenario | None, ids) -> tuple[np.ndarray, str]:
    """Premise of the Lyapunov claims per transition k -> k+1, and a note on what it excluded."""
    premise = transition_premise(trace, scenario or trace.scenario, ids)
    note = ""
    if (~premise).any():
        note = (f"; {int((~premise).sum())} transitions outside the premise (a solve failed, "
                "k = 0 was not solved, or a group-level follower's start-up k < N_f)")
    return premise, note


def _startup_transitions(trace: Trace, scenario: Scenario | None, ids,
                         premise: np.ndarray) -> np.ndarray:
    """Transitions outside ``premise`` only because of a start-up window k < N_f."""
    return transition_premise(trace, scenario or trace.scenario, ids,
                              with_startup=True) & ~premise


def _transition_rows(trace: Trace, ids, refiner: Refiner, k: int, with_eta: bool):
    """Tight (margin, bound) of transition k -> k+1, or None if a re-solve failed."""
    now = [refiner.tight(k, int(i)) for i in ids]
    nxt = [refiner.tight(k + 1, int(i)) for i in ids]
    if any(t is None for t in now + nxt):
        return None
    J_now, J_next = sum(t.cost for t in now), sum(t.cost for t in nxt)
    bound = sum(t.cost_bound for t in now + nxt)
    if not with_eta:
        return J_now - J_next, bound
    return (sum(t.eta for t in now) - (J_next - J_now),
            bound + sum(t.eta_bound for t in now))


def _lyapunov(
    claim: str, trace: Trace, ids, scope: str, scenario: Scenario | None, laws: Laws | None,
    refiner: Refiner | None, with_eta: bool, note: str,
) -> ClaimResult:
    scenario = scenario or trace.scenario
    cols = _columns(trace, ids)
    J, eta = trace.cost[:, cols].sum(axis=1), trace.eta[:, cols].sum(axis=1)
    premise, pnote = _transitions(trace, scenario, ids)
    margin = (eta[:-1] - (J[1:] - J[:-1])) if with_eta else (J[:-1] - J[1:])
    with np.errstate(invalid="ignore"):
        tol = _cost_tol(J[:-1], J[1:])
    # every J*(k), J*(k+1) (and eta(k)) in the margin contributes its own bound
    cb = cost_bounds(trace)[:, cols]
    bound = cb[:-1].sum(axis=1) + cb[1:].sum(axis=1)
    if with_eta:
        eb = eta_bounds(trace, scenario, ids, laws or (refiner.laws if refiner else None))
        bound = bound + eb[:-1].sum(axis=1)
    extra: dict = {}

    def where(r: int) -> dict:
        return {"k": int(r), "agent": "all"}

    if refiner is not None:
        margin, bound, info = refine_rows(
            margin, tol, bound, premise,
            lambda r: _transition_rows(trace, ids, refiner, int(r), with_eta), refiner.limit)
        extra.update(_refined_extra(info, where))
    return summarise(claim, scope, margin, tol, where, note=note + pnote, extra=extra,
                     premise=premise, premise_text=TRANSITION, error_bound=bound,
                     startup=_startup_transitions(trace, scenario, ids, premise))


def lyapunov_bound(
    trace: Trace, agent_ids=None, scope: str = SCOPE, equation: str = "(26)",
    scenario: Scenario | None = None, laws: Laws | None = None, refiner: Refiner | None = None,
) -> ClaimResult:
    """J_Sigma*(k+1) - J_Sigma*(k) <= sum_i eta_i*(k): eq. (26), or (41) for a group.

    Premise (:func:`~gfc_verify.claims.premises.transition_premise`): the
    scope solved at k and k+1, and every plan entering its problems was
    solved at k; J(k) of a plan nobody solved for is not J*(k).  The error
    bound of a row sums the bounds of its J*(k), J*(k+1) and eta(k).
    """
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    return _lyapunov("lyapunov_bound", trace, ids, scope, scenario, laws, refiner, True,
                     f"{equation}: margin = sum eta(k) - (J_Sigma(k+1) - J_Sigma(k))")


def lyapunov_decrease(
    trace: Trace, agent_ids=None, scope: str = SCOPE, scenario: Scenario | None = None,
    laws: Laws | None = None, refiner: Refiner | None = None,
) -> ClaimResult:
    """J_Sigma*(k+1) <= J_Sigma*(k), the conclusion of Theorems 1-3 (premise as for (26))."""
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    return _lyapunov("lyapunov_decrease", trace, ids, scope, scenario, laws, refiner, False,
                     "margin = J_Sigma(k) - J_Sigma(k+1)")


def _pairs(ids, against) -> list[tuple[int, int]]:
    """Unordered pairs (i, j), i in ids, j in against, i != j, each once."""
    out = set()
    for i in ids:
        for j in against:
            if int(i) != int(j):
                out.add((min(int(i), int(j)), max(int(i), int(j))))
    return sorted(out)


def position_compatibility(
    trace: Trace, R: float, agent_ids=None, scope: str = SCOPE
) -> ClaimResult:
    """(11) on the optimal plans and the chain (12) on planned positions.

    (11): ||p*_i(k+l|k) - hat p_i(k+l|k)|| <= mu_i(k+l|k), l = 0..N, for
    every agent with neighbours.  (12): ||p*_i(k+l|k) - p*_j(k+l|k)|| >= 2R
    for every pair an agent avoids (its collision set), which (10)-(11) are
    meant to imply.  Premise: the plans compared are optimal, i.e. the agent
    (for (11)) or both agents (for (12)) solved at k.
    """
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    ids = np.array([i for i in ids if trace.neighbours[int(i)]], dtype=int)
    cols = _columns(trace, ids)
    ok = solved(trace)
    ok_all = solved(trace, with_startup=True)
    h = int(trace.horizon[cols].min()) if len(cols) else 0
    dev = np.linalg.norm(
        trace.z_plan[:, cols, : h + 1, 0:3] - trace.z_assumed[:, cols, : h + 1, 0:3], axis=-1
    )
    m11 = trace.mu[:, cols, : h + 1] - dev  # (K, n, h+1)
    p11 = np.broadcast_to(ok[:, cols, None], m11.shape)
    s11 = np.broadcast_to((ok_all & ~ok)[:, cols, None], m11.shape)
    idx11 = np.argwhere(np.ones(m11.shape, dtype=bool))
    pairs = sorted({(min(int(i), j), max(int(i), j)) for i in ids
                    for j in trace.neighbours[int(i)]})
    blocks, prem12, start12, rows12 = [], [], [], []
    for q, (i, j) in enumerate(pairs):
        a, b = trace.index(i), trace.index(j)
        hq = int(min(trace.horizon[a], trace.horizon[b]))
        d = np.linalg.norm(
            trace.z_plan[:, a, : hq + 1, 0:3] - trace.z_plan[:, b, : hq + 1, 0:3], axis=-1,
        ) - 2 * R  # (K, hq+1)
        blocks.append(d.reshape(-1))
        prem12.append(np.repeat(ok[:, a] & ok[:, b], hq + 1))
        start12.append(np.repeat(ok_all[:, a] & ok_all[:, b] & ~(ok[:, a] & ok[:, b]), hq + 1))
        rows12 += [(k, q, l) for k in range(d.shape[0]) for l in range(d.shape[1])]
    m12 = np.concatenate(blocks) if blocks else np.empty(0)
    p12 = np.concatenate(prem12) if prem12 else np.empty(0, dtype=bool)

    def where(r: int) -> dict:
        if r < len(idx11):
            k, a, l = idx11[r]
            return {"k": int(k), "agent": int(ids[a]), "l": int(l), "label": "(11)"}
        k, q, l = rows12[r - len(idx11)]
        i, j = pairs[q]
        return {"k": int(k), "agent": i, "other": j, "l": int(l), "label": "(12)"}

    margins = np.concatenate([m11.reshape(-1), m12])
    premise = np.concatenate([p11.reshape(-1), p12])
    start = np.concatenate([s11.reshape(-1), *start12])
    # (11) and (12) are rows of the solved problems: each inherits its plans' primal residual
    res = np.nan_to_num(plan_residuals(trace, trace.agent_ids), nan=0.0)  # (K, all agents)
    # (11) is the cone (22.e)/(14.a) of dimension 3: 2 + sqrt 3 residuals (row_residual_factor)
    b11 = row_residual_factor("(11)") * np.broadcast_to(res[:, cols, None], m11.shape).reshape(-1)
    b12 = [np.repeat(res[:, trace.index(i)] + res[:, trace.index(j)],
                     int(min(trace.horizon[trace.index(i)], trace.horizon[trace.index(j)])) + 1)
           for i, j in pairs]
    bound = np.concatenate([b11, *b12]) + rounding(margins, 2 * R)

    def worst(m, p):
        return float(m[p].min()) if p.any() else None

    return summarise(
        "position_compatibility", scope, margins, GEOMETRY_ATOL, where,
        note="(11): mu_i - ||p* - hat p|| on the optimal plans; (12): planned pair "
        "distance - 2R over each collision set, l = 0..N",
        extra={"worst_11": worst(m11.reshape(-1), p11.reshape(-1)), "worst_12": worst(m12, p12)},
        premise=premise, premise_text=POSITION_PREMISE,
        empty_reason="no agent has a collision set", error_bound=bound, startup=start,
    )


def _fallback_note(violated: np.ndarray, after: np.ndarray) -> tuple[dict, str]:
    """How many realised violations came after a fallback of an agent involved."""
    n_after = int(np.sum(violated & after))
    extra = {"violations_after_fallback": n_after}
    return extra, (f"; {n_after} of {int(violated.sum())} violations after a fallback"
                   if violated.any() else "")


def collision_safety(
    trace: Trace, R: float, agent_ids=None, scope: str = SCOPE, against=None
) -> ClaimResult:
    """Realised ||p_i(k) - p_j(k)|| >= 2R for every pair i in ``agent_ids``, j in ``against``.

    Defaults: pairs of leaders (what Theorem 1 covers).  Every row counts;
    ``extra["violations_after_fallback"]`` says how many violations came
    after either agent had applied a fallback input.
    """
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    pairs = _pairs(ids, ids if against is None else against)
    if not pairs:
        return summarise("collision_safety", scope, np.empty(0), GEOMETRY_ATOL, note="no pairs",
                         premise_text=REALISED, empty_reason="no pairs")
    ia = np.array([trace.index(i) for i, _ in pairs])
    ib = np.array([trace.index(j) for _, j in pairs])
    p = trace.z[..., 0:3]
    margin = np.linalg.norm(p[:, ia] - p[:, ib], axis=-1) - 2 * R  # (K+1, P)
    after = after_fallback(trace)
    extra, note = _fallback_note(margin < -GEOMETRY_ATOL, after[:, ia] | after[:, ib])
    n_pairs = len(pairs)
    return summarise(
        "collision_safety", scope, margin, GEOMETRY_ATOL,
        lambda r: {"k": r // n_pairs, "agent": pairs[r % n_pairs][0],
                   "other": pairs[r % n_pairs][1]},
        note="true Euclidean distance at sampling instants, margin = d_ij - 2R" + note,
        extra=extra, premise_text=REALISED,
    )


def obstacle_safety(
    trace: Trace, scenario: Scenario, agent_ids=None, scope: str = SCOPE, note: str = ""
) -> ClaimResult:
    """Realised distance to each obstacle's axis segment >= R + r_s, eq. (4)/(13).

    Every row counts; ``extra["violations_after_fallback"]`` as in
    :func:`collision_safety`.
    """
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    cols = _columns(trace, ids)
    obs = scenario.obstacles
    if not obs or not len(cols):
        return summarise("obstacle_safety", scope, np.empty(0), GEOMETRY_ATOL,
                         note="no obstacles" if not obs else "no agents",
                         premise_text=REALISED,
                         empty_reason="no obstacles" if not obs else "no agents")
    d = obstacle_distances(
        trace.z[:, cols, 0:3], trace.obstacle_centres,
        np.array([o.h_min for o in obs]), np.array([o.h_max for o in obs]),
    )  # (K+1, n, n_obs)
    need = scenario.controller.R + np.array([o.radius for o in obs])
    margin = d - need
    after = np.broadcast_to(after_fallback(trace)[:, cols, None], margin.shape)
    extra, fb_note = _fallback_note(margin < -GEOMETRY_ATOL, after)
    n, n_obs = len(cols), len(obs)
    return summarise(
        "obstacle_safety", scope, margin, GEOMETRY_ATOL,
        lambda r: {"k": r // (n * n_obs), "agent": int(ids[(r // n_obs) % n]),
                   "obstacle": obs[r % n_obs].name},
        note="true distance to the finite vertical axis segment at sampling instants, "
        "margin = d - (R + r_s)" + note + fb_note,
        extra=extra, premise_text=REALISED,
    )


# ------------------------------------------------------------ the claims, declared
def _recursive_feasibility(ctx: CheckContext, scope: str) -> ClaimResult:
    return recursive_feasibility(ctx.trace, ctx.scenario, agent_ids=ctx.ids(scope), scope=scope,
                                 laws=ctx.laws, variant=ctx.variant)


def _eta_nonpositive(ctx: CheckContext, scope: str) -> ClaimResult:
    return eta_nonpositive(ctx.trace, agent_ids=ctx.ids(scope), scope=scope,
                           scenario=ctx.scenario, laws=ctx.laws, refiner=ctx.refiner)


def _position_compatibility(ctx: CheckContext, scope: str) -> ClaimResult:
    return position_compatibility(ctx.trace, ctx.scenario.controller.R, agent_ids=ctx.ids(scope),
                                  scope=scope)


def _collision_safety(ctx: CheckContext, scope: str) -> ClaimResult:
    # a follower group's pairs: each follower against every UAV (Theorem 2's C1)
    against = ctx.trace.agent_ids if scope != SCOPE else None
    return collision_safety(ctx.trace, ctx.scenario.controller.R, agent_ids=ctx.ids(scope),
                            scope=scope, against=against)


def _obstacle_safety(ctx: CheckContext, scope: str) -> ClaimResult:
    return obstacle_safety(ctx.trace, ctx.scenario, agent_ids=ctx.ids(scope), scope=scope,
                           note=obstacle_note(ctx.scenario, scope))


def _candidate_breaks(trace: Trace, scenario: Scenario) -> Trace:
    """The leader's plan at k = 3 outruns the velocity box by 100 m/s."""
    z = trace.z_plan.copy()
    z[3, trace.index(1), :, 3:6] += 100.0
    return dataclasses.replace(trace, z_plan=z)


def _eta_positive(trace: Trace, scenario: Scenario) -> Trace:
    return dataclasses.replace(trace, eta=np.abs(trace.eta) + 1e3)


#: Theorem 1's claims checked by this module's checkers (also in every follower group).
PAPER_SPECS = (
    ClaimSpec(
        name="recursive_feasibility", scopes=("leaders", "group"), unit="label",
        premise=CANDIDATE,
        check=_recursive_feasibility, certifier=refine.cert_candidate, importance=6, order=10,
        holds=Case(fixture="two_leaders", scope="leaders"),
        violated=Case(fixture="two_leaders", scope="leaders", craft=_candidate_breaks)),
    ClaimSpec(
        name="eta_nonpositive", scopes=("leaders", "group"), unit="cost",
        premise=SOLVED_AT_K, check=_eta_nonpositive, certifier=refine.cert_eta,
        importance=8, order=20, holds=small_group(scope="leaders"),
        violated=small_group(_eta_positive, "leaders")),
    ClaimSpec(
        name="position_compatibility", scopes=("leaders", "group"), unit="m",
        premise=POSITION_PREMISE,
        check=_position_compatibility, certifier=refine.cert_position, importance=11,
        order=150, holds=small_group(),
        violated=small_group(lambda t, s: plans(t, 2, slice(None), 10.0))),
    ClaimSpec(
        name="collision_safety", scopes=("leaders", "group"), unit="m", premise=REALISED,
        check=_collision_safety, certifier=refine.cert_collision, importance=0, order=160,
        holds=small_group(),
        violated=small_group(collide)),
    ClaimSpec(
        name="obstacle_safety", scopes=("leaders", "group"), unit="m", premise=REALISED,
        check=_obstacle_safety, certifier=refine.cert_obstacle, importance=1, order=170,
        holds=small_group(),
        violated=small_group(into_obstacle)),
)
