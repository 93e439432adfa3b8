"""The conclusion of Theorems 1-3, "asymptotically stable", as far as a finite run can show it.

The other claims check the steps of the proofs; none checks the conclusion.
Two leaders placed exactly 2R apart with swapped slots never move: every
constraint holds and J* stays constant, so every step-wise claim passes,
yet the swarm never reaches its formation.  ``convergence`` catches that.

Per scope (the leaders, or the followers of group m) it examines

* the tracking error: (51) for the leaders; for followers, each follower's
  distance to the reference its law tracks: p_r + d_irm (member-level,
  (53)) or the leader's record p_m(k - N_f) + d_im (group-level, (42));
* the formation error: (52) over leader pairs, (55) over the group's
  follower pairs;
* J_Sigma*, the scope's summed optimal cost, on steps where every agent of
  the scope solved.

Bands are those of Table 2, 1 m per UAV (tracking) and 1 m per pair
(formation); J's band is the cost of holding every UAV 1 m off its slot at
rest over the horizon, ``alpha N + lambda_max(P)`` per UAV, plus ``4 beta
N |N_i|`` per follower (two UAVs 1 m off in opposite directions).

The test, on the last ``CONVERGENCE_TAIL`` share of the run
(:func:`gfc_verify.metrics.convergence`): each error is in its band and not
rising.  Outcomes (``extra["outcome"]``):

``settled``          errors and J in their bands, not rising: **holds**;
``deadlock``         an error above its band while every UAV of the scope
                     moved less than ``STALL_DISTANCE`` over the tail, and at
                     least ``STALL_STEPS`` periods: **violated**;
``diverging``        the tracking error above its band, rising over the tail,
                     and larger than at k = 0 by more than its band:
                     **violated**.  The formation error alone never decides
                     divergence: it rises in transit whenever the UAVs close
                     in at different speeds, and it is bounded by (n - 1)
                     times the tracking error;
``still_converging`` an error above its band, the tracking error not rising:
                     **within_precision**, since only a longer run can tell;
``not_settled``      the tracking error rising (but not past its start), an
                     error rising inside its band, or J above its band:
                     **within_precision**.

A run shorter than ``STALL_STEPS`` periods is ``not_checked``, and so is a
run in which an agent of the scope, or one whose plan enters its problems,
applied a fallback input: from then on the closed loop follows the
toolkit's fallback rule, not the paper's law, and the failure to report is
the infeasibility (``recursive_feasibility``, the diagnoses).  The outcome
the errors would give is still in ``extra``.

What a finite run cannot show: that the errors stay in band after the run,
or converge to zero rather than to a small band.  ``holds`` means "settled
within the run", no more.
"""

from __future__ import annotations

import numpy as np

from gfc_verify.claims.premises import PREMISES, plan_sources, solved
from gfc_verify.claims.verdict import ClaimResult
from gfc_verify.metrics import (
    BAND_PER_PAIR,
    BAND_PER_UAV,
    CONVERGENCE_TAIL,
    formation_error,
    tracking_error,
)
from gfc_verify.metrics import convergence as tail_test
from gfc_verify.scenario.schema import Scenario
from gfc_verify.tolerances import GEOMETRY_ATOL, STALL_DISTANCE, STALL_STEPS
from gfc_verify.trace import Trace

__all__ = ["OUTCOMES", "scope_errors", "cost_band", "stall_step", "convergence"]

#: Outcome -> verdict.
OUTCOMES = {
    "settled": "holds",
    "deadlock": "violated",
    "diverging": "violated",
    "still_converging": "within_precision",
    "not_settled": "within_precision",
}


def scope_errors(trace: Trace, scenario: Scenario, ids) -> dict[str, np.ndarray]:
    """Tracking and formation error series (K+1,) of the agents ``ids`` (see module doc)."""
    ids = [int(i) for i in np.asarray(ids).tolist()]
    cols = [trace.index(i) for i in ids]
    p = np.asarray(trace.z, dtype=float)[:, cols, 0:3]
    p_r = np.asarray(trace.z_r, dtype=float)[:, 0:3]
    absolute = np.array([scenario.absolute_offset(i) for i in ids], dtype=float).reshape(-1, 3)
    roles = {scenario.agent(i).role for i in ids}
    out: dict[str, np.ndarray] = {}
    if roles == {"follower"} and scenario.controller.strategy == "group":
        # (42): follower i tracks its leader's record delayed by N_f, plus d_im.
        leader = trace.index(scenario.leader_of(scenario.agent(ids[0]).group))
        delay = scenario.controller.follower_horizon
        k = np.maximum(np.arange(p.shape[0]) - delay, 0)
        own = np.array([scenario.agent(i).offset for i in ids], dtype=float).reshape(-1, 3)
        target = trace.z[k, leader, 0:3][:, None, :] + own[None]
        out["tracking"] = np.linalg.norm(p - target, axis=-1).sum(axis=1)
    else:
        out["tracking"] = tracking_error(p, p_r, absolute)
    if len(ids) > 1:
        out["formation"] = formation_error(p, absolute)
    return out


def cost_band(scenario: Scenario, ids) -> float:
    """J_Sigma*'s band: the cost of every UAV 1 m off its slot, at rest (module doc)."""
    c = scenario.controller
    lam = float(np.linalg.eigvalsh(c.P_matrix).max())
    total = 0.0
    for i in np.asarray(ids).tolist():
        spec = scenario.agent(int(i))
        N = c.N if spec.role == "leader" else c.follower_horizon
        total += c.alpha * N * BAND_PER_UAV**2 + lam * BAND_PER_UAV**2
        if spec.role == "follower":
            n_form = len(scenario.topology.formation_neighbours(int(i)))
            total += c.beta * N * n_form * (2 * BAND_PER_UAV) ** 2
    return total


def stall_step(p: np.ndarray, distance: float = STALL_DISTANCE) -> int:
    """First k from which every UAV stays within ``distance`` of its final position.

    ``p`` has shape (K+1, n, 3); returns K (only the last sample is "still")
    if the UAVs move up to the end, 0 if they never move.
    """
    off = np.linalg.norm(p - p[-1][None], axis=-1).max(axis=1)  # (K+1,)
    moving = np.flatnonzero(off >= distance)
    return int(moving[-1] + 1) if moving.size else 0


def convergence(
    trace: Trace, scenario: Scenario, agent_ids=None, scope: str = "leaders",
    tail: float = CONVERGENCE_TAIL,
) -> ClaimResult:
    """Did the scope settle within the run, deadlock, or diverge?  See the module docstring."""
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    if not len(ids):
        return ClaimResult("convergence", scope, True, "not_checked", float("nan"), {}, 0,
                           GEOMETRY_ATOL, 0, reason="no agents", premise=PREMISES["convergence"])
    if trace.n_steps < STALL_STEPS:
        return ClaimResult(
            "convergence", scope, True, "not_checked", float("nan"), {}, 0, GEOMETRY_ATOL, 0,
            reason=f"a run of {trace.n_steps} steps is shorter than the {STALL_STEPS} the test "
            "needs", premise=PREMISES["convergence"])
    cols = [trace.index(int(i)) for i in ids.tolist()]
    t = np.asarray(trace.t, dtype=float)
    n = len(ids)
    bands = {"tracking": BAND_PER_UAV * n, "formation": BAND_PER_PAIR * n * (n - 1) / 2}
    errors = scope_errors(trace, scenario, ids)
    tests = {name: tail_test(t, e, bands[name], tail=tail) for name, e in errors.items()}
    grown = {name for name, e in errors.items() if e[-1] > e[0] + bands[name]}

    # J_Sigma* on the tail's steps where the whole scope solved (J* defined).
    ok = solved(trace)[:, cols].all(axis=1)
    J = np.asarray(trace.cost, dtype=float)[:, cols].sum(axis=1)
    J_band = cost_band(scenario, ids)
    m = tests["tracking"].tail_samples
    tail_J = J[-m:][ok[-m:]] if trace.n_steps else np.empty(0)
    J_in_band = bool(tail_J.size) and bool(np.all(tail_J <= J_band))

    p = np.asarray(trace.z, dtype=float)[:, cols, 0:3]
    stall = stall_step(p)
    stalled = stall <= p.shape[0] - max(m, STALL_STEPS)  # motionless over tail and more
    above = [name for name, r in tests.items() if not r.in_band]
    rising = [name for name, r in tests.items() if not r.non_increasing]
    if not above and not rising and J_in_band:
        outcome = "settled"
    elif above and stalled:
        outcome = "deadlock"
    elif {"tracking"} & set(above) & set(rising) & grown:
        outcome = "diverging"
    elif above and "tracking" not in rising:
        outcome = "still_converging"
    else:
        outcome = "not_settled"
    margins = {name: r.band - r.tail_max for name, r in tests.items()}
    involved = sorted({trace.index(j) for i in ids.tolist()
                       for j in (int(i), *plan_sources(trace, scenario, int(i)))})
    fell_back = np.argwhere(np.asarray(trace.fallback)[:, involved])
    worst = min(margins, key=lambda k: margins[k] if np.isfinite(margins[k]) else -np.inf)
    verdict = OUTCOMES[outcome]
    if verdict == "holds" and margins[worst] < GEOMETRY_ATOL:
        verdict = "within_precision"
    k_where = stall if outcome == "deadlock" else int(p.shape[0] - m)
    where = {"k": int(k_where), "agent": "all", "series": worst, "outcome": outcome}
    extra = {
        "outcome": outcome,
        "series": {name: r.to_dict() for name, r in tests.items()},
        "J_band": J_band,
        "J_tail_max": float(tail_J.max()) if tail_J.size else None,
        "J_in_band": J_in_band,
        "stalled_from_k": int(stall) if stalled else None,
    }
    if fell_back.size:
        k0, a0 = fell_back[0]
        agent = int(trace.agent_ids[involved[a0]])
        extra["first_fallback"] = {"k": int(k0), "agent": agent}
        return ClaimResult(
            "convergence", scope, True, "not_checked", float("nan"), {}, 0, GEOMETRY_ATOL, 0,
            note=f"the errors alone would say {outcome}", extra=extra,
            premise=PREMISES["convergence"], n_premise_unmet=1,
            reason=f"agent {agent} fell back at k = {int(k0)}; the loop after it is not the "
            "paper's law")
    return ClaimResult(
        "convergence", scope, verdict != "violated", verdict, float(margins[worst]), where,
        int(verdict == "violated"), GEOMETRY_ATOL, len(tests),
        int(verdict == "within_precision"),
        note=f"outcome {outcome}: errors against 1 m per UAV / per pair over the last "
        f"{m} samples; a finite run shows settling within the run, not the limit",
        extra=extra,
        premise=PREMISES["convergence"],
        error_bound=GEOMETRY_ATOL,  # errors of realised states: rounding only, the floor
    )
