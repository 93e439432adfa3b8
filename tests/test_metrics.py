"""Closed-form checks of the metrics: eq. (45)-(48), Table 2 and Section 4.2's (51)-(57)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gfc_verify.metrics import (
    CONVERGENCE_TAIL,
    ROLE_PAIRS,
    Convergence,
    LeaderMetrics,
    MinDistance,
    MinObstacleDistance,
    SwarmMetrics,
    convergence,
    d_ij_min,
    d_obs_min,
    formation_band,
    formation_error,
    leader_metrics,
    metrics_for,
    min_obstacle_clearance,
    obstacle_clearance,
    obstacle_distances,
    pairwise_distances,
    settling_time,
    swarm_metrics,
    tracking_band,
    tracking_error,
)
from gfc_verify.scenario.expr import Expr
from gfc_verify.scenario.schema import (
    AgentSpec,
    ControllerSpec,
    ModelSpec,
    ObstacleSpec,
    ReferenceSpec,
    Scenario,
    SimulationSpec,
    TopologySpec,
)
from gfc_verify.trace import Trace

# ---------------------------------------------------------------- fixtures


def _scenario(ids, offsets, obstacles=(), R=0.5) -> Scenario:
    """A minimal Scenario; only R, the offsets and the obstacles matter here."""
    return Scenario(
        name="synthetic",
        description="",
        model=ModelSpec(3.0, 0.2, (15.0,) * 3, (15.0,) * 3),
        controller=ControllerSpec(
            N=3, alpha=1.0, rho=0.1, P=tuple(tuple(float(i == j) for j in range(6))
                                             for i in range(6)),
            R=R, vo_steps=1,
        ),
        agents=tuple(AgentSpec(i, "leader", 1, (0.0,) * 6, tuple(map(float, d)))
                     for i, d in zip(ids, offsets, strict=True)),
        topology=TopologySpec(()),
        reference=ReferenceSpec("fixed", (0.0,) * 6),
        obstacles=tuple(obstacles),
        simulation=SimulationSpec(1),
    )


def _trace(ids, t, p, p_r, centres) -> Trace:
    """A Trace whose solver fields are zeros of the right shapes."""
    K1, n = p.shape[:2]
    K, N = K1 - 1, 3
    z = np.concatenate([p, np.zeros_like(p)], axis=-1)
    z_r = np.concatenate([p_r, np.zeros_like(p_r)], axis=-1)
    zeros = np.zeros
    return Trace(
        scenario_toml="", overrides=(), agent_ids=np.asarray(ids), neighbours={},
        t=np.asarray(t, dtype=float), z=z, u=zeros((K, n, 3)), u_plan=zeros((K, n, N, 3)),
        z_plan=zeros((K, n, N + 1, 6)), u_assumed=zeros((K, n, N, 3)),
        z_assumed=zeros((K, n, N + 1, 6)), cost=zeros((K, n)), eta=zeros((K, n)),
        mu=zeros((K, n, N + 1)), status=np.full((K, n), "optimal"),
        p1_status=np.full((K, n), "optimal"), fallback=zeros((K, n), dtype=bool),
        solve_time=zeros((K, n)), z_r=z_r, obstacle_centres=centres, data={},
    )


# ------------------------------------------------------------- eq. (45)


def test_pairwise_distances_symmetric_zero_diagonal():
    p = np.array([[[0.0, 0, 0], [3, 4, 0], [0, 0, 12]]])
    d = pairwise_distances(p)
    assert d.shape == (1, 3, 3)
    np.testing.assert_allclose(d[0], [[0, 5, 12], [5, 0, 13], [12, 13, 0]])


def test_d_ij_min_value_and_where_in_ids_and_positions():
    # Three UAVs over three samples; the closest approach is between the
    # first and third UAV at k = 1 (distance 0.5).
    p = np.zeros((3, 3, 3))
    p[:, 0] = [[0, 0, 0], [0, 0, 0], [0, 0, 0]]
    p[:, 1] = [[10, 0, 0], [10, 0, 0], [10, 0, 0]]
    p[:, 2] = [[0, 3, 0], [0, 0.5, 0], [0, 2, 0]]
    assert d_ij_min(p, np.array([7, 8, 9])) == MinDistance(0.5, 1, 7, 9)
    assert d_ij_min(p) == MinDistance(0.5, 1, 0, 2)


def test_d_ij_min_tie_goes_to_earliest_sample():
    p = np.array([[[0.0, 0, 0], [1, 0, 0]], [[0.0, 0, 0], [1, 0, 0]]])
    assert d_ij_min(p).k == 0


def test_d_ij_min_needs_two_uavs():
    with pytest.raises(ValueError, match="at least two"):
        d_ij_min(np.zeros((4, 1, 3)))


# ------------------------------------------------------------- eq. (46)

_SPAN = (np.array([0.0]), np.array([2.0]))
_AXIS = np.zeros((1, 1, 2))  # one obstacle with its axis through the origin


@pytest.mark.parametrize(
    ("point", "expected"),
    [
        ((3.0, 4.0, 1.0), 5.0),  # inside the height span: horizontal distance
        ((3.0, 4.0, 2.0), 5.0),  # on the top end's height: still horizontal
        ((3.0, 4.0, 5.0), math.sqrt(25 + 9)),  # above: to the top end point
        ((3.0, 4.0, -1.0), math.sqrt(25 + 1)),  # below: to the bottom end point
        ((0.0, 0.0, 5.0), 3.0),  # straight above the axis
    ],
)
def test_obstacle_distance_to_axis_segment(point, expected):
    p = np.array(point).reshape(1, 1, 3)
    d = obstacle_distances(p, _AXIS, *_SPAN)
    assert d.shape == (1, 1, 1)
    assert d[0, 0, 0] == pytest.approx(expected)


def test_obstacle_clearance_subtracts_R_plus_radius():
    p = np.array([3.0, 4.0, 1.0]).reshape(1, 1, 3)
    clearance = obstacle_clearance(p, _AXIS, *_SPAN, R=0.5, radii=[3.0])
    assert clearance[0, 0, 0] == pytest.approx(5.0 - 3.5)


def test_obstacle_distances_follow_moving_centres():
    p = np.zeros((2, 1, 3))
    centres = np.array([[[4.0, 0.0]], [[0.0, 2.0]]])
    d = obstacle_distances(p, centres, [0.0], [1.0])
    np.testing.assert_allclose(d[:, 0, 0], [4.0, 2.0])


def test_d_obs_min_where_with_ids_and_names():
    # Two UAVs, two obstacles, two samples; UAV 12 comes within 1 m of
    # obstacle "b" at k = 1.
    p = np.array([[[0.0, 0, 1], [20, 0, 1]], [[0.0, 0, 1], [11, 0, 1]]])
    centres = np.array([[[0.0, 10.0], [10.0, 0.0]]] * 2)
    m = d_obs_min(p, centres, [0.0, 0.0], [3.0, 3.0], agent_ids=np.array([11, 12]),
                  names=("a", "b"))
    assert m == MinObstacleDistance(1.0, 1, 12, 1, "b")
    assert d_obs_min(p, centres, [0.0, 0.0], [3.0, 3.0]) == MinObstacleDistance(1.0, 1, 1, 1)


def test_min_clearance_is_the_most_threatening_not_the_closest():
    # 4 m from a small obstacle (r = 1), 6 m from a large one (r = 5).
    p = np.array([[[0.0, 0.0, 1.0]]])
    centres = np.array([[[4.0, 0.0], [0.0, 6.0]]])
    span = ([0.0, 0.0], [3.0, 3.0])
    assert d_obs_min(p, centres, *span).obstacle == 0
    worst = min_obstacle_clearance(p, centres, *span, R=0.5, radii=[1.0, 5.0])
    assert worst.obstacle == 1
    assert worst.value == pytest.approx(6.0 - 5.5)


def test_d_obs_min_needs_an_obstacle():
    with pytest.raises(ValueError, match="at least one"):
        d_obs_min(np.zeros((2, 3, 3)), np.zeros((2, 0, 2)), [], [])


# --------------------------------------------------------- eq. (47)-(48)

_OFFSETS = np.array([[0.0, 0, 0], [-10, 10, 0], [-10, -10, 0]])


def test_exact_formation_on_reference_has_zero_errors():
    p_r = np.array([[100.0, 0, 3], [101, 1, 3]])
    p = p_r[:, None, :] + _OFFSETS[None]
    np.testing.assert_allclose(formation_error(p, _OFFSETS), 0.0, atol=1e-12)
    np.testing.assert_allclose(tracking_error(p, p_r, _OFFSETS), 0.0, atol=1e-12)


def test_formation_kept_but_shifted_tracks_with_n_times_shift():
    p_r = np.array([[0.0, 0, 0]])
    shift = np.array([3.0, 4.0, 0.0])  # |shift| = 5
    p = (p_r[:, None, :] + _OFFSETS[None]) + shift
    assert formation_error(p, _OFFSETS)[0] == pytest.approx(0.0, abs=1e-12)
    assert tracking_error(p, p_r, _OFFSETS)[0] == pytest.approx(3 * 5.0)


def test_one_displaced_uav_counts_in_each_of_its_pairs():
    p_r = np.array([[0.0, 0, 0]])
    p = (p_r[:, None, :] + _OFFSETS[None]).copy()
    p[0, 2] += [0.0, 0.0, 2.0]  # UAV 3 two metres too high
    # e_f: pairs (1,3) and (2,3) are each 2 m off; e_t: one UAV 2 m off.
    assert formation_error(p, _OFFSETS)[0] == pytest.approx(4.0)
    assert tracking_error(p, p_r, _OFFSETS)[0] == pytest.approx(2.0)


@settings(deadline=None, max_examples=30)
@given(
    p=arrays(np.float64, (2, 4, 3), elements=st.floats(-50, 50)),
    d=arrays(np.float64, (4, 3), elements=st.floats(-30, 30)),
)
def test_formation_error_matches_the_double_sum(p, d):
    brute = [
        sum(np.linalg.norm(p[k, i] - p[k, j] - (d[i] - d[j]))
            for i in range(4) for j in range(i + 1, 4))
        for k in range(2)
    ]
    np.testing.assert_allclose(formation_error(p, d), brute, rtol=1e-12, atol=1e-9)


def test_table_2_bands():
    assert formation_band(7) == 21.0
    assert tracking_band(7) == 7.0
    assert formation_band(1) == 0.0


# ----------------------------------------------------------- settling time

_T = np.arange(6) * 0.2


def test_settling_counts_from_the_last_entry():
    e = np.array([5.0, 3.0, 0.5, 2.0, 0.8, 0.9])  # enters at k=2, leaves, re-enters at 4
    assert settling_time(_T, e, 1.0) == pytest.approx(0.8)


def test_settling_band_is_inclusive_and_all_inside_gives_start():
    assert settling_time(_T, np.array([1.0, 1.0, 0.0, 1.0, 0.5, 1.0]), 1.0) == 0.0


def test_never_settled_when_the_last_sample_is_outside():
    assert settling_time(_T, np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.5]), 1.0) is None


def test_nan_counts_as_outside():
    e = np.array([0.0, 0.0, np.nan, 0.0, 0.0, 0.0])
    assert settling_time(_T, e, 1.0) == pytest.approx(0.6)
    assert settling_time(_T, np.array([0.0] * 5 + [np.nan]), 1.0) is None


# --------------------------------------------------------- leader_metrics


def _converging_run():
    """Two UAVs closing on their targets; one static obstacle."""
    ids = np.array([4, 9])
    offsets = [(0.0, 5.0, 0.0), (0.0, -5.0, 0.0)]
    t = np.arange(5) * 0.5
    p_r = np.tile([10.0, 0.0, 2.0], (5, 1))
    target = p_r[:, None, :] + np.array(offsets)[None]
    decay = np.array([8.0, 5.0, 0.5, 0.2, 0.1])[:, None, None]
    p = target + decay * np.array([[-1.0, 0, 0], [-1.0, 0, 0]])[None]
    centres = np.tile([[5.0, 0.0]], (5, 1, 1))
    obstacle = ObstacleSpec("pillar", Expr.parse("5"), Expr.parse("0"), 1.0, 0.0, 3.0)
    scenario = _scenario(ids, offsets, [obstacle], R=0.5)
    return _trace(ids, t, p, p_r, centres), scenario


def test_leader_metrics_closed_forms():
    trace, scenario = _converging_run()
    m = leader_metrics(trace, scenario)
    assert isinstance(m, LeaderMetrics)
    # The UAVs translate together: the formation is exact, tracking is 2 x decay.
    np.testing.assert_allclose(m.e_f, 0.0, atol=1e-12)
    np.testing.assert_allclose(m.e_t, 2 * np.array([8.0, 5.0, 0.5, 0.2, 0.1]))
    assert (m.band_f, m.band_t) == (1.0, 2.0)
    assert m.t_formation == 0.0
    assert m.t_tracking == pytest.approx(1.0)  # e_t = 1.0 <= 2 from k = 2
    assert m.d_ij_min == MinDistance(10.0, 0, 4, 9)
    # Closest approach to the pillar at (5, 0): x = 5 at k = 1, y = +-5.
    assert m.d_obs_min.value == pytest.approx(5.0)
    assert (m.d_obs_min.k, m.d_obs_min.agent, m.d_obs_min.name) == (1, 4, "pillar")
    assert m.obs_clearance_min.value == pytest.approx(5.0 - 1.5)


def test_leader_metrics_to_dict_is_plain_json():
    trace, scenario = _converging_run()
    d = leader_metrics(trace, scenario).to_dict()
    text = json.dumps(d, allow_nan=False)
    assert json.loads(text) == d
    assert d["d_ij_min"] == {"value": 10.0, "unit": "m", "where": {"k": 0, "i": 4, "j": 9}}
    assert d["d_obs_min"]["where"] == {"k": 1, "agent": 4, "obstacle": "pillar",
                                      "obstacle_number": 1}
    assert d["t_tracking"] == pytest.approx(1.0)
    assert isinstance(d["e_f"], list) and len(d["e_t"]) == 5


def test_leader_metrics_without_obstacles_or_partners():
    ids = np.array([1])
    p = np.zeros((3, 1, 3))
    trace = _trace(ids, np.arange(3.0), p, np.zeros((3, 3)), np.zeros((3, 0, 2)))
    m = leader_metrics(trace, _scenario(ids, [(0.0, 0.0, 0.0)]))
    assert m.d_ij_min is None and m.d_obs_min is None and m.obs_clearance_min is None
    assert m.to_dict()["d_obs_min"] is None


# ================================================= Section 4.2, eq. (51)-(57)

# Two groups: leader 1 with followers 3, 4, 5; leader 2 with follower 6.
# Offsets: d_ir for leaders, d_irm (relative to the group's reference) for
# followers, as AgentSpec.offset holds them.
_LEADERS = {1: (1, (0.0, 10.0, 0.0)), 2: (2, (0.0, -10.0, 0.0))}
_FOLLOWERS = {3: (1, (0.0, 2.0, 0.0)), 4: (1, (-2.0, 0.0, 0.0)), 5: (1, (0.0, -2.0, 0.0)),
              6: (2, (-2.0, 0.0, 0.0))}
_SWARM_IDS = np.array([1, 2, 3, 4, 5, 6])


def _swarm_scenario(strategy="member", obstacles=(), R=0.5) -> Scenario:
    base = _scenario([1], [(0.0, 0.0, 0.0)], obstacles, R)
    agents = tuple(AgentSpec(i, "leader", g, (0.0,) * 6, d) for i, (g, d) in _LEADERS.items())
    agents += tuple(AgentSpec(i, "follower", g, (0.0,) * 6, d)
                    for i, (g, d) in _FOLLOWERS.items())
    controller = ControllerSpec(**{**vars(base.controller), "strategy": strategy})
    return Scenario(**{**vars(base), "agents": agents, "controller": controller})


def _slots(scenario: Scenario, p_r: np.ndarray) -> np.ndarray:
    """Every UAV exactly at p_r + d_ir (leaders) or p_r + d_mr + d_irm (followers)."""
    d = np.array([scenario.absolute_offset(int(i)) for i in _SWARM_IDS])
    return p_r[:, None, :] + d[None]


def _swarm_run(p, p_r, scenario, centres=None):
    K1 = p.shape[0]
    centres = np.zeros((K1, 0, 2)) if centres is None else centres
    return _trace(_SWARM_IDS, 0.2 * np.arange(K1), p, p_r, centres)


_P_R = np.array([[5.0, 1.0, 3.0], [6.0, 1.5, 3.0], [7.0, 2.0, 3.0]])


def test_exact_swarm_formation_has_zero_layered_errors():
    sc = _swarm_scenario()
    m = swarm_metrics(_swarm_run(_slots(sc, _P_R), _P_R, sc), sc)
    assert isinstance(m, SwarmMetrics)
    for name, _ in SwarmMetrics.SERIES:
        np.testing.assert_allclose(getattr(m, name), 0.0, atol=1e-12, err_msg=name)
    assert m.groups == (1, 2)
    # Terms: 6 UAVs tracked; 1 leader pair + 3 pairs in G1 + none in G2 (one follower).
    assert (m.n_tracking_terms, m.n_formation_terms) == (6, 4)
    assert (m.band_t, m.band_f) == (6.0, 4.0)
    assert m.t_tracking == 0.0 and m.t_formation == 0.0


def test_group_kept_in_formation_but_displaced_from_its_leader():
    # G1's three followers all shifted by v: their own formation is exact
    # (55) = 0, each is |v| from its slot by both (53) and (54).
    sc = _swarm_scenario()
    p = _slots(sc, _P_R)
    v = np.array([3.0, 0.0, 4.0])  # |v| = 5
    p[:, 2:5] += v
    m = swarm_metrics(_swarm_run(p, _P_R, sc), sc)
    np.testing.assert_allclose(m.e_f_follower, 0.0, atol=1e-12)
    np.testing.assert_allclose(m.e_t1_follower, 3 * 5.0)
    np.testing.assert_allclose(m.e_t2_follower, 3 * 5.0)
    np.testing.assert_allclose(m.e_t_leader, 0.0, atol=1e-12)
    np.testing.assert_allclose(m.e_f_leader, 0.0, atol=1e-12)


def test_one_follower_displaced_by_a_known_vector():
    sc = _swarm_scenario()
    p = _slots(sc, _P_R)
    u = np.array([0.0, 1.2, 0.5])  # |u| = 1.3
    p[:, 3] += u  # follower 4 of G1
    m = swarm_metrics(_swarm_run(p, _P_R, sc), sc)
    np.testing.assert_allclose(m.e_t1_follower, 1.3)
    np.testing.assert_allclose(m.e_t2_follower, 1.3)
    # (55): follower 4 is in pairs (3,4) and (4,5), each 1.3 m off.
    np.testing.assert_allclose(m.e_f_follower, 2 * 1.3)
    np.testing.assert_allclose(m.e_t_swarm, 1.3)
    np.testing.assert_allclose(m.e_f_swarm, 2 * 1.3)


def test_displaced_leader_separates_53_from_54():
    # Leader 1 off its reference by w, its followers on theirs: (53) sees
    # nothing, (54) (relative to the leader's realised position) sees |w|
    # for each of the three followers.
    sc = _swarm_scenario()
    p = _slots(sc, _P_R)
    w = np.array([0.0, 0.0, 2.0])
    p[:, 0] += w
    m = swarm_metrics(_swarm_run(p, _P_R, sc), sc)
    np.testing.assert_allclose(m.e_t_leader, 2.0)
    np.testing.assert_allclose(m.e_f_leader, 2.0)  # the one leader pair
    np.testing.assert_allclose(m.e_t1_follower, 0.0, atol=1e-12)
    np.testing.assert_allclose(m.e_t2_follower, 3 * 2.0)
    np.testing.assert_allclose(m.e_f_follower, 0.0, atol=1e-12)


@settings(deadline=None, max_examples=25)
@given(p=arrays(np.float64, (2, 6, 3), elements=st.floats(-50, 50)),
       p_r=arrays(np.float64, (2, 3), elements=st.floats(-50, 50)))
def test_layered_errors_match_the_sums_and_56_57_are_identities(p, p_r):
    sc = _swarm_scenario()
    m = swarm_metrics(_swarm_run(p, p_r, sc), sc)
    at = {int(i): a for a, i in enumerate(_SWARM_IDS)}
    own = {i: np.array(sc.agent(i).offset) for i in at}
    nrm = np.linalg.norm
    e51 = sum(nrm(p[:, at[i]] - p_r - own[i], axis=1) for i in (1, 2))
    e52 = nrm(p[:, at[1]] - p[:, at[2]] - (own[1] - own[2]), axis=1)
    e53 = sum(nrm(p[:, at[i]] - (p_r + own[sc.leader_of(g)]) - own[i], axis=1)
              for i, (g, _) in _FOLLOWERS.items())
    e54 = sum(nrm(p[:, at[i]] - p[:, at[sc.leader_of(g)]] - own[i], axis=1)
              for i, (g, _) in _FOLLOWERS.items())
    e55 = sum(nrm(p[:, at[i]] - p[:, at[j]] - (own[i] - own[j]), axis=1)
              for i, j in ((3, 4), (3, 5), (4, 5)))
    for got, want in ((m.e_t_leader, e51), (m.e_f_leader, e52), (m.e_t1_follower, e53),
                      (m.e_t2_follower, e54), (m.e_f_follower, e55)):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(m.e_t_swarm, m.e_t_leader + m.e_t1_follower, rtol=1e-15)
    np.testing.assert_allclose(m.e_f_swarm, m.e_f_leader + m.e_f_follower, rtol=1e-15)


def test_minimum_distances_by_role_pair():
    sc = _swarm_scenario()
    p = _slots(sc, _P_R)
    p[1, 5] = p[1, 0] + [0.0, 0.0, 0.7]  # follower 6 passes 0.7 m above leader 1 at k = 1
    p[2, 4] = p[2, 3] + [0.9, 0.0, 0.0]  # followers 4, 5 0.9 m apart at k = 2
    m = swarm_metrics(_swarm_run(p, _P_R, sc), sc)
    assert set(m.d_ij_min_by_role) == set(ROLE_PAIRS)
    assert m.d_ij_min_by_role["leader-follower"] == MinDistance(pytest.approx(0.7), 1, 1, 6)
    assert m.d_ij_min_by_role["follower-follower"] == MinDistance(pytest.approx(0.9), 2, 4, 5)
    assert m.d_ij_min_by_role["leader-leader"].value == pytest.approx(20.0)
    assert m.d_ij_min == m.d_ij_min_by_role["leader-follower"]
    np.testing.assert_allclose(m.d_min_series["all"][1], 0.7)
    np.testing.assert_allclose(
        m.d_min_series["all"], np.minimum.reduce([m.d_min_series[r] for r in ROLE_PAIRS]))


def test_obstacle_distances_are_reported_per_role():
    pillar = ObstacleSpec("pillar", Expr.parse("0"), Expr.parse("0"), 1.0, 0.0, 10.0)
    sc = _swarm_scenario("group", [pillar])
    p_r = np.zeros((2, 3))
    p = _slots(sc, p_r)
    # Leaders at y = +-10, followers of G1 at y = 8-12 and of G2 at y = -10:
    # the follower at (-2, 10) is farther than leader 1 at (0, 10).
    p[1, 3] = [0.0, 3.0, 1.0]  # follower 4 comes within 3 m of the axis at k = 1
    trace = _swarm_run(p, p_r, sc, centres=np.zeros((2, 1, 2)))
    m = swarm_metrics(trace, sc)
    assert not m.followers_avoid_obstacles and m.strategy == "group"
    assert m.d_obs_min_leaders.value == pytest.approx(10.0)
    assert m.d_obs_min_followers == MinObstacleDistance(pytest.approx(3.0), 1, 4, 0, "pillar")
    assert m.obs_clearance_min_followers.value == pytest.approx(3.0 - 1.5)
    assert m.d_obs_min == m.d_obs_min_followers
    np.testing.assert_allclose(m.d_obs_series["followers"], [8.0, 3.0])
    np.testing.assert_allclose(m.clearance_series["leaders"], [10.0 - 1.5] * 2)
    assert swarm_metrics(trace, _swarm_scenario("member", [pillar])).followers_avoid_obstacles


def test_cost_is_summed_per_layer_and_group():
    sc = _swarm_scenario()
    trace = _swarm_run(_slots(sc, _P_R), _P_R, sc)
    trace.cost[:] = np.array([1.0, 2.0, 10.0, 20.0, 40.0, 100.0]) * np.array([[1.0], [0.5]])
    m = swarm_metrics(trace, sc)
    np.testing.assert_allclose(m.J_leaders, [3.0, 1.5])
    np.testing.assert_allclose(m.J_followers[1], [70.0, 35.0])
    np.testing.assert_allclose(m.J_followers[2], [100.0, 50.0])
    trace.cost[1, 4] = np.nan  # an unknown cost stays unknown in its group's sum
    d = swarm_metrics(trace, sc).to_dict()
    assert d["J_followers"] == {"1": [70.0, None], "2": [100.0, 50.0]}


def test_swarm_to_dict_is_strict_json_and_metrics_for_merges_it():
    sc = _swarm_scenario()
    p = _slots(sc, _P_R)
    p[:, 3] += [0.0, 1.2, 0.5]
    trace = _swarm_run(p, _P_R, sc)
    d = swarm_metrics(trace, sc).to_dict()
    assert json.loads(json.dumps(d, allow_nan=False)) == d
    assert d["final"]["e_t_swarm"] == pytest.approx(1.3)
    assert d["convergence"]["e_t_swarm"]["converges"] is True
    assert set(d["d_ij_min_by_role"]) == set(ROLE_PAIRS)
    merged = metrics_for(trace, sc)
    plain = leader_metrics(trace, sc).to_dict()
    assert {k: v for k, v in merged.items() if k != "swarm"} == plain
    assert merged["swarm"] == d
    for key in ("d_ij_min", "d_obs_min", "t_formation", "t_tracking", "band_f", "band_t",
                "e_f", "e_t"):
        assert key in merged


def test_leader_only_scenario_reduces_to_the_leader_layer():
    trace, scenario = _converging_run()
    assert "swarm" not in metrics_for(trace, scenario)
    m = swarm_metrics(trace, scenario)
    np.testing.assert_allclose(m.e_t_swarm, leader_metrics(trace, scenario).e_t)
    np.testing.assert_allclose(m.e_f_swarm, leader_metrics(trace, scenario).e_f)
    np.testing.assert_allclose(m.e_t1_follower, 0.0)
    assert m.d_ij_min_by_role["leader-follower"] is None
    assert "followers" not in m.d_obs_series and m.d_obs_min_followers is None
    assert m.J_followers == {}


# ---------------------------------------------------------- convergence

_T20 = 0.2 * np.arange(20)


def test_decaying_error_converges():
    c = convergence(_T20, 5.0 * np.exp(-_T20), band=1.0)
    assert isinstance(c, Convergence)
    assert c.converges and c.in_band and c.non_increasing
    assert c.tail_samples == max(2, int(np.ceil(CONVERGENCE_TAIL * 20))) == 2
    assert c.final == pytest.approx(5.0 * np.exp(-_T20[-1]))


def test_error_rising_inside_the_band_does_not_converge():
    e = np.r_[np.full(10, 5.0), np.linspace(0.1, 0.9, 10)]
    c = convergence(_T20, e, band=1.0, tail=0.5)
    assert c.in_band and not c.non_increasing and not c.converges
    assert c.rise == pytest.approx(0.8)


def test_flat_noise_inside_the_band_converges_within_the_trend_tolerance():
    e = 0.3 + 1e-4 * (-1.0) ** np.arange(20)
    assert convergence(_T20, e, band=1.0, tail=0.5).converges


def test_a_tail_sample_outside_the_band_or_nan_fails():
    e = np.full(20, 0.5)
    e[-2] = 1.5
    c = convergence(_T20, e, band=1.0)
    assert not c.in_band and not c.converges
    e[-2] = np.nan
    c = convergence(_T20, e, band=1.0)
    assert not c.converges and math.isnan(c.rise)
    assert c.to_dict()["rise"] is None


def test_convergence_needs_a_sample():
    with pytest.raises(ValueError):
        convergence(np.array([]), np.array([]), 1.0)
    single = convergence(np.array([0.0]), np.array([0.5]), 1.0)
    assert single.converges and single.tail_samples == 1
