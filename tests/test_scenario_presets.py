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


def test_paper_presets_are_listed():
    assert list_presets() == ("paper-4.1", "paper-4.1-followers", PAPER, "paper-4.2-group",
                              "paper-4.2-member")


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
        load_preset("paper-4.1-leeder")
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
    assert "available presets: paper-4.1, paper-4.1-followers, " + PAPER in str(info.value)
    assert info.value.field is None


# --- paper-4.1: Section 4.1 as the paper ran it -----------------------------------------

# eps^2 of Section 4.1 (the matrix after eq. (44)), row by row: row 4 is all
# ones, rows 1-3 join 1-4, rows 5-7 join 4-7
EPS2 = {1: (2, 3, 4), 2: (1, 3, 4), 3: (1, 2, 4), 4: (1, 2, 3, 5, 6, 7),
        5: (4, 6, 7), 6: (4, 5, 7), 7: (4, 5, 6)}


def test_paper_4_1_is_one_member_level_group_led_by_uav_4():
    s = load_preset("paper-4.1")
    assert s.leader_ids == (4,) and s.follower_ids == (1, 2, 3, 5, 6, 7)
    assert {a.group for a in s.agents} == {4}
    assert s.leader_of(4) == 4 and s.followers_of(4) == (1, 2, 3, 5, 6, 7)
    for agent, z0, offset in zip(s.agents, Z0, OFFSETS, strict=True):
        assert agent.z0 == z0
        # d_4r = 0, so d_irm = d_ir and the absolute offsets are eq. (49)'s
        assert agent.offset == offset
        np.testing.assert_array_equal(s.absolute_offset(agent.id), offset)
    c = s.controller
    assert (c.strategy, c.beta, c.gamma, c.N_f, c.follower_horizon, c.drop) == (
        "member", 1.0, 0.9, None, 5, ())


def test_paper_4_1_neighbours_are_eps2_and_communication_eps1():
    top = load_preset("paper-4.1").topology
    assert {i: top.formation_neighbours(i) for i in range(1, 8)} == EPS2
    assert top.communication == tuple((i, j) for i in range(1, 8) for j in range(i + 1, 8))


def test_paper_4_1_shares_everything_else_with_the_leader_preset():
    s, leader = load_preset("paper-4.1"), load_preset(PAPER)
    assert (s.model, s.controller, s.reference, s.obstacles, s.simulation) == (
        leader.model, leader.controller, leader.reference, leader.obstacles, leader.simulation)
    assert [a.z0 for a in s.agents] == [a.z0 for a in leader.agents]
    assert [a.offset for a in s.agents] == [a.offset for a in leader.agents]
    assert s.topology.communication == leader.topology.communication


# --- paper-4.2-member / paper-4.2-group: Section 4.2 ------------------------------------

PAPER_42 = ("paper-4.2-member", "paper-4.2-group")

# Section 4.2: z_i(0) (the 11x6 matrix) and offsets: d_1r, d_2r, d_3r, then
# d_41, d_51, d_61, d_72, d_82, d_93, d_10,3, d_11,3
Z0_42 = [(0, 10), (0, 0), (0, -10), (0, 12), (-2, 10), (0, 8), (0, 2), (0, -2), (0, -8),
         (-2, -10), (0, -12)]
OFFSETS_42 = [(-5, 8.6, 0), (10, 0, 0), (-5, -8.6, 0), (0, 2, 0), (-2, 0, 0), (0, -2, 0),
              (0, 2, 0), (0, -2, 0), (0, 2, 0), (-2, 0, 0), (0, -2, 0)]
GROUPS_42 = {1: (4, 5, 6), 2: (7, 8), 3: (9, 10, 11)}

# eps^4 of eq. (50), row by row
EPS4 = {1: (2, 3, 4, 5, 6), 2: (1, 3, 7, 8), 3: (1, 2, 9, 10, 11), 4: (1, 5, 6), 5: (1, 4, 6),
        6: (1, 4, 5), 7: (2, 8), 8: (2, 7), 9: (3, 10, 11), 10: (3, 9, 11), 11: (3, 9, 10)}


@pytest.mark.parametrize("name", PAPER_42)
def test_paper_4_2_groups_states_and_offsets(name):
    s = load_preset(name)
    assert s.agent_ids == tuple(range(1, 12))
    assert s.leader_ids == (1, 2, 3) and s.follower_ids == tuple(range(4, 12))
    for m, members in GROUPS_42.items():
        assert s.leader_of(m) == m and s.followers_of(m) == members
    for agent, xy, offset in zip(s.agents, Z0_42, OFFSETS_42, strict=True):
        assert agent.z0 == (*xy, 0, 0, 0, 0) and agent.offset == offset
    # the paper's data are consistent: every follower starts exactly at its
    # leader's position plus d_irm
    for i in s.follower_ids:
        leader = s.agent(s.leader_of(s.agent(i).group))
        assert np.allclose(np.add(leader.z0[:3], s.agent(i).offset), s.agent(i).z0[:3])


@pytest.mark.parametrize("name", PAPER_42)
def test_paper_4_2_relative_offsets_follow_eq_58(name):
    s = load_preset(name)
    d = {i: s.absolute_offset(i) for i in s.agent_ids}
    # leaders: d_ij = d_ir - d_jr; followers of one group: d_ij = d_irm - d_jrm
    np.testing.assert_allclose(d[1] - d[2], [-15, 8.6, 0])
    np.testing.assert_allclose(d[4] - d[6], [0, 4, 0])
    np.testing.assert_allclose(d[9] - d[10], [2, 2, 0])
    np.testing.assert_allclose(d[7], [10, 2, 0])


@pytest.mark.parametrize("name", PAPER_42)
def test_paper_4_2_topologies_are_eps3_and_eps4(name):
    top = load_preset(name).topology
    assert len(top.communication) == 55  # eps^3: complete on 11 nodes
    assert {i: top.formation_neighbours(i) for i in range(1, 12)} == EPS4


@pytest.mark.parametrize("name", PAPER_42)
def test_paper_4_2_parameters(name):
    s = load_preset(name)
    m, c = s.model, s.controller
    assert (m.tau_v, m.Ts, m.v_max, m.u_max) == (3.0, 0.2, (15.0,) * 3, (15.0,) * 3)
    assert (c.N, c.N_f, c.follower_horizon, c.alpha, c.beta, c.rho, c.gamma, c.R) == (
        5, 3, 3, 1.0, 1.0, 0.1, 0.9, 0.5)
    assert np.array_equal(c.P_matrix, np.diag([120.0, 120, 120, 20, 20, 20]))
    assert (c.vo_steps, c.initial_plan, c.collision_set, c.drop) == (10, "hold", "paper", ())
    assert s.simulation.steps == 150  # 30 s, see the preset's comment
    assert c.strategy == name.removeprefix("paper-4.2-")


@pytest.mark.parametrize("name", PAPER_42)
def test_paper_4_2_reference_is_eq_59(name):
    ref = load_preset(name).reference
    assert ref.kind == "input" and ref.z == (50.0, 0, 3, 0, 0, 0)
    assert [seg.until for seg in ref.segments] == [4.0, None]
    for t in (0.0, 2.0, 4.0):
        assert ref.input_at(t).tolist() == [3.0, 0.0, 0.0]
    for t in (4.2, 7.5, 29.0):
        np.testing.assert_allclose(ref.input_at(t), [3.0, 2 * np.sin(t), 0.0])


@pytest.mark.parametrize("name", PAPER_42)
def test_paper_4_2_obstacles(name):
    obstacles = load_preset(name).obstacles
    assert [o.name for o in obstacles] == ["o1", "o2", "o3"]
    assert all((o.radius, o.h_min, o.h_max) == (2.0, 0.0, 3.5) for o in obstacles)  # 4R
    assert [o.moving for o in obstacles] == [False, False, True]
    t = np.linspace(0.0, 30.0, 7)
    np.testing.assert_allclose(obstacles[0].centre(t), np.broadcast_to([30, 10], (7, 2)))
    np.testing.assert_allclose(obstacles[1].centre(t), np.broadcast_to([30, 0], (7, 2)))
    np.testing.assert_allclose(
        obstacles[2].centre(t), np.stack([30 - 3 * np.sin(0.5 * t), -8 + 3 * np.cos(0.5 * t)], -1))
    # it circles (30, -8) at radius 3
    np.testing.assert_allclose(np.linalg.norm(obstacles[2].centre(t) - [30, -8], axis=-1), 3.0)


def test_paper_4_2_presets_differ_only_in_strategy_and_naming():
    member, group = (load_preset(n) for n in PAPER_42)
    assert dataclasses.replace(
        member, name=group.name, description=group.description,
        controller=dataclasses.replace(member.controller, strategy="group"),
    ) == group


def test_paper_4_2_strategy_by_override():
    for value in ('"group"', "group"):
        s = load_preset("paper-4.2-member", [f"controller.strategy={value}"])
        assert s.controller.strategy == "group"
        assert s.overrides == (("controller.strategy", value),)
        assert dataclasses.replace(s, name="paper-4.2-group", overrides=(),
                                   description=load_preset("paper-4.2-group").description
                                   ) == load_preset("paper-4.2-group")
    s = load_preset("paper-4.2-group", ['controller.drop=["(30)"]', "controller.N_f=5"])
    assert s.controller.drop == ("(30)",) and s.controller.follower_horizon == 5
    assert loads_scenario(export_toml(s)) == dataclasses.replace(s, overrides=())


@pytest.mark.parametrize(
    ("name", "citations"),
    [
        ("paper-4.1", ("Section 4.1", "eq. (49)", "eq. (44)", "eq. (28)", "(30)", "eps^2",
                       "6R = 3 m")),
        ("paper-4.2-member", ("Section 4.2", "eq. (59)", "eq. (50)", "eq. (28)", "(30)",
                              "eq. (58)", "4R = 2 m", "N_f = 3", "duration")),
        ("paper-4.2-group", ("Section 4.2", "eq. (59)", "eq. (50)", "eq. (42)", "4R = 2 m",
                             "N_f = 3", "duration")),
    ],
)
def test_follower_preset_texts_cite_the_paper(name, citations):
    text = preset_text(name)
    for citation in citations:
        assert citation in text, citation
