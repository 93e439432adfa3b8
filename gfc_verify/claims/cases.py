"""Crafted cases a claim declares beside its spec: one its checker must find holding, one violated.

Every checker must be able to fail.  A :class:`~gfc_verify.claims.spec.ClaimSpec`
proves it with two :class:`Case` s (its ``holds`` and ``violated``), which
``tests/test_claims_registry.py`` runs for every registered spec: a short
run of a fixture scenario of ``tests/data`` (10 steps), each violated case the
same run with one recorded quantity corrupted the way a wrong law would.
This module holds the case type and the corruptions several claims share; a
corruption only one claim uses lives beside that claim's spec.

A corruption is ``craft(trace, scenario) -> trace``: it returns a new trace
(``dataclasses.replace``), never edits the recorded one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from gfc_verify.scenario.schema import Scenario
    from gfc_verify.trace import Trace

__all__ = [
    "Case",
    "Craft",
    "collide",
    "compat",
    "cost_rise",
    "into_obstacle",
    "leader_plan",
    "neighbour_plan",
    "plans",
    "small_group",
    "unchanged",
]

#: A crafting of a recorded run: (trace, scenario) -> the trace the checker sees.
Craft = Callable[["Trace", "Scenario"], "Trace"]


def unchanged(trace: Trace, scenario: Scenario) -> Trace:
    """The run as recorded."""
    return trace


@dataclass(frozen=True, kw_only=True)
class Case:
    """A crafted case: fixture ``tests/data/<fixture>.toml``, run, crafted, checked in ``scope``.

    Attributes
    ----------
    fixture : str   the scenario file's stem under ``tests/data`` (``deadlock_leaders`` runs
                    its own 40 steps)
    scope : str     the scope the claim is checked in (``"leaders"``, ``"group 1"``, ...)
    craft : Craft   the corruption (or, for a holds case, the idealisation) of the run
    """

    fixture: str
    scope: str
    craft: Craft = unchanged


def small_group(craft: Craft = unchanged, scope: str = "group 1") -> Case:
    """A case of ``tests/data/small_group.toml`` (one leader, two member-level followers, one
    obstacle), checked in ``scope``."""
    return Case(fixture="small_group", scope=scope, craft=craft)


def plans(trace: Trace, agent: int, rows: slice, delta: float) -> Trace:
    """Agent ``agent``'s planned positions over ``rows`` moved by ``delta`` m, every step."""
    z = trace.z_plan.copy()
    z[:, trace.index(agent), rows, 0:3] += delta
    return dataclasses.replace(trace, z_plan=z)


def cost_rise(trace: Trace, scenario: Scenario) -> Trace:
    """J jumps by 1e6 between k = 4 and 5, with every solve as recorded."""
    cost = trace.cost.copy()
    cost[5:] += 1e6
    return dataclasses.replace(trace, cost=cost)


def compat(**scale: float) -> Craft:
    """The recorded compatibility quantities (``nu``, ``nu_ray``, ...) scaled by ``scale``."""
    def craft(trace: Trace, scenario: Scenario) -> Trace:
        return dataclasses.replace(trace, compat={
            **trace.compat, **{k: trace.compat[k] * f for k, f in scale.items()}})
    return craft


def collide(trace: Trace, scenario: Scenario) -> Trace:
    """Agent 3 flies agent 2's recorded path (states and commands)."""
    z = trace.z.copy()
    z[:, trace.index(3)] = z[:, trace.index(2)]
    u = trace.u.copy()
    u[:, trace.index(3)] = u[:, trace.index(2)]
    return dataclasses.replace(trace, z=z, u=u)


def into_obstacle(trace: Trace, scenario: Scenario) -> Trace:
    """Agent 2 sits on the first obstacle's axis, halfway up."""
    z = trace.z.copy()
    o = scenario.obstacles[0]
    z[:, trace.index(2), 0:2] = trace.obstacle_centres[:, 0]
    z[:, trace.index(2), 2] = 0.5 * (o.h_min + o.h_max)
    return dataclasses.replace(trace, z=z)


def leader_plan(rows: slice) -> Craft:
    """The leader's (agent 1's) plan of step 5 alone moved by 50 m over ``rows`` (its exchange
    unchanged)."""
    def craft(trace: Trace, scenario: Scenario) -> Trace:
        z = trace.z_plan.copy()
        z[5, trace.index(1), rows, 0:3] += 50.0
        return dataclasses.replace(trace, z_plan=z)
    return craft


def neighbour_plan(trace: Trace, scenario: Scenario) -> Trace:
    """Agent 3's planned positions after the first row moved by 50 m, every step."""
    N = int(trace.horizon[trace.index(3)])
    return plans(trace, 3, slice(1, N), 50.0)

