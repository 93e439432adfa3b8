"""Tests of the built-in presets and of scenario resolution."""

import dataclasses
import math

import numpy as np
import pytest

from gfc_verify.scenario import (
    Expr,
    ScenarioError,
    export_toml,
    list_presets,
    load_preset,
    loads_scenario,
    preset_text,
    resolve_scenario,
)

PAPER = "paper-4.1-leader"

# Eq. (49) of the paper: initial states and offsets d_ir of the seven UAVs.
Z0 = [
    (6, 6, 0, 0, 0, 0),
    (8, 4, 0, 0, 0, 0),
    (6, 2, 0, 0, 0, 0),
    (10, 0, 0, 0, 0, 0),
    (6, -2, 0, 0, 0, 0),
    (8, -4, 0, 0, 0, 0),
    (6, -6, 0, 0, 0, 0),
]
OFFSETS = [(-20, 30, 0), (-10, 20, 0), (-20, 10, 0), (0, 0, 0), (-20, -10, 0), (-10, -20, 0),
           (-20, -30, 0)]


def test_paper_preset_is_listed():
    assert PAPER in list_presets()
    assert list_presets() == tuple(sorted(list_presets()))


@pytest.mark.parametrize("name", list_presets())
def test_every_preset_loads_exports_and_reloads_identically(name):
    s = load_preset(name)
    assert s.name == name
    assert loads_scenario(export_toml(s)) == s


def test_paper_preset_matches_section_4_1():
    s = load_preset(PAPER)
    m, c = s.model, s.controller
    assert (m.tau_v, m.Ts, m.v_max, m.u_max) == (3.0, 0.2, (15.0,) * 3, (15.0,) * 3)
    assert (c.N, c.alpha, c.rho, c.R, c.vo_steps, c.initial_plan) == (
        5, 1.0, 0.1, 0.5, 10, "hold")
    assert np.array_equal(c.P_matrix, np.diag([100.0, 100, 100, 20, 20, 20]))
    assert s.simulation.steps == 100
    assert s.agent_ids == (1, 2, 3, 4, 5, 6, 7)
    for agent, z0, offset in zip(s.agents, Z0, OFFSETS, strict=True):
        assert agent.role == "leader" and agent.group == agent.id
        assert agent.z0 == z0 and agent.offset == offset
    # eps^1 of eq. (44): complete graph on 7 nodes
    assert len(s.topology.communication) == 21
    assert all(s.topology.neighbours(i) == tuple(j for j in range(1, 8) if j != i)
               for i in range(1, 8))
    assert s.reference.kind == "fixed" and s.reference.z == (100.0, 0, 3, 0, 0, 0)
    assert "group = id" in s.description


def test_paper_preset_obstacles():
    s = load_preset(PAPER)
    expected = {
        "o1": ("30", "20"),
        "o2": ("30", "0"),
        "o3": ("30 + t", "-15 - t - sin(0.5*t)"),
        "o4": ("45 + t", "10 + 3*t"),
        "o5": ("45", "-10"),
    }
    assert [o.name for o in s.obstacles] == list(expected)
    for o in s.obstacles:
        assert (o.x, o.y) == tuple(Expr.parse(e) for e in expected[o.name])
        assert (o.radius, o.h_min, o.h_max) == (3.0, 0.0, 3.5)  # r_s = 6R
    moving = [o.name for o in s.obstacles if o.moving]
    assert moving == ["o3", "o4"]
    o3 = s.obstacles[2]
    t = np.array([0.0, 1.0, 2.5])
    np.testing.assert_allclose(o3.centre(t), np.stack([30 + t, -15 - t - np.sin(0.5 * t)], -1))
    np.testing.assert_allclose(
        o3.velocity(t), np.stack([np.ones(3), -1 - 0.5 * np.cos(0.5 * t)], -1))


def test_paper_preset_text_cites_the_paper():
    text = preset_text(PAPER)
    for citation in ("eq. (49)", "eq. (44)", "Section 4.1", "6R = 3 m"):
        assert citation in text


def test_paper_initial_minimum_distance_is_2_sqrt_2():
    # Section 4.1: "The minimum distance between UAVs was 2*sqrt(2) m at the
    # starting point"
    s = load_preset(PAPER)
    pos = [a.z0[:3] for a in s.agents]
    d = min(math.dist(p, q) for i, p in enumerate(pos) for q in pos[i + 1:])
    assert d == pytest.approx(2 * math.sqrt(2))


def test_overrides_on_a_preset_round_trip_through_export():
    s = load_preset(PAPER, ["controller.vo_steps=25", "obstacles[0].x=30 + t",
                            "agents[2].z0=[6, 1, 0, 0, 0, 0]"])
    assert s.controller.vo_steps == 25 and s.obstacles[0].moving
    assert s.overrides[0] == ("controller.vo_steps", "25")
    exported = export_toml(s)
    assert "--set controller.vo_steps=25" in exported
    again = loads_scenario(exported)
    assert again.overrides == ()
    assert again == dataclasses.replace(s, overrides=())


def test_unknown_preset_lists_available_names():
    with pytest.raises(ScenarioError) as info:
        load_preset("paper-4.1")
    message = str(info.value)
    assert PAPER in message and "did you mean" in message and "\n" not in message
    with pytest.raises(ScenarioError, match=PAPER):
        preset_text("nope")


def test_resolve_scenario_prefers_presets_then_paths(tmp_path):
    assert resolve_scenario(PAPER) == load_preset(PAPER)
    path = tmp_path / "mine.toml"
    path.write_text(preset_text(PAPER).replace('name = "paper-4.1-leader"', 'name = "mine"'))
    assert resolve_scenario(path).name == "mine"
    assert resolve_scenario(str(path), ["simulation.steps=5"]).simulation.steps == 5
    with pytest.raises(ScenarioError) as info:
        resolve_scenario(tmp_path / "missing.toml")
    assert "available presets: " + PAPER in str(info.value)
    assert info.value.field is None
