"""The scenario: frozen dataclasses holding everything a run needs.

A :class:`Scenario` is what :func:`gfc_verify.scenario.load_scenario` returns
after validating a TOML file (``docs`` in ``gfc_verify/scenario/SCHEMA.md``).
The core never validates; it trusts these objects.  Vectors are tuples of
floats so that two scenarios compare equal field by field (export/load round
trip) and the objects stay immutable.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gfc_verify.scenario.expr import Expr

__all__ = [
    "SCHEMA_VERSION",
    "INITIAL_PLAN_RULES",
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
    initial_plan: str = "hold"

    @property
    def P_matrix(self) -> np.ndarray:
        return np.array(self.P, dtype=float)


@dataclass(frozen=True)
class AgentSpec:
    """One UAV: id, role, group, initial state z_i(0), offset d_ir (eq. (8))."""

    id: int
    role: str  # "leader"
    group: int
    z0: Vec6
    offset: Vec3


@dataclass(frozen=True)
class TopologySpec:
    """Undirected communication edges (the matrix epsilon^1 of eq. (44))."""

    communication: tuple[tuple[int, int], ...]

    def neighbours(self, agent_id: int) -> tuple[int, ...]:
        out = {b for a, b in self.communication if a == agent_id}
        out |= {a for a, b in self.communication if b == agent_id}
        return tuple(sorted(out))


@dataclass(frozen=True)
class ReferenceSegment:
    """u_r(t) = [ux(t), uy(t), uz(t)] for t up to ``until`` (None: forever)."""

    u: tuple[Expr, Expr, Expr]
    until: float | None = None


@dataclass(frozen=True)
class ReferenceSpec:
    """The common reference z_r(k), u_r(k) of eq. (8).

    ``kind == "fixed"``: z_r(k) = ``z`` and u_r(k) = ``z``'s velocity for all k.
    ``kind == "input"``: z_r(0) = ``z``, and u_r(k) = u(k Ts) from the
    piecewise ``segments`` driven through eq. (3), as in eq. (59).
    """

    kind: str
    z: Vec6
    segments: tuple[ReferenceSegment, ...] = ()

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
    """How long to run: ``steps`` sampling periods."""

    steps: int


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
