"""Where a convergence claim's targets and the obstacles are: the slots, their keep-out cover.

The geometry :mod:`gfc_verify.claims.convergence` decides with: each UAV's
target state (its reference slot, eq. (10)), the keep-out radius each
agent's own law applies (R + r_s plus the law's ``extra_radius``: the
group-level leader's enlarged region), the samples at which a moving
obstacle's keep-out region covers a target (outside the premise: no
admissible state has zero error there), the stretches between them, and how
far obstacles closing in can push a UAV (an allowance, not a verdict).
"""

from __future__ import annotations

import numpy as np

from gfc_verify.claims.accuracy import Laws
from gfc_verify.metrics.run import obstacle_distances
from gfc_verify.scenario.schema import Scenario
from gfc_verify.trace import Trace

__all__ = ["target_states", "keep_out_radii", "covered_samples", "obstacle_push",
           "clear_stretches"]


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


def obstacle_push(trace: Trace, scenario: Scenario, ids, ks: np.ndarray,
                   look: float, laws: Laws) -> tuple[float, dict | None]:
    """Metres of tracking error moving obstacles can explain over the samples ``ks``.

    An obstacle pushes a UAV only while it is in reach and approaching: within
    the keep-out radius its law applies (:func:`keep_out_radii`) plus how far
    the UAV's problem looks, ``look`` = (N + W) Ts (the plan's horizon and the
    VO rays of (15)), times twice the UAV's fastest speed (a tangent
    half-plane of (13) lies up to the plan's span beyond the disk) plus the
    obstacle's speed; beyond it no obstacle row of the problem can bind.  A
    pushed UAV is displaced no faster than the obstacle closes in on it, and
    no further aside than the keep-out diameter, so per UAV the allowance is
    ``sum_k Ts max_s (closing speed)`` over the samples with some obstacle in
    reach and approaching, plus twice the largest such keep-out radius.  The
    speeds come from the recorded centres.

    Returns
    -------
    (float, dict or None)
        The allowance summed over the UAVs, and the first sample at which an
        obstacle pushes (k, agent, obstacle, distance, reach), None if none does.
    """
    if not scenario.obstacles or ks.size == 0:
        return 0.0, None
    K = int(ks.max())
    centres, (h_lo, h_hi), velocity = _obstacle_arrays(trace, scenario, K)
    keep_out = keep_out_radii(scenario, ids, laws)  # (n, n_obs)
    cols = [trace.index(int(i)) for i in ids]
    p = np.asarray(trace.z, dtype=float)[ks][:, cols, 0:3]  # (m, n, 3)
    d = obstacle_distances(p, centres[ks], h_lo, h_hi)  # (m, n, n_obs)
    v = velocity[ks]  # (m, n_obs, 2)
    speed = np.linalg.norm(v, axis=-1)  # (m, n_obs)
    v_uav = float(np.linalg.norm(np.asarray(scenario.model.v_max, dtype=float)))
    reach = keep_out[None] + look * (2 * v_uav + speed[:, None, :])
    towards = p[:, :, None, 0:2] - centres[ks][:, None]  # obstacle -> UAV, (m, n, n_obs, 2)
    norm = np.linalg.norm(towards, axis=-1)
    closing = np.einsum("mnsx,msx->mns", towards, v) / np.where(norm > 0, norm, 1.0)
    pushing = (d <= reach) & (closing > 0)
    if not pushing.any():
        return 0.0, None
    Ts = float(scenario.model.Ts)
    along = Ts * np.where(pushing, closing, 0.0).max(axis=2).sum()
    aside = np.where(pushing, 2 * keep_out[None], 0.0).max(axis=(0, 2)).sum()
    m, a, o = (int(x) for x in np.argwhere(pushing)[0])
    return float(along + aside), {"k": int(ks[m]), "agent": int(ids[a]),
                                  "obstacle": scenario.obstacles[o].name,
                                  "distance": float(d[m, a, o]), "reach": float(reach[m, a, o])}


def keep_out_radii(scenario: Scenario, ids, laws: Laws) -> np.ndarray:
    """(n, n_obs): the keep-out radius (13) each agent's own law applies to each obstacle.

    R + r_s plus the law's ``extra_radius``: under the group-level strategy a
    leader keeps its whole group clear, R + max ||d_im|| + r_s
    (:func:`~gfc_verify.laws.common.group_safety_radius`), the radius of its
    problem and of ``ray_clearance``; every other law keeps R + r_s.
    """
    r_s = np.array([o.radius for o in scenario.obstacles], dtype=float)
    extra = np.array([float(laws.law(int(i)).extra_radius) for i in ids])
    return scenario.controller.R + r_s[None, :] + extra[:, None]


def _obstacle_arrays(trace: Trace, scenario: Scenario, K: int):
    """Recorded centres (K+1, n_obs, 2), height spans and velocities."""
    obs = scenario.obstacles
    centres = np.asarray(trace.obstacle_centres, dtype=float)[:K + 1]
    h = (np.array([o.h_min for o in obs]), np.array([o.h_max for o in obs]))
    t = np.asarray(trace.t, dtype=float)[:K + 1]
    # from the recorded centres, not the expressions: the claim reads the trace.  Forward
    # differences (the last repeated): exactly zero for a static obstacle
    velocity = np.zeros_like(centres)
    if t.size >= 2:
        velocity[:-1] = np.diff(centres, axis=0) / np.diff(t)[:, None, None]
        velocity[-1] = velocity[-2]
    return centres, h, velocity


def covered_samples(trace: Trace, scenario: Scenario, ids, K: int,
                    laws: Laws | None = None) -> np.ndarray:
    """(K+1,) bool: some target of ``ids`` inside the keep-out region (13) its law applies.

    The radius is the agent's own law's (:func:`keep_out_radii`: R + r_s, or
    the group-level leader's R + max ||d_im|| + r_s).  There the tracking
    objective of (4) contradicts the obstacle objective: no state the law
    admits has zero error, so no law can converge while it lasts.  ``laws``:
    the trace's laws (built here when not given).
    """
    if not scenario.obstacles:
        return np.zeros(K + 1, dtype=bool)
    keep_out = keep_out_radii(scenario, ids, Laws(trace, scenario) if laws is None else laws)
    centres, (h_lo, h_hi), _ = _obstacle_arrays(trace, scenario, K)
    targets = np.stack([target_states(trace, scenario, i)[:K + 1, 0:3] for i in ids], axis=1)
    d = obstacle_distances(targets, centres, h_lo, h_hi)
    return (d < keep_out[None]).any(axis=(1, 2))


def clear_stretches(covered: np.ndarray) -> list[int]:
    """Lengths of the runs of uncovered samples between two covered ones (recurrences).

    The stretch before the first covering is none: an obstacle that passes a
    slot once (uniform motion does) has not come back.
    """
    out, run, seen = [], 0, False
    for c in covered.tolist():
        if c:
            if run and seen:
                out.append(run)
            run, seen = 0, True
        else:
            run += 1
    return out
