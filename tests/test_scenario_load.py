"""Tests of scenario loading, validation, overrides and export."""

import dataclasses
import pickle
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from gfc_verify.scenario import (
    SCHEMA_VERSION,
    Expr,
    Scenario,
    ScenarioError,
    apply_overrides,
    export_toml,
    load_scenario,
    loads_scenario,
    time_grid,
)

BASE = """\
version = 1
name = "base"
description = "two UAVs and one moving obstacle"

[model]
tau_v = 3
Ts = 0.2
v_max = [15, 15, 15]
u_max = [15, 15, 15]

[controller]
N = 5
alpha = 1
rho = 0.1
P = [100, 100, 100, 20, 20, 20]
R = 0.5
vo_steps = 10

[simulation]
steps = 20

[topology]
communication = "complete"

[reference]
kind = "fixed"
z = [100, 0, 3, 0, 0, 0]

[[agents]]
id = 1
role = "leader"
z0 = [0, 2, 0, 0, 0, 0]
offset = [0, 2, 0]

[[agents]]
id = 2
role = "leader"
group = 7
z0 = [0, -2, 0, 1, 0, 0]
offset = [0, -2, 0]

[[obstacles]]
name = "o1"
x = "30 + t"
y = -15
radius = 3.0
h_min = 0.0
h_max = 3.5
"""

INPUT_REFERENCE = """\
[reference]
kind = "input"
z = [0, 0, 3, 3, 0, 0]

[[reference.segments]]
until = 4.0
u = [3, 0, 0]

[[reference.segments]]
u = ["3", "2*sin(t)", "0"]
"""


# BASE plus two followers of group 1 (leader 1); leader 2 heads group 7 alone.
FOLLOWERS = BASE.replace(
    "[[obstacles]]",
    """[[agents]]
id = 3
role = "follower"
group = 1
z0 = [-2, 3, 0, 0, 0, 0]
offset = [-2, 1, 0]

[[agents]]
id = 4
role = "follower"
group = 1
z0 = [-2, 1, 0, 0, 0, 0]
offset = [-2, -1, 0]

[[obstacles]]""",
    1,
)

# every key the follower layer added, each set away from its default
ALL_NEW_KEYS = """vo_steps = 10
beta = 2.5
gamma = 0.5
N_f = 3
strategy = "group"
collision_set = "communication"
drop = ["(30)", "(15.b)"]"""


def edit(old, new, text=BASE):
    assert old in text, old
    return text.replace(old, new, 1)


def error_of(text, overrides=()):
    with pytest.raises(ScenarioError) as info:
        loads_scenario(text, "case.toml", overrides)
    err = info.value
    message = str(err)
    assert "\n" not in message, message  # one paragraph for the CLI
    assert message.startswith("scenario file 'case.toml'")
    assert message.endswith((".", "?"))
    return err


# --- the happy path -----------------------------------------------------------------


def test_base_loads_with_defaults_and_expansions():
    s = loads_scenario(BASE)
    assert isinstance(s, Scenario)
    assert s.version == SCHEMA_VERSION
    assert s.model.tau_v == 3.0 and isinstance(s.model.tau_v, float)
    assert s.model.v_max == (15.0, 15.0, 15.0)
    assert s.controller.initial_plan == "hold"
    assert s.controller.P_matrix.tolist() == np.diag([100, 100, 100, 20, 20, 20.0]).tolist()
    assert s.topology.communication == ((1, 2),)
    assert s.agent(1).group == 1 and s.agent(2).group == 7
    assert s.agents[1].z0 == (0.0, -2.0, 0.0, 1.0, 0.0, 0.0)
    assert s.obstacles[0].x == Expr.parse("30 + t")
    assert s.obstacles[0].y == Expr.parse(-15)
    assert s.obstacles[0].moving
    assert s.overrides == ()


def test_group_defaults_to_id_and_optional_tables():
    text = edit("group = 7\n", "")
    text = text[: text.index("[[obstacles]]")]
    s = loads_scenario(text)
    assert s.agent(2).group == 2
    assert s.obstacles == ()
    assert s.description == "two UAVs and one moving obstacle"
    s = loads_scenario(edit('description = "two UAVs and one moving obstacle"\n', "", text))
    assert s.description == ""


def test_full_matrix_p_and_edge_list():
    rows = np.diag([2.0] * 6)
    rows[0, 1] = rows[1, 0] = 0.5
    matrix = "[" + ", ".join(str(r.tolist()) for r in rows) + "]"
    text = edit("P = [100, 100, 100, 20, 20, 20]", f"P = {matrix}")
    text = edit('communication = "complete"', "communication = [[2, 1], [1, 2]]", text)
    s = loads_scenario(text)
    assert np.array_equal(s.controller.P_matrix, rows)
    assert s.topology.communication == ((1, 2),)
    assert s.topology.neighbours(1) == (2,)


def test_input_reference():
    text = BASE[: BASE.index("[reference]")] + INPUT_REFERENCE + BASE[BASE.index("[[agents]]"):]
    s = loads_scenario(text)
    ref = s.reference
    assert ref.kind == "input"
    assert ref.segments[0].until == 4.0 and ref.segments[1].until is None
    assert ref.input_at(1.0).tolist() == [3.0, 0.0, 0.0]
    np.testing.assert_allclose(ref.input_at(5.0), [3.0, 2 * np.sin(5.0), 0.0])


def test_load_scenario_reads_files(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(BASE, encoding="utf-8")
    assert load_scenario(path) == loads_scenario(BASE)
    assert load_scenario(str(path), ["simulation.steps=3"]).simulation.steps == 3


def test_schema_md_example_loads():
    doc = Path(__file__).parents[1] / "gfc_verify" / "scenario" / "SCHEMA.md"
    example = re.search(r"## Example\s+```toml\n(.*?)```", doc.read_text(), re.S).group(1)
    s = loads_scenario(example, "SCHEMA.md")
    assert s.reference.kind == "input" and len(s.agents) == 2


def test_schema_md_follower_example_loads():
    doc = Path(__file__).parents[1] / "gfc_verify" / "scenario" / "SCHEMA.md"
    example = re.search(r"## Follower example.*?```toml\n(.*?)```", doc.read_text(), re.S)
    s = loads_scenario(example.group(1), "SCHEMA.md")
    assert s.follower_ids == (3, 4) and s.followers_of(1) == (3, 4)
    # the example's comments state these
    assert s.topology.neighbours_edges == ((1, 2), (1, 3), (1, 4), (3, 4))
    np.testing.assert_array_equal(s.absolute_offset(3), [-2, 3, 0])


def test_scenario_error_pickles():
    err = error_of(edit("N = 5", "N = 0"))
    again = pickle.loads(pickle.dumps(err))
    assert (again.file, again.field, again.reason) == (err.file, err.field, err.reason)
    assert str(again) == str(err)


def test_time_grid_covers_run_horizon_and_vo_rows():
    s = loads_scenario(BASE)
    grid = time_grid(s.model, s.controller, s.simulation.steps)
    assert len(grid) == 20 + 5 + 10 + 3
    assert grid[0] == 0.0 and grid[-1] == pytest.approx(37 * 0.2)


# --- file-level errors ----------------------------------------------------------------


def test_toml_syntax_error_reports_line():
    err = error_of(edit("N = 5", "N = = 5"))
    assert err.field is None
    assert "line 12" in str(err) and "column" in str(err)


@pytest.mark.parametrize("text", ["", "  \n\n", "# only a comment\n"])
def test_empty_file(text):
    err = error_of(text)
    assert err.field is None
    assert "empty" in str(err) or "no keys" in str(err)


def test_non_utf8_file_reports_byte_offset(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(b'version = 1\nname = "caf\xe9"\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert "UTF-8" in message and "byte offset 23" in message and "0xe9" in message
    assert "\n" not in message and info.value.file == str(path)


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="cannot be read"):
        load_scenario(tmp_path / "nope.toml")


def test_version_missing():
    err = error_of(edit("version = 1\n", ""))
    assert err.field == "version" and "missing" in err.reason


def test_version_mismatch_is_checked_before_unknown_keys():
    err = error_of(edit("version = 1\n", "version = 2\nnew_feature = 1\n"))
    assert err.field == "version" and "unsupported schema version 2" in err.reason


# --- keys -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("old", "new", "field", "suggestion"),
    [
        ("vo_steps = 10", "vo_step = 10", "controller.vo_step", "vo_steps"),
        ('name = "base"', 'name = "base"\nmodle = 3', "modle", "model"),
        ("radius = 3.0", "radius = 3.0\nhmax = 1", "obstacles[0].hmax", "h_max"),
        ("offset = [0, -2, 0]", "offsets = [0, -2, 0]", "agents[1].offsets", "offset"),
    ],
)
def test_unknown_key_names_it_and_suggests(old, new, field, suggestion):
    err = error_of(edit(old, new))
    assert err.field == field
    assert f"did you mean '{suggestion}'" in str(err)


def test_unknown_key_without_close_match_lists_valid_keys():
    err = error_of(edit("steps = 20", "steps = 20\nzzzzzz = 1"))
    assert err.field == "simulation.zzzzzz" and "valid keys are steps" in str(err)


@pytest.mark.parametrize(
    ("old", "field"),
    [
        ("N = 5\n", "controller.N"),
        ("Ts = 0.2\n", "model.Ts"),
        ("offset = [0, 2, 0]\n", "agents[0].offset"),
        ("h_min = 0.0\n", "obstacles[0].h_min"),
        ('name = "base"\n', "name"),
    ],
)
def test_missing_required_key(old, field):
    err = error_of(edit(old, ""))
    assert err.field == field and "missing required key" in err.reason


def test_missing_table():
    text = BASE.replace("[simulation]\nsteps = 20\n", "")
    err = error_of(text)
    assert err.field == "simulation"


# --- values ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("old", "new", "field", "fragment"),
    [
        ("v_max = [15, 15, 15]", "v_max = [15, 15]", "model.v_max", "array of 3 numbers"),
        ("z0 = [0, 2, 0, 0, 0, 0]", "z0 = [0, 2, 0, 0, 0]", "agents[0].z0", "length 5"),
        ("offset = [0, 2, 0]", "offset = 0", "agents[0].offset", "integer 0"),
        ("tau_v = 3", 'tau_v = "3"', "model.tau_v", "string '3'"),
        ("alpha = 1", "alpha = true", "controller.alpha", "boolean true"),
        ("v_max = [15, 15, 15]", 'v_max = [15, "a", 15]', "model.v_max[1]", "string"),
        ("rho = 0.1", "rho = nan", "controller.rho", "finite"),
        ("radius = 3.0", "radius = inf", "obstacles[0].radius", "finite"),
        ("z0 = [0, 2, 0, 0, 0, 0]", "z0 = [0, 2, -inf, 0, 0, 0]", "agents[0].z0[2]", "finite"),
        ("Ts = 0.2", "Ts = 0", "model.Ts", "> 0"),
        ("tau_v = 3", "tau_v = -3", "model.tau_v", "> 0"),
        ("R = 0.5", "R = 0.0", "controller.R", "> 0"),
        ("radius = 3.0", "radius = -1", "obstacles[0].radius", "> 0"),
        ("v_max = [15, 15, 15]", "v_max = [15, 0, 15]", "model.v_max[1]", "> 0"),
        ("u_max = [15, 15, 15]", "u_max = [15, 15, -1]", "model.u_max[2]", "> 0"),
        ("N = 5", "N = 0", "controller.N", "must be an integer >= 1, got 0"),
        ("N = 5", "N = 5.0", "controller.N", "float 5.0"),
        ("vo_steps = 10", "vo_steps = -1", "controller.vo_steps", ">= 0"),
        ("alpha = 1", "alpha = 0", "controller.alpha", "> 0"),
        ("rho = 0.1", "rho = -0.1", "controller.rho", ">= 0"),
        ("steps = 20", "steps = 0", "simulation.steps", ">= 1"),
        ("h_max = 3.5", "h_max = 0.0", "obstacles[0].h_max", "h_min"),
        ("vo_steps = 10", 'vo_steps = 10\ninitial_plan = "warm"', "controller.initial_plan",
         "'hold', 'solve'"),
        ('kind = "fixed"', 'kind = "moving"', "reference.kind", "'fixed', 'input'"),
        ('z = [100, 0, 3, 0, 0, 0]', 'z = [100, 0, 3, 1, 0, 0]', "reference.z", "zero velocity"),
        ("z0 = [0, -2, 0, 1, 0, 0]", "z0 = [0, -2, 0, 16, 0, 0]", "agents[1].z0[3]", "v_max"),
        ('name = "base"', 'name = " "', "name", "empty"),
        ('name = "o1"', "name = 1", "obstacles[0].name", "string"),
    ],
)
def test_bad_values(old, new, field, fragment):
    err = error_of(edit(old, new))
    assert err.field == field
    assert fragment in err.reason, err.reason
    assert f"field '{field}'" in str(err)


def test_zero_vo_steps_and_rho_are_allowed():
    s = loads_scenario(edit("rho = 0.1", "rho = 0", edit("vo_steps = 10", "vo_steps = 0")))
    assert s.controller.vo_steps == 0 and s.controller.rho == 0.0


def test_initial_plan_solve():
    s = loads_scenario(edit("vo_steps = 10", 'vo_steps = 10\ninitial_plan = "solve"'))
    assert s.controller.initial_plan == "solve"


@pytest.mark.parametrize(
    ("p", "field", "fragment"),
    [
        ("[1, 1, 1, 1, 1]", "controller.P", "length 5"),
        ("[1, 1, 1, 0, 1, 1]", "controller.P[3]", "> 0"),
        ("[[1, 0, 0, 0, 0, 0]]", "controller.P", "6 rows"),
        ("[[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0], [0, 0, 1, 0, 0, 0], [0, 0, 0, 1, 0, 0],"
         " [0, 0, 0, 0, 1, 0], [0, 0, 0, 0, 0, 1]]", "controller.P[1]", "length 5"),
        ("[[1, 0.5, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0, 0, 1, 0, 0, 0], [0, 0, 0, 1, 0, 0],"
         " [0, 0, 0, 0, 1, 0], [0, 0, 0, 0, 0, 1]]", "controller.P[0][1]", "symmetric"),
        ("[[1, 2, 0, 0, 0, 0], [2, 1, 0, 0, 0, 0], [0, 0, 1, 0, 0, 0], [0, 0, 0, 1, 0, 0],"
         " [0, 0, 0, 0, 1, 0], [0, 0, 0, 0, 0, 1]]", "controller.P", "positive definite"),
        ('"diag"', "controller.P", "string"),
    ],
)
def test_bad_weight_matrix(p, field, fragment):
    err = error_of(edit("P = [100, 100, 100, 20, 20, 20]", f"P = {p}"))
    assert err.field == field
    assert fragment in err.reason, err.reason


def test_duplicate_agent_ids():
    err = error_of(edit("id = 2", "id = 1"))
    assert err.field == "agents[1].id" and "duplicate agent id 1" in err.reason


def test_topology_unknown_id():
    err = error_of(edit('communication = "complete"', "communication = [[1, 2], [2, 9]]"))
    assert err.field == "topology.communication[1]" and "unknown agent id 9" in err.reason


def test_topology_self_loop():
    err = error_of(edit('communication = "complete"', "communication = [[2, 2]]"))
    assert err.field == "topology.communication[0]" and "self-loop" in err.reason


def test_topology_bad_string():
    err = error_of(edit('communication = "complete"', 'communication = "all"'))
    assert err.field == "topology.communication"


def test_initial_positions_too_close_names_both_ids_and_distance():
    err = error_of(edit("z0 = [0, -2, 0, 1, 0, 0]", "z0 = [0, 1.6, 0, 0, 0, 0]"))
    assert err.field == "agents[1].z0"
    assert "agents 1 and 2" in err.reason and "0.4 m" in err.reason and "2R = 1" in err.reason


@pytest.mark.parametrize(
    ("value", "fragment"),
    [
        ('"__import__(\'os\')"', "'__import__'"),
        ('"t.real"', ".real"),
        ('"open(\'x\')"', "'open'"),
        ('"x + 1"', "unknown name 'x'"),
        ("true", "boolean"),
        ("[1]", "array"),
        ("nan", "finite"),
    ],
)
def test_bad_expression_names_field(value, fragment):
    err = error_of(edit('x = "30 + t"', f"x = {value}"))
    assert err.field == "obstacles[0].x"
    assert fragment in err.reason, err.reason


def test_expression_non_finite_on_time_grid():
    err = error_of(edit('x = "30 + t"', 'x = "sqrt(1 - t)"'))
    assert err.field == "obstacles[0].x"
    assert "not finite at t = 1.2 s (k = 6)" in err.reason


def test_expression_finite_only_inside_the_window_is_accepted():
    # 37 * 0.2 = 7.4 s is the last grid point; the function blows up after 8 s
    s = loads_scenario(edit('x = "30 + t"', 'x = "sqrt(8 - t)"'))
    assert s.obstacles[0].x.source == "sqrt(8 - t)"
    err = error_of(edit('x = "30 + t"', 'x = "sqrt(8 - t)"'), ["simulation.steps=30"])
    assert err.field == "obstacles[0].x" and "--set simulation.steps=30" not in err.reason


def test_obstacle_velocity_must_be_finite_and_differentiable():
    err = error_of(edit("y = -15", 'y = "sqrt(t)"'))
    assert err.field == "obstacles[0].y" and "derivative" in err.reason
    err = error_of(edit("y = -15", 'y = "t**t"'))
    assert err.field == "obstacles[0].y" and "cannot differentiate" in err.reason


def test_obstacle_names_default_and_must_be_unique():
    s = loads_scenario(edit('name = "o1"\n', ""))
    assert s.obstacles[0].name == "o1"
    second = BASE[BASE.index("[[obstacles]]"):]
    err = error_of(BASE + "\n" + second)
    assert err.field == "obstacles[1].name" and "duplicate" in err.reason


def test_no_agents():
    text = BASE[: BASE.index("[[agents]]")] + "agents = []\n"
    err = error_of(text)
    assert err.field == "agents"


# --- followers, groups and the follower-layer controller keys -----------------------


def test_followers_groups_and_controller_defaults():
    s = loads_scenario(FOLLOWERS)
    c = s.controller
    assert (c.beta, c.gamma, c.N_f, c.strategy, c.collision_set, c.drop) == (
        1.0, 0.9, None, "member", "paper", ())
    assert c.follower_horizon == 5
    assert s.leader_ids == (1, 2) and s.follower_ids == (3, 4)
    assert s.leader_of(1) == 1 and s.leader_of(7) == 2
    assert s.followers_of(1) == (3, 4) and s.followers_of(7) == ()
    # a follower's offset is relative to its group's reference, eq. (58)
    np.testing.assert_array_equal(s.absolute_offset(3), [-2, 3, 0])
    np.testing.assert_array_equal(s.absolute_offset(3) - s.absolute_offset(4), [0, 2, 0])
    assert s.topology.neighbours_edges == ()


def test_every_new_controller_key_is_read():
    s = loads_scenario(edit("vo_steps = 10", ALL_NEW_KEYS, FOLLOWERS))
    c = s.controller
    assert (c.beta, c.gamma, c.N_f, c.strategy, c.collision_set) == (
        2.5, 0.5, 3, "group", "communication")
    assert c.drop == ("(30)", "(15.b)") and c.follower_horizon == 3
    assert isinstance(c.beta, float)
    assert loads_scenario(edit("vo_steps = 10", "vo_steps = 10\nbeta = 0", FOLLOWERS)
                          ).controller.beta == 0.0


def _neighbours(spec, text=FOLLOWERS):
    return edit('communication = "complete"',
                f'communication = "complete"\nneighbours = {spec}', text)


def test_neighbours_complete_groups_and_edge_lists():
    top = loads_scenario(_neighbours('"complete"')).topology
    assert top.neighbours_edges == top.communication == (
        (1, 2), (1, 3), (1, 4), (2, 3), (2, 4), (3, 4))
    # eps^4 rule of eq. (50): leaders pairwise, then every pair within a
    # group, its leader included; leader 2's group 7 adds nothing
    top = loads_scenario(_neighbours('"groups"')).topology
    assert top.neighbours_edges == ((1, 2), (1, 3), (1, 4), (3, 4))
    assert top.formation_neighbours(3) == (1, 4) and top.formation_neighbours(2) == (1,)
    top = loads_scenario(_neighbours("[[4, 3], [3, 4], [2, 1]]")).topology
    assert top.neighbours_edges == ((1, 2), (3, 4))
    assert loads_scenario(_neighbours("[]")).topology.neighbours_edges == ()


def test_time_grid_covers_a_follower_horizon_longer_than_n():
    s = loads_scenario(edit("vo_steps = 10", "vo_steps = 10\nN_f = 8", FOLLOWERS))
    assert len(time_grid(s.model, s.controller, s.simulation.steps)) == 20 + 8 + 10 + 3
    s = loads_scenario(edit("vo_steps = 10", "vo_steps = 10\nN_f = 2", FOLLOWERS))
    assert len(time_grid(s.model, s.controller, s.simulation.steps)) == 20 + 5 + 10 + 3


@pytest.mark.parametrize(
    ("new", "field", "fragment"),
    [
        ("beta = -1", "controller.beta", "must be >= 0, got -1.0"),
        ('beta = "1"', "controller.beta", "must be a number"),
        ("gamma = 0", "controller.gamma", "0 < gamma < 1"),
        ("gamma = 1", "controller.gamma", "0 < gamma < 1 (gamma_i of eq. (30)), got 1.0"),
        ("gamma = 1.5", "controller.gamma", "0 < gamma < 1"),
        ("gamma = -0.1", "controller.gamma", "0 < gamma < 1"),
        ("gamma = nan", "controller.gamma", "finite"),
        ("N_f = 1", "controller.N_f", "must be an integer >= 2, got 1"),
        ("N_f = 3.0", "controller.N_f", "float 3.0"),
        ("N_f = true", "controller.N_f", "boolean"),
        ('strategy = "leader"', "controller.strategy", "'member', 'group', got 'leader'"),
        ('collision_set = "all"', "controller.collision_set", "'paper', 'communication'"),
        ('drop = "(30)"', "controller.drop", "must be an array of constraint-family strings"),
        ('drop = ["(22.a)"]', "controller.drop[0]", "must be one of '(22.c)'"),
        ("drop = [30]", "controller.drop[0]", "must be a string, got integer 30"),
        ('drop = ["(30)", "(31)", "(30)"]', "controller.drop[2]",
         "duplicate family '(30)' (already controller.drop[0])"),
        ("betta = 1", "controller.betta", "did you mean 'beta'"),
    ],
)
def test_bad_follower_controller_keys(new, field, fragment):
    err = error_of(edit("vo_steps = 10", f"vo_steps = 10\n{new}", FOLLOWERS))
    assert err.field == field
    assert fragment in err.reason, err.reason
    assert f"field '{field}'" in str(err)


@pytest.mark.parametrize(
    ("spec", "field", "fragment"),
    [
        ('"all"', "topology.neighbours",
         'must be "complete" or "groups" or an array of [id, id] edges, got \'all\''),
        ("3", "topology.neighbours", 'array of [id, id] edges (or the string "complete" or'),
        ("[[1, 9]]", "topology.neighbours[0]", "unknown agent id 9 (agent ids: 1, 2, 3, 4)"),
        ("[[1, 2], [3, 3]]", "topology.neighbours[1]", "edge [3, 3] is a self-loop"),
        ("[1, 2]", "topology.neighbours[0]", "must be an array of agent ids, got integer 1"),
        ("[[1, 2, 3]]", "topology.neighbours[0]", "array of 2 agent ids"),
        ('[[1, "2"]]', "topology.neighbours[0][1]", "must be an integer"),
    ],
)
def test_bad_neighbours(spec, field, fragment):
    err = error_of(_neighbours(spec))
    assert err.field == field
    assert fragment in err.reason, err.reason


def test_communication_does_not_accept_groups():
    err = error_of(edit('communication = "complete"', 'communication = "groups"', FOLLOWERS))
    assert err.field == "topology.communication"
    assert 'must be "complete" or an array' in err.reason


def test_unknown_role():
    err = error_of(edit('role = "leader"', 'role = "pilot"'))
    assert err.field == "agents[0].role"
    assert "must be one of 'leader', 'follower', got 'pilot'" in err.reason


def test_follower_must_give_its_group():
    err = error_of(edit('role = "follower"\ngroup = 1\n', 'role = "follower"\n', FOLLOWERS))
    assert err.field == "agents[2].group"
    assert "missing" in err.reason and "follower 3 must name its group" in err.reason


def test_follower_whose_group_has_no_leader_is_named():
    text = edit('id = 4\nrole = "follower"\ngroup = 1', 'id = 4\nrole = "follower"\ngroup = 5',
                FOLLOWERS)
    err = error_of(text)
    assert err.field == "agents[3].group"
    assert "follower 4 is in group 5, which has no leader" in err.reason


def test_a_follower_cannot_lead_a_group_by_its_id():
    # a follower is never the leader of anything, even of the group with its id
    text = edit('id = 4\nrole = "follower"\ngroup = 1', 'id = 4\nrole = "follower"\ngroup = 4',
                FOLLOWERS)
    assert "follower 4 is in group 4, which has no leader" in error_of(text).reason


def test_two_leaders_in_one_group_are_both_named():
    err = error_of(edit("group = 7", "group = 1"))
    assert err.field == "agents[1].group"
    assert "agents 1 and 2 are both leaders of group 1" in err.reason
    assert "exactly one leader" in err.reason
    # the default group (the id) counts: leader 2 in group 1 clashes with leader 1
    text = edit("id = 1\nrole = \"leader\"\n", "id = 1\nrole = \"leader\"\ngroup = 7\n")
    assert "agents 1 and 2 are both leaders of group 7" in error_of(text).reason


def test_followers_need_a_horizon_of_at_least_two():
    err = error_of(edit("N = 5", "N = 1", FOLLOWERS))
    assert err.field == "controller.N"
    assert "must be >= 2 when there are followers (agents 3, 4)" in err.reason
    assert "N_f" in err.reason and "(30)" in err.reason
    s = loads_scenario(edit("vo_steps = 10", "vo_steps = 10\nN_f = 2",
                            edit("N = 5", "N = 1", FOLLOWERS)))
    assert (s.controller.N, s.controller.follower_horizon) == (1, 2)
    assert loads_scenario(edit("N = 5", "N = 1")).controller.N == 1  # no followers


def test_follower_keys_by_override():
    s = loads_scenario(
        FOLLOWERS,
        overrides=[
            'controller.strategy="group"',
            "controller.collision_set=communication",
            "controller.N_f=3",
            "controller.beta=0.5",
            "controller.gamma=0.25",
            'controller.drop=["(30)", "(32)"]',
            "topology.neighbours=groups",
            "agents[3].group=7",
            "agents[3].offset=[0, -1, 0]",
        ],
    )
    c = s.controller
    assert (c.strategy, c.collision_set, c.N_f, c.beta, c.gamma, c.drop) == (
        "group", "communication", 3, 0.5, 0.25, ("(30)", "(32)"))
    assert s.topology.neighbours_edges == ((1, 2), (1, 3), (2, 4))
    assert s.followers_of(7) == (4,) and s.followers_of(1) == (3,)
    assert s.overrides[0] == ("controller.strategy", '"group"')


def test_follower_key_overrides_are_validated():
    err = error_of(FOLLOWERS, ["controller.strategy=swarm"])
    assert err.field == "controller.strategy" and "--set controller.strategy=swarm" in str(err)
    err = error_of(FOLLOWERS, ["controller.gamma=1"])
    assert err.field == "controller.gamma" and "--set controller.gamma=1" in str(err)
    err = error_of(FOLLOWERS, ['controller.drop=["(30)", "(30)"]'])
    assert err.field == "controller.drop[1]"
    err = error_of(FOLLOWERS, ["agents[2].role=leader"])
    assert err.field == "agents[2].group" and "both leaders of group 1" in err.reason
    err = error_of(FOLLOWERS, ["topology.neighbour=groups"])
    assert err.field == "--set topology.neighbour" and "did you mean 'neighbours'" in err.reason


# --- input references --------------------------------------------------------------


def _with_reference(reference):
    return BASE[: BASE.index("[reference]")] + reference + BASE[BASE.index("[[agents]]"):]


def test_segments_until_must_increase():
    text = _with_reference(
        INPUT_REFERENCE.replace(
            '[[reference.segments]]\nu = ["3"',
            '[[reference.segments]]\nuntil = 4.0\nu = [1, 1, 1]\n\n'
            '[[reference.segments]]\nu = ["3"',
        )
    )
    err = error_of(text)
    assert err.field == "reference.segments[1].until" and "strictly increasing" in err.reason


def test_last_segment_must_be_open_ended():
    text = _with_reference(INPUT_REFERENCE.replace('u = ["3"', 'until = 9.0\nu = ["3"'))
    err = error_of(text)
    assert err.field == "reference.segments[1].until" and "open-ended" in err.reason


def test_inner_segment_needs_until():
    text = _with_reference(INPUT_REFERENCE.replace("until = 4.0\n", ""))
    err = error_of(text)
    assert err.field == "reference.segments[0].until"


def test_segment_expressions_are_checked_where_in_force():
    ok = _with_reference(INPUT_REFERENCE.replace("u = [3, 0, 0]", 'u = ["sqrt(4 - t)", 0, 0]'))
    assert loads_scenario(ok).reference.segments[0].u[0].source == "sqrt(4 - t)"
    bad = _with_reference(INPUT_REFERENCE.replace('"2*sin(t)"', '"sqrt(4 - t)"'))
    err = error_of(bad)
    assert err.field == "reference.segments[1].u[1]" and "not finite" in err.reason
    bad = _with_reference(INPUT_REFERENCE.replace('"2*sin(t)"', '"2*y"'))
    assert error_of(bad).field == "reference.segments[1].u[1]"


def test_segments_need_input_kind_and_input_needs_segments():
    err = error_of(_with_reference(INPUT_REFERENCE.replace('"input"', '"fixed"')))
    assert err.field in {"reference.segments", "reference.z"}
    only_head = INPUT_REFERENCE[: INPUT_REFERENCE.index("[[reference.segments]]")]
    err = error_of(_with_reference(only_head))
    assert err.field == "reference.segments"


# --- overrides -------------------------------------------------------------------------


def test_overrides_are_applied_validated_and_recorded():
    s = loads_scenario(
        BASE,
        overrides=[
            "controller.vo_steps=25",
            "controller.P=[1,1,1,1,1,1]",
            "agents[1].z0=[0,-3,0,0,0,0]",
            'obstacles[0].x="30 + 2*t"',
            "obstacles[0].y=-15 - t",
            "controller.initial_plan=solve",
            "agents[0].z0[0] = 0.5",
        ],
    )
    assert s.controller.vo_steps == 25
    assert s.controller.P_matrix.tolist() == np.eye(6).tolist()
    assert s.agents[1].z0 == (0.0, -3.0, 0.0, 0.0, 0.0, 0.0)
    assert s.obstacles[0].x.source == "30 + 2*t"
    assert s.obstacles[0].y.source == "-15 - t"
    assert s.controller.initial_plan == "solve"
    assert s.agents[0].z0[0] == 0.5
    assert s.overrides == (
        ("controller.vo_steps", "25"),
        ("controller.P", "[1,1,1,1,1,1]"),
        ("agents[1].z0", "[0,-3,0,0,0,0]"),
        ("obstacles[0].x", '"30 + 2*t"'),
        ("obstacles[0].y", "-15 - t"),
        ("controller.initial_plan", "solve"),
        ("agents[0].z0[0]", "0.5"),
    )


def test_apply_overrides_leaves_the_input_alone():
    raw = tomllib.loads(BASE)
    doc = apply_overrides(raw, ["simulation.steps=3"])
    assert doc["simulation"]["steps"] == 3 and raw["simulation"]["steps"] == 20


@pytest.mark.parametrize(
    ("override", "option", "fragment"),
    [
        ("controller.vo_step=3", "--set controller.vo_step", "did you mean 'vo_steps'"),
        ("agents[5].z0=[0,0,0,0,0,0]", "--set agents[5].z0", "out of range"),
        ("nosuch.key=1", "--set nosuch.key", "no key 'nosuch'"),
        ("model.Ts.x=1", "--set model.Ts.x", "not a table"),
        ("controller[0]=1", "--set controller[0]", "not an array"),
        ("controller.N", "--set controller.N", "KEY=VALUE"),
        ("agents[x].id=1", "--set agents[x].id", "malformed"),
    ],
)
def test_override_naming_a_nonexistent_path(override, option, fragment):
    err = error_of(BASE, [override])
    assert err.field == option
    assert fragment in err.reason, err.reason
    assert f"option '{option}'" in str(err)


def test_override_values_are_validated_like_the_file():
    err = error_of(BASE, ["controller.N=0"])
    assert err.field == "controller.N" and "--set controller.N=0" in str(err)
    err = error_of(BASE, ["obstacles[0].x=__import__('os')"])
    assert err.field == "obstacles[0].x"


# --- export ---------------------------------------------------------------------------


def test_export_round_trip_of_variants():
    texts = [
        BASE,
        _with_reference(INPUT_REFERENCE),
        edit('communication = "complete"', "communication = []"),
        edit("P = [100, 100, 100, 20, 20, 20]",
             "P = [[2, 0.1, 0, 0, 0, 0], [0.1, 2, 0, 0, 0, 0], [0, 0, 2, 0, 0, 0],"
             " [0, 0, 0, 2, 0, 0], [0, 0, 0, 0, 2, 0], [0, 0, 0, 0, 0, 2]]"),
        edit('description = "two UAVs and one moving obstacle"',
             'description = "quote \\" backslash \\\\ tab \\t newline \\n del \\u007f é"'),
        edit("y = -15", 'y = "1e3 + -0.0*t"', edit('x = "30 + t"', "x = 1e3")),
    ]
    for text in texts:
        s = loads_scenario(text)
        exported = export_toml(s)
        assert loads_scenario(exported) == s, exported


def test_export_writes_diagonal_p_and_bare_numbers():
    exported = export_toml(loads_scenario(BASE))
    assert "P = [100.0, 100.0, 100.0, 20.0, 20.0, 20.0]" in exported
    assert 'x = "30 + t"' in exported and "y = -15\n" in exported
    assert 'communication = "complete"' in exported


def test_export_with_overrides_lists_them_and_drops_them():
    # an expression is one line (a newline is refused at load); a tab, which it may hold,
    # must still not break the comment that lists the overrides
    with pytest.raises(ScenarioError, match="line break"):
        loads_scenario(BASE, overrides=["obstacles[0].x=(t\n+ 1)"])
    s = loads_scenario(BASE, overrides=["controller.vo_steps=25", "obstacles[0].x=(t\t+ 1)"])
    exported = export_toml(s)
    assert "#   --set controller.vo_steps=25" in exported
    assert "#   --set obstacles[0].x=(t\\t+ 1)" in exported
    again = loads_scenario(exported)
    assert again.overrides == ()
    assert again.controller.vo_steps == 25
    assert again == dataclasses.replace(s, overrides=())


def test_export_round_trip_with_every_follower_field_set():
    texts = [
        FOLLOWERS,
        edit("vo_steps = 10", ALL_NEW_KEYS, FOLLOWERS),
        _neighbours('"groups"'),
        _neighbours('"complete"'),
        _neighbours("[[1, 3], [3, 4]]"),
        _neighbours('"groups"', edit("vo_steps = 10", ALL_NEW_KEYS, FOLLOWERS)),
        edit('collision_set = "communication"\ndrop = ["(30)", "(15.b)"]',
             'drop = ["(22.c)", "(22.d)", "(22.e)", "(22.f)", "(22.g)", "(14.a)", "(14.b)",'
             ' "(14.c)", "(15.a)", "(15.b)", "(15.c)", "(30)", "(31)", "(32)"]',
             edit("vo_steps = 10", ALL_NEW_KEYS, FOLLOWERS)),
    ]
    for text in texts:
        s = loads_scenario(text)
        exported = export_toml(s)
        assert loads_scenario(exported) == s, exported


def test_export_writes_neighbour_keywords_and_every_default_but_an_absent_n_f():
    exported = export_toml(loads_scenario(_neighbours('"groups"')))
    assert 'neighbours = "groups"' in exported and "N_f" not in exported
    assert 'strategy = "member"' in exported and "drop = []" in exported
    exported = export_toml(loads_scenario(_neighbours("[[3, 1], [4, 3]]")))
    assert "neighbours = [[1, 3], [3, 4]]" in exported
    exported = export_toml(loads_scenario(edit("vo_steps = 10", ALL_NEW_KEYS, FOLLOWERS)))
    assert "N_f = 3\n" in exported and 'drop = ["(30)", "(15.b)"]' in exported
    # no neighbours: written as the empty default (it reads back the same)
    plain = export_toml(loads_scenario(FOLLOWERS))
    assert "neighbours = []\n" in plain
    assert loads_scenario(plain) == loads_scenario(FOLLOWERS)
