"""The chain of the stability proof of Theorems 2-3, link by link, recomputed from raw data.

The proof of (41) strings together (proofs/theorem2.md, S2-S8):

* **(38)**, ``exchange_identity``: the assumed plan a neighbour sends at k+1
  is its optimal plan of k shifted, hat z_j(k+1+l|k+1) = z*_j(k+1+l|k),
  l = 0..N-1, so the candidate's formation terms are the optimal ones.
* **(33)**, formation part, ``terminal_formation`` (group sum) and
  ``terminal_formation_per_agent``: the candidate's formation term at l = N,
  beta_i sum_j ||z*_i(k+N|k) - z*_j(k+N|k) - d_ij||^2, is at most
  2 sum_j (beta_i + beta_j) ||dz*_i(k+N|k)||^2, the formation part of
  Lambda_{i-f} (erratum E17: only after summing over a group whose
  neighbours are its own followers, with symmetric sets).
* **(39)**, ``candidate_bound``: J_Sigma-f*(k+1) - J_Sigma-f*(k) <= sum_i
  [F_i + ||dz*_i(k+N|k)||^2_{Lambda_{i-f}} - L_{i-f}(k|k)], F_i =
  beta_i sum_{l=1}^{N-1} sum_j (||z*_ij||^2 - ||hat z*_ij||^2): optimality at
  k+1, (38) and (33) together.
* **(40)**, split by term, ``formation_term_leader`` and
  ``formation_term_follower``: F_i = sum_j F_ij, and the right side
  gamma alpha ||dz_i(k|k)||^2 = (N-1)(a_i nu_i^2 + b_i nu_i) is a sum of one
  budget per neighbour, (N-1)[(beta_i + 2 beta_j) nu_i^2 + 2 beta_j phi_ij nu_i]
  (the agent's own compatibility radius nu_i); each row is one neighbour's
  budget minus its term, labelled by the neighbour's role.
* **the swarm**, ``swarm_lyapunov_bound`` and ``swarm_lyapunov_decrease``:
  the sum of the leaders' and every group's Lyapunov functions, the
  "entire swarm system is stable" that closes Sections 3.3.3 and 3.4.2.

Every quantity is rebuilt here from the realised states and inputs, the
recorded plans, the scenario (offsets, weights, reference) and the model:
the assumed plans by shifting the plans in force
(:func:`assumed_plans`), the reference from the
scenario or the leader's realised states, phi and nu from their definitions
under (30).  Nothing the law recorded about the chain (nu, S, eta, the
exchanged plans) enters, except in ``exchange_identity``, whose subject is
the exchanged plan itself.

:func:`first_failing_links` names, for each transition where (41) (or the
decrease) fails, the first link of the chain that failed there.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from flint import arb

import gfc_verify.certify as certify
from gfc_verify.claims.accuracy import Laws, cost_bounds, eta_bounds, rounding
from gfc_verify.claims.cases import cost_rise, leader_plan, neighbour_plan, small_group
from gfc_verify.claims.premises import (
    AGENT_FORMATION,
    GROUP_FORMATION,
    TRANSITION,
    solved,
    transition_premise,
)
from gfc_verify.claims.spec import CheckContext, ClaimSpec
from gfc_verify.claims.theorem1 import lyapunov_bound, lyapunov_decrease
from gfc_verify.claims.verdict import ClaimResult, summarise, summarise_identity
from gfc_verify.intervals import arb_of, nonneg_sqrt, upper_fraction
from gfc_verify.laws.common import build_model
from gfc_verify.reference import reference_trajectory
from gfc_verify.scenario.schema import Scenario
from gfc_verify.tolerances import COST_ATOL, COST_RTOL, IDENTITY_RTOL
from gfc_verify.trace import Trace

__all__ = [
    "CHAIN",
    "PROOF_ORDER",
    "PAPER_SPECS",
    "AgentChain",
    "GroupChain",
    "assumed_plans",
    "hold_steps",
    "agent_chain",
    "reference_window",
    "exchange_identity",
    "chain_claims",
    "certify_link",
    "budget_ball",
    "first_failing_links",
]

#: The links of the chain to (41) in the order the proof uses them, with their equation.
CHAIN = (
    ("exchange_identity", "(38)"),
    ("terminal_formation", "(33)"),
    ("candidate_bound", "(39)"),
    ("formation_bound", "(40)"),
    ("lyapunov_bound", "(41)"),
    ("eta_nonpositive", "(35) <= 0"),
)

#: Every claim of the chain in the order the proof uses it: each link, its per-agent
#: form, (40)'s terms after (40), the decrease after (41).  The graph conditions list
#: the claims needing them in this order (:mod:`gfc_verify.claims.graph`).
PROOF_ORDER = (
    "exchange_identity", "terminal_formation", "terminal_formation_per_agent", "candidate_bound",
    "formation_bound", "formation_bound_per_agent", "formation_term_leader",
    "formation_term_follower", "lyapunov_bound", "lyapunov_decrease",
)


def hold_steps(G: np.ndarray, H: np.ndarray, z: np.ndarray, steps: int) -> list[np.ndarray]:
    """``steps`` states after ``z`` under velocity hold, z+ = G z + H v (eq. (3), u = v)."""
    out = []
    for _ in range(steps):
        z = G @ z + H @ z[3:6]
        out.append(z)
    return out


def assumed_plans(trace: Trace, G: np.ndarray, H: np.ndarray, col: int, N: int) -> np.ndarray:
    """(K, N+1, 6): agent ``col``'s assumed states at every k, rebuilt from its plans.

    k = 0: the hold plan from z(0) (constant input v(0), Algorithm 1(i)); k >= 1:
    the plan in force at k-1 shifted by one step with the velocity-hold input
    appended, eq. (5)-(6); extended by velocity hold to N+1 states when the
    agent plans fewer.  ``trace.z_assumed`` is not read.
    """
    own = int(trace.horizon[col])
    K = trace.n_steps
    out = np.empty((K, N + 1, 6))
    z0 = trace.z[0, col]
    rows, z = [z0], z0
    for _ in range(own):
        z = G @ z + H @ z0[3:6]  # the hold plan's input is v(0) throughout
        rows.append(z)
    plan0 = np.array(rows)
    for k in range(K):
        if k == 0:
            plan = plan0
        else:
            prev = trace.z_plan[k - 1, col, : own + 1]
            plan = np.vstack([prev[1:], hold_steps(G, H, prev[-1], 1)])
        if own < N:
            plan = np.vstack([plan, hold_steps(G, H, plan[-1], N - own)])
        out[k] = plan[: N + 1]
    return out


def _plans(trace: Trace, G, H, col: int, N: int) -> np.ndarray:
    """(K, N+1, 6): agent ``col``'s recorded plans, extended by velocity hold to N+1 states."""
    own = int(trace.horizon[col])
    z = np.asarray(trace.z_plan[:, col, : min(own, N) + 1], dtype=float)
    if own >= N:
        return z
    ext = np.empty((z.shape[0], N + 1, 6))
    for k in range(z.shape[0]):
        ext[k] = np.vstack([z[k], hold_steps(G, H, z[k, -1], N - own)])
    return ext


def reference_window(trace: Trace, scenario: Scenario, i: int, N: int):
    """(K, N+1, 6) reference states and (K, N+1, 3) inputs agent i tracks over its horizon.

    Member-level (28): the common reference (eq. (8), (59) driven through
    the model) plus the absolute offset.  Group-level (42), erratum E15: the
    leader's realised state and input N_f steps back plus the own offset;
    before the leader has flown N_f steps, its initial state held at rest.
    Rebuilt from the scenario and the realised trajectory only.
    """
    K = trace.n_steps
    spec = scenario.agent(i)
    l = np.arange(N + 1)
    if spec.role == "follower" and scenario.controller.strategy == "group":
        m = trace.index(scenario.leader_of(spec.group))
        times = np.arange(K)[:, None] + l[None] - N  # (K, N+1)
        off = np.concatenate([spec.offset, np.zeros(3)])
        zr = trace.z[np.maximum(times, 0), m] + off
        ur = np.where((times >= 0)[..., None], trace.u[np.clip(times, 0, K - 1), m],
                      trace.z[0, m, 3:6])
        return zr, ur
    z_r, u_r = reference_trajectory(scenario.reference, build_model(scenario), K + N + 1)
    off = np.concatenate([scenario.absolute_offset(i), np.zeros(3)])
    idx = np.arange(K)[:, None] + l[None]
    return z_r[idx] + off, u_r[idx]


@dataclass(frozen=True)
class AgentChain:
    """Every quantity of the chain for follower ``agent`` at every k (arrays of shape (K,)).

    ``terms[j]`` is F_ij (neighbour j's part of (40)'s left side), ``budget[j]``
    its share of the right side; ``form_N[j]`` is beta_i ||z*_ij(k+N|k)||^2,
    (33)'s formation term; ``kappa_dzN`` is 2 sum_j (beta_i + beta_j)
    ||dz*_i(k+N|k)||^2; ``T`` is ||dz*_i(k+N|k)||^2_{Lambda_{i-f}} under the
    terminal law (17); ``L`` is L_{i-f}(k|k); ``S`` is gamma alpha
    ||dz_i(k|k)||^2; ``eta`` is (35).  ``slip[j]`` is the worst over l of
    ||eps_j|| + phi_ij - ||hat z*_ij||, the second step of (40) as printed;
    ``premise`` says the agent and its formation neighbours solved at k.
    """

    agent: int
    neighbours: tuple[int, ...]
    roles: tuple[str, ...]
    terms: dict[int, np.ndarray]
    budget: dict[int, np.ndarray]
    form_N: dict[int, np.ndarray]
    kappa_dzN: np.ndarray
    T: np.ndarray
    L: np.ndarray
    S: np.ndarray
    eta: np.ndarray
    slip: dict[int, np.ndarray]
    premise: np.ndarray
    startup: np.ndarray  # rows outside ``premise`` only because of a start-up window k < N_f

    @property
    def F(self) -> np.ndarray:
        return sum(self.terms.values(), np.zeros_like(self.S))


def agent_chain(trace: Trace, scenario: Scenario, i: int) -> AgentChain | None:
    """The chain's quantities for follower ``i`` (None if it has no formation neighbours)."""
    form = scenario.topology.formation_neighbours(int(i))
    if not form:
        return None
    c = scenario.controller
    model = build_model(scenario)
    G, H, P = model.G, model.H, c.P_matrix
    a = trace.index(int(i))
    N = int(trace.horizon[a])
    K = trace.n_steps
    ok = solved(trace)
    ok_all = solved(trace, with_startup=True)
    zr, ur = reference_window(trace, scenario, int(i), N)
    zi = np.asarray(trace.z_plan[:, a, : N + 1], dtype=float)
    hat_i = assumed_plans(trace, G, H, a, N)
    dz = zi - zr
    dzN, w = dz[:, N], zi[:, N, 3:6] - ur[:, N]
    dz0 = np.asarray(trace.z[:K, a], dtype=float) - zr[:, 0]
    du0 = np.asarray(trace.u_plan[:, a, 0], dtype=float) - ur[:, 0]
    beta = c.beta
    kappa = sum(2 * (beta + beta) for _ in form)
    nrm = np.einsum("ki,ki->k", dzN, dzN)
    nxt = dzN @ G.T + w @ H.T  # error model (19) under the terminal law (17)
    T = ((c.alpha + kappa) * nrm + c.rho * np.einsum("ki,ki->k", w, w)
         + np.einsum("ki,ij,kj->k", nxt, P, nxt) - np.einsum("ki,ij,kj->k", dzN, P, dzN))
    S = c.gamma * c.alpha * np.einsum("ki,ki->k", dz0, dz0)
    terms, budget, form_N, slip, phi = {}, {}, {}, {}, {}
    z0_form = np.zeros(K)
    premise = ok[:, a].copy()
    premise_all = ok_all[:, a].copy()
    for j in form:
        b = trace.index(j)
        premise &= ok[:, b]
        premise_all &= ok_all[:, b]
        d = np.concatenate([scenario.absolute_offset(int(i)) - scenario.absolute_offset(j),
                            np.zeros(3)])
        zj = _plans(trace, G, H, b, N)
        hat_j = assumed_plans(trace, G, H, b, N)
        star = zi - zj - d  # z*_ij
        hat = zi - hat_j - d  # hat z*_ij
        diff = np.sum(star[:, 1:N] ** 2 - hat[:, 1:N] ** 2, axis=(1, 2))
        terms[j] = beta * diff
        form_N[j] = beta * np.sum(star[:, N] ** 2, axis=1)
        rel = np.linalg.norm(hat_i[:, 1:N] - hat_j[:, 1:N] - d, axis=-1)  # (K, N-1)
        phi[j] = rel.max(axis=1) if N > 1 else np.zeros(K)
        eps_j = np.linalg.norm(zj[:, 1:N] - hat_j[:, 1:N], axis=-1)
        gap = eps_j + phi[j][:, None] - np.linalg.norm(hat[:, 1:N], axis=-1)
        slip[j] = gap.min(axis=1) if N > 1 else np.zeros(K)
        z0_form += np.sum((trace.z[:K, a] - hat_j[:, 0] - d) ** 2, axis=1)
    A = sum(beta + 2 * beta for _ in form)
    B = sum(2 * beta * phi[j] for j in form)
    cq = S / max(N - 1, 1)
    root = np.sqrt(B**2 + 4 * A * cq)
    with np.errstate(invalid="ignore", divide="ignore"):
        nu = np.where(cq > 0, 2 * cq / (B + root), 0.0)  # cancellation-free root (E13)
    for j in form:
        budget[j] = (N - 1) * ((beta + 2 * beta) * nu**2 + 2 * beta * phi[j] * nu)
    L = c.alpha * np.einsum("ki,ki->k", dz0, dz0) + beta * z0_form + c.rho * np.einsum(
        "ki,ki->k", du0, du0)
    eta = T - L + S
    roles = tuple(scenario.agent(j).role for j in form)
    return AgentChain(int(i), tuple(form), roles, terms, budget, form_N, kappa * nrm, T, L, S,
                      eta, slip, premise, premise_all & ~premise)


def exchange_identity(trace: Trace, scenario: Scenario, ids, scope: str) -> ClaimResult:
    """(38): the assumed plan of each formation neighbour at k equals its optimal plan of k-1.

    Rows (k, i, j), k >= 1: max_l ||hat z_j(k+l|k) - z*_j(k+l|k-1)||, l = 0..N_i-1,
    with hat z_j the plan agent i's problem received (``z_hat_form``) and
    z*_j the plan j solved at k-1 (extended by velocity hold beyond its
    horizon).  Premise: j solved at k-1.  A law that exchanges anything
    else (a stale plan, a plan of another step) fails here.
    """
    model = build_model(scenario)
    ok = solved(trace)
    ok_all = solved(trace, with_startup=True)
    res, tols, prem, where, start = [], [], [], [], []
    for i in np.asarray(ids).tolist():
        a = trace.index(int(i))
        N = int(trace.horizon[a])
        form = scenario.topology.formation_neighbours(int(i))
        if not form:
            continue
        sent = np.asarray(trace.data[f"z_hat_form@{i}"], dtype=float)  # (K, n_form, N+1, 6)
        for q, j in enumerate(form):
            b = trace.index(j)
            zj = _plans(trace, model.G, model.H, b, N + 1)  # rows k-1+1 .. k-1+N
            gap = np.linalg.norm(sent[1:, q, :N] - zj[:-1, 1 : N + 1], axis=-1).max(axis=1)
            scale = np.abs(zj[:-1, 1 : N + 1]).max(axis=(1, 2))
            for k in range(1, trace.n_steps):
                res.append(gap[k - 1])
                tols.append(IDENTITY_RTOL * max(1.0, scale[k - 1]))
                prem.append(ok[k - 1, b])
                start.append(ok_all[k - 1, b] and not ok[k - 1, b])
                where.append({"k": k, "agent": int(i), "neighbour": int(j),
                              "role": scenario.agent(j).role})
    return summarise_identity(
        "exchange_identity", scope, np.array(res), np.array(tols) if tols else IDENTITY_RTOL,
        where, note="(38): residual max_l ||hat z_j(k+l|k) - z*_j(k+l|k-1)|| (m, m/s)",
        premise=np.array(prem, dtype=bool) if prem else None,
        premise_text=_PREMISES["exchange_identity"],
        startup=np.array(start, dtype=bool) if prem else None,
    )


def _tol(*scales) -> np.ndarray:
    return COST_ATOL + COST_RTOL * np.max(np.abs(np.stack(scales)), axis=0)


def _by_role(chains: list[AgentChain], k: int) -> dict[str, float]:
    """(40)'s margin at step k split by the neighbour's role: sum of budget - term."""
    out: dict[str, float] = {}
    for ch in chains:
        for j, role in zip(ch.neighbours, ch.roles, strict=True):
            out[role] = out.get(role, 0.0) + float(ch.budget[j][k] - ch.terms[j][k])
    return out


@dataclass(frozen=True)
class _Rows:
    """Group-level margins of one link per step or transition: margin, tolerance, bound, premise."""

    margin: np.ndarray
    tol: np.ndarray
    bound: np.ndarray
    premise: np.ndarray

    def failed(self, k: int) -> bool:
        if k >= self.margin.size or not self.premise[k]:
            return False
        m = self.margin[k]
        return bool(np.isnan(m) or m < -max(self.tol[k], self.bound[k]))


@dataclass(frozen=True)
class GroupChain:
    """One group's chain: each follower's :class:`AgentChain` and each link's group rows."""

    chains: tuple[AgentChain, ...]
    rows: dict[str, _Rows]


def _group_rows(trace: Trace, scenario: Scenario, ids, chains: list[AgentChain],
                laws: Laws | None) -> dict[str, _Rows]:
    """Per-transition group margins of every link of :data:`CHAIN` (for the first failing one)."""
    K = trace.n_steps
    cols = [trace.index(int(i)) for i in ids]
    P = np.stack([ch.premise for ch in chains], axis=1).all(axis=1)
    out: dict[str, _Rows] = {}
    # (38) at k+1 for transition k: every exchanged neighbour plan of the group
    ex = np.zeros(K - 1)
    ex_tol = np.full(K - 1, np.inf)
    model = build_model(scenario)
    ok = solved(trace)
    ex_prem = np.ones(K - 1, dtype=bool)
    for ch in chains:
        a = trace.index(ch.agent)
        N = int(trace.horizon[a])
        sent = np.asarray(trace.data[f"z_hat_form@{ch.agent}"], dtype=float)
        for q, j in enumerate(ch.neighbours):
            b = trace.index(j)
            zj = _plans(trace, model.G, model.H, b, N + 1)
            gap = np.linalg.norm(sent[1:, q, :N] - zj[:-1, 1 : N + 1], axis=-1).max(axis=1)
            ex = np.maximum(ex, gap)
            scale = np.maximum(1.0, np.abs(zj[:-1, 1 : N + 1]).max(axis=(1, 2)))
            ex_tol = np.minimum(ex_tol, IDENTITY_RTOL * scale)
            ex_prem &= ok[:-1, b]
    out["exchange_identity"] = _Rows(-ex, ex_tol, ex_tol, ex_prem)
    m33 = sum(ch.kappa_dzN - sum(ch.form_N.values()) for ch in chains)
    s33 = sum(ch.kappa_dzN + sum(ch.form_N.values()) for ch in chains)
    out["terminal_formation"] = _Rows(m33[:-1], _tol(s33)[:-1], rounding(s33)[:-1], P[:-1])
    J = trace.cost[:, cols].sum(axis=1)
    rhs = sum(ch.F + ch.T - ch.L for ch in chains)
    m39 = rhs[:-1] - (J[1:] - J[:-1])
    cb = cost_bounds(trace)[:, cols].sum(axis=1)
    scale39 = np.abs(rhs[:-1]) + np.abs(J[1:]) + np.abs(J[:-1])
    tp = transition_premise(trace, scenario, ids)
    with np.errstate(invalid="ignore"):
        out["candidate_bound"] = _Rows(m39, _tol(J[:-1], J[1:]), cb[:-1] + cb[1:]
                                       + rounding(scale39), tp)
    m40 = sum(ch.S - ch.F for ch in chains)
    s40 = sum(ch.S + np.abs(ch.F) for ch in chains)
    out["formation_bound"] = _Rows(m40[:-1], _tol(s40)[:-1], rounding(s40)[:-1], P[:-1])
    eta = trace.eta[:, cols].sum(axis=1)
    eb = eta_bounds(trace, scenario, ids, laws)[:, : len(cols)].sum(axis=1)
    with np.errstate(invalid="ignore"):
        t41 = _tol(J[:-1], J[1:])
    out["lyapunov_bound"] = _Rows(eta[:-1] - (J[1:] - J[:-1]), t41,
                                  cb[:-1] + cb[1:] + eb[:-1], tp)
    out["eta_nonpositive"] = _Rows(-eta[:-1], _tol(J[:-1]), eb[:-1], tp)
    out["lyapunov_decrease"] = _Rows(J[:-1] - J[1:], t41, cb[:-1] + cb[1:], tp)
    return out


def first_failing_links(
    trace: Trace, scenario: Scenario, ids, claim: str, laws: Laws | None = None,
    group: GroupChain | None = None, skip: tuple[str, ...] = (),
) -> dict:
    """For every transition where ``claim`` (41 or the decrease) fails: the first failing link.

    Returns ``{"transitions": {k: link}, "counts": {link: n}}``, ``link``
    being the first entry of :data:`CHAIN` (up to (40) for ``lyapunov_bound``,
    then (41) and ``eta_nonpositive`` for ``lyapunov_decrease``) whose
    group-level margin is below its bound at that transition; ``"none"``
    when every link before the claim holds there (the claim's own row then
    decides).  A failing (40) also names its margin by neighbour role.
    ``group``: the chain as :func:`chain_claims` computed it (else rebuilt).
    ``skip``: links not considered (those a controller variant retires, whose
    step its own proof replaces).
    """
    if group is None:
        chains = [ch for i in np.asarray(ids).tolist()
                  if (ch := agent_chain(trace, scenario, int(i))) is not None]
        group = GroupChain(tuple(chains),
                           _group_rows(trace, scenario, ids, chains, laws) if chains else {})
    chains, rows = list(group.chains), group.rows
    if not chains:
        return {"transitions": {}, "counts": {}}
    links = [name for name, _ in CHAIN if name not in skip or name == claim]
    # (41) is reached through (38), (33), (39), (40); the decrease adds (41) and eta <= 0
    order = links[: links.index("lyapunov_bound")] if claim == "lyapunov_bound" else links
    target = rows[claim]
    out, counts = {}, {}
    for k in range(target.margin.size):
        if not target.failed(k):
            continue
        link = next((n for n in order if rows[n].failed(k)), "none")
        entry = {"link": link, "equation": dict(CHAIN).get(link, "-")}
        if link != "none":
            entry["margin"] = float(rows[link].margin[k])
        if link == "formation_bound":
            entry["by_role"] = _by_role(chains, k)
        out[int(k)] = entry
        counts[link] = counts.get(link, 0) + 1
    return {"transitions": out, "counts": counts}


def _term_claim(name: str, role: str, chains: list[AgentChain], scope: str,
                K: int) -> ClaimResult:
    margins, tols, bounds, prem, where, slips, start = [], [], [], [], [], [], []
    for ch in chains:
        for j, r in zip(ch.neighbours, ch.roles, strict=True):
            if r != role:
                continue
            m = ch.budget[j] - ch.terms[j]
            margins.append(m)
            scale = np.abs(ch.budget[j]) + np.abs(ch.terms[j])
            tols.append(_tol(scale))
            bounds.append(rounding(scale, ch.S))
            prem.append(ch.premise)
            start.append(ch.startup)
            slips.append(np.where(ch.premise, ch.slip[j], np.inf))
            where += [{"k": k, "agent": ch.agent, "neighbour": j, "role": role}
                      for k in range(K)]
    if not margins:
        return summarise(name, scope, np.empty(0), COST_ATOL, premise_text=_PREMISES[name],
                         empty_reason=f"no follower of the scope has a {role} as a "
                         "formation neighbour")
    slip = np.concatenate(slips)
    extra = {"printed_step_violations": int(np.sum(slip < -COST_ATOL)),
             "printed_step_worst": float(slip.min()) if np.isfinite(slip.min()) else None}
    return summarise(
        name, scope, np.concatenate(margins), np.concatenate(tols), where,
        note=f"(40) split by neighbour: margin = (N-1)[(beta_i + 2 beta_j) nu_i^2 + 2 beta_j "
        f"phi_ij nu_i] - beta_i sum_l (||z*_ij||^2 - ||hat z*_ij||^2), neighbours j of role "
        f"{role}; nu_i, phi_ij rebuilt from raw data; printed_step_*: the second step of (40) "
        "as printed, ||hat z*_ij|| <= ||eps_j|| + phi_ij (the index slip)",
        extra=extra, premise=np.concatenate(prem), premise_text=_PREMISES[name],
        error_bound=np.concatenate(bounds), startup=np.concatenate(start),
    )


def chain_claims(
    trace: Trace, scenario: Scenario, ids, scope: str, laws: Laws | None = None,
) -> tuple[tuple[ClaimResult, ...], GroupChain]:
    """The chain's link claims (:data:`PAPER_SPECS`, in order) of followers ``ids``, the chain."""
    K = trace.n_steps
    chains = [ch for i in np.asarray(ids).tolist()
              if (ch := agent_chain(trace, scenario, int(i))) is not None]
    ex = exchange_identity(trace, scenario, ids, scope)
    if not chains:
        empty = tuple(summarise(n, scope, np.empty(0), COST_ATOL, premise_text=_PREMISES[n],
                                empty_reason="no follower has formation neighbours")
                      for n in _LINKS[1:])
        return (ex, *empty), GroupChain((), {})
    agents = [ch.agent for ch in chains]
    n = len(chains)
    Pm = np.stack([ch.premise for ch in chains], axis=1)
    Sm = np.stack([ch.startup for ch in chains], axis=1)
    lhs33 = np.stack([sum(ch.form_N.values()) for ch in chains], axis=1)
    rhs33 = np.stack([ch.kappa_dzN for ch in chains], axis=1)
    tol33 = _tol(lhs33, rhs33)
    per33 = summarise(
        "terminal_formation_per_agent", scope, rhs33 - lhs33, tol33,
        lambda r: {"k": r // n, "agent": agents[r % n]},
        note="(33), formation part, agent by agent: 2 sum_j (beta_i + beta_j) ||dz*_i(k+N|k)||^2 "
        "- beta_i sum_j ||z*_i(k+N|k) - z*_j(k+N|k) - d_ij||^2",
        premise=Pm, premise_text=_PREMISES["terminal_formation_per_agent"],
        error_bound=rounding(lhs33, rhs33), startup=Sm,
    )
    grp33 = summarise(
        "terminal_formation", scope, (rhs33 - lhs33).sum(axis=1), tol33.sum(axis=1),
        lambda r: {"k": int(r), "agent": "all"},
        note="(33), formation part, summed over the group (E17)",
        premise=Pm.all(axis=1), premise_text=_PREMISES["terminal_formation"],
        error_bound=rounding(lhs33, rhs33).sum(axis=1),
        startup=~Pm.all(axis=1) & (Pm | Sm).all(axis=1),
    )
    rows = _group_rows(trace, scenario, ids, chains, laws)
    r39 = rows["candidate_bound"]
    cand = summarise(
        "candidate_bound", scope, r39.margin, r39.tol, lambda r: {"k": int(r), "agent": "all"},
        note="(39): sum_i [F_i + ||dz*_i(k+N|k)||^2_Lambda - L_i(k|k)] - (J_Sigma-f(k+1) - "
        "J_Sigma-f(k)), the right side rebuilt from plans, assumed plans and the reference",
        premise=r39.premise, premise_text=_PREMISES["candidate_bound"], error_bound=r39.bound,
        startup=transition_premise(trace, scenario, ids, with_startup=True) & ~r39.premise,
    )
    terms = tuple(_term_claim(f"formation_term_{role}", role, chains, scope, K)
                  for role in ("leader", "follower"))
    return (ex, grp33, per33, cand, *terms), GroupChain(tuple(chains), rows)


def _cert_swarm(res: ClaimResult, ctx: CheckContext) -> tuple[bool | None, str]:
    """Certify the swarm sum's deciding transition as the groups' rows are certified."""
    trace, refiner = ctx.trace, ctx.refiner
    k, ids = res.where["k"], trace.agent_ids.tolist()
    try:
        total = certify.Interval(0.0, 0.0)
        if res.claim == "swarm_lyapunov_bound":
            now = [refiner.bracket(k, int(i)) for i in ids]
            nxt = [refiner.cost_bracket(k + 1, int(i)) for i in ids]
            margin = certify.lyapunov_interval(nxt, [b[0] for b in now], [b[1] for b in now])
        else:
            # the decrease reads J* alone: no eta interval is spent on it
            for i in ids:
                total = total + refiner.cost_bracket(k, int(i)) \
                    - refiner.cost_bracket(k + 1, int(i))
            margin = total
    except (ArithmeticError, LookupError, ValueError, TypeError, np.linalg.LinAlgError) as err:
        return None, f"certification failed: {type(err).__name__}"
    if not np.isfinite(margin.width):
        return False, "no finite bracket"
    return bool(margin.hi < 0), (f"Jansson brackets on every J* (and eta) of the "
                                 f"swarm: margin in [{margin.lo:.6g}, {margin.hi:.6g}]")


def _swarm(claim: str, ctx: CheckContext, scope: str) -> ClaimResult:
    """``swarm_lyapunov_bound`` / ``_decrease``: (26) and every (41) summed, or the decrease.

    The leaders' and every follower's Lyapunov function summed; the scope
    ``swarm`` exists only for a swarm with followers (without, the leaders'
    claims already are the swarm's).
    """
    fn, kw = ((lyapunov_bound, {"equation": "sum of (26) and (41)"})
              if claim == "swarm_lyapunov_bound" else (lyapunov_decrease, {}))
    r = fn(ctx.trace, agent_ids=ctx.ids(scope), scope=scope, scenario=ctx.scenario,
           laws=ctx.laws, refiner=ctx.refiner, **kw)
    return dataclasses.replace(r, claim=claim, premise=_PREMISES[claim])


def _q(x) -> Fraction:
    return Fraction(float(x))


def _sq(v) -> Fraction:
    return sum((_q(a) * _q(a) for a in np.ravel(v)), Fraction(0))


def _exact_33(trace: Trace, scenario: Scenario, k: int, i: int) -> Fraction:
    """(33)'s formation margin of agent i at step k in rational arithmetic on the recorded data."""
    c = scenario.controller
    model = build_model(scenario)
    a = trace.index(i)
    N = int(trace.horizon[a])
    zr, _ = reference_window(trace, scenario, i, N)
    zi = trace.z_plan[k, a, N]
    form = scenario.topology.formation_neighbours(i)
    beta = Fraction(c.beta)
    kappa = sum((2 * (beta + beta) for _ in form), Fraction(0))
    dzN = [_q(x) - _q(y) for x, y in zip(zi, zr[k, N], strict=True)]
    rhs = kappa * sum((x * x for x in dzN), Fraction(0))
    lhs = Fraction(0)
    for j in form:
        zj = _plans(trace, model.G, model.H, trace.index(j), N)[k, N]
        d = np.concatenate([scenario.absolute_offset(i) - scenario.absolute_offset(j),
                            np.zeros(3)])
        lhs += beta * sum(((_q(p) - _q(q) - _q(e)) ** 2 for p, q, e in zip(zi, zj, d,
                                                                           strict=True)),
                          Fraction(0))
    return rhs - lhs


def _exact_term(trace: Trace, scenario: Scenario, k: int, i: int, j: int) -> Fraction:
    """F_ij of (40) at step k, in rational arithmetic on the recorded and rebuilt plans."""
    model = build_model(scenario)
    a, b = trace.index(i), trace.index(j)
    N = int(trace.horizon[a])
    zi = trace.z_plan[k, a, : N + 1]
    zj = _plans(trace, model.G, model.H, b, N)[k]
    hat_j = assumed_plans(trace, model.G, model.H, b, N)[k]
    d = np.concatenate([scenario.absolute_offset(i) - scenario.absolute_offset(j), np.zeros(3)])
    total = Fraction(0)
    for l in range(1, N):
        for p, q, h, e in zip(zi[l], zj[l], hat_j[l], d, strict=True):
            total += (_q(p) - _q(q) - _q(e)) ** 2 - (_q(p) - _q(h) - _q(e)) ** 2
    return Fraction(scenario.controller.beta) * total


def budget_ball(trace: Trace, scenario: Scenario, k: int, i: int, j: int) -> arb:
    """Neighbour j's share of (40)'s right side for follower i at step k, as an arb ball.

    ``(N-1)[(beta_i + 2 beta_j) nu_i^2 + 2 beta_j phi_ij nu_i]`` with nu_i the
    positive root of ``a nu^2 + b nu = S/(N-1)`` (cancellation-free form, E13)
    and phi_ij = max_l ||hat z_i - hat z_j - d_ij|| (l = 1..N-1), computed
    from the same floats as :func:`agent_chain` (realised state, rebuilt
    reference and assumed plans), each taken exactly, in ball arithmetic:
    the square roots and the division enclosed, no float safety factor.
    """
    form = scenario.topology.formation_neighbours(int(i))
    c = scenario.controller
    model = build_model(scenario)
    a = trace.index(int(i))
    N = int(trace.horizon[a])
    zr, _ = reference_window(trace, scenario, int(i), N)
    dz0 = [arb_of(p) - arb_of(q) for p, q in zip(trace.z[k, a], zr[k, 0], strict=True)]
    beta = arb_of(c.beta)
    S = arb_of(c.gamma) * arb_of(c.alpha) * sum((x * x for x in dz0), arb(0))
    hat_i = assumed_plans(trace, model.G, model.H, a, N)[k]
    phi = {}
    for q in form:
        hat_q = assumed_plans(trace, model.G, model.H, trace.index(q), N)[k]
        d = np.concatenate([scenario.absolute_offset(int(i)) - scenario.absolute_offset(q),
                            np.zeros(3)])
        norms = [nonneg_sqrt(sum(((arb_of(x) - arb_of(y) - arb_of(e)) ** 2
                                  for x, y, e in zip(hat_i[l], hat_q[l], d, strict=True)),
                                 arb(0)))
                 for l in range(1, N)]
        phi[q] = _ball_max(norms) if norms else arb(0)
    A = sum((beta + 2 * beta for _ in form), arb(0))
    B = sum((2 * beta * phi[q] for q in form), arb(0))
    cq = S / max(N - 1, 1)
    if cq == 0:
        nu = arb(0)
    else:
        nu = 2 * cq / (B + nonneg_sqrt(B * B + 4 * A * cq))
    return (N - 1) * ((beta + 2 * beta) * nu * nu + 2 * beta * phi[j] * nu)


def _ball_max(balls: list) -> arb:
    """A ball containing the maximum of the reals the balls contain."""
    lo = max((b.lower() for b in balls), key=float)
    hi = max((b.upper() for b in balls), key=float)
    return lo.union(hi)


def _cert_link(result: ClaimResult, ctx: CheckContext) -> tuple[bool | None, str]:
    """Certify a violated chain claim's deciding row.

    (33): both sides in rational arithmetic on the recorded plans and the
    rebuilt reference.  (40) terms: the neighbour's term in rational
    arithmetic; the budget (square roots) bounded above by arb ball
    arithmetic (:func:`budget_ball`).  (38): the recorded floats differ
    exactly.  (39) mixes solver costs with plan quantities and is not
    certified (its spec says why).
    """
    trace, scenario, w = ctx.trace, ctx.scenario, result.where
    if result.claim == "exchange_identity":
        return True, ("the exchanged plan and the shifted optimal plan are different floats "
                      f"(residual {-result.worst_margin:.3g})")
    if result.claim in ("terminal_formation", "terminal_formation_per_agent"):
        ids = ([w["agent"]] if w["agent"] != "all" else
               [int(i) for i in _scope_followers(trace, result.scope)
                if scenario.topology.formation_neighbours(int(i))])
        margin = sum((_exact_33(trace, scenario, int(w["k"]), i) for i in ids), Fraction(0))
        return bool(margin < 0), (
            f"exact rational evaluation of both sides of (33): margin {float(margin):.6g}")
    k, i, j = int(w["k"]), int(w["agent"]), int(w["neighbour"])
    budget = upper_fraction(budget_ball(trace, scenario, k, i, j))
    term = _exact_term(trace, scenario, k, i, j)
    return bool(term > budget), ("exact rational evaluation of the neighbour's "
                                 f"term ({float(term):.6g}) against the budget bounded above "
                                 f"in ball arithmetic ({float(budget):.6g})")


def certify_link(result: ClaimResult, trace: Trace, scenario: Scenario) -> ClaimResult:
    """A chain claim's result with its certificate if violated (its spec's, :data:`PAPER_SPECS`).

    Needs no refiner: every link is certified on recorded data.
    """
    spec = next(s for s in PAPER_SPECS if s.name == result.claim)
    if result.verdict != "violated":
        return result
    if spec.certifier is None:
        return dataclasses.replace(result, certified=None, certified_by=spec.uncertifiable)
    ok, by = spec.certifier(result, CheckContext.build(trace, scenario))
    return dataclasses.replace(result, certified=ok, certified_by=by)


def _scope_followers(trace: Trace, scope: str) -> np.ndarray:
    g = int(scope.split()[-1])
    return np.array([i for i in trace.agents_of(group=g)
                     if trace.law[trace.index(int(i))] != "leader"], dtype=int)


def _link(claim: str, ctx: CheckContext, scope: str) -> ClaimResult:
    """One link claim of ``scope``'s chain (:func:`chain_claims`, computed once per group)."""
    results, _ = group_chain(ctx, scope)
    return next(r for r in results if r.claim == claim)


def group_chain(ctx: CheckContext, scope: str) -> tuple[tuple[ClaimResult, ...], GroupChain]:
    """:func:`chain_claims` of a group scope, computed once per context."""
    return ctx.shared(("chain", scope), lambda: chain_claims(ctx.trace, ctx.scenario,
                                                              ctx.ids(scope), scope, ctx.laws))


def _spec(*, name: str, scopes: tuple[str, ...], unit: str = "cost", **kw) -> ClaimSpec:
    """A link's spec (scope ``group``) or the swarm's (``swarm``), checked by its scope's chain."""
    check = (lambda ctx, scope: _swarm(name, ctx, scope)) if scopes == ("swarm",) else (
        lambda ctx, scope: _link(name, ctx, scope))
    return ClaimSpec(name=name, scopes=scopes, unit=unit, check=check, **kw)


def _stale_exchange(trace: Trace, scenario: Scenario) -> Trace:
    """Agent 2's recorded formation exchange 1 m off the plan it was sent."""
    data = dict(trace.data)
    data["z_hat_form@2"] = data["z_hat_form@2"] + 1.0
    return dataclasses.replace(trace, data=data)


_SWARM = ("every agent of the swarm solved at k and at k+1 (every plan entering any problem "
          "is then solved at k)")

#: The links of the chain per group, in report order, then the swarm's two claims.
PAPER_SPECS = (
    # a residual of states (m and m/s): the position rows dominate
    _spec(name="exchange_identity", scopes=("group",), order=80, unit="m",
          premise="the neighbour solved its problem at k-1 (its plan of k-1 is optimal)",
          certifier=_cert_link, needs=("communication",),
          holds=small_group(), violated=small_group(_stale_exchange)),
    _spec(name="terminal_formation", scopes=("group",), order=90, premise=GROUP_FORMATION,
          certifier=_cert_link, needs=("symmetric", "within_group", "communication"),
          holds=small_group(), violated=small_group(leader_plan(slice(3, 4)))),
    _spec(name="terminal_formation_per_agent", scopes=("group",), order=100,
          premise=AGENT_FORMATION, certifier=_cert_link, needs=("communication",),
          holds=small_group(), violated=small_group(leader_plan(slice(3, 4)))),
    _spec(name="candidate_bound", scopes=("group",), order=110, premise=TRANSITION,
          needs=("symmetric", "within_group", "communication"),
          uncertifiable="not certified: (39) mixes solver costs J* and plan quantities; where "
                        "(33) fails at the same row, its certificate covers the deficit",
          holds=small_group(), violated=small_group(cost_rise)),
    _spec(name="formation_term_leader", scopes=("group",), order=120, premise=AGENT_FORMATION,
          certifier=_cert_link, needs=("constrained", "communication"),
          holds=small_group(), violated=small_group(leader_plan(slice(1, 3)))),
    _spec(name="formation_term_follower", scopes=("group",), order=130,
          premise=AGENT_FORMATION, certifier=_cert_link, needs=("communication",),
          holds=small_group(), violated=small_group(neighbour_plan)),
    _spec(name="swarm_lyapunov_bound", scopes=("swarm",), order=210, premise=_SWARM,
          certifier=_cert_swarm,
          holds=small_group(scope="swarm"), violated=small_group(cost_rise, "swarm")),
    _spec(name="swarm_lyapunov_decrease", scopes=("swarm",), order=220, premise=_SWARM,
          certifier=_cert_swarm,
          holds=small_group(scope="swarm"), violated=small_group(cost_rise, "swarm")),
)

_PREMISES = {s.name: s.premise for s in PAPER_SPECS}
_LINKS = tuple(s.name for s in PAPER_SPECS if s.scopes == ("group",))
