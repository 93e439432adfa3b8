"""Checkers for Theorem 1 (leader layer): each takes a Trace and returns a ClaimResult.

The claims and the proof steps they test (see ``proofs/theorem1.md``):

* ``recursive_feasibility`` -- proof part (i): the shifted candidate (24)-(25)
  built from the plan at k satisfies every constraint of the k+1 problem,
  evaluated with the k+1 data.  Whether the solver found a solution is
  reported separately (``extra["solver_status"]``); it is not the check.
* ``eta_nonpositive`` -- eta_i*(k) <= 0, the premise taken from (21).
* ``lyapunov_bound`` -- J_Sigma*(k+1) - J_Sigma*(k) <= sum_i eta_i*(k), eq. (26).
* ``lyapunov_decrease`` -- J_Sigma*(k+1) <= J_Sigma*(k), the conclusion.
* ``position_compatibility`` -- (11) on the optimal plans, and the chain (12)
  (planned positions of every pair at least 2R apart).
* ``collision_safety`` / ``obstacle_safety`` -- the realised trajectory against
  the true, non-convex geometry: ||p_i - p_j|| >= 2R, and distance to each
  obstacle's axis segment >= R + r_s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gfc_verify.claims.verdict import ClaimResult, summarise
from gfc_verify.dmpc import LeaderLaw, build_model, shift_plan
from gfc_verify.metrics import obstacle_distances
from gfc_verify.problems.p2_leader import LABELS
from gfc_verify.scenario.schema import Scenario
from gfc_verify.tolerances import COST_ATOL, COST_RTOL, GEOMETRY_ATOL
from gfc_verify.trace import Trace

__all__ = [
    "CLAIMS",
    "CandidateCheck",
    "shifted_candidates",
    "recursive_feasibility",
    "eta_nonpositive",
    "lyapunov_bound",
    "lyapunov_decrease",
    "position_compatibility",
    "collision_safety",
    "obstacle_safety",
    "check_theorem1",
]

SCOPE = "leaders"
EQUALITY_LABELS = ("(22.a)", "(22.b)")


@dataclass(frozen=True)
class CandidateCheck:
    """The shifted candidate of every agent at every k+1, evaluated on the k+1 problem.

    ``margins[label]`` has shape (K-1, n): the smallest row margin of that
    family (nan where the agent's problem has no such family); ``cost`` is
    J_i of the candidate under the k+1 data, shape (K-1, n).
    """

    margins: dict[str, np.ndarray]
    cost: np.ndarray


def shifted_candidates(trace: Trace, scenario: Scenario | None = None) -> CandidateCheck:
    """Build (24)-(25) from each plan at k and evaluate it on the k+1 Problem 2."""
    scenario = scenario or trace.scenario
    model = build_model(scenario)
    K, n = trace.n_steps, len(trace.agent_ids)
    margins = {label: np.full((max(K - 1, 0), n), np.nan) for label in LABELS}
    cost = np.full((max(K - 1, 0), n), np.nan)
    for a, i in enumerate(trace.agent_ids.tolist()):
        problem = LeaderLaw(scenario, model, i).problem
        for k in range(K - 1):
            candidate = shift_plan(model, trace.u_plan[k, a], trace.z_plan[k, a])
            problem.set_data(trace.leader_data(k + 1, i))
            cost[k, a], rows = problem.evaluate(*candidate)
            for label, m in rows.items():
                margins[label][k, a] = m.min()
    return CandidateCheck(margins, cost)


def _status_counts(trace: Trace) -> dict[str, int]:
    values, counts = np.unique(trace.status, return_counts=True)
    return {str(v): int(c) for v, c in zip(values, counts, strict=True)}


def recursive_feasibility(
    trace: Trace, scenario: Scenario | None = None, candidates: CandidateCheck | None = None
) -> ClaimResult:
    """Proof part (i) of Theorem 1, checked on the shifted candidate at every k+1."""
    cand = candidates or shifted_candidates(trace, scenario)
    labels = [lbl for lbl, m in cand.margins.items() if np.isfinite(m).any()]
    stack = np.stack([cand.margins[lbl] for lbl in labels], axis=-1)  # (K-1, n, L)
    valid = np.isfinite(stack)
    # An equality cannot hold "with margin": its rows count only when the
    # residual exceeds the tolerance, i.e. when they are violated.
    for j, lbl in enumerate(labels):
        if lbl in EQUALITY_LABELS:
            valid[..., j] &= stack[..., j] < -GEOMETRY_ATOL
    idx = np.argwhere(valid)
    ids = trace.agent_ids

    def where(r: int) -> dict:
        k, a, j = idx[r]
        return {"k": int(k) + 1, "agent": int(ids[a]), "label": labels[j]}

    per_label = {lbl: float(np.nanmin(cand.margins[lbl])) for lbl in labels}
    return summarise(
        "recursive_feasibility", SCOPE, stack[valid], GEOMETRY_ATOL, where,
        note="shifted candidate (24)-(25) from the plan at k, every constraint row of the "
        "k+1 problem (convexified as solved) with the k+1 data; margins in m (m/s for boxes); "
        "equality rows (22.a)-(22.b) count only if their residual exceeds the tolerance",
        extra={"worst_margin_per_label": per_label, "solver_status": _status_counts(trace)},
    )


def _cost_tol(*scales: np.ndarray) -> np.ndarray:
    return COST_ATOL + COST_RTOL * np.max(np.abs(np.stack(scales)), axis=0)


def eta_nonpositive(trace: Trace) -> ClaimResult:
    """eta_i*(k) <= 0 for every leader and k, the premise of (26) taken from (21)."""
    ids = trace.agent_ids
    n = len(ids)
    return summarise(
        "eta_nonpositive", SCOPE, -trace.eta, _cost_tol(trace.cost),
        lambda r: {"k": r // n, "agent": int(ids[r % n])},
        note="margin = -eta_i(k); eta from (21) with the terminal law (17), which fixes "
        "Lambda's value for every feasible K (Problem 1 is degenerate)",
        extra={"eta_max": float(np.max(trace.eta)), "p1_status": _p1_counts(trace)},
    )


def _p1_counts(trace: Trace) -> dict[str, int]:
    values, counts = np.unique(trace.p1_status, return_counts=True)
    return {str(v): int(c) for v, c in zip(values, counts, strict=True)}


def _transitions(trace: Trace) -> tuple[np.ndarray, str]:
    """Steps k whose k -> k+1 transition has J* defined at k+1 (no failed solve there)."""
    failed = trace.fallback.any(axis=1)
    keep = np.flatnonzero(~failed[1:])
    note = ""
    if failed[1:].any():
        note = f"; excluded {int(failed[1:].sum())} transitions into a failed solve (J* undefined)"
    return keep, note


def lyapunov_bound(trace: Trace) -> ClaimResult:
    """J_Sigma*(k+1) - J_Sigma*(k) <= sum_i eta_i*(k), eq. (26)."""
    J, eta = trace.cost.sum(axis=1), trace.eta.sum(axis=1)
    keep, note = _transitions(trace)
    margin = eta[keep] - (J[keep + 1] - J[keep])
    return summarise(
        "lyapunov_bound", SCOPE, margin, _cost_tol(J[keep], J[keep + 1]),
        lambda r: {"k": int(keep[r]), "agent": "all"},
        note="margin = sum eta(k) - (J_Sigma(k+1) - J_Sigma(k))" + note,
    )


def lyapunov_decrease(trace: Trace) -> ClaimResult:
    """J_Sigma*(k+1) <= J_Sigma*(k), the conclusion of Theorem 1."""
    J = trace.cost.sum(axis=1)
    keep, note = _transitions(trace)
    margin = J[keep] - J[keep + 1]
    return summarise(
        "lyapunov_decrease", SCOPE, margin, _cost_tol(J[keep], J[keep + 1]),
        lambda r: {"k": int(keep[r]), "agent": "all"},
        note="margin = J_Sigma(k) - J_Sigma(k+1)" + note,
    )


def _pair_index(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.triu_indices(n, k=1)


def position_compatibility(trace: Trace, R: float) -> ClaimResult:
    """(11) on the optimal plans and the chain (12) on planned positions.

    (11): ||p*_i(k+l|k) - hat p_i(k+l|k)|| <= mu_i(k+l|k), l = 0..N, for
    every agent with neighbours.  (12): ||p*_i(k+l|k) - p*_j(k+l|k)|| >= 2R
    for every communicating pair, which (10)-(11) are meant to imply.
    """
    ids = trace.agent_ids
    dev = np.linalg.norm(trace.z_plan[..., 0:3] - trace.z_assumed[..., 0:3], axis=-1)
    m11 = trace.mu - dev  # (K, n, N+1); inf where an agent has no neighbours
    has_nb = np.array([len(trace.neighbours[int(i)]) > 0 for i in ids])
    m11 = m11[:, has_nb]
    idx11 = np.argwhere(np.ones(m11.shape, dtype=bool))
    ids11 = ids[has_nb]
    pairs = [
        (a, b) for a, b in zip(*_pair_index(len(ids)), strict=True)
        if int(ids[b]) in trace.neighbours[int(ids[a])]
    ]
    p = trace.z_plan[..., 0:3]
    if pairs:
        ia, ib = np.array(pairs).T
        m12 = np.linalg.norm(p[:, ia] - p[:, ib], axis=-1) - 2 * R  # (K, P, N+1)
    else:
        m12 = np.empty((trace.n_steps, 0, p.shape[2]))
    idx12 = np.argwhere(np.ones(m12.shape, dtype=bool))

    def where(r: int) -> dict:
        if r < len(idx11):
            k, a, l = idx11[r]
            return {"k": int(k), "agent": int(ids11[a]), "l": int(l), "label": "(11)"}
        k, q, l = idx12[r - len(idx11)]
        a, b = pairs[q]
        return {"k": int(k), "agent": int(ids[a]), "other": int(ids[b]), "l": int(l),
                "label": "(12)"}

    margins = np.concatenate([m11.reshape(-1), m12.reshape(-1)])
    return summarise(
        "position_compatibility", SCOPE, margins, GEOMETRY_ATOL, where,
        note="(11): mu_i - ||p* - hat p|| on the optimal plans; (12): planned pair "
        "distance - 2R, l = 0..N",
        extra={
            "worst_11": float(m11.min()) if m11.size else None,
            "worst_12": float(m12.min()) if m12.size else None,
        },
    )


def collision_safety(trace: Trace, R: float) -> ClaimResult:
    """Realised ||p_i(k) - p_j(k)|| >= 2R for every pair and sampling instant."""
    ids = trace.agent_ids
    ia, ib = _pair_index(len(ids))
    p = trace.z[..., 0:3]
    margin = np.linalg.norm(p[:, ia] - p[:, ib], axis=-1) - 2 * R  # (K+1, P)
    n_pairs = len(ia)
    return summarise(
        "collision_safety", SCOPE, margin, GEOMETRY_ATOL,
        lambda r: {"k": r // n_pairs, "agent": int(ids[ia[r % n_pairs]]),
                   "other": int(ids[ib[r % n_pairs]])},
        note="true Euclidean distance at sampling instants, margin = d_ij - 2R",
    )


def obstacle_safety(trace: Trace, scenario: Scenario) -> ClaimResult:
    """Realised distance to each obstacle's axis segment >= R + r_s, eq. (4)/(13)."""
    ids = trace.agent_ids
    obs = scenario.obstacles
    if not obs:
        return summarise("obstacle_safety", SCOPE, np.empty(0), GEOMETRY_ATOL,
                         note="no obstacles")
    d = obstacle_distances(
        trace.z[..., 0:3], trace.obstacle_centres,
        np.array([o.h_min for o in obs]), np.array([o.h_max for o in obs]),
    )  # (K+1, n, n_obs)
    need = scenario.controller.R + np.array([o.radius for o in obs])
    margin = d - need
    n, n_obs = len(ids), len(obs)
    return summarise(
        "obstacle_safety", SCOPE, margin, GEOMETRY_ATOL,
        lambda r: {"k": r // (n * n_obs), "agent": int(ids[(r // n_obs) % n]),
                   "obstacle": obs[r % n_obs].name},
        note="true distance to the finite vertical axis segment at sampling instants, "
        "margin = d - (R + r_s)",
    )


#: Claim names in report order.
CLAIMS = (
    "recursive_feasibility",
    "eta_nonpositive",
    "lyapunov_bound",
    "lyapunov_decrease",
    "position_compatibility",
    "collision_safety",
    "obstacle_safety",
)


def check_theorem1(trace: Trace, scenario: Scenario | None = None) -> tuple[ClaimResult, ...]:
    """Every Theorem 1 claim on one trace, in :data:`CLAIMS` order."""
    scenario = scenario or trace.scenario
    R = scenario.controller.R
    return (
        recursive_feasibility(trace, scenario),
        eta_nonpositive(trace),
        lyapunov_bound(trace),
        lyapunov_decrease(trace),
        position_compatibility(trace, R),
        collision_safety(trace, R),
        obstacle_safety(trace, scenario),
    )
