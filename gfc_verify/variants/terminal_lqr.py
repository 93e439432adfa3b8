"""Variant ``terminal-lqr``: stabilising terminal ingredients (LQR law, cost-to-go, invariant set).

Repairs steps S3-S4 of Theorem 1 (and S1 of Theorems 2-3): under the
paper's velocity-hold terminal law no P makes eta <= 0 provable
(``proofs/theorem1.md``).  Here every agent

* appends the LQR input ``u_r(k+N) + K (z*(k+N|k) - z_r(k+N))`` to its
  shifted plan (the candidate, and the plan it exchanges);
* weighs the terminal error with the P of that law,
  ``Lambda_i(P_i, K) = 0`` (q_i = alpha for leaders, alpha + kappa_i for
  followers, eq. (33)), so eta_i = -L_i(k|k) <= 0;
* constrains the terminal error to the invariant set X_f, family ``(Xf)``;
* drops the VO rows (15): they constrain the velocity-hold ray, which is no
  longer the candidate's tail; imposes the obstacle rows (13) on the
  terminal law's first step instead, family ``(14.c+)``, and keeps each
  agent's appended position R beyond the mid-plane of the assumed appended
  points of each neighbour on the common reference, family ``(14.a+)``
  (what (14.a)-(14.b) at l = N of the k+1 problem need).

A scenario in which some agent cannot reach the designed terminal set
within its horizon is refused (:func:`terminal_refusal`, at load and when a
law is built); the
theorem's other hypotheses are :data:`TERMINAL_LQR_HYPOTHESES`, reported
on every run.

The gain, the set and each P are designed by
:func:`gfc_verify.problems.terminal_lqr.design_terminal` from the scenario
alone (its boxes, its reference and the agents' initial errors).  The proof,
what it costs and which constraints it keeps: ``proofs/variant-terminal-lqr.md``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from gfc_verify.claims.terminal_invariance import SPEC as TERMINAL_INVARIANCE
from gfc_verify.laws.common import build_model
from gfc_verify.laws.paper import FollowerLaw, LeaderLaw
from gfc_verify.problems.p3_terminal_follower import kappa
from gfc_verify.problems.terminal_lqr import (
    AXIS_STATES,
    TERMINAL_LABELS,
    VO_FAMILIES,
    LqrTerminal,
    TerminalDesign,
    TerminalFollowerProblem,
    TerminalGroupFollowerProblem,
    TerminalLeaderProblem,
    design_terminal,
    lqr_candidate,
)
from gfc_verify.reference import reference_trajectory
from gfc_verify.variants.base import Variant
from gfc_verify.variants.hypotheses import (
    ClearApproach,
    ClearSlots,
    CollisionSetCoverage,
    CommonReference,
    ReferenceAdmissible,
    SynchronousExchange,
    UniformObstacleMotion,
)

__all__ = [
    "ETA_STATUS",
    "scenario_design",
    "terminal_refusal",
    "TERMINAL_LQR_HYPOTHESES",
    "TerminalLeaderLaw",
    "TerminalFollowerLaw",
    "TerminalLqrVariant",
    "TERMINAL_LQR",
]

#: ``p1_status`` recorded for this variant's eta: no Problem 1/3 is solved,
#: the terminal value is the closed form ||dz_N||^2_Lambda(P, K) (zero up to rounding).
ETA_STATUS = "lqr_closed_form"


def _contain_rows(scenario, model) -> tuple[np.ndarray, list[int]]:
    """The errors X_f must contain (see :func:`scenario_design`) and the agent of each row."""
    c = scenario.controller
    N = max(c.N, c.follower_horizon)
    z_r, _ = reference_trajectory(scenario.reference, model, scenario.simulation.steps + N + 2)
    contain, owner = [], []
    for a in scenario.agents:
        if a.role == "follower" and c.strategy == "group":
            lead = scenario.agent(scenario.leader_of(a.group))
            target = np.concatenate([np.asarray(lead.z0[0:3]) + a.offset, np.zeros(3)])
            contain.append(np.asarray(a.z0) - target)
            owner.append(a.id)
        offset = np.concatenate([scenario.absolute_offset(a.id), np.zeros(3)])
        contain.extend(np.asarray(a.z0) - (z_r[t] + offset) for t in range(N + 2))
        owner.extend([a.id] * (N + 2))
    return np.array(contain).reshape(-1, 6), owner


def _reaches_xf(design: TerminalDesign, model, scenario, agent_id: int) -> tuple[bool, int]:
    """Whether ``agent_id`` can bring its error into X_f at l = N of its first problem, per axis.

    The first problem is solved at k = 0 from z(0), or under ``initial_plan =
    "hold"`` at k = 1 from the state one velocity-hold step later.

    The k = 0 problem without agents and obstacles: dz(l+1) = g dz(l) + h du(l)
    on each axis (model (3) is per-axis), |v_r(l) + dv(l)| <= v_max for l < N
    (22.c), |u_r(l) + du(l)| <= u_max (22.d), dz(N) in X_f (Xf); z_r + d_i is
    the common reference.  A small SOCP per axis (CVXPY, Clarabel).

    Returns
    -------
    reachable : bool
    axis : int
        The first axis that cannot (-1 if all can).
    """
    import cvxpy as cp

    from gfc_verify.problems.solver import SOLVED
    from gfc_verify.problems.terminal_lqr import axis_model

    c = scenario.controller
    me = scenario.agent(agent_id)
    N = c.N if me.role == "leader" else c.follower_horizon
    # under initial_plan = "hold" the first problem is solved at k = 1, from the state
    # one velocity-hold step (u = v(0), Algorithm 1(i)) after z(0)
    k0 = 1 if c.initial_plan == "hold" else 0
    z_r, u_r = reference_trajectory(scenario.reference, model, N + 1 + k0)
    z_r, u_r = z_r[k0:], u_r[k0:]
    z_ref = z_r + np.concatenate([scenario.absolute_offset(agent_id), np.zeros(3)])
    z_start = np.asarray(me.z0, dtype=float)
    if k0:
        z_start = model.G @ z_start + model.H @ z_start[3:6]
    dz0 = z_start - z_ref[0]
    g, h = axis_model(model.G, model.H)
    for a, (ip, iv) in enumerate(AXIS_STATES):
        x = cp.Variable((N + 1, 2))
        du = cp.Variable(N)
        cons = [x[0] == dz0[[ip, iv]],
                x[1:].T == g @ x[:N].T + h @ cp.reshape(du, (1, N), order="C"),
                cp.abs(z_ref[:N, iv] + x[:N, 1]) <= scenario.model.v_max[a],
                cp.abs(u_r[:N, a] + du) <= scenario.model.u_max[a]]
        if design.equality_axes[a]:
            cons.append(x[N] == 0)
        else:
            L = np.linalg.cholesky(design.E_inv[a])
            cons.append(cp.norm(L.T @ x[N], 2) <= 1.0)
        problem = cp.Problem(cp.Minimize(0), cons)
        try:
            problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            return False, a
        if problem.status not in SOLVED:
            return False, a
    return True, -1


def terminal_refusal(scenario) -> tuple[str, str] | None:
    """Why ``terminal-lqr`` cannot run ``scenario``, as (field, reason), or None.

    When :func:`scenario_design` finds a set containing every required
    initial error, nothing is refused.  Otherwise (the gentlest design of the
    family still misses some error, or an axis has collapsed to the point
    {0} because the reference leaves no slack on it) the scenario is refused
    if some agent cannot bring its error into that X_f within its horizon
    from z(0) inside the boxes (:func:`_reaches_xf`): its k = 0 problem, and
    every later one, would be infeasible instead of stabilising anything.
    A scenario whose errors the set misses but every agent can reach it runs
    (its first candidate may leave X_f, which ``recursive_feasibility`` shows).
    """
    model = build_model(scenario)
    design = scenario_design(scenario, model)
    if design.contained:
        return None
    stuck = [(a.id, axis) for a in scenario.agents
             for ok, axis in [_reaches_xf(design, model, scenario, a.id)] if not ok]
    if not stuck:
        return None
    agent, a = stuck[0]
    axes = "xyz"
    others = f" (and {len(stuck) - 1} more agents)" if len(stuck) > 1 else ""
    if design.equality_axes[a]:
        return ("reference", f"controller variant 'terminal-lqr' needs the reference strictly "
                f"inside the velocity and input boxes on axis {axes[a]}: it leaves "
                f"v_max - max|v_r| = {design.v_slack[a]:.4g} m/s, u_max - max|u_r| = "
                f"{design.u_slack[a]:.4g} m/s, so X_f is the point {{0}} there, which agent "
                f"{agent} cannot reach within its horizon{others}")
    rows, owner = _contain_rows(scenario, model)
    mine = [r for r, o in enumerate(owner) if o == agent]
    level = float(design.levels(rows[mine])[:, a].max())
    return ("agents", f"controller variant 'terminal-lqr': no terminal set of the LQR family "
            f"(design input weight up to {design.rho_d:.3g}) is reachable for agent {agent} "
            f"within its horizon inside the boxes: its initial error "
            f"{np.round(rows[mine[0]], 3).tolist()} sits at level {level:.3g} of X_f on axis "
            f"{axes[a]}{others} (start it closer to its slot, or raise v_max/u_max)")


def scenario_design(scenario, model) -> TerminalDesign:
    """The terminal gain and set of a scenario, by :func:`~.terminal_lqr.design_terminal`.

    Boxes tightened by the scenario's reference over the run and one
    horizon beyond: ``v_max - max_t |v_r(t)|``, ``u_max - max_t |u_r(t)|``
    (a group-level follower tracks its leader's realised motion instead; the
    proof file states what that leaves open).  The set must contain every
    agent's initial error against the common reference over the first
    horizon (z(0) - z_r(t) - d_i, t = 0..N+1) and, for group-level
    followers, also against the leader's initial state plus the offset (the
    reference they track at first), so that the k = 1 candidate of the hold
    plan meets (Xf).
    """
    c = scenario.controller
    N = max(c.N, c.follower_horizon)
    z_r, u_r = reference_trajectory(scenario.reference, model, scenario.simulation.steps + N + 2)
    v_slack = np.asarray(scenario.model.v_max, dtype=float) - np.abs(z_r[:, 3:6]).max(axis=0)
    u_slack = np.asarray(scenario.model.u_max, dtype=float) - np.abs(u_r).max(axis=0)
    contain, _ = _contain_rows(scenario, model)
    return design_terminal(model.G, model.H, c.alpha, c.rho, v_slack, u_slack, contain)


class _LqrTerminalLaw:
    """What the leader and follower laws of this variant share (a mixin before LeaderLaw)."""

    design: TerminalDesign

    def _terminal_q(self) -> float:
        """State weight of the terminal equation: alpha (leaders), alpha + kappa_i (followers)."""
        return self.c.alpha

    def _weight(self, scenario) -> np.ndarray:
        if not hasattr(self, "design"):
            refused = terminal_refusal(scenario)
            if refused is not None:  # a Scenario built without the loader (dataclasses.replace)
                from gfc_verify.scenario import ScenarioError

                raise ScenarioError(None, refused[0], refused[1])
            self.design = scenario_design(scenario, self.model)
        return self.design.weight(self._terminal_q(), self.c.rho)

    def problem_spec(self, scenario, prune=()):
        """The paper's spec with P of eq. (8) the LQR law's cost-to-go and no VO rows (15)."""
        spec = super().problem_spec(scenario, prune)
        drop = spec.drop + tuple(f for f in VO_FAMILIES if f not in spec.drop)
        return dataclasses.replace(spec, P=self._weight(scenario), drop=drop)

    def _tail_kwargs(self) -> dict:
        """(14.a+) for a law on the common reference: d_j - d_i per collision neighbour.

        A neighbour that tracks another reference (a group-level follower)
        gets a NaN row (left out); a group-level follower's own tail is
        extrapolated from its leader's realised motion, so it gets no (14.a+)
        (``proofs/variant-terminal-lqr.md`` states what that leaves open).
        """
        if self.kind == "group" or not self.neighbours:
            return {}
        scenario = self._scenario
        group_level = self.c.strategy == "group"
        mine = np.asarray(scenario.absolute_offset(self.agent.id), dtype=float)
        offsets = np.array([
            np.full(3, np.nan) if group_level and scenario.agent(j).role == "follower"
            else np.asarray(scenario.absolute_offset(j), dtype=float) - mine
            for j in self.neighbours])
        return {"tail_offsets": offsets}

    def build_terminal(self, scenario) -> LqrTerminal:
        weight = self._weight(scenario)  # designs the terminal law first (the problem is lazy)
        return LqrTerminal.build(self.design, weight, self._terminal_q(), self.c.rho)

    def data(self, z_k, ctx):
        """The paper's data with u_r(k+N) appended to ``u_ref`` (for (14.c+))."""
        base = super().data(z_k, ctx)
        u_ref = self.reference(ctx)[1][: self.horizon + 1]
        if self.kind == "group":  # u_m(k), decided this step by the leader (as simulate passes it)
            u_ref = u_ref.copy()
            u_ref[-1] = ctx.u_hist[ctx.k, ctx.index[self.leader]]
        return dataclasses.replace(base, u_ref=np.array(u_ref, dtype=float))

    def eta(self, data, u_plan, z_plan, u_r_N) -> tuple[float, str, float]:
        """eta (21)/(35) under the LQR law: ||dz_N||^2_Lambda(P, K) - L(k|k), Lambda = 0.

        No terminal problem is solved, so there is no check margin (NaN).
        """
        dz = z_plan - data.z_ref
        stage0 = self.stage_cost_0(data, u_plan[0] - data.u_ref[0], dz[0])
        return self.terminal.value(dz[-1]) - stage0, ETA_STATUS, float("nan")


class TerminalLeaderLaw(_LqrTerminalLaw, LeaderLaw):
    """Algorithm 1 with the LQR terminal ingredients (:class:`TerminalLeaderProblem`)."""

    def build_problem(self, spec) -> TerminalLeaderProblem:
        return TerminalLeaderProblem(**spec.kwargs(), design=self.design, **self._tail_kwargs())


class TerminalFollowerLaw(_LqrTerminalLaw, FollowerLaw):
    """Algorithms 2-3 with the LQR terminal ingredients (Problems 4-5 with (Xf), no (15))."""

    def _terminal_q(self) -> float:
        return self.c.alpha + kappa(self.c.beta, np.full(len(self.formation), self.c.beta))

    def build_problem(self, spec):
        cls = TerminalGroupFollowerProblem if self.kind == "group" else TerminalFollowerProblem
        return cls(**spec.kwargs(), design=self.design, **self._tail_kwargs())


@dataclass(frozen=True)
class TerminalLqrVariant(Variant):
    """The ``terminal-lqr`` variant (see the module docstring)."""

    labels: dict = field(default_factory=lambda: dict(TERMINAL_LABELS))

    def make_law(self, scenario, model, agent_id):
        if scenario.agent(agent_id).role == "leader":
            return TerminalLeaderLaw(scenario, model, agent_id)
        return TerminalFollowerLaw(scenario, model, agent_id)

    def refusal(self, scenario):
        """No run with a terminal set some agent cannot reach (:func:`terminal_refusal`)."""
        return terminal_refusal(scenario)

    def candidate(self, law, u_plan, z_plan):
        raise TypeError("the terminal-lqr candidate needs the step's reference: "
                        "use gfc_verify.dmpc.step_candidate (candidate_at)")

    def candidate_at(self, law, u_plan, z_plan, data, u_r_N):
        """Shift and append the LQR input (:func:`~.terminal_lqr.lqr_candidate`)."""
        m = law.model
        return lqr_candidate(m.G, m.H, law.design.K, u_plan, z_plan, data.z_ref[-1], u_r_N)



#: Theorem TL's hypotheses (proofs/variant-terminal-lqr.md).  Load refuses a
#: scenario without a terminal set (:func:`terminal_refusal`); these are the rest.
TERMINAL_LQR_HYPOTHESES = (
    ReferenceAdmissible(
        name="reference_admissible",
        text="the reference's velocity and input inside the boxes (22.c)-(22.d) with margin "
             "(the terminal law's operating point, and the slack X_f lives in)",
        needed_by=("recursive_feasibility", "terminal_invariance", "lyapunov_bound",
                   "lyapunov_decrease", "convergence")),
    UniformObstacleMotion(
        name="uniform_obstacle_motion",
        text="every obstacle static or at constant velocity (the (14.c+) rows extrapolate it)",
        needed_by=("recursive_feasibility",)),
    CommonReference(
        name="common_reference",
        text="every agent on the common reference (no group-level follower): (14.a+), which "
             "carries (14.a) at l = N to k+1, is built only for such agents",
        needed_by=("recursive_feasibility",)),
    ClearApproach(
        name="clear_approach",
        text="no collision-set pair must pass the other: the straight segment from each pair's "
             "initial to its slot relative position keeps 2R (a head-on swap does not); "
             "(14.a+) at k+1 (TL.F7) is unsupported for a pair that must pass",
        needed_by=("recursive_feasibility", "lyapunov_bound", "lyapunov_decrease",
                   "collision_safety")),
    ClearSlots(
        name="clear_slots",
        text="every agent's slot p_r(t) + d_i keeps R + r_s from every obstacle over the run "
             "(the terminal law drives the agent onto it; (14.c+) at k+1, TL.F5, is "
             "unsupported for a tail that meets an obstacle)",
        needed_by=("recursive_feasibility", "lyapunov_bound", "lyapunov_decrease",
                   "obstacle_safety")),
    CollisionSetCoverage(
        name="collision_set_coverage",
        text="2R is kept only between collision-set pairs: every pair collision_safety checks "
             "(leaders with leaders, a group's followers with every agent) must be one (a "
             "follower and its group leader are not under collision_set = \"paper\", E14)",
        needed_by=("collision_safety",)),
    SynchronousExchange(
        name="synchronous_exchange",
        text="every agent receives its neighbours' step-k plans before solving at k+1, without "
             "loss or delay (the simulator's synchronous loop does so by construction)",
        needed_by=("recursive_feasibility", "lyapunov_bound", "lyapunov_decrease")),
)

TERMINAL_LQR = TerminalLqrVariant(
    name="terminal-lqr",
    summary="LQR terminal law, its cost-to-go as P (Lambda = 0) and an invariant terminal set; "
            "no VO rows (15)",
    proof="proofs/variant-terminal-lqr.md",
    # (33) and (39) of the paper's chain price the terminal state with the paper's
    # P and Lambda_{i-f}; this variant's step is Lambda(P, K) = 0 (terminal_invariance).
    retires=("nu_root_identity", "terminal_formation", "terminal_formation_per_agent",
             "candidate_bound"),
    adds=(TERMINAL_INVARIANCE,),
    hypotheses=TERMINAL_LQR_HYPOTHESES,
)
