"""The follower claims of variant ``follower-repair`` whose statement changes (steps TF.S2-TF.S4).

``proofs/variant-follower-repair.md`` states them; each is the paper's
checker (:mod:`gfc_verify.claims.theorem2`) with the group leader's row
taken as the variant defines it, rebuilt from raw data:

* ``formation_bound`` / ``formation_bound_per_agent`` -- the chain (40):
  beta sum_{l=1}^{N-1} sum_j (||z*_i - w_j(k+1) - d_ij||^2 - ||z*_i - w_j(k) - d_ij||^2)
  <= gamma alpha ||dz_i(k|k)||^2, where w_j is follower j's plan (its
  optimal plan at k, which is its assumed plan at k+1) and, for the group
  leader, the trajectory the follower tracks less the offset (its
  reference slot, or its realised record N_f steps back) at k+l, the
  same at k and at k+1.  Premise: the agent and its *follower*
  neighbours solved at k (the leader's plan no longer enters).
* ``nu_root_identity`` -- (30)-(31): M (a nu^2 + b nu) = gamma alpha
  ||dz(k|k)||^2 with phi recomputed from the rebuilt assumed plans and the
  leader's rows; (32'): nu' = ||M_t||_2 nu(k, N), M_t rebuilt from G, H.

The two (40) claims are certified exactly (:func:`certify_formation_fixed_leader`):
both sides in rationals on the recorded plans and the rebuilt leader rows
(:func:`gfc_verify.rational_checks.formation_sides`), beyond the deciding
row's bound.  ``nu_root_identity`` keeps its reason: its residual is a
float measurement of recomputed roots.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from gfc_verify.claims.cases import compat, neighbour_plan, small_group
from gfc_verify.claims.chain import assumed_plans
from gfc_verify.claims.premises import solved
from gfc_verify.claims.spec import CheckContext, ClaimSpec
from gfc_verify.claims.theorem2 import formation_results
from gfc_verify.claims.verdict import ClaimResult, deciding_bound, summarise_identity
from gfc_verify.laws.common import build_model
from gfc_verify.rational_checks import formation_sides
from gfc_verify.reference import reference_trajectory
from gfc_verify.scenario.schema import Scenario
from gfc_verify.tolerances import IDENTITY_RTOL
from gfc_verify.trace import Trace

__all__ = [
    "PREMISE_FORMATION",
    "PREMISE_FORMATION_PER_AGENT",
    "PREMISE_NU",
    "tracked_states",
    "formation_bound_fixed_leader",
    "certify_formation_fixed_leader",
    "nu_identity_repaired",
    "SPECS",
]

PREMISE_FORMATION = ("every follower of the group and its follower neighbours solved at k "
                     "(the group leader enters as data, not as a plan)")
PREMISE_FORMATION_PER_AGENT = "the agent and its follower neighbours solved at k"
PREMISE_NU = "none: an identity of the data exchanged at k, solved or not"


def tracked_states(trace: Trace, scenario: Scenario, i: int, n_after: int) -> np.ndarray:
    """(K + n_after, 6): what follower i tracks at k = 0..K-1+n_after, from the scenario.

    Member-level: z_r(k) + d_i (the reference rebuilt through (3));
    group-level: z_m(k - N_f) + d_im, the leader's realised state (its
    initial state before k = N_f), as :func:`~gfc_verify.claims.convergence.target_states`.
    """
    K = trace.n_steps
    n = K + n_after
    spec = scenario.agent(i)
    if scenario.controller.strategy == "group":
        lead = trace.index(scenario.leader_of(spec.group))
        back = np.maximum(np.arange(n) - scenario.controller.follower_horizon, 0)
        if back.max() > trace.z.shape[0] - 1:
            raise ValueError("the leader's record does not reach that far")
        return trace.z[back, lead] + np.concatenate([spec.offset, np.zeros(3)])
    z_r, _ = reference_trajectory(scenario.reference, build_model(scenario), n)
    return z_r[:n] + np.concatenate([scenario.absolute_offset(i), np.zeros(3)])


def _offset_z(scenario: Scenario, i: int, j: int) -> np.ndarray:
    return np.concatenate([scenario.absolute_offset(i) - scenario.absolute_offset(j),
                           np.zeros(3)])


def formation_bound_fixed_leader(
    trace: Trace, scenario: Scenario, ids, scope: str
) -> tuple[ClaimResult, ClaimResult]:
    """(40) summed over the group and per agent, the leader's row as the variant defines it."""
    beta = scenario.controller.beta
    ok = solved(trace)
    K = trace.n_steps
    lhs, rhs, prem = {}, {}, {}
    for i in np.asarray(ids).tolist():
        i = int(i)
        a = trace.index(i)
        N = int(trace.horizon[a])
        form = scenario.topology.formation_neighbours(i)
        if not form:
            continue
        z_i = trace.z_plan[:, a, 1:N, :]  # l = 1..N-1
        leader = scenario.leader_of(scenario.agent(i).group)
        target = tracked_states(trace, scenario, i, N)  # (K+N, 6)
        total = np.zeros(K)
        premise = ok[:, a].copy()
        for q, j in enumerate(form):
            d_z = _offset_z(scenario, i, j)
            if j == leader:
                # k+l for l = 1..N-1: the row at k, and the row l-1 at k+1 (the same instant)
                idx = np.arange(K)[:, None] + np.arange(1, N)[None, :]
                w_next = target[idx] - d_z
                w_now = target[idx] - d_z
            else:
                b = trace.index(j)
                premise &= ok[:, b]
                w_next = trace.z_plan[:, b, 1:N, :]
                w_now = trace.data[f"z_hat_form@{i}"][:, q, 1:N, :]
            total += beta * np.sum((z_i - w_next - d_z) ** 2 - (z_i - w_now - d_z) ** 2,
                                   axis=(1, 2))
        lhs[i], rhs[i], prem[i] = total, trace.compat["S"][:, a], premise
    return formation_results(
        scope, lhs, rhs, prem,
        ("(40) summed over the group, the group leader's row the tracked trajectory (data)",
         "(40) agent by agent, the group leader's row the tracked trajectory (data)"),
        (PREMISE_FORMATION, PREMISE_FORMATION_PER_AGENT),
    )


def _exact_sides(ctx: CheckContext, k: int, i: int) -> tuple[Fraction, Fraction]:
    """Both sides of (40) for follower i at k, exactly, the group leader's row as data."""
    trace, scenario = ctx.trace, ctx.scenario
    a = trace.index(i)
    N = int(trace.horizon[a])
    leader = scenario.leader_of(scenario.agent(i).group)
    target = tracked_states(trace, scenario, i, N)
    idx = k + np.arange(1, N)
    z_j, z_hat, d = [], [], []
    for q, j in enumerate(scenario.topology.formation_neighbours(i)):
        d_z = _offset_z(scenario, i, j)
        if j == leader:  # the same tracked rows at k and k+1: their terms cancel exactly
            z_j.append(target[idx] - d_z)
            z_hat.append(target[idx] - d_z)
        else:
            z_j.append(trace.z_plan[k, trace.index(j), 1:N, :])
            z_hat.append(trace.data[f"z_hat_form@{i}"][k, q, 1:N, :])
        d.append(d_z)
    lhs, rhs, _ = formation_sides(scenario.controller.beta, trace.z_plan[k, a, 1:N, :],
                                  np.stack(z_j), np.stack(z_hat), np.stack(d),
                                  trace.compat["S"][k, a])
    return lhs, rhs


def certify_formation_fixed_leader(res: ClaimResult, ctx: CheckContext) -> tuple[bool, str]:
    """Is ``rhs - lhs`` of (40) (summed, or the deciding agent's) below minus its bound, exactly?

    The sides are those of :func:`formation_bound_fixed_leader` evaluated
    in rationals on the recorded floats: the plans at k, the exchanged
    assumed plans, the recorded right-hand side, and the group leader's
    rows rebuilt from the scenario (floats, read exactly).
    """
    k, agent = int(res.where["k"]), res.where["agent"]
    ids = ([int(agent)] if agent != "all" else
           [int(i) for i in ctx.ids(res.scope).tolist()
            if ctx.scenario.topology.formation_neighbours(int(i))])
    margin = sum((r - lo for lo, r in (_exact_sides(ctx, k, i) for i in ids)), Fraction(0))
    b = Fraction(deciding_bound(res))
    return margin < -b, (f"exact rational evaluation of both sides of (40) at k={k} "
                         f"({'summed over the group' if agent == 'all' else f'agent {agent}'}, "
                         f"the leader's rows as data), margin below -{float(b):.2g}")


def _hold_gains(G: np.ndarray, H: np.ndarray, W: int) -> np.ndarray:
    """||M_t||_2, t = 1..W, with M_t written out: M_1 = G + H [0 I], M_{t+1} = (G + H [0 I]) M_t."""
    step = G + H @ np.hstack([np.zeros((3, 3)), np.eye(3)])
    M, out = np.eye(6), []
    for _ in range(W):
        M = step @ M
        out.append(np.linalg.norm(M, 2))
    return np.array(out)


def nu_identity_repaired(trace: Trace, scenario: Scenario, ids, scope: str) -> ClaimResult:
    """The root identities of (30)-(31) and the envelope identity of (32'), from raw data."""
    c = scenario.controller
    model = build_model(scenario)
    G, H = model.G, model.H
    K, W = trace.n_steps, c.vo_steps
    gains = _hold_gains(G, H, W)
    res, tols, where = [], [], []
    for i in np.asarray(ids).tolist():
        i = int(i)
        a_col = trace.index(i)
        N = int(trace.horizon[a_col])
        form = scenario.topology.formation_neighbours(i)
        if not form or c.beta <= 0:
            continue
        leader = scenario.leader_of(scenario.agent(i).group)
        target = tracked_states(trace, scenario, i, N + 1)
        dz0 = trace.z[:K, a_col] - target[:K]
        S = c.gamma * c.alpha * np.einsum("ki,ki->k", dz0, dz0)
        A = 3.0 * c.beta * len(form)
        hat_i = assumed_plans(trace, G, H, a_col, N)
        b = np.zeros((K, 2))
        for j in form:
            d_z = _offset_z(scenario, i, j)
            if j == leader:
                rows = target[np.arange(K)[:, None] + np.arange(N + 1)[None, :]] - d_z
            else:
                rows = assumed_plans(trace, G, H, trace.index(j), N)
            rel = np.linalg.norm(hat_i - rows - d_z, axis=-1)  # (K, N+1)
            phi_n1 = rel[:, 1:N].max(axis=1) if N > 1 else np.zeros(K)
            b += 2 * c.beta * np.stack([phi_n1, rel[:, 1 : N + 1].max(axis=1)], axis=1)
        nu, nu_r = trace.compat["nu"][:, a_col], trace.compat["nu_ray"][:, a_col]
        r_main = np.array([N - 1, N]) * (A * nu**2 + b * nu) - S[:, None]
        r_ray = nu_r - gains[None, :] * nu[:, 1:2]
        for k in range(K):
            scale = max(S[k], 1.0)
            for label, r, tol in (("(30)", r_main[k, :1], scale), ("(31)", r_main[k, 1:], scale),
                                  ("(32')", r_ray[k], max(float(nu[k, 1]), 1.0))):
                for col, value in enumerate(r):
                    res.append(value)
                    tols.append(IDENTITY_RTOL * tol)
                    where.append({"k": k, "agent": i, "label": label, "row": col})
    return summarise_identity(
        "nu_root_identity", scope, np.array(res), np.array(tols) if res else IDENTITY_RTOL,
        where,
        note="(30)-(31): M (a nu^2 + b nu) - gamma alpha ||dz(k|k)||^2 with the leader's rows "
        "the tracked trajectory; (32'): nu' - ||M_t||_2 nu(k, N); recomputed from raw data",
        premise_text=PREMISE_NU,
    )


def _formation(claim: str, ctx: CheckContext, scope: str) -> ClaimResult:
    summed, per_agent = ctx.shared(("fixed-leader formation", scope), lambda: (
        formation_bound_fixed_leader(ctx.trace, ctx.scenario, ctx.ids(scope), scope)))
    return summed if claim == "formation_bound" else per_agent


_PROOF = "proofs/variant-follower-repair.md"

#: The three claims, in report order per group (``follower-repair``'s statements;
#: ``terminal-repair`` adds the first two with its own proof links).
SPECS = (
    ClaimSpec(name="formation_bound", scopes=("group",), unit="cost", premise=PREMISE_FORMATION,
              check=lambda ctx, scope: _formation("formation_bound", ctx, scope),
              certifier=certify_formation_fixed_leader, importance=9,
              proof=(f"{_PROOF}#the-proof-of-s3-40-step-by-step",),
              holds=small_group(), violated=small_group(neighbour_plan)),
    ClaimSpec(name="formation_bound_per_agent", scopes=("group",), unit="cost",
              premise=PREMISE_FORMATION_PER_AGENT,
              check=lambda ctx, scope: _formation("formation_bound_per_agent", ctx, scope),
              certifier=certify_formation_fixed_leader, importance=10,
              proof=(f"{_PROOF}#the-proof-of-s3-40-step-by-step",),
              holds=small_group(), violated=small_group(neighbour_plan)),
    ClaimSpec(name="nu_root_identity", scopes=("group",), unit="cost", premise=PREMISE_NU,
              check=lambda ctx, scope: nu_identity_repaired(ctx.trace, ctx.scenario,
                                                            ctx.ids(scope), scope),
              uncertifiable="not certifiable: an identity with recomputed roots: its residual "
                            "is a float measurement", importance=13,
              proof=(f"{_PROOF}#claims-it-makes",),
              holds=small_group(), violated=small_group(compat(nu=2))),
)
