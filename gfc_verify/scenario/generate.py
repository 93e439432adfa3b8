"""Grouped swarms of any size: Section 4.2's structure scaled up, valid by construction.

:func:`grouped_swarm` lays out ``ceil(n / group_size)`` groups, each a
leader with up to ``group_size - 1`` followers, like ``paper-4.2-member``
(leaders in the middle of their group, followers on a diamond of radius
``slot`` around them), on a lattice of ``columns`` groups across the flight
direction (y) and as many rows along it (x) as needed, ``pitch`` apart:

* formation neighbours (eq. (28), epsilon^4): within each group, every pair
  (leader included, as "groups" expands); between groups, leaders that are
  lattice neighbours (left/right/front/back), so a follower's adjacent
  groups N_m of eq. (29) are at most four;
* communication (epsilon^3): every formation edge, every pair of leaders
  (Problem 2's leaders avoid one another), and every pair of followers in
  the same or adjacent groups (whom eq. (29) makes them avoid);
* the reference flies straight along x at ``speed`` (eq. (59)'s first
  segment), the swarm starting ``behind`` metres back at rest on its slots;
* obstacles of radius ``obstacle_radius`` sit in the lanes between lattice
  columns (two per lane by default), ``obstacle_gap`` apart along x, ahead
  of the start.

Valid by construction (:func:`check_layout` asserts it): every two slots
(hence every two starts, which are the slots shifted by one vector) are at
least ``min(slot * sqrt(2), pitch - 2 slot) > 2R`` apart, and every slot
keeps at least ``pitch/2 - slot - (R + r_s)`` > 0 horizontally from every
obstacle axis, at the start and along the straight reference.
"""

from __future__ import annotations

import math

import numpy as np

from gfc_verify.scenario.export import export_toml
from gfc_verify.scenario.expr import Expr
from gfc_verify.scenario.load import loads_scenario
from gfc_verify.scenario.schema import (
    AgentSpec,
    ControllerSpec,
    ModelSpec,
    ObstacleSpec,
    ReferenceSegment,
    ReferenceSpec,
    Scenario,
    SimulationSpec,
    TopologySpec,
)

__all__ = ["SWARM_SIZES", "grouped_swarm", "swarm_toml", "check_layout"]

#: Sizes shipped as presets ``swarm-<n>`` (``scenario/presets/swarm-*.toml``).
SWARM_SIZES = (20, 50, 100)

# Follower slots around the leader as in paper-4.2 (G1: +y, -x, -y): none ahead of it, since
# leaders do not avoid followers (Problem 2) and would run over a slot in front.
_DIAMOND = ((0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))


def _lattice(n_groups: int, columns: int, pitch: float) -> list[tuple[int, int, np.ndarray]]:
    """(row, column, leader offset d_mr) per group, centred across y."""
    out = []
    for m in range(n_groups):
        row, col = divmod(m, columns)
        y = (col - (columns - 1) / 2) * pitch
        out.append((row, col, np.array([-row * pitch, y, 0.0])))
    return out


def grouped_swarm(
    n_uavs: int,
    group_size: int = 4,
    columns: int = 5,
    pitch: float = 8.0,
    slot: float = 2.0,
    steps: int = 100,
    strategy: str = "member",
    prune: str = "implied",
    obstacles: int | None = None,
    obstacle_radius: float = 1.0,
    obstacle_gap: float = 20.0,
    behind: float = 10.0,
    speed: float = 3.0,
    moving: bool = False,
) -> Scenario:
    """A validated grouped swarm of ``n_uavs`` UAVs (see the module docstring).

    Parameters
    ----------
    n_uavs : int
        Number of UAVs, >= 1 (the last group may be smaller).
    group_size : int
        UAVs per group, leader included, 1..4.
    columns : int
        Groups across the flight direction.
    pitch, slot : float
        Lattice spacing of the groups and radius of the follower diamond, m.
    steps : int
    strategy : {"member", "group"}
    prune : {"off", "implied"}
        ``controller.prune`` (``proofs/pruning.md``).
    obstacles : int, optional
        Number of obstacles (default: two per lane between columns, at most 50).
    obstacle_radius, obstacle_gap : float
        Threat radius r_s and spacing along x of the obstacles, m.
    behind, speed : float
        Start distance behind the slots (m) and reference speed (m/s).
    moving : bool
        Start the reference and every UAV at ``speed`` along x (default: at rest).

    Returns
    -------
    Scenario
        Loaded back through the validating loader, name ``swarm-<n_uavs>``.
    """
    if n_uavs < 1 or not 1 <= group_size <= 1 + len(_DIAMOND):
        raise ValueError(f"need n_uavs >= 1 and 1 <= group_size <= {1 + len(_DIAMOND)}")
    R = 0.5
    n_groups = math.ceil(n_uavs / group_size)
    columns = max(1, min(columns, n_groups))
    lattice = _lattice(n_groups, columns, pitch)
    z_r0 = np.array([behind, 0.0, 3.0])
    v0 = (float(speed) if moving else 0.0, 0.0, 0.0)
    agents: list[AgentSpec] = []
    formation: set[tuple[int, int]] = set()
    members: dict[int, list[int]] = {}
    next_id = n_groups + 1
    for m, (_, _, d_mr) in enumerate(lattice, start=1):
        start = d_mr  # the reference starts `behind` ahead of the origin
        agents.append(AgentSpec(m, "leader", m, tuple(start.tolist()) + v0,
                                tuple(d_mr.tolist())))
        members[m] = [m]
    remaining = n_uavs - n_groups
    for m in range(1, n_groups + 1):
        d_mr = lattice[m - 1][2]
        for dx, dy in _DIAMOND[: min(group_size - 1, remaining)]:
            offset = np.array([dx * slot, dy * slot, 0.0])
            agents.append(AgentSpec(next_id, "follower", m,
                                    tuple((d_mr + offset).tolist()) + v0,
                                    tuple(offset.tolist())))
            members[m].append(next_id)
            next_id += 1
            remaining -= 1
    for ids in members.values():
        formation |= {(a, b) for a in ids for b in ids if a < b}
    adjacent: dict[int, set[int]] = {m: set() for m in members}
    for m, (row, col, _) in enumerate(lattice, start=1):
        for n, (row2, col2, _) in enumerate(lattice, start=1):
            if m < n and abs(row - row2) + abs(col - col2) == 1:
                formation.add((m, n))
                adjacent[m].add(n)
                adjacent[n].add(m)
    communication = set(formation)
    leaders = list(members)
    communication |= {(a, b) for a in leaders for b in leaders if a < b}
    for m, ids in members.items():
        near = [f for n in {m} | adjacent[m] for f in members[n][1:]]
        communication |= {(min(a, b), max(a, b)) for a in ids[1:] for b in near if a != b}
    lanes = [(c - (columns - 1) / 2 + 0.5) * pitch for c in range(columns - 1)] or [pitch / 2]
    n_obs = min(50, 2 * len(lanes) if obstacles is None else obstacles)
    obs = []
    for s in range(n_obs):
        lane, rank = s % len(lanes), s // len(lanes)
        x = z_r0[0] + 2 * pitch + obstacle_gap * (rank + 1)
        obs.append(ObstacleSpec(f"o{s + 1}", Expr(repr(float(x))), Expr(repr(float(lanes[lane]))),
                                obstacle_radius, 0.0, 3.5))
    scenario = Scenario(
        name=f"swarm-{n_uavs}",
        description=(f"Generated grouped swarm (gfc_verify.scenario.generate): {n_uavs} UAVs in "
                     f"{n_groups} groups of up to {group_size} (Section 4.2's structure on a "
                     f"{columns}-column lattice, pitch {pitch:g} m), {n_obs} obstacles in the "
                     f"lanes, straight reference at {speed:g} m/s, {strategy}-level followers, "
                     f"prune = {prune}, solve_method = condensed-qoco (the fast path)."),
        model=ModelSpec(3.0, 0.2, (15.0,) * 3, (15.0,) * 3),
        controller=ControllerSpec(
            N=5, alpha=1.0, rho=0.1,
            P=tuple(tuple(float(v) for v in row)
                    for row in np.diag([120.0] * 3 + [20.0] * 3)),
            R=R, vo_steps=10, beta=1.0, gamma=0.9, N_f=3, strategy=strategy, prune=prune,
            solve_method="condensed-qoco",  # large swarms: speed over the reference iterates
        ),
        agents=tuple(agents),
        topology=TopologySpec(tuple(sorted(communication)), tuple(sorted(formation))),
        reference=ReferenceSpec("input", tuple(z_r0.tolist()) + v0,
                                (ReferenceSegment((Expr(repr(float(speed))), Expr("0"),
                                                   Expr("0"))),)),
        obstacles=tuple(obs),
        simulation=SimulationSpec(steps),
    )
    check_layout(scenario)
    return loads_scenario(export_toml(scenario), source_name=f"<swarm-{n_uavs}>")


def check_layout(scenario: Scenario) -> None:
    """Raise ``ValueError`` unless slots and starts are 2R apart and clear of every obstacle.

    Checked: pairwise distance of the starts and of the desired slots
    (absolute offsets) >= 2R, and horizontal distance from every start and
    every slot's straight-line path (the slot moving along x) to every
    obstacle axis >= R + r_s.
    """
    R = scenario.controller.R
    ids = scenario.agent_ids
    start = np.array([scenario.agent(i).z0[0:3] for i in ids])
    slots = np.array([scenario.absolute_offset(i) for i in ids])
    for what, p in (("starts", start), ("slots", slots)):
        d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(len(ids)) * 1e9
        if d.min() < 2 * R:
            a, b = np.unravel_index(d.argmin(), d.shape)
            raise ValueError(f"{what} of UAVs {ids[a]} and {ids[b]} are {d.min():.3g} m apart")
    for o in scenario.obstacles:
        centre = o.centre(0.0)
        # every start and slot moves along x: only the lateral (y) distance is left
        lateral = np.abs(np.concatenate([start[:, 1], slots[:, 1]]) - centre[1])
        if lateral.min() < R + o.radius:
            raise ValueError(f"obstacle {o.name} is within R + r_s of a UAV's lane")


def swarm_toml(n_uavs: int, **kwargs) -> str:
    """The scenario file of :func:`grouped_swarm` (what ``scenarios generate`` prints)."""
    header = ("# Generated by `gfc-verify scenarios generate --uavs "
              f"{n_uavs}` (gfc_verify/scenario/generate.py): do not edit by hand.\n")
    return header + export_toml(grouped_swarm(n_uavs, **kwargs))
