"""Scenarios: the validated, immutable description of one run.

Users write TOML files (layout in ``SCHEMA.md`` beside this module) or pick a
built-in preset; :func:`resolve_scenario` accepts either, applies ``--set``
overrides and returns a :class:`Scenario`.  All validation happens here, so
the numerical core can trust what it receives.
"""

from gfc_verify.scenario.export import export_toml
from gfc_verify.scenario.expr import Expr, ExprError
from gfc_verify.scenario.load import (
    ScenarioError,
    apply_overrides,
    load_scenario,
    loads_scenario,
    time_grid,
)
from gfc_verify.scenario.presets import list_presets, load_preset, preset_text, resolve_scenario
from gfc_verify.scenario.schema import (
    COLLISION_SETS,
    DROPPABLE_FAMILIES,
    FALLBACKS,
    INITIAL_PLAN_RULES,
    ROLES,
    SCHEMA_VERSION,
    STRATEGIES,
    TERMINAL_ETA_RULES,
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

__all__ = [
    "SCHEMA_VERSION",
    "INITIAL_PLAN_RULES",
    "ROLES",
    "STRATEGIES",
    "COLLISION_SETS",
    "FALLBACKS",
    "TERMINAL_ETA_RULES",
    "DROPPABLE_FAMILIES",
    "AgentSpec",
    "ControllerSpec",
    "ModelSpec",
    "ObstacleSpec",
    "ReferenceSegment",
    "ReferenceSpec",
    "Scenario",
    "SimulationSpec",
    "TopologySpec",
    "Expr",
    "ExprError",
    "ScenarioError",
    "apply_overrides",
    "export_toml",
    "list_presets",
    "load_preset",
    "load_scenario",
    "loads_scenario",
    "preset_text",
    "resolve_scenario",
    "time_grid",
]
