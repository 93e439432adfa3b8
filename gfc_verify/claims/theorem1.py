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
from gfc_verify.dmpc import build_model, make_law, shift_plan
from gfc_verify.metrics import obstacle_distances
from gfc_verify.problems.p2_leader import LABELS
from gfc_verify.problems.p4_follower_member import FOLLOWER_LABELS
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


def _columns(trace: Trace, ids) -> np.ndarray:
    return np.array([trace.index(int(i)) for i in ids], dtype=int)


def shifted_candidates(
    trace: Trace, scenario: Scenario | None = None, agent_ids=None
) -> CandidateCheck:
    """Build (24)-(25) from each plan at k and evaluate it on the k+1 problem.

    ``agent_ids`` defaults to the leaders; columns of the result follow it.
    """
    scenario = scenario or trace.scenario
    model = build_model(scenario)
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    K, n = trace.n_steps, len(ids)
    margins = {label: np.full((max(K - 1, 0), n), np.nan)
               for label in (*LABELS, *FOLLOWER_LABELS)}
    cost = np.full((max(K - 1, 0), n), np.nan)
    for a, i in enumerate(ids.tolist()):
        problem = make_law(scenario, model, i).problem
        for k in range(K - 1):
            candidate = shift_plan(model, *trace.plan(k, i))
            problem.set_data(trace.problem_data(k + 1, i))
            cost[k, a], rows = problem.evaluate(*candidate)
            for label, m in rows.items():
                margins[label][k, a] = m.min()
    return CandidateCheck(margins, cost)


def _status_counts(trace: Trace, cols: np.ndarray) -> dict[str, int]:
    values, counts = np.unique(trace.status[:, cols], return_counts=True)
    return {str(v): int(c) for v, c in zip(values, counts, strict=True)}


def recursive_feasibility(
    trace: Trace, scenario: Scenario | None = None, candidates: CandidateCheck | None = None,
    agent_ids=None, scope: str = SCOPE,
) -> ClaimResult:
    """Proof part (i) of Theorems 1-3, checked on the shifted candidate at every k+1."""
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    cand = candidates or shifted_candidates(trace, scenario, ids)
    labels = [lbl for lbl, m in cand.margins.items() if np.isfinite(m).any()]
    stack = np.stack([cand.margins[lbl] for lbl in labels], axis=-1)  # (K-1, n, L)
    valid = np.isfinite(stack)
    # An equality cannot hold "with margin": its rows count only when the
    # residual exceeds the tolerance, i.e. when they are violated.
    for j, lbl in enumerate(labels):
        if lbl in EQUALITY_LABELS:
            valid[..., j] &= stack[..., j] < -GEOMETRY_ATOL
    idx = np.argwhere(valid)

    def where(r: int) -> dict:
        k, a, j = idx[r]
        return {"k": int(k) + 1, "agent": int(ids[a]), "label": labels[j]}

    per_label = {lbl: float(np.nanmin(cand.margins[lbl])) for lbl in labels}
    return summarise(
        "recursive_feasibility", scope, stack[valid], GEOMETRY_ATOL, where,
        note="shifted candidate (24)-(25) from the plan at k, every constraint row of the "
        "k+1 problem (convexified as solved) with the k+1 data; margins in m (m/s for boxes); "
        "equality rows (22.a)-(22.b) count only if their residual exceeds the tolerance",
        extra={"worst_margin_per_label": per_label,
               "solver_status": _status_counts(trace, _columns(trace, ids))},
    )


def _cost_tol(*scales: np.ndarray) -> np.ndarray:
    return COST_ATOL + COST_RTOL * np.max(np.abs(np.stack(scales)), axis=0)


def eta_nonpositive(trace: Trace, agent_ids=None, scope: str = SCOPE) -> ClaimResult:
    """eta_i*(k) <= 0 for every agent and k: (21) for leaders, (35) for followers."""
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    cols = _columns(trace, ids)
    n = len(ids)
    eta = trace.eta[:, cols]
    return summarise(
        "eta_nonpositive", scope, -eta, _cost_tol(trace.cost[:, cols]),
        lambda r: {"k": r // n, "agent": int(ids[r % n])},
        note="margin = -eta_i(k); eta from (21)/(35) with the terminal law (17), which fixes "
        "Lambda's value for every feasible K (Problems 1 and 3 are degenerate)",
        extra={"eta_max": float(np.max(eta)) if eta.size else None,
               "p1_status": _p1_counts(trace, cols)},
    )


def _p1_counts(trace: Trace, cols: np.ndarray) -> dict[str, int]:
    values, counts = np.unique(trace.p1_status[:, cols], return_counts=True)
    return {str(v): int(c) for v, c in zip(values, counts, strict=True)}


def _transitions(trace: Trace, cols: np.ndarray) -> tuple[np.ndarray, str]:
    """Steps k whose k -> k+1 transition has J* defined at k+1 (no failed solve there)."""
    failed = trace.fallback[:, cols].any(axis=1)
    keep = np.flatnonzero(~failed[1:])
    note = ""
    if failed[1:].any():
        note = f"; excluded {int(failed[1:].sum())} transitions into a failed solve (J* undefined)"
    return keep, note


def lyapunov_bound(
    trace: Trace, agent_ids=None, scope: str = SCOPE, equation: str = "(26)"
) -> ClaimResult:
    """J_Sigma*(k+1) - J_Sigma*(k) <= sum_i eta_i*(k): eq. (26), or (41) for a group."""
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    cols = _columns(trace, ids)
    J, eta = trace.cost[:, cols].sum(axis=1), trace.eta[:, cols].sum(axis=1)
    keep, note = _transitions(trace, cols)
    margin = eta[keep] - (J[keep + 1] - J[keep])
    return summarise(
        "lyapunov_bound", scope, margin, _cost_tol(J[keep], J[keep + 1]),
        lambda r: {"k": int(keep[r]), "agent": "all"},
        note=f"{equation}: margin = sum eta(k) - (J_Sigma(k+1) - J_Sigma(k))" + note,
    )


def lyapunov_decrease(trace: Trace, agent_ids=None, scope: str = SCOPE) -> ClaimResult:
    """J_Sigma*(k+1) <= J_Sigma*(k), the conclusion of Theorems 1-3."""
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    cols = _columns(trace, ids)
    J = trace.cost[:, cols].sum(axis=1)
    keep, note = _transitions(trace, cols)
    margin = J[keep] - J[keep + 1]
    return summarise(
        "lyapunov_decrease", scope, margin, _cost_tol(J[keep], J[keep + 1]),
        lambda r: {"k": int(keep[r]), "agent": "all"},
        note="margin = J_Sigma(k) - J_Sigma(k+1)" + note,
    )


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
    meant to imply.
    """
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    ids = np.array([i for i in ids if trace.neighbours[int(i)]], dtype=int)
    cols = _columns(trace, ids)
    h = int(trace.horizon[cols].min()) if len(cols) else 0
    dev = np.linalg.norm(
        trace.z_plan[:, cols, : h + 1, 0:3] - trace.z_assumed[:, cols, : h + 1, 0:3], axis=-1
    )
    m11 = trace.mu[:, cols, : h + 1] - dev  # (K, n, h+1)
    idx11 = np.argwhere(np.ones(m11.shape, dtype=bool))
    pairs = sorted({(min(int(i), j), max(int(i), j)) for i in ids
                    for j in trace.neighbours[int(i)]})
    blocks, rows12 = [], []
    for q, (i, j) in enumerate(pairs):
        hq = int(min(trace.horizon[trace.index(i)], trace.horizon[trace.index(j)]))
        d = np.linalg.norm(
            trace.z_plan[:, trace.index(i), : hq + 1, 0:3]
            - trace.z_plan[:, trace.index(j), : hq + 1, 0:3], axis=-1,
        ) - 2 * R  # (K, hq+1)
        blocks.append(d.reshape(-1))
        rows12 += [(k, q, l) for k in range(d.shape[0]) for l in range(d.shape[1])]
    m12 = np.concatenate(blocks) if blocks else np.empty(0)

    def where(r: int) -> dict:
        if r < len(idx11):
            k, a, l = idx11[r]
            return {"k": int(k), "agent": int(ids[a]), "l": int(l), "label": "(11)"}
        k, q, l = rows12[r - len(idx11)]
        i, j = pairs[q]
        return {"k": int(k), "agent": i, "other": j, "l": int(l), "label": "(12)"}

    margins = np.concatenate([m11.reshape(-1), m12])
    return summarise(
        "position_compatibility", scope, margins, GEOMETRY_ATOL, where,
        note="(11): mu_i - ||p* - hat p|| on the optimal plans; (12): planned pair "
        "distance - 2R over each collision set, l = 0..N",
        extra={
            "worst_11": float(m11.min()) if m11.size else None,
            "worst_12": float(m12.min()) if m12.size else None,
        },
    )


def collision_safety(
    trace: Trace, R: float, agent_ids=None, scope: str = SCOPE, against=None
) -> ClaimResult:
    """Realised ||p_i(k) - p_j(k)|| >= 2R for every pair i in ``agent_ids``, j in ``against``.

    Defaults: pairs of leaders (what Theorem 1 covers).
    """
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    pairs = _pairs(ids, ids if against is None else against)
    if not pairs:
        return summarise("collision_safety", scope, np.empty(0), GEOMETRY_ATOL, note="no pairs")
    ia = np.array([trace.index(i) for i, _ in pairs])
    ib = np.array([trace.index(j) for _, j in pairs])
    p = trace.z[..., 0:3]
    margin = np.linalg.norm(p[:, ia] - p[:, ib], axis=-1) - 2 * R  # (K+1, P)
    n_pairs = len(pairs)
    return summarise(
        "collision_safety", scope, margin, GEOMETRY_ATOL,
        lambda r: {"k": r // n_pairs, "agent": pairs[r % n_pairs][0],
                   "other": pairs[r % n_pairs][1]},
        note="true Euclidean distance at sampling instants, margin = d_ij - 2R",
    )


def obstacle_safety(
    trace: Trace, scenario: Scenario, agent_ids=None, scope: str = SCOPE, note: str = ""
) -> ClaimResult:
    """Realised distance to each obstacle's axis segment >= R + r_s, eq. (4)/(13)."""
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    cols = _columns(trace, ids)
    obs = scenario.obstacles
    if not obs or not len(cols):
        return summarise("obstacle_safety", scope, np.empty(0), GEOMETRY_ATOL,
                         note="no obstacles" if not obs else "no agents")
    d = obstacle_distances(
        trace.z[:, cols, 0:3], trace.obstacle_centres,
        np.array([o.h_min for o in obs]), np.array([o.h_max for o in obs]),
    )  # (K+1, n, n_obs)
    need = scenario.controller.R + np.array([o.radius for o in obs])
    margin = d - need
    n, n_obs = len(cols), len(obs)
    return summarise(
        "obstacle_safety", scope, margin, GEOMETRY_ATOL,
        lambda r: {"k": r // (n * n_obs), "agent": int(ids[(r // n_obs) % n]),
                   "obstacle": obs[r % n_obs].name},
        note="true distance to the finite vertical axis segment at sampling instants, "
        "margin = d - (R + r_s)" + note,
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
