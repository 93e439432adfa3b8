"""The scenario: frozen dataclasses holding everything a run needs.

A :class:`Scenario` is what :func:`gfc_verify.scenario.load_scenario` returns
after validating a TOML file (``docs`` in ``gfc_verify/scenario/SCHEMA.md``).
The core never validates; it trusts these objects.  Vectors are tuples of
floats so that two scenarios compare equal field by field (export/load round
trip) and the objects stay immutable.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np

from gfc_verify.scenario.expr import Expr
from gfc_verify.scenario.fields import DERIVED, Field, default_of, field_index
from gfc_verify.solve_method_names import NAMES
from gfc_verify.variants.registry import DEFAULT_VARIANT

__all__ = [
    "SCHEMA_VERSION",
    "INITIAL_PLAN_RULES",
    "ROLES",
    "STRATEGIES",
    "COLLISION_SETS",
    "FALLBACKS",
    "TERMINAL_ETA_RULES",
    "PRUNE_RULES",
    "SOLVE_METHODS",
    "CONVEXIFICATIONS",
    "Convexification",
    "DROPPABLE_FAMILIES",
    "LIMITS",
    "Limits",
    "FIELDS",
    "ModelSpec",
    "ControllerSpec",
    "AgentSpec",
    "TopologySpec",
    "ReferenceSegment",
    "ReferenceSpec",
    "ObstacleSpec",
    "SimulationSpec",
    "Scenario",
]

SCHEMA_VERSION = 1

#: Rules for the k = 0 plan of Algorithm 1(i), which the paper leaves open.
#: ``"hold"`` (default): u*(l|0) = v_i(0) for every l, so the UAV keeps its
#: initial velocity; this plan is applied at k = 0 without solving.
#: ``"solve"``: the hold plan is only the assumed trajectory exchanged at
#: k = 0; every agent then solves Problem 2 at k = 0 against it.
INITIAL_PLAN_RULES = ("hold", "solve")

#: Agent roles: leaders run Algorithm 1 (Problem 2); followers run Algorithm 2
#: (Problem 4) or Algorithm 3 (Problem 5), chosen by ``controller.strategy``.
ROLES = ("leader", "follower")

#: Follower-layer strategies of Section 3.1: "member" = member-level obstacle
#: avoidance (Problems 3+4, Theorem 2); "group" = group-level (Problems 3+5,
#: Theorem 3: followers track the leader's recorded trajectory, no obstacle rows).
STRATEGIES = ("member", "group")

#: Whom an agent keeps 2R away from in (10)/(14.b)/(15.b).  "paper": leaders
#: avoid the other leaders (Problem 2, j in N_leader), followers avoid the
#: followers of their own and adjacent groups (eq. (29)); "communication":
#: every communication neighbour, whatever its role.  Either way only agents
#: that communicate (topology.communication) can be avoided.
COLLISION_SETS = ("paper", "communication")

#: What an agent applies after a failed solve (not in the paper, a modelling
#: choice): "shifted" = its assumed plan, the shifted candidate (24)-(25);
#: "elastic" = the plan of the elastic re-solve, which minimises the total
#: constraint violation (slack per family) with the dynamics kept exact.
FALLBACKS = ("shifted", "elastic")

#: How eta of (21)/(35) is computed.  "closed_form": from the plan, by the
#: closed form of the degenerate Problems 1 and 3 (proofs/terminal_problems.md);
#: "solve": also solve Problem 1 or 3 each step and record its status and the
#: difference from the closed form (a check, not needed for any claim).
TERMINAL_ETA_RULES = ("closed_form", "solve")
#: Neighbour pruning of Problems 2/4/5 (``gfc_verify.pruning``, ``proofs/pruning.md``):
#: "off" (default) solves every collision row; "implied" leaves out the
#: collision half-planes (22.f)/(14.b)/(15.b), which the compatibility cones
#: (22.e)/(14.a)/(15.a) imply, so the same plans are found with rows that no
#: longer grow with the number of neighbours.
PRUNE_RULES = ("off", "implied")

#: How each agent's problem is solved: the names of the registry of solver classes
#: (:data:`gfc_verify.solve_methods.METHODS`, named in :mod:`gfc_verify.solve_method_names`).
#: "compiled" (default): Clarabel on CVXPY's own conic data, the same
#: iterates as ``problem.solve``; "condensed" / "condensed-qoco": the
#: condensed form (proofs/condensation.md), faster per solve but not the same
#: iterates, and the closed loop amplifies differences of 1e-8 per solve into
#: different runs (on paper-4.2-group: 0 failed solves under "compiled", 56
#: under "condensed-qoco"); "dpp": ``problem.solve`` itself.
SOLVE_METHODS = NAMES

#: How the keep-out rows (10), (13), (14.b)-(14.c), (15.b)-(15.c) are convexified
#: (proofs/convexification.md).  "reference": one half-plane per row, through the
#: boundary point nearest the assumed point, or the tangent seen from z(k) where
#: that point is inside (gfc_verify.problems.convexify); an infeasible solve falls
#: back.  "iterated" (default for the paper's variant): the same, and where that
#: problem is infeasible but the exact search finds a point of the paper's problem,
#: every keep-out row is re-linearised at that point and re-solved, a few times
#: (gfc_verify.scp): the agent applies a plan feasible for the paper's problem
#: instead of a fallback.  Other variants run "reference" (their own rows are not
#: re-linearised).
Convexification = Literal["reference", "iterated"]
CONVEXIFICATIONS: tuple[str, ...] = get_args(Convexification)

#: Constraint families a diagnosis run may drop (``controller.drop``); the
#: definitional (22.a)-(22.b) cannot be dropped.
DROPPABLE_FAMILIES = (
    "(22.c)", "(22.d)", "(22.e)", "(22.f)", "(22.g)",
    "(14.a)", "(14.b)", "(14.c)", "(15.a)", "(15.b)", "(15.c)",
    "(30)", "(31)", "(32)",
)

@dataclass(frozen=True)
class Limits:
    """Upper (and a few lower) bounds every scenario must respect (``SCHEMA.md``, "Limits").

    They keep values meaningful (finite, representable, a well-conditioned
    eq. (3)) and the loader's own work bounded (file size, tables to parse,
    the time grid its expression checks walk); each is far beyond the
    paper's presets (100 steps, N = 5, vo_steps = 10, 11 UAVs, 5 obstacles,
    P <= 100) and the largest scenario space a hunt or sweep accepts
    (:data:`gfc_verify.strategies` ``_SPECS``: 200 steps, N <= 20, vo_steps
    <= 30, 9 UAVs, 6 obstacles, P <= 1e4).  What a run costs (N, N_f and
    vo_steps have no cap of their own) is bounded by resource:
    :mod:`gfc_verify.scenario.resources`.
    """

    file_bytes: int = 1_000_000  # a scenario file; the presets are ~5 KB
    steps: int = 10_000  # simulation.steps, and --steps
    agents: int = 200  # [[agents]] tables (gfc_verify.scenario.generate: up to 100)
    obstacles: int = 50  # [[obstacles]] tables
    segments: int = 100  # [[reference.segments]] tables
    label: int = 100  # characters of an obstacle name (it labels figures and tables)
    # nodes of the obstacle expressions and their derivatives, summed over the file: the
    # derivative of a product of n factors has ~n^2 nodes, and every check evaluates them
    # on the whole time grid (50 obstacles of 71-factor sin products took ~27 s to load)
    expression_nodes: int = 100_000
    position: float = 1e5  # m: |coordinates| of z0, offsets, z_r, obstacle axes and heights
    speed: float = 1e3  # m/s: v_max, u_max, |reference velocity and input|
    speed_min: float = 1e-3  # m/s: v_max, u_max
    tau_v: tuple[float, float] = (1e-2, 1e3)  # 1/s
    Ts: tuple[float, float] = (1e-3, 10.0)  # s
    tau_v_Ts_min: float = 1e-4  # exp(-tau_v Ts) away from 1, so that H of (3) is not ~0
    weight: float = 1e6  # alpha, rho, beta and the eigenvalues of P
    weight_min: float = 1e-6  # alpha and the smallest eigenvalue of P
    length: tuple[float, float] = (1e-3, 1e4)  # m: R and obstacle radii
    time: float = 1e7  # s: |until| of a reference segment
    replicas: int = 64  # simulation.replicas, and --replicas: runs of one ensemble
    perturbation: float = 1.0  # m: simulation.perturbation, far above any rounding


#: The limits in force; documented in SCHEMA.md, checked by the loader.
LIMITS = Limits()


#: Every key of a scenario file, once (:mod:`gfc_verify.scenario.fields`): it
#: drives the dataclass defaults below, the loader, the exporter and the field
#: tables of SCHEMA.md.  Order within a table is the exported order.
FIELDS: tuple[Field, ...] = (
    Field(path="version", kind="integer",
          doc="the schema version, checked before anything else",
          constraint=f"must equal `{SCHEMA_VERSION}`"),
    Field(path="name", kind="string",
          doc="identifies the run and names its default output directory "
              "`gfc-verify-out/<name>`, so separators, `..`, control and bidi characters are "
              "refused",
          constraint="a safe name: 1-100 ASCII letters, digits, `.`, `_`, `-`, starting with a "
                     "letter or digit, without `..`"),
    Field(path="description", kind="string", default="", doc="free text"),
    Field(path="model", kind="table", doc="`[model]`, eq. (1)-(3)"),
    Field(path="controller", kind="table", doc="`[controller]`"),
    Field(path="simulation", kind="table", doc="`[simulation]`"),
    Field(path="topology", kind="table", doc="`[topology]`"),
    Field(path="reference", kind="table", doc="`[reference]`"),
    Field(path="agents", kind="tables", doc="`[[agents]]`", constraint="at least one"),
    Field(path="obstacles", kind="tables", default=(), default_text="none",
          doc="`[[obstacles]]`"),
    # [model]
    Field(path="model.tau_v", kind="number", unit="1/s", sign="positive", limits=LIMITS.tau_v,
          doc="velocity-loop constant of eq. (2)"),
    Field(path="model.Ts", kind="number", unit="s", sign="positive", limits=LIMITS.Ts,
          doc="sampling period of eq. (3)"),
    Field(path="model.v_max", kind="vector", length=3, unit="m/s", sign="positive",
          limits=(LIMITS.speed_min, LIMITS.speed),
          doc="box bound on the velocity components (set Z_i)"),
    Field(path="model.u_max", kind="vector", length=3, unit="m/s", sign="positive",
          limits=(LIMITS.speed_min, LIMITS.speed),
          doc="box bound on the velocity commands (set U_i)"),
    # [controller]
    Field(path="controller.N", kind="integer", minimum=1,
          constraint=">= 1; >= 2 if there are followers and no `N_f`",
          doc="prediction horizon (leaders; followers too unless `N_f` is given)"),
    Field(path="controller.alpha", kind="number", sign="positive",
          limits=(LIMITS.weight_min, LIMITS.weight), doc="state-error weight alpha_i"),
    Field(path="controller.rho", kind="number", sign="nonnegative", limits=(0.0, LIMITS.weight),
          doc="input-error weight rho_i"),
    Field(path="controller.P", kind="matrix", type_text="6 numbers or 6x6",
          constraint="symmetric positive definite",
          doc="terminal weight P_i (6x6): the diagonal, or the nested rows (below)"),
    Field(path="controller.R", kind="number", unit="m", sign="positive", limits=LIMITS.length,
          doc="safety radius R"),
    Field(path="controller.vo_steps", kind="integer", minimum=0,
          doc="rows `t = Ts, ..., vo_steps*Ts` of the VO constraint (15); 0 = none"),
    Field(path="controller.initial_plan", kind="string", default="hold",
          choices=INITIAL_PLAN_RULES, doc="k = 0 plan rule, see `INITIAL_PLAN_RULES`"),
    Field(path="controller.beta", kind="number", default=1.0, sign="nonnegative",
          limits=(0.0, LIMITS.weight),
          doc="formation weight beta_i of the follower cost, eq. (28)"),
    Field(path="controller.gamma", kind="number", default=0.9,
          constraint="0 < gamma < 1 (strict)",
          doc="convergence-speed parameter gamma_i of the state compatibility constraint (30)"),
    Field(path="controller.N_f", kind="integer", default=None, minimum=2,
          default_text="absent (= `N`)",
          doc="follower prediction horizon (Section 4.2's N_f); under `\"group\"` also the "
              "tracking delay in steps (Section 3.4.1)"),
    Field(path="controller.strategy", kind="string", default="member", choices=STRATEGIES,
          doc="follower law, see `STRATEGIES`"),
    Field(path="controller.collision_set", kind="string", default="paper",
          choices=COLLISION_SETS, doc="whom an agent keeps 2R from, see `COLLISION_SETS`"),
    Field(path="controller.drop", kind="strings", default=(), choices=DROPPABLE_FAMILIES,
          constraint="each in `DROPPABLE_FAMILIES`, no duplicates",
          doc="constraint families removed, for diagnosis runs only"),
    Field(path="controller.fallback", kind="string", default="shifted", choices=FALLBACKS,
          doc="what an agent applies after a failed solve, see `FALLBACKS`"),
    Field(path="controller.terminal_eta", kind="string", default="closed_form",
          choices=TERMINAL_ETA_RULES,
          doc="how eta of (21)/(35) is computed, see `TERMINAL_ETA_RULES`"),
    Field(path="controller.prune", kind="string", default="off", choices=PRUNE_RULES,
          doc="neighbour pruning: `\"implied\"` leaves out the collision half-planes "
              "(22.f)/(14.b)/(15.b) that the compatibility cones imply (same plans, rows "
              "independent of the number of neighbours; `proofs/pruning.md`), see "
              "`PRUNE_RULES`; the paper's variant only (refused with any other `variant`)"),
    Field(path="controller.variant", kind="string", default=DEFAULT_VARIANT,
          constraint="a registered variant (`gfc-verify scenarios list`)",
          doc="controller variant: the paper's scheme or a repair of it, see "
              "`gfc_verify/variants/`"),
    Field(path="controller.solve_method", kind="string", default="compiled",
          choices=SOLVE_METHODS,
          doc="how each agent's problem is solved, see `SOLVE_METHODS`: the condensed forms "
              "are faster per solve, but the closed loop amplifies their 1e-8 differences "
              "into a different run; `\"compiled\"` stays the default because, as ensembles of "
              "3 replicas on the paper presets, `\"condensed-qoco\"` turned robust verdicts "
              "(`paper-4.2-member` group 3's `collision_safety` holds -> violated) and added "
              "failed solves (`paper-4.2-group`: 16 per replica against none); "
              "see `gfc_verify/solve_methods.py`"),
    Field(path="controller.convexification", kind="string", default="iterated",
          choices=CONVEXIFICATIONS,
          default_text="`\"iterated\"` (`\"reference\"` under another `variant`)",
          doc="how the keep-out rows are convexified, see `CONVEXIFICATIONS` and "
              "`proofs/convexification.md`: `\"iterated\"` re-linearises them at the exact "
              "search's point where the convex problem is infeasible; the paper's variant "
              "only: any other `variant` runs `\"reference\"` (its own rows are not "
              "re-linearised), and the report's solver section says so"),
    # [simulation]
    Field(path="simulation.steps", kind="integer", minimum=1, maximum=LIMITS.steps,
          doc="number of sampling periods to simulate"),
    Field(path="simulation.replicas", kind="integer", default=None, minimum=1,
          maximum=LIMITS.replicas,
          default_text="the command line's (`--replicas`, default 5)",
          doc="runs of the ensemble verdict: replica 0 is the run as written, replicas 1.. "
              "have perturbed initial positions"),
    # 1e-9 m: far below any tolerance, far above the rounding of z0
    Field(path="simulation.perturbation", kind="number", default=1e-9, unit="m",
          limits=(0.0, LIMITS.perturbation),
          doc="delta: each replica r >= 1 moves every agent's initial position p_i(0) by "
              "exactly this distance"),
    Field(path="simulation.perturbation_seed", kind="integer", default=0, minimum=0,
          maximum=2**63 - 1,
          doc="seed of the perturbation directions"),
    # [topology]
    Field(path="topology.communication", kind="edges", choices=("complete",),
          type_text="`\"complete\"` or array of `[id, id]`",
          doc="who exchanges assumed trajectories (eq. (44), epsilon^3), hence whom an agent "
              "can avoid"),
    Field(path="topology.neighbours", kind="edges", default=(), attr="neighbours_edges",
          choices=("complete", "groups"),
          type_text="`\"complete\"`, `\"groups\"` or array of `[id, id]`", default_text="`[]`",
          doc="the neighbour sets N_i of the formation term of eq. (28) (epsilon^2 of Section "
              "4.1, epsilon^4 of eq. (50))"),
    # [reference]
    Field(path="reference.kind", kind="string", choices=("fixed", "input"),
          doc="a fixed point, or driven by the input segments"),
    Field(path="reference.z", kind="vector", length=6,
          magnitude=(LIMITS.position,) * 3 + (LIMITS.speed,) * 3, unit="m, m/s",
          doc="the fixed point, or z_r(0) for `\"input\"`"),
    Field(path="reference.segments", kind="tables", default=(),
          required_text="with `\"input\"` only", default_text="none",
          doc="`[[reference.segments]]`"),
    Field(path="reference.segments[].until", kind="number", default=None, unit="s",
          magnitude=LIMITS.time, required_text="all but the last", default_text="forever",
          doc="the segment holds for t <= `until`"),
    Field(path="reference.segments[].u", kind="expressions", length=3, unit="m/s",
          doc="`[ux(t), uy(t), uz(t)]`"),
    # [[agents]]
    Field(path="agents[].id", kind="integer", minimum=0, constraint=">= 0, unique",
          doc="the UAV's id"),
    Field(path="agents[].role", kind="string", choices=ROLES,
          doc="leader (Algorithm 1) or follower (Algorithm 2 or 3)"),
    Field(path="agents[].group", kind="integer", default=DERIVED, minimum=0,
          required_text="leaders: no; followers: yes", default_text="leaders: the id",
          doc="group number m"),
    Field(path="agents[].z0", kind="vector", length=6,
          magnitude=(LIMITS.position,) * 3 + (LIMITS.speed,) * 3, unit="m, m/s",
          doc="initial state z_i(0)"),
    Field(path="agents[].offset", kind="vector", length=3, magnitude=LIMITS.position, unit="m",
          doc="formation offset: d_ir for a leader, d_irm = d_im for a follower (below)"),
    # [[obstacles]]
    Field(path="obstacles[].name", kind="string", default=DERIVED,
          default_text="`\"o<position+1>\"`", constraint="unique", doc="label"),
    Field(path="obstacles[].x", kind="expression", unit="m", doc="axis position x at time t"),
    Field(path="obstacles[].y", kind="expression", unit="m", doc="axis position y at time t"),
    Field(path="obstacles[].radius", kind="number", unit="m", sign="positive",
          limits=LIMITS.length, doc="threat radius r_s"),
    Field(path="obstacles[].h_min", kind="number", unit="m", magnitude=LIMITS.position,
          doc="bottom height"),
    Field(path="obstacles[].h_max", kind="number", unit="m", magnitude=LIMITS.position,
          constraint="> `h_min`", doc="top height"),
)

_FIELDS = field_index(FIELDS)


def _default(path: str):
    """A dataclass default, taken from :data:`FIELDS`."""
    return default_of(FIELDS, path)


Vec3 = tuple[float, float, float]
Vec6 = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class ModelSpec:
    """Eq. (1)-(3): velocity-loop constant, sampling period, box bounds."""

    tau_v: float
    Ts: float
    v_max: Vec3
    u_max: Vec3


@dataclass(frozen=True)
class ControllerSpec:
    """Weights and horizon of Problem 2, eq. (7)-(8), (14)-(15)."""

    N: int
    alpha: float
    rho: float
    P: tuple[Vec6, ...]  # 6x6, symmetric positive definite
    R: float
    vo_steps: int  # rows t = Ts, 2Ts, ..., vo_steps*Ts of (15)
    initial_plan: str = _default("controller.initial_plan")
    beta: float = _default("controller.beta")  # formation weight beta_i, eq. (28)
    gamma: float = _default("controller.gamma")  # gamma_i in (0, 1), eq. (30)
    N_f: int | None = _default("controller.N_f")  # Section 4.2's N_f; None: N
    strategy: str = _default("controller.strategy")  # follower law, see STRATEGIES
    collision_set: str = _default("controller.collision_set")
    drop: tuple[str, ...] = _default("controller.drop")  # diagnosis runs only
    fallback: str = _default("controller.fallback")
    terminal_eta: str = _default("controller.terminal_eta")
    prune: str = _default("controller.prune")
    solve_method: str = _default("controller.solve_method")
    variant: str = _default("controller.variant")  # see gfc_verify.variants
    convexification: Convexification = _default("controller.convexification")

    def __post_init__(self) -> None:
        # "iterated" re-linearises the paper's keep-out rows only: another variant's own
        # rows are not covered, so it runs the reference rule (the report says so; an
        # explicit "iterated" is not refused, so that exported files stay runnable
        # under --set controller.variant=...)
        if self.variant != DEFAULT_VARIANT and self.convexification == "iterated":
            object.__setattr__(self, "convexification", "reference")

    @property
    def follower_horizon(self) -> int:
        return self.N if self.N_f is None else self.N_f

    @property
    def P_matrix(self) -> np.ndarray:
        return np.array(self.P, dtype=float)


@dataclass(frozen=True)
class AgentSpec:
    """One UAV: id, role, group, initial state z_i(0), offset.

    For a leader ``offset`` is d_ir, relative to the common reference (eq. (8)).
    For a follower it is d_irm = d_im, relative to its group's reference,
    i.e. to the leader's reference (member-level, eq. (28)) or to the leader's
    realised trajectory (group-level, eq. (42)); eq. (58).
    """

    id: int
    role: str  # one of ROLES
    group: int
    z0: Vec6
    offset: Vec3


@dataclass(frozen=True)
class TopologySpec:
    """Undirected edges: communication (epsilon^1, epsilon^3) and neighbours (epsilon^2, epsilon^4).

    ``communication`` decides who exchanges assumed trajectories, hence whom
    an agent can avoid; ``neighbours`` is the set N_i of the formation term of
    eq. (28).
    """

    communication: tuple[tuple[int, int], ...]
    neighbours_edges: tuple[tuple[int, int], ...] = _default("topology.neighbours")

    @staticmethod
    def _adjacent(edges: tuple[tuple[int, int], ...], agent_id: int) -> tuple[int, ...]:
        out = {b for a, b in edges if a == agent_id} | {a for a, b in edges if b == agent_id}
        return tuple(sorted(out))

    def neighbours(self, agent_id: int) -> tuple[int, ...]:
        """Communication neighbours of ``agent_id``."""
        return self._adjacent(self.communication, agent_id)

    def formation_neighbours(self, agent_id: int) -> tuple[int, ...]:
        """The neighbour set N_i of the formation term, eq. (28)."""
        return self._adjacent(self.neighbours_edges, agent_id)


@dataclass(frozen=True)
class ReferenceSegment:
    """u_r(t) = [ux(t), uy(t), uz(t)] for t up to ``until`` (None: forever)."""

    u: tuple[Expr, Expr, Expr]
    until: float | None = _default("reference.segments[].until")


@dataclass(frozen=True)
class ReferenceSpec:
    """The common reference z_r(k), u_r(k) of eq. (8).

    ``kind == "fixed"``: z_r(k) = ``z`` and u_r(k) = ``z``'s velocity for all k.
    ``kind == "input"``: z_r(0) = ``z``, and u_r(k) = u(k Ts) from the
    piecewise ``segments`` driven through eq. (3), as in eq. (59).
    """

    kind: str
    z: Vec6
    segments: tuple[ReferenceSegment, ...] = _default("reference.segments")

    def input_at(self, t: float) -> np.ndarray:
        if self.kind == "fixed":
            return np.array(self.z[3:6], dtype=float)
        for seg in self.segments:
            if seg.until is None or t <= seg.until:
                return np.array([float(e(t)) for e in seg.u])
        return np.array([float(e(t)) for e in self.segments[-1].u])


@dataclass(frozen=True)
class ObstacleSpec:
    """A vertical cylinder: axis (x(t), y(t)), radius r_s, heights [h_min, h_max]."""

    name: str
    x: Expr
    y: Expr
    radius: float
    h_min: float
    h_max: float

    @property
    def moving(self) -> bool:
        return not (self.x.is_constant and self.y.is_constant)

    def centre(self, t: np.ndarray | float) -> np.ndarray:
        """Axis position (x, y) at time(s) t; shape ``t.shape + (2,)``."""
        t = np.asarray(t, dtype=float)
        return np.stack([np.broadcast_to(self.x(t), t.shape),
                         np.broadcast_to(self.y(t), t.shape)], axis=-1)

    def velocity(self, t: np.ndarray | float) -> np.ndarray:
        """Axis velocity (dx/dt, dy/dt) at time(s) t, exact from the expression."""
        t = np.asarray(t, dtype=float)
        dx, dy = self.x.derivative(), self.y.derivative()
        return np.stack([np.broadcast_to(dx(t), t.shape),
                         np.broadcast_to(dy(t), t.shape)], axis=-1)


@dataclass(frozen=True)
class SimulationSpec:
    """How long to run (``steps`` sampling periods) and how often (the ensemble).

    ``replicas`` is the number of runs of an ensemble verdict
    (:mod:`gfc_verify.ensemble`), ``None`` when the file does not say (the
    command line's default then applies); replica r >= 1 moves every agent's
    initial position by ``perturbation`` metres in a direction drawn from
    ``perturbation_seed`` and r, replica 0 is the unperturbed run.
    """

    steps: int
    replicas: int | None = _default("simulation.replicas")
    perturbation: float = _default("simulation.perturbation")  # m
    perturbation_seed: int = _default("simulation.perturbation_seed")


@dataclass(frozen=True)
class Scenario:
    """A complete, validated scenario."""

    name: str
    description: str
    model: ModelSpec
    controller: ControllerSpec
    agents: tuple[AgentSpec, ...]
    topology: TopologySpec
    reference: ReferenceSpec
    obstacles: tuple[ObstacleSpec, ...]
    simulation: SimulationSpec
    version: int = SCHEMA_VERSION
    #: "--set" overrides applied after loading, as (dotted key, TOML value text)
    overrides: tuple[tuple[str, str], ...] = field(default=())

    @property
    def agent_ids(self) -> tuple[int, ...]:
        return tuple(a.id for a in self.agents)

    def agent(self, agent_id: int) -> AgentSpec:
        for a in self.agents:
            if a.id == agent_id:
                return a
        raise KeyError(agent_id)

    @property
    def leader_ids(self) -> tuple[int, ...]:
        return tuple(a.id for a in self.agents if a.role == "leader")

    @property
    def follower_ids(self) -> tuple[int, ...]:
        return tuple(a.id for a in self.agents if a.role == "follower")

    def leader_of(self, group: int) -> int:
        """Id of the leader of ``group`` (validation guarantees exactly one)."""
        return next(a.id for a in self.agents if a.role == "leader" and a.group == group)

    def followers_of(self, group: int) -> tuple[int, ...]:
        """The set G_m of followers of ``group``."""
        return tuple(a.id for a in self.agents if a.role == "follower" and a.group == group)

    def absolute_offset(self, agent_id: int) -> np.ndarray:
        """Desired position relative to the common reference p_r.

        A leader's is d_ir; a follower's is d_mr + d_irm (its leader's plus its
        own), so d_ij = absolute_offset(i) - absolute_offset(j) for any pair,
        eq. (58).
        """
        a = self.agent(agent_id)
        own = np.array(a.offset, dtype=float)
        if a.role == "leader":
            return own
        return own + np.array(self.agent(self.leader_of(a.group)).offset, dtype=float)
