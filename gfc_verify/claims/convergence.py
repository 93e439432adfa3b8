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

**The window.**  The closed loop is time-invariant, so after a fallback
the theorem applies afresh from the first step k0 at which every agent of
the scope, and every agent whose plan enters its problems, solves again
(the state and the exchanged plans at k0 play the role of k = 0).  The test
runs on [k0, K] (``extra["evaluated_from_k"]``); before k0 the loop follows
the toolkit's fallback rule, not the paper's law, and what fails there is
recursive feasibility.  A window shorter than ``STALL_STEPS`` periods is
``not_checked``.

**The test**, on the last ``CONVERGENCE_TAIL`` share of the window and at
least ``STALL_STEPS`` samples (:func:`gfc_verify.metrics.convergence`): each
error in its band and not rising.  Outcomes (``extra["outcome"]``):

``deadlock``         the error vectors (each UAV's position minus its target)
                     move less than ``STALL_DISTANCE`` over the examined tail
                     while some UAV is more than ``STALL_DISTANCE`` from its
                     slot: **violated**, inside the band or not (bands are
                     absolute, a small-scale deadlock is still one; measured
                     relative to the slots, a deadlock that flies along with
                     a moving reference is one too);  the margin is minus the
                     largest distance from a slot;
``settled``          errors and J in their bands, not rising: **holds**;
``diverging``        the tracking error above its band, rising over the tail,
                     and larger than at k0 by more than its band plus the
                     distance the initial relative velocities carry the UAVs
                     before the velocity loop brakes them (sum |v_rel| /
                     tau_v): **violated**.  The formation error alone never
                     decides divergence: it rises in transit whenever the
                     UAVs close in at different speeds, and it is at most
                     (n - 1) times the tracking error;
``still_converging`` an error above its band, the tracking error not rising:
                     **within_precision**, since only a longer run can tell;
``not_settled``      the tracking error rising (but not past its start and
                     momentum), an error rising inside its band, or J above
                     its band: **within_precision**.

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
)
from gfc_verify.metrics import convergence as tail_test
from gfc_verify.scenario.schema import Scenario
from gfc_verify.tolerances import GEOMETRY_ATOL, STALL_DISTANCE, STALL_STEPS
from gfc_verify.trace import Trace

__all__ = [
    "OUTCOMES",
    "target_states",
    "error_vectors",
    "scope_errors",
    "cost_band",
    "stall_step",
    "convergence",
]

#: Outcome -> verdict.
OUTCOMES = {
    "settled": "holds",
    "deadlock": "violated",
    "diverging": "violated",
    "still_converging": "within_precision",
    "not_settled": "within_precision",
}


def target_states(trace: Trace, scenario: Scenario, agent_id: int) -> np.ndarray:
    """(K+1, 6): the state agent ``agent_id``'s law tracks at each sampling instant.

    Leaders and member-level followers (28): the common reference plus the
    absolute offset.  Group-level followers (42): the leader's realised
    state N_f steps back (its initial state before that) plus the
    follower's own offset.  Rebuilt from the scenario and the realised
    states, not from anything the law recorded.
    """
    spec = scenario.agent(agent_id)
    if spec.role == "follower" and scenario.controller.strategy == "group":
        leader = trace.index(scenario.leader_of(spec.group))
        back = np.maximum(np.arange(trace.z.shape[0]) - scenario.controller.follower_horizon, 0)
        return trace.z[back, leader] + np.concatenate([spec.offset, np.zeros(3)])
    return trace.z_r + np.concatenate([scenario.absolute_offset(agent_id), np.zeros(3)])


def error_vectors(trace: Trace, scenario: Scenario, ids) -> np.ndarray:
    """(K+1, n, 3): each UAV's position minus the target its law tracks (see module doc)."""
    ids = [int(i) for i in np.asarray(ids).tolist()]
    p = np.asarray(trace.z, dtype=float)[:, [trace.index(i) for i in ids], 0:3]
    targets = np.stack([target_states(trace, scenario, i)[:, 0:3] for i in ids], axis=1)
    return p - targets


def scope_errors(trace: Trace, scenario: Scenario, ids) -> dict[str, np.ndarray]:
    """Tracking and formation error series (K+1,) of the agents ``ids`` (see module doc)."""
    ids = [int(i) for i in np.asarray(ids).tolist()]
    ev = error_vectors(trace, scenario, ids)
    out = {"tracking": np.linalg.norm(ev, axis=-1).sum(axis=1)}
    if len(ids) > 1:
        cols = [trace.index(i) for i in ids]
        p = np.asarray(trace.z, dtype=float)[:, cols, 0:3]
        absolute = np.array([scenario.absolute_offset(i) for i in ids],
                            dtype=float).reshape(-1, 3)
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
    """First k from which every row of ``p`` stays within ``distance`` of its last value.

    Applied to the error vectors (position minus target), so a UAV that
    moves with a moving reference but never closes in counts as still.

    ``p`` has shape (K+1, n, 3); returns K (only the last sample is "still")
    if the UAVs move up to the end, 0 if they never move.
    """
    off = np.linalg.norm(p - p[-1][None], axis=-1).max(axis=1)  # (K+1,)
    moving = np.flatnonzero(off >= distance)
    return int(moving[-1] + 1) if moving.size else 0


def _not_checked(scope: str, reason: str, extra: dict | None = None,
                 unmet: int = 0) -> ClaimResult:
    return ClaimResult("convergence", scope, True, "not_checked", float("nan"), {}, 0,
                       GEOMETRY_ATOL, 0, extra=extra or {}, premise=PREMISES["convergence"],
                       n_premise_unmet=unmet, reason=reason)


def convergence(
    trace: Trace, scenario: Scenario, agent_ids=None, scope: str = "leaders",
    tail: float = CONVERGENCE_TAIL,
) -> ClaimResult:
    """Did the scope settle within the run, deadlock, or diverge?  See the module docstring."""
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    if not len(ids):
        return _not_checked(scope, "no agents")
    cols = [trace.index(int(i)) for i in ids.tolist()]
    n = len(ids)

    # The window: from the first step after the last fallback of any agent involved
    # (the closed loop is time-invariant, so the theorem applies again from there).
    involved = sorted({trace.index(j) for i in ids.tolist()
                       for j in (int(i), *plan_sources(trace, scenario, int(i)))})
    fb = np.asarray(trace.fallback)[:, involved]
    k0 = int(np.flatnonzero(fb.any(axis=1))[-1]) + 1 if fb.any() else 0
    extra: dict = {"evaluated_from_k": k0}
    if fb.any():
        k_first, a_first = np.argwhere(fb)[0]
        extra["first_fallback"] = {"k": int(k_first),
                                   "agent": int(trace.agent_ids[involved[a_first]])}
        extra["last_fallback_k"] = k0 - 1
    clean = trace.n_steps - k0
    if clean < STALL_STEPS:
        why = (f"a run of {trace.n_steps} step{'s' if trace.n_steps != 1 else ''}"
               if not fb.any() else
               f"only {clean} steps after the last fallback (k = {k0 - 1})")
        return _not_checked(scope, f"{why}: the test needs {STALL_STEPS} fallback-free steps",
                            extra, unmet=int(fb.any()))

    t = np.asarray(trace.t, dtype=float)[k0:]
    bands = {"tracking": BAND_PER_UAV * n, "formation": BAND_PER_PAIR * n * (n - 1) / 2}
    errors = {name: e[k0:] for name, e in scope_errors(trace, scenario, ids).items()}
    tail_eff = max(tail, STALL_STEPS / t.size)  # examine at least STALL_STEPS samples
    tests = {name: tail_test(t, e, bands[name], tail=tail_eff) for name, e in errors.items()}
    m = tests["tracking"].tail_samples
    ev = error_vectors(trace, scenario, ids)[k0:]
    # Growth allowance: the distance the initial relative velocity carries a UAV
    # before the velocity loop (3) brakes it, sum_i |v_rel,i| / tau_v.
    v_rel = np.linalg.norm(ev[1] - ev[0], axis=-1) / scenario.model.Ts
    allowance = float(v_rel.sum() / scenario.model.tau_v)
    e_t = errors["tracking"]
    grown = bool(e_t[-1] > e_t[0] + bands["tracking"] + allowance)

    # J_Sigma* on the tail's steps where the whole scope solved (J* defined).
    ok = solved(trace)[k0:, cols].all(axis=1)
    J = np.asarray(trace.cost, dtype=float)[k0:, cols].sum(axis=1)
    J_band = cost_band(scenario, ids)
    mJ = min(m, J.size)
    tail_J = J[-mJ:][ok[-mJ:]]
    J_in_band = bool(tail_J.size) and bool(np.all(tail_J <= J_band))

    stall = stall_step(ev)
    stalled = stall <= ev.shape[0] - m  # no progress over the whole examined tail
    off_slot = float(np.linalg.norm(ev[-1], axis=-1).max())
    above = [name for name, r in tests.items() if not r.in_band]
    rising = [name for name, r in tests.items() if not r.non_increasing]
    if stalled and off_slot > STALL_DISTANCE:
        outcome = "deadlock"
    elif not above and not rising and J_in_band:
        outcome = "settled"
    elif "tracking" in above and "tracking" in rising and grown:
        outcome = "diverging"
    elif above and "tracking" not in rising:
        outcome = "still_converging"
    else:
        outcome = "not_settled"
    margins = {name: r.band - r.tail_max for name, r in tests.items()}
    worst = min(margins, key=lambda k: margins[k] if np.isfinite(margins[k]) else -np.inf)
    margin = -off_slot if outcome == "deadlock" else float(margins[worst])
    verdict = OUTCOMES[outcome]
    if verdict == "holds" and margin < GEOMETRY_ATOL:
        verdict = "within_precision"
    k_where = k0 + (stall if outcome == "deadlock" else ev.shape[0] - m)
    where = {"k": int(k_where), "agent": "all",
             "series": "tracking" if outcome == "deadlock" else worst, "outcome": outcome}
    extra.update({
        "outcome": outcome,
        "series": {name: r.to_dict() for name, r in tests.items()},
        "J_band": J_band,
        "J_tail_max": float(tail_J.max()) if tail_J.size else None,
        "J_in_band": J_in_band,
        "stalled_from_k": int(k0 + stall) if stalled else None,
        "largest_distance_from_slot": off_slot,
        "growth_allowance": allowance,
    })
    window = f" from k = {k0} (after the last fallback)" if k0 else ""
    return ClaimResult(
        "convergence", scope, verdict != "violated", verdict, margin, where,
        int(verdict == "violated"), GEOMETRY_ATOL, 1, int(verdict == "within_precision"),
        note=f"outcome {outcome}{window}: errors against 1 m per UAV / per pair over the last "
        f"{m} samples; a finite run shows settling within the run, not the limit",
        extra=extra, premise=PREMISES["convergence"], n_premise_unmet=int(fb.any()),
        error_bound=GEOMETRY_ATOL,  # errors of realised states: rounding only, the floor
    )
