"""Safety between the sampling instants: the flown path, not only its samples.

``collision_safety`` and ``obstacle_safety`` check the realised positions at
t = k Ts, as the paper's (12) and (13) are written; the UAVs fly the
continuous model (2) in between.  These two claims check the same
inequalities over every instant of the flown path (:mod:`gfc_verify.intersample`,
``proofs/intersample.md``), for every law (leader, member-level, group-level
and the baselines alike: they only read the realised states, the held inputs
and the model):

* ``intersample_collision_safety`` -- min over [t_k, t_k+1] of ||p_i(t) - p_j(t)|| >= 2R;
* ``intersample_obstacle_safety`` -- min over [t_k, t_k+1] of the distance to the
  obstacle's axis segment (moving with its expressions) >= R + r_s.

A row is one sampling interval of one pair (or UAV and obstacle).  Its
margin is the smallest distance *evaluated* on the interval less the
threshold, a point of the flown path; its error bound is how far below it the
true minimum can lie (evaluated minimum less the certified lower bound), so
``holds`` means the certified lower bound clears the threshold on every
interval, and ``violated`` that a point of the flown path is inside.
"""

from __future__ import annotations

import numpy as np

from gfc_verify.claims import refine
from gfc_verify.claims.cases import collide, into_obstacle, small_group
from gfc_verify.claims.premises import FLOWN, after_fallback
from gfc_verify.claims.spec import CheckContext, ClaimSpec
from gfc_verify.claims.verdict import ClaimResult, summarise
from gfc_verify.intersample import intersample_state, obstacle_clearance, pair_clearance
from gfc_verify.scenario.schema import Scenario
from gfc_verify.tolerances import FLOAT_ROUNDING, GEOMETRY_ATOL
from gfc_verify.trace import Trace

__all__ = [
    "INTERSAMPLE_CLAIMS",
    "PAPER_SPECS",
    "closed_form_residual",
    "obstacle_note",
    "intersample_collision_safety",
    "intersample_obstacle_safety",
]

def closed_form_residual(trace: Trace, scenario: Scenario) -> float:
    """max |x(Ts) - z(k+1)| over the run: does the trace follow model (2) under hold?

    The intersample path is the closed form started at z(k) with u(k) held;
    it ends at z(k+1) exactly when the law applied u(k) through eq. (3).  A
    residual above ``GEOMETRY_ATOL`` means the recorded inputs do not explain
    the recorded states, and the claims say so.
    """
    if trace.n_steps == 0:
        return 0.0
    end = intersample_state(trace.z[:-1], trace.u, scenario.model.tau_v, scenario.model.Ts)
    return float(np.max(np.abs(end - trace.z[1:]), initial=0.0))


def _pairs(ids, against) -> list[tuple[int, int]]:
    out = {(min(int(i), int(j)), max(int(i), int(j)))
           for i in ids for j in against if int(i) != int(j)}
    return sorted(out)


def _common(trace: Trace, scenario: Scenario, bounds, need) -> tuple[np.ndarray, np.ndarray, dict]:
    """Margins, error bounds and the extra record shared by both claims."""
    # an interval whose lower bound is not a number (an obstacle expression with a pole
    # between samples, say) certifies nothing: its error bound is infinite, so its row
    # can be within precision or violated by an evaluated point, never "holds"
    certified = np.isfinite(bounds.lower)
    upper = np.where(np.isfinite(bounds.upper), bounds.upper, -np.inf)
    margin = upper - need
    # the evaluation's own rounding (the distance from O(10) float terms) as a floor
    rounding = FLOAT_ROUNDING * (1.0 + np.abs(np.where(certified, upper, 0.0)))
    error = np.where(certified & np.isfinite(upper),
                     np.maximum(upper - np.where(certified, bounds.lower, 0.0), rounding),
                     np.inf)
    residual = closed_form_residual(trace, scenario)
    lower_ok = (bounds.lower - need)[certified]
    extra = {"evaluations": int(bounds.evaluations),
             "closed_form_residual": residual,
             "uncertified_intervals": int(np.sum(~certified)),
             "certified_lower_min": float(np.min(lower_ok)) if lower_ok.size else None}
    return margin, error, extra


def _notes(margin, error, after, residual) -> tuple[str, dict]:
    violated = margin < -np.maximum(GEOMETRY_ATOL, error)
    n_after = int(np.sum(violated & after))
    extra = {"violations_after_fallback": n_after}
    note = (f"; {n_after} of {int(violated.sum())} violations after a fallback"
            if violated.any() else "")
    if residual > GEOMETRY_ATOL:
        note += (f"; the recorded inputs do not reproduce the recorded states through eq. (3) "
                 f"(residual {residual:.3g}): the path between samples is the closed form "
                 "from z(k) with u(k) held, not necessarily what the law flew")
    return note, extra


def intersample_collision_safety(
    trace: Trace, scenario: Scenario, agent_ids=None, scope: str = "leaders", against=None,
) -> ClaimResult:
    """min over each sampling interval of ||p_i(t) - p_j(t)|| >= 2R, every pair.

    Pairs as in :func:`~gfc_verify.claims.theorem1.collision_safety` (default:
    the leaders among themselves).  Row (k, pair): the interval [k Ts, (k+1) Ts].
    """
    name = "intersample_collision_safety"
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    pairs = _pairs(ids, ids if against is None else against)
    R = scenario.controller.R
    if not pairs or trace.n_steps == 0:
        reason = "no pairs" if not pairs else "no sampling interval"
        return summarise(name, scope, np.empty(0), GEOMETRY_ATOL, note=reason,
                         premise_text=FLOWN, empty_reason=reason)
    ia = np.array([trace.index(i) for i, _ in pairs])
    ib = np.array([trace.index(j) for _, j in pairs])
    Ts = scenario.model.Ts
    bounds = pair_clearance(trace.z, trace.u, scenario.model.tau_v, Ts, ia, ib, 2 * R)
    margin, error, extra = _common(trace, scenario, bounds, 2 * R)
    after = after_fallback(trace)[1:]
    note, more = _notes(margin, error, after[:, ia] | after[:, ib],
                        extra["closed_form_residual"])
    extra.update(more)
    n_pairs = len(pairs)

    def where(r: int) -> dict:
        k, c = divmod(r, n_pairs)
        s = float(bounds.s_at[k, c])
        return {"k": k, "agent": pairs[c][0], "other": pairs[c][1], "s": s,
                "t": float(k * Ts + s)}

    return summarise(
        name, scope, margin, GEOMETRY_ATOL, where,
        note="true Euclidean distance over each sampling interval of the flown path "
        "(closed form of eq. (2) under zero-order hold), margin = d_ij - 2R at the "
        "worst evaluated instant s; error bound = how far below it a certified "
        "(Lipschitz) lower bound lets the true minimum lie" + note,
        extra=extra, premise_text=FLOWN, error_bound=error,
    )


def intersample_obstacle_safety(
    trace: Trace, scenario: Scenario, agent_ids=None, scope: str = "leaders", note: str = "",
) -> ClaimResult:
    """min over each sampling interval of the distance to each obstacle's axis >= R + r_s.

    Agents as in :func:`~gfc_verify.claims.theorem1.obstacle_safety`; the
    obstacle's centre follows its expressions at every instant.
    """
    name = "intersample_obstacle_safety"
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    cols = np.array([trace.index(int(i)) for i in ids], dtype=int)
    obs = scenario.obstacles
    if not obs or not len(cols) or trace.n_steps == 0:
        reason = ("no obstacles" if not obs else "no agents" if not len(cols)
                  else "no sampling interval")
        return summarise(name, scope, np.empty(0), GEOMETRY_ATOL, note=reason,
                         premise_text=FLOWN, empty_reason=reason)
    Ts = scenario.model.Ts
    need = scenario.controller.R + np.array([o.radius for o in obs])
    bounds = obstacle_clearance(trace.z, trace.u, scenario.model.tau_v, Ts, obs, cols, need)
    n_obs = len(obs)
    need_rows = np.tile(need, len(cols))[None, :]
    margin, error, extra = _common(trace, scenario, bounds, need_rows)
    after = np.repeat(after_fallback(trace)[1:][:, cols], n_obs, axis=1)
    fb_note, more = _notes(margin, error, after, extra["closed_form_residual"])
    extra.update(more)

    def where(r: int) -> dict:
        k, c = divmod(r, len(cols) * n_obs)
        s = float(bounds.s_at[k, c])
        return {"k": k, "agent": int(ids[c // n_obs]), "obstacle": obs[c % n_obs].name,
                "s": s, "t": float(k * Ts + s)}

    return summarise(
        name, scope, margin, GEOMETRY_ATOL, where,
        note="true distance to the finite vertical axis segment (moving with its "
        "expressions) over each sampling interval of the flown path, margin = d - (R + r_s) "
        "at the worst evaluated instant s; error bound = how far below it the certified "
        "lower bound lets the true minimum lie" + note + fb_note,
        extra=extra, premise_text=FLOWN, error_bound=error,
    )


def obstacle_note(scenario: Scenario, scope: str) -> str:
    """What an obstacle claim of ``scope`` measures: a group-level follower has no obstacle rows."""
    if scope == "leaders" or scenario.controller.strategy != "group":
        return ""
    return ("; group-level strategy: followers have no obstacle constraints, so this is a "
            "measurement, not a guarantee of the strategy")


def _collision(ctx: CheckContext, scope: str) -> ClaimResult:
    against = ctx.trace.agent_ids if scope != "leaders" else None
    return intersample_collision_safety(ctx.trace, ctx.scenario, agent_ids=ctx.ids(scope),
                                        scope=scope, against=against)


def _obstacle(ctx: CheckContext, scope: str) -> ClaimResult:
    return intersample_obstacle_safety(ctx.trace, ctx.scenario, agent_ids=ctx.ids(scope),
                                       scope=scope, note=obstacle_note(ctx.scenario, scope))


#: The two claims, each checked in every scope its sampled counterpart is.
PAPER_SPECS = (
    ClaimSpec(name="intersample_collision_safety", scopes=("leaders", "group"), unit="m",
              premise=FLOWN, check=_collision, certifier=refine.cert_intersample_collision,
              proof=("proofs/intersample.md#margins-error-bounds-and-verdicts",), importance=2,
              order=180, holds=small_group(), violated=small_group(collide)),
    ClaimSpec(name="intersample_obstacle_safety", scopes=("leaders", "group"), unit="m",
              premise=FLOWN, check=_obstacle, certifier=refine.cert_intersample_obstacle,
              proof=("proofs/intersample.md#margins-error-bounds-and-verdicts",), importance=3,
              order=190, holds=small_group(), violated=small_group(into_obstacle)),
)

#: The two claims, in report order (each after its sampled counterpart).
INTERSAMPLE_CLAIMS = tuple(s.name for s in PAPER_SPECS)
