"""The figures (Figs. 2-11 and the comparison overlays) render from recorded traces alone:
no solver, no display."""

from __future__ import annotations

import cvxpy
import numpy as np
import pytest
from matplotlib.figure import Figure

from gfc_verify.metrics import leader_metrics, swarm_metrics
from gfc_verify.plots import (
    COMPARE_FIGURE_FILES,
    FIGURE_FILES,
    RUN_LINESTYLES,
    SWARM_FIGURE_FILES,
    OverlayRun,
    plot_compare_distances,
    plot_compare_errors,
    plot_cost_groups,
    plot_distances,
    plot_errors,
    plot_eta_cost,
    plot_groups_top,
    plot_swarm_distances,
    plot_swarm_errors,
    plot_trajectories_3d,
    plot_trajectories_top,
    save_compare_figures,
    save_figures,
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

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PLOTTERS = (plot_trajectories_top, plot_trajectories_3d, plot_distances, plot_errors,
             plot_eta_cost)


def _scenario(obstacles: tuple[ObstacleSpec, ...]) -> Scenario:
    offsets = ((0.0, 10.0, 0.0), (0.0, 0.0, 0.0), (0.0, -10.0, 0.0))
    return Scenario(
        name="synthetic",
        description="",
        model=ModelSpec(3.0, 0.2, (15.0,) * 3, (15.0,) * 3),
        controller=ControllerSpec(
            N=3, alpha=1.0, rho=0.1, P=tuple(tuple(float(i == j) for j in range(6))
                                             for i in range(6)),
            R=0.5, vo_steps=1,
        ),
        agents=tuple(AgentSpec(i + 1, "leader", 1, (0.0,) * 6, d)
                     for i, d in enumerate(offsets)),
        topology=TopologySpec(()),
        reference=ReferenceSpec("fixed", (40.0, 0.0, 3.0, 0.0, 0.0, 0.0)),
        obstacles=obstacles,
        simulation=SimulationSpec(20),
    )


_OBSTACLES = (
    ObstacleSpec("static", Expr.parse("20"), Expr.parse("5"), 2.0, 0.0, 3.5),
    ObstacleSpec("moving", Expr.parse("15 + t"), Expr.parse("-8 + t"), 2.0, 0.0, 3.5),
)


def _trace(scenario: Scenario, overrides: tuple[str, ...] = ()) -> Trace:
    """Three UAVs converging on their targets; cost and eta decaying."""
    K, n, N = 20, 3, 3
    t = 0.2 * np.arange(K + 1)
    p_r = np.array(scenario.reference.z[0:3])
    target = p_r + np.array([a.offset for a in scenario.agents])
    start = np.array([[0.0, 4.0, 0.0], [2.0, 0.0, 0.0], [0.0, -4.0, 0.0]])
    s = (1.0 - np.exp(-t / 1.0))[:, None, None]
    z = np.zeros((K + 1, n, 6))
    z[..., 0:3] = start + s * (target - start)
    centres = np.array([o.centre(t) for o in scenario.obstacles]).reshape(
        len(scenario.obstacles), K + 1, 2).transpose(1, 0, 2)
    cost = 1e3 * np.exp(-t[:K])[:, None] * np.array([1.0, 2.0, 3.0])
    eta = -1e2 * np.exp(-2 * t[:K])[:, None] * np.ones(n)
    eta[5, 1] = 0.5  # a positive eta (a Theorem 1 failure) must plot too
    zeros = np.zeros
    return Trace(
        scenario_toml="", overrides=overrides, agent_ids=np.arange(1, n + 1), neighbours={},
        t=t, z=z, u=zeros((K, n, 3)), u_plan=zeros((K, n, N, 3)),
        z_plan=zeros((K, n, N + 1, 6)), u_assumed=zeros((K, n, N, 3)),
        z_assumed=zeros((K, n, N + 1, 6)), cost=cost, eta=eta, mu=zeros((K, n, N + 1)),
        status=np.full((K, n), "optimal"), p1_status=np.full((K, n), "optimal"),
        fallback=zeros((K, n), dtype=bool), solve_time=zeros((K, n)),
        z_r=np.tile(scenario.reference.z, (K + 1, 1)), obstacle_centres=centres, data={},
    )


@pytest.fixture
def no_solver(monkeypatch):
    """Fail loudly if anything tries to solve an optimisation problem."""

    def refuse(*args, **kwargs):
        raise AssertionError("plotting must not solve")

    monkeypatch.setattr(cvxpy.Problem, "solve", refuse)


def test_save_figures_writes_non_empty_pngs(tmp_path, no_solver):
    scenario = _scenario(_OBSTACLES)
    out = tmp_path / "nested" / "figures"
    written = save_figures(_trace(scenario), scenario, out)
    assert [p.name for p in written] == list(FIGURE_FILES)
    # Leaders only: no Section 4.2 figures.
    assert not any((out / name).exists() for name in SWARM_FIGURE_FILES)
    for path in written:
        data = path.read_bytes()
        assert data.startswith(_PNG_SIGNATURE), path
        assert len(data) > 10_000, path  # a real picture, not an empty canvas


@pytest.mark.parametrize("plot", _PLOTTERS, ids=lambda f: f.__name__)
def test_modified_runs_are_marked_in_every_title(plot, no_solver):
    scenario = _scenario(_OBSTACLES)
    trace = _trace(scenario, overrides=("controller.R=0.6",))
    marked = plot(trace, scenario, modified=True, title_suffix=" [seed 3]")
    plain = plot(trace, scenario)
    assert isinstance(marked, Figure)
    assert "MODIFIED SCENARIO" in marked.get_suptitle()
    assert "controller.R=0.6" in marked.get_suptitle()
    assert "[seed 3]" in marked.get_suptitle()
    assert "MODIFIED" not in plain.get_suptitle()


def test_figures_render_without_obstacles(tmp_path, no_solver):
    scenario = _scenario(())
    written = save_figures(_trace(scenario), scenario, tmp_path)
    assert all(p.stat().st_size > 0 for p in written)


def test_precomputed_metrics_are_used_as_given(no_solver):
    scenario = _scenario(_OBSTACLES)
    trace = _trace(scenario)
    metrics = leader_metrics(trace, scenario)
    fig = plot_errors(trace, scenario, metrics)
    labels = [text.get_text() for ax in fig.axes for text in ax.get_legend().get_texts()]
    assert any(f"{metrics.t_formation:.2f} s" in label for label in labels)
    assert any("band 3 m" in label for label in labels)  # 1 m x 3 pairs


def test_nan_cost_and_eta_do_not_break_the_plot(no_solver):
    scenario = _scenario(_OBSTACLES)
    trace = _trace(scenario)
    trace.cost[3, 0] = np.nan
    trace.eta[4, 2] = np.nan
    assert isinstance(plot_eta_cost(trace, scenario), Figure)


# ============================================= Section 4.2: Figs. 6-11, overlays


def _swarm_scenario(strategy: str = "group", R: float = 0.5) -> Scenario:
    """Two leaders, three followers in groups 1 (two) and 2 (one)."""
    base = _scenario(_OBSTACLES)
    leaders = ((1, 1, (0.0, 10.0, 0.0)), (2, 2, (0.0, -10.0, 0.0)))
    followers = ((3, 1, (0.0, 2.0, 0.0)), (4, 1, (0.0, -2.0, 0.0)), (5, 2, (-2.0, 0.0, 0.0)))
    agents = tuple(AgentSpec(i, "leader", g, (0.0,) * 6, d) for i, g, d in leaders)
    agents += tuple(AgentSpec(i, "follower", g, (0.0,) * 6, d) for i, g, d in followers)
    controller = ControllerSpec(**{**vars(base.controller), "strategy": strategy, "R": R})
    return Scenario(**{**vars(base), "agents": agents, "controller": controller})


def _swarm_trace(scenario: Scenario, overrides: tuple[str, ...] = ()) -> Trace:
    """Five UAVs converging on their slots; the followers' cost starts at exactly 0."""
    K, n, N = 20, 5, 3
    t = 0.2 * np.arange(K + 1)
    ids = np.array(scenario.agent_ids)
    slots = np.array(scenario.reference.z[0:3]) + np.array(
        [scenario.absolute_offset(int(i)) for i in ids])
    start = slots - np.array([40.0, 0.0, 3.0]) + np.array(
        [[0, 0, 0], [0, 0, 0], [0, 1.0, 0], [0, -1.0, 0], [-1.0, 0, 0]])
    s = (1.0 - np.exp(-t / 1.0))[:, None, None]
    z = np.zeros((K + 1, n, 6))
    z[..., 0:3] = start + s * (slots - start)
    centres = np.array([o.centre(t) for o in scenario.obstacles]).reshape(
        len(scenario.obstacles), K + 1, 2).transpose(1, 0, 2)
    cost = 1e3 * np.exp(-t[:K])[:, None] * np.arange(1.0, n + 1)
    cost[0, 2:] = 0.0  # group-level followers on a leader at rest: J = 0 exactly
    zeros = np.zeros
    return Trace(
        scenario_toml="", overrides=overrides, agent_ids=ids, neighbours={},
        t=t, z=z, u=zeros((K, n, 3)), u_plan=zeros((K, n, N, 3)),
        z_plan=zeros((K, n, N + 1, 6)), u_assumed=zeros((K, n, N, 3)),
        z_assumed=zeros((K, n, N + 1, 6)), cost=cost, eta=-cost, mu=zeros((K, n, N + 1)),
        status=np.full((K, n), "optimal"), p1_status=np.full((K, n), "optimal"),
        fallback=zeros((K, n), dtype=bool), solve_time=zeros((K, n)),
        z_r=np.tile(scenario.reference.z, (K + 1, 1)), obstacle_centres=centres, data={},
    )


_SWARM_PLOTTERS = (plot_groups_top, plot_swarm_distances, plot_swarm_errors, plot_cost_groups)


def _assert_pngs(paths, names):
    assert [p.name for p in paths] == list(names)
    for path in paths:
        data = path.read_bytes()
        assert data.startswith(_PNG_SIGNATURE), path
        assert len(data) > 10_000, path


def test_save_figures_adds_the_swarm_figures_for_followers(tmp_path, no_solver):
    scenario = _swarm_scenario()
    written = save_figures(_swarm_trace(scenario), scenario, tmp_path)
    _assert_pngs(written, FIGURE_FILES + SWARM_FIGURE_FILES)


@pytest.mark.parametrize("plot", _SWARM_PLOTTERS, ids=lambda f: f.__name__)
def test_swarm_figures_mark_modified_runs(plot, no_solver):
    scenario = _swarm_scenario()
    trace = _swarm_trace(scenario, overrides=("controller.R=0.6",))
    marked = plot(trace, scenario, modified=True, title_suffix=" [seed 3]")
    plain = plot(trace, scenario)
    assert "MODIFIED SCENARIO" in marked.get_suptitle()
    assert "controller.R=0.6" in marked.get_suptitle()
    assert "[seed 3]" in marked.get_suptitle()
    assert "MODIFIED" not in plain.get_suptitle()
    assert "group-level" in plain.get_suptitle()


def _legend_texts(fig: Figure) -> list[str]:
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    legends += list(fig.legends)
    return [text.get_text() for leg in legends for text in leg.get_texts()]


def test_swarm_figures_say_what_they_show(no_solver):
    scenario = _swarm_scenario("group")
    trace = _swarm_trace(scenario)
    swarm = swarm_metrics(trace, scenario)
    groups = _legend_texts(plot_groups_top(trace, scenario))
    assert "G1: leader 1" in groups and "G1: followers 3, 4" in groups
    assert "G2: followers 5" in groups
    distances = _legend_texts(plot_swarm_distances(trace, scenario, swarm))
    assert {"leader-leader", "leader-follower", "follower-follower"} <= set(distances)
    assert any("no obstacle constraint" in s for s in distances)
    errors = _legend_texts(plot_swarm_errors(trace, scenario, swarm))
    for eq in ("(51)", "(52)", "(53)", "(54)", "(55)", "(56)", "(57)"):
        assert any(eq in s for s in errors), eq
    costs = plot_cost_groups(trace, scenario, swarm)
    assert costs.axes[0].get_yscale() == "log"
    assert any("not drawn" in s for s in _legend_texts(costs))  # the exact zeros at k = 0


def test_compare_figures_overlay_the_runs_in_paper_line_styles(tmp_path, no_solver):
    member, group = _swarm_scenario("member"), _swarm_scenario("group", R=0.6)
    runs = [OverlayRun(label, tr, sc, swarm_metrics(tr, sc)) for label, tr, sc in (
        ("member", _swarm_trace(member), member),
        ("group", _swarm_trace(group, overrides=("controller.R=0.6",)), group))]
    written = save_compare_figures(runs, tmp_path / "cmp")
    _assert_pngs(written, COMPARE_FIGURE_FILES)
    fig = plot_compare_errors(runs)
    styles = {line.get_linestyle() for line in fig.axes[0].get_lines()
              if line.get_color() == "k"}
    assert RUN_LINESTYLES[:2] == ("-", "--")  # the paper's Figs. 7-10: solid, then dashed
    assert {"-", "--"} <= styles
    assert "MODIFIED SCENARIO: group" in fig.get_suptitle()
    assert "member solid, group dashed" in fig.get_suptitle()
    assert {"member", "group"} <= set(_legend_texts(fig))
    assert "MODIFIED" in plot_compare_distances(runs).get_suptitle()


@pytest.fixture(scope="module")
def simulated_group_run():
    """A real 3-step group-level run, simulated before any test patches the solver."""
    import warnings

    from gfc_verify.dmpc import simulate
    from gfc_verify.scenario import load_preset

    scenario = load_preset("paper-4.2-group")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate(scenario, steps=3), scenario


def test_real_follower_trace_plots_without_the_solver(simulated_group_run, tmp_path, no_solver):
    trace, scenario = simulated_group_run
    written = save_figures(trace, scenario, tmp_path)
    _assert_pngs(written, FIGURE_FILES + SWARM_FIGURE_FILES)
