"""Checkers for Theorem 2 (member-level followers, Problems 3+4) per group m.

Every claim takes a Trace and returns a ClaimResult with ``scope = "group m"``:

* ``recursive_feasibility`` (T2.F1-T2.F2) -- the shifted candidate on every row of the k+1
  follower problem (proof part (i): "the same as Theorem 1").
* ``eta_nonpositive`` (T2.S1) -- eta_{i-f}*(k) <= 0, eq. (35).
* ``lyapunov_bound`` (T2.S5) -- (41):
  J_Sigma-f*(k+1) - J_Sigma-f*(k) <= sum_{i in G_m} eta_{i-f}*(k).
* ``lyapunov_decrease`` (T2.S6) -- J_Sigma-f*(k+1) <= J_Sigma-f*(k).
* ``state_compatibility`` (T2.F3) -- (30)-(32) on the optimal plans.
* ``formation_bound`` (T2.S3) -- the chain (40) summed over the group, which (41) needs;
  ``formation_bound_per_agent`` (T2.S2) -- the same inequality agent by agent, as (40)
  is written term by term.  They can differ.
* ``nu_root_identity`` (T2.S4) -- (N-1)(a nu^2 + b nu) = gamma alpha ||dz(k|k)||^2 for
  (30), N(...) for (31), and (N + t/Ts)(a nu'^2 + b' nu') for (32).
* ``position_compatibility`` (T2.C1) -- (11)/(12) for the follower collision sets.
* ``collision_safety`` (T2.C1) -- every pair with a follower of group m, against all UAVs.
* ``obstacle_safety`` (T2.C2) -- the followers of group m against every obstacle.
* ``intersample_collision_safety`` / ``intersample_obstacle_safety`` -- the same two
  over the flown path between samples (:mod:`gfc_verify.claims.intersample`).
* ``convergence`` (T2.S7) -- the group settles within the run (:mod:`.convergence`).

Premises as in :mod:`gfc_verify.claims.premises`.  Under the group-level strategy
(Theorem 3) the same checkers carry the steps T3.*.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gfc_verify.claims import refine
from gfc_verify.claims.accuracy import plan_residuals, rounding, row_residual_factor
from gfc_verify.claims.cases import compat, cost_rise, neighbour_plan, small_group
from gfc_verify.claims.chain import (
    assumed_plans,
    first_failing_links,
    group_chain,
    hold_steps,
)
from gfc_verify.claims.convergence_geometry import target_states
from gfc_verify.claims.premises import (
    AGENT_FORMATION,
    GROUP_FORMATION,
    TRANSITION,
    solved,
)
from gfc_verify.claims.refine import Refiner, refine_deciding
from gfc_verify.claims.spec import CheckContext, ClaimSpec
from gfc_verify.claims.theorem1 import lyapunov_bound, lyapunov_decrease
from gfc_verify.claims.verdict import ClaimResult, summarise, summarise_identity
from gfc_verify.laws.common import build_model
from gfc_verify.problems.p4_follower_member import state_margins
from gfc_verify.scenario.schema import Scenario
from gfc_verify.tolerances import COST_ATOL, COST_RTOL, GEOMETRY_ATOL, IDENTITY_RTOL
from gfc_verify.trace import Trace

__all__ = [
    "PAPER_SPECS",
    "state_compatibility",
    "formation_bound",
    "formation_results",
    "nu_root_identity",
    "recompute_bounds",
    "state_margins",
]


def state_compatibility(trace: Trace, scenario: Scenario, ids, scope: str,
                        refiner: Refiner | None = None) -> ClaimResult:
    """(30)-(32) on the optimal plans: ||z* - hat z|| <= nu, (horizon and VO extension).

    Families left out with ``controller.drop`` are not checked.  Each row's
    bound is its plan's primal residual times ``2 + sqrt 6`` (a 6-dimensional
    cone through its epigraph, :func:`~gfc_verify.claims.accuracy.row_residual_factor`).
    With ``refiner``, the deciding row is re-solved tightly and re-evaluated
    on the tight plan, repeatedly while the deciding row is one not yet
    re-solved (:func:`~gfc_verify.claims.refine.refine_deciding`): a
    violation decided at the tolerance floor by a solver's residual is not
    reported as the law's.
    """
    model = build_model(scenario)
    W = scenario.controller.vo_steps
    ok = solved(trace)
    ok_all = solved(trace, with_startup=True)
    residual = np.nan_to_num(plan_residuals(trace, trace.agent_ids), nan=0.0)
    rows, where, premise, bound, start = [], [], [], [], []
    for i in ids:
        a = trace.index(int(i))
        N = int(trace.horizon[a])
        if not trace.data[f"z_hat_form@{i}"].shape[1]:
            continue
        dev = trace.z_plan[:, a, : N + 1] - trace.z_assumed[:, a, : N + 1]  # (K, N+1, 6)
        margins = state_margins(model.G, model.H, W, dev, trace.compat["nu"][:, a],
                                trace.compat["nu_ray"][:, a])
        for label, m in margins.items():
            if label in scenario.controller.drop:
                continue  # left out of the problem (--drop): nothing to check
            factor = row_residual_factor(label)
            for k, col in np.argwhere(np.ones(m.shape, dtype=bool)):
                rows.append(m[k, col])
                bound.append(factor * residual[k, a])
                premise.append(ok[k, a])
                start.append(ok_all[k, a] and not ok[k, a])
                where.append({"k": int(k), "agent": int(i), "label": label, "row": int(col)})
    margin = np.array(rows)
    bound = np.array(bound) + rounding(margin) if rows else None
    extra = None
    if refiner is not None and rows:
        prem = np.array(premise, dtype=bool)

        def resolve(r: int):
            w = where[r]
            t = refiner.tight_state(int(w["k"]), int(w["agent"]), model, W)
            if t is None:
                return None
            m, res = t
            return (float(m[w["label"]][0, w["row"]]),
                    row_residual_factor(w["label"]) * res + float(rounding(m[w["label"]][0,
                                                                               w["row"]])))

        margin, bound, info = refine_deciding(margin, GEOMETRY_ATOL, bound, prem, resolve,
                                              refiner.limit)
        extra = {"refined": info["refined"], "changed_class": info["changed_class"],
                 "refine_failed": info["refine_failed"],
                 "refined_rows": [{**where[r.pop("row")], **r} for r in info["rows"]]}
    return summarise(
        "state_compatibility", scope, margin, GEOMETRY_ATOL, where,
        note="margin = nu - ||z* - hat z||; (32) along the velocity-hold extension",
        premise=np.array(premise, dtype=bool), premise_text=_PREMISES["state_compatibility"],
        error_bound=bound, extra=extra,
        startup=np.array(start, dtype=bool) if rows else None,
    )


def formation_bound(
    trace: Trace, scenario: Scenario, ids, scope: str
) -> tuple[ClaimResult, ClaimResult]:
    """The chain (40): formation-cost change <= gamma alpha ||dz(k|k)||^2, per group and per agent.

    Left side for agent i at k: beta sum_{l=1}^{N-1} sum_{j in N_i} (||z*_ij||^2 - ||hat z*_ij||^2)
    with z*_ij = z*_i - z*_j - d_ij (the neighbours' optimal plans, eq. (38)) and
    hat z*_ij = z*_i - hat z_j - d_ij (their assumed plans).  Premise: the
    agent and its formation neighbours solved at k (the summed form: every
    follower of the group and their neighbours).  ``extra["lhs_by_role"]``
    splits the left side at the worst row by the neighbours' role: the
    group leader is a formation neighbour of every follower but carries no
    constraint (30).
    """
    beta = scenario.controller.beta
    ok = solved(trace)
    ok_all = solved(trace, with_startup=True)
    lhs, rhs, prem, by_role, start = {}, {}, {}, {}, {}
    for i in ids:
        a = trace.index(int(i))
        N = int(trace.horizon[a])
        form = scenario.topology.formation_neighbours(int(i))
        if not form:
            continue
        d = trace.data[f"d_form@{i}"][0]  # (n_form, 3)
        z_i = trace.z_plan[:, a, 1:N, :]  # l = 1..N-1
        parts = {"leader": np.zeros(trace.n_steps), "follower": np.zeros(trace.n_steps)}
        premise = ok[:, a].copy()
        premise_all = ok_all[:, a].copy()
        for q, j in enumerate(form):
            b = trace.index(j)
            premise &= ok[:, b]
            premise_all &= ok_all[:, b]
            d_z = np.concatenate([d[q], np.zeros(3)])
            z_j = trace.z_plan[:, b, 1:N, :]
            z_hat_j = trace.data[f"z_hat_form@{i}"][:, q, 1:N, :]
            term = np.sum((z_i - z_j - d_z) ** 2 - (z_i - z_hat_j - d_z) ** 2, axis=(1, 2))
            parts[scenario.agent(j).role] += beta * term
        lhs[int(i)] = parts["leader"] + parts["follower"]
        by_role[int(i)] = parts
        rhs[int(i)] = trace.compat["S"][:, a]
        prem[int(i)] = premise
        start[int(i)] = premise_all & ~premise
    summed, per_agent = formation_results(
        scope, lhs, rhs, prem,
        ("(40) summed over the group, the form (41) uses",
         "(40) agent by agent: gamma alpha ||dz_i(k|k)||^2 - beta sum_l sum_j "
         "(||z*_ij||^2 - ||hat z*_ij||^2)"),
        (GROUP_FORMATION, AGENT_FORMATION), start,
    )
    if lhs:
        agents = list(lhs)
        roles = {role: np.stack([by_role[i][role] for i in agents], axis=1)
                 for role in ("leader", "follower")}
        if per_agent.where:
            k, i = per_agent.where["k"], agents.index(per_agent.where["agent"])
            per_agent = dataclasses.replace(per_agent, extra={
                **per_agent.extra, "lhs_by_role": {r: float(v[k, i]) for r, v in roles.items()}})
        if summed.where:
            k = summed.where["k"]
            summed = dataclasses.replace(summed, extra={
                **summed.extra, "lhs_by_role": {r: float(v[k].sum()) for r, v in roles.items()}})
    return summed, per_agent


def formation_results(
    scope: str, lhs: dict, rhs: dict, prem: dict, notes: tuple[str, str],
    premise_texts: tuple[str, str], startup: dict | None = None,
) -> tuple[ClaimResult, ClaimResult]:
    """``formation_bound`` (group sum) and ``formation_bound_per_agent`` from their sides.

    ``lhs``, ``rhs``, ``prem``: agent -> (K,) left side, right side and premise
    of (40); ``notes`` and ``premise_texts`` for the summed and the per-agent
    result; ``startup``: agent -> (K,) rows outside the premise only because of
    a start-up window k < N_f (counted apart, :func:`~gfc_verify.claims.verdict.summarise`).
    (40) is evaluated on recorded plans (what was exchanged), so the
    error bound is rounding only; its certification is exact
    (:func:`gfc_verify.rational_checks.formation_sides`).
    """
    if not lhs:
        return tuple(summarise(name, scope, np.empty(0), COST_ATOL, premise_text=text)
                     for name, text in zip(("formation_bound", "formation_bound_per_agent"),
                                           premise_texts, strict=True))
    agents = list(lhs)
    L = np.stack([lhs[i] for i in agents], axis=1)  # (K, n)
    Rr = np.stack([rhs[i] for i in agents], axis=1)
    P = np.stack([prem[i] for i in agents], axis=1)
    St = (np.stack([startup[i] for i in agents], axis=1) if startup
          else np.zeros_like(P))
    tol = COST_ATOL + COST_RTOL * np.maximum(np.abs(L), np.abs(Rr))
    rnd = rounding(L, Rr)
    n = len(agents)
    per_agent = summarise(
        "formation_bound_per_agent", scope, Rr - L, tol,
        lambda r: {"k": r // n, "agent": agents[r % n]},
        note=notes[1], premise=P, premise_text=premise_texts[1], error_bound=rnd, startup=St,
    )
    summed = summarise(
        "formation_bound", scope, Rr.sum(axis=1) - L.sum(axis=1), tol.sum(axis=1),
        lambda r: {"k": int(r), "agent": "all"},
        note=notes[0],
        extra={"per_agent_verdict": per_agent.verdict,
               "per_agent_worst_margin": per_agent.worst_margin},
        premise=P.all(axis=1), premise_text=premise_texts[0], error_bound=rnd.sum(axis=1),
        startup=~P.all(axis=1) & (P | St).all(axis=1),
    )
    return summed, per_agent


def recompute_bounds(trace: Trace, scenario: Scenario, i: int) -> dict[str, np.ndarray]:
    """a, b, b_ray and S of (30)-(32) for follower i at every k, from raw trace data.

    Written independently of the law (:func:`~gfc_verify.problems.p4_follower_member.
    compatibility_bounds`, :func:`~gfc_verify.laws.common.assumed_view`, ``shift_plan``):
    explicit loops over l and j, velocity-hold extensions written out from
    G and H, the assumed plans rebuilt from the realised initial states and
    the plans in force (:func:`~gfc_verify.claims.chain.assumed_plans`), the reference from the
    scenario and the scenario's offsets.  Nothing the law recorded about
    (30)-(32), nor the exchanged plans it recorded, enters.
    """
    c = scenario.controller
    model = build_model(scenario)
    G, H = model.G, model.H
    a_col = trace.index(i)
    N = int(trace.horizon[a_col])
    W = c.vo_steps
    form = scenario.topology.formation_neighbours(i)
    K = trace.n_steps
    z_ref = target_states(trace, scenario, i)[:K]
    dz0 = trace.z[:K, a_col] - z_ref
    S = c.gamma * c.alpha * np.einsum("ki,ki->k", dz0, dz0)
    a = sum(c.beta + 2 * c.beta for _ in form)
    b = np.zeros((K, 2))
    b_ray = np.zeros((K, W))
    hat_i_all = assumed_plans(trace, G, H, a_col, N)
    hat_form = {j: assumed_plans(trace, G, H, trace.index(j), N) for j in form}
    for k in range(K):
        hat_i = hat_i_all[k]
        ext_i = hold_steps(G, H, hat_i[N], W)  # the same for every j
        for j in form:
            hat_j = hat_form[j][k]
            d_z = np.concatenate([scenario.absolute_offset(i) - scenario.absolute_offset(j),
                                  np.zeros(3)])
            rel = [float(np.linalg.norm(hat_i[l] - hat_j[l] - d_z)) for l in range(N + 1)]
            phi_n1 = max(rel[1:N], default=0.0)
            phi_n = max(rel[1 : N + 1])
            b[k] += 2 * c.beta * np.array([phi_n1, phi_n])
            running = phi_n
            ext_j = hold_steps(G, H, hat_j[N], W)
            for t in range(W):
                running = max(running, float(np.linalg.norm(ext_i[t] - ext_j[t] - d_z)))
                b_ray[k, t] += 2 * c.beta * running
    return {"a": np.full(K, float(a)), "b": b, "b_ray": b_ray, "S": S}


def nu_root_identity(trace: Trace, scenario: Scenario, ids, scope: str) -> ClaimResult:
    """(N-1)(a nu^2 + b nu) = gamma alpha ||dz(k|k)||^2, and the (31), (32) analogues.

    a, b and S are recomputed from raw trace data (:func:`recompute_bounds`);
    only nu, the root the law put into (30)-(32), is read from the record.
    A wrong phi, index range, offset or S in the law therefore fails here.
    """
    res, where = [], []
    for i in ids:
        a_col = trace.index(int(i))
        N = int(trace.horizon[a_col])
        if not scenario.topology.formation_neighbours(int(i)) or scenario.controller.beta <= 0:
            continue  # no formation weight: (30) has no root to check (NU_UNBOUNDED)
        raw = recompute_bounds(trace, scenario, int(i))
        A, S, b, b_r = raw["a"], raw["S"], raw["b"], raw["b_ray"]
        nu, nu_r = trace.compat["nu"][:, a_col], trace.compat["nu_ray"][:, a_col]
        M = np.array([N - 1, N])
        r_main = M * (A[:, None] * nu**2 + b * nu) - S[:, None]  # (K, 2)
        t = np.arange(1, b_r.shape[1] + 1)
        r_ray = (N + t) * (A[:, None] * nu_r**2 + b_r * nu_r) - S[:, None]  # (K, W)
        scale = np.maximum(S, 1.0)[:, None]
        for label, r in (("(30)", r_main[:, :1]), ("(31)", r_main[:, 1:]), ("(32)", r_ray)):
            for k, col in np.argwhere(np.ones(r.shape, dtype=bool)):
                res.append((r[k, col], IDENTITY_RTOL * scale[k, 0]))
                where.append({"k": int(k), "agent": int(i), "label": label, "row": int(col)})
    residuals = np.array([r for r, _ in res])
    tols = np.array([t for _, t in res])
    return summarise_identity(
        "nu_root_identity", scope, residuals, tols if res else IDENTITY_RTOL, where,
        note="residual of M (a nu^2 + b nu) - gamma alpha ||dz(k|k)||^2, M = N-1, N, N + t/Ts, "
        "with a, b, S recomputed from the realised states and exchanged plans",
        premise_text=_PREMISES["nu_root_identity"],
    )


def _first_failing_link(result: ClaimResult, ctx: CheckContext, scope: str) -> dict:
    """The first link of the chain that failed where ``result`` (41) / the decrease failed.

    ``failing_links``: how many failing transitions each link was the first
    to fail at (:func:`~gfc_verify.claims.chain.first_failing_links`);
    ``first_failing_link``: the link at the deciding transition, when the
    claim is violated there.  The variant's retired links are skipped.
    """
    _, chain = group_chain(ctx, scope)
    links = first_failing_links(ctx.trace, ctx.scenario, ctx.ids(scope), result.claim, ctx.laws,
                                chain, skip=ctx.variant.retires)
    out = {"failing_links": links["counts"]}
    k = result.where.get("k") if result.verdict == "violated" else None
    entry = links["transitions"].get(k) if k is not None else None
    if entry is not None:
        out["first_failing_link"] = {"k": int(k), **entry}
    return out


def _lyapunov(claim: str, ctx: CheckContext, scope: str) -> ClaimResult:
    """(26) / (41) or the decrease in ``scope``; a group's names its chain's first failing link."""
    fn = lyapunov_bound if claim == "lyapunov_bound" else lyapunov_decrease
    kw = {"equation": "(41)"} if claim == "lyapunov_bound" and scope != "leaders" else {}
    r = fn(ctx.trace, agent_ids=ctx.ids(scope), scope=scope, scenario=ctx.scenario,
           laws=ctx.laws, refiner=ctx.refiner, **kw)
    if scope == "leaders":
        return r
    return dataclasses.replace(r, extra={**r.extra, **_first_failing_link(r, ctx, scope)})


def _formation(claim: str, ctx: CheckContext, scope: str) -> ClaimResult:
    summed, per_agent = ctx.shared(("formation", scope), lambda: formation_bound(
        ctx.trace, ctx.scenario, ctx.ids(scope), scope))
    return summed if claim == "formation_bound" else per_agent


#: The graph conditions (41) needs of the group (:mod:`gfc_verify.claims.graph`).
_CHAIN_NEEDS = ("symmetric", "constrained", "within_group", "communication")

#: The follower-group claims this module checks, and the Lyapunov claims of every scope.
PAPER_SPECS = (
    ClaimSpec(name="lyapunov_bound", scopes=("leaders", "group"), unit="cost",
              premise=TRANSITION, check=lambda ctx, scope: _lyapunov("lyapunov_bound", ctx, scope),
              certifier=refine.cert_lyapunov, needs=_CHAIN_NEEDS, importance=7, order=30,
              holds=small_group(), violated=small_group(cost_rise)),
    ClaimSpec(name="lyapunov_decrease", scopes=("leaders", "group"), unit="cost",
              premise=TRANSITION,
              check=lambda ctx, scope: _lyapunov("lyapunov_decrease", ctx, scope),
              certifier=refine.cert_lyapunov, needs=_CHAIN_NEEDS, importance=5, order=40,
              holds=small_group(), violated=small_group(cost_rise)),
    ClaimSpec(name="state_compatibility", scopes=("group",), unit="label",
              premise="the agent solved its problem at k",
              check=lambda ctx, scope: state_compatibility(ctx.trace, ctx.scenario,
                                                           ctx.ids(scope), scope, ctx.refiner),
              certifier=refine.cert_state, importance=12, order=50,
              holds=small_group(compat(nu=10, nu_ray=10)),
              violated=small_group(compat(nu=-1, nu_ray=-1))),
    ClaimSpec(name="formation_bound", scopes=("group",), unit="cost", premise=GROUP_FORMATION,
              check=lambda ctx, scope: _formation("formation_bound", ctx, scope),
              certifier=refine.cert_formation, needs=_CHAIN_NEEDS, importance=9, order=60,
              holds=small_group(), violated=small_group(neighbour_plan)),
    ClaimSpec(name="formation_bound_per_agent", scopes=("group",), unit="cost",
              premise=AGENT_FORMATION,
              check=lambda ctx, scope: _formation("formation_bound_per_agent", ctx, scope),
              certifier=refine.cert_formation, needs=("communication",), importance=10,
              order=70, holds=small_group(), violated=small_group(neighbour_plan)),
    ClaimSpec(name="nu_root_identity", scopes=("group",), unit="cost",
              premise="none: an identity of the data exchanged at k, solved or not",
              check=lambda ctx, scope: nu_root_identity(ctx.trace, ctx.scenario, ctx.ids(scope),
                                                        scope),
              uncertifiable="not certifiable: an identity with recomputed roots: its residual "
                            "is a float measurement", importance=13, order=140,
              holds=small_group(), violated=small_group(compat(nu=2))),
)

_PREMISES = {s.name: s.premise for s in PAPER_SPECS}
