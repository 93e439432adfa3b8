"""The figures render from a recorded trace alone: no solver, no display."""

from __future__ import annotations

import cvxpy
import numpy as np
import pytest
from matplotlib.figure import Figure

from gfc_verify.metrics import leader_metrics
from gfc_verify.plots import (
    FIGURE_FILES,
    plot_distances,
    plot_errors,
    plot_eta_cost,
    plot_trajectories_3d,
    plot_trajectories_top,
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
