"""The synchronous closed loop of Algorithm 1 (leader law), producing a Trace.

Each step k, every agent i (synchronously, one exchange per step):

1. samples z_i(k) and receives its neighbours' assumed states, eq. (5)-(6);
2. solves Problem 2 (and Problem 1 alongside, Algorithm 1 step 2);
3. applies u_i(k) = u_i*(k|k) and forms the next assumed plan by shifting
   its optimal plan and appending the velocity-hold input u^K = v_i*(k+N|k).

A failed solve (any status other than optimal / optimal_inaccurate) is
recorded with its status; the agent then applies its assumed input (the
shifted candidate) and an elastic re-solve records which constraint
families conflict and by how much.  The run always continues.

The simulator never plots and never checks claims: it records.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gfc_verify.model import LinearModel
from gfc_verify.problems.p1_terminal_leader import TerminalProblem
from gfc_verify.problems.p2_leader import LeaderData, LeaderProblem, pairwise_mu
from gfc_verify.reference import reference_trajectory
from gfc_verify.scenario.export import export_toml
from gfc_verify.scenario.schema import Scenario
from gfc_verify.trace import Diagnosis, Trace

__all__ = ["build_model", "hold_plan", "shift_plan", "LeaderLaw", "simulate"]


def build_model(scenario: Scenario) -> LinearModel:
    """The discrete model (3) of a scenario."""
    m = scenario.model
    return LinearModel.from_parameters(m.tau_v, m.Ts, m.v_max, m.u_max)


def hold_plan(model: LinearModel, z0: np.ndarray, N: int) -> tuple[np.ndarray, np.ndarray]:
    """Initial-plan rule "hold": u*(l|0) = v_i(0), l < N (Algorithm 1(i))."""
    u = np.tile(z0[3:6], (N, 1))
    return u, model.rollout(z0, u)


def shift_plan(
    model: LinearModel, u_plan: np.ndarray, z_plan: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Assumed input and state for k+1 from the plan at k, eq. (5)-(6).

    This is also the shifted candidate (24)-(25) of the feasibility proof:
    drop the first element and append the velocity-hold input
    u^K(k+N|k) = v*(k+N|k) of eq. (17).
    """
    u_hold = z_plan[-1, 3:6]
    u_next = np.vstack([u_plan[1:], u_hold])
    z_next = np.vstack([z_plan[1:], model.step(z_plan[-1], u_hold)])
    return u_next, z_next


@dataclass
class _StepResult:
    u_plan: np.ndarray
    z_plan: np.ndarray
    cost: float
    eta: float
    status: str
    p1_status: str
    fallback: bool
    solve_time: float
    diagnosis: dict[str, float] | None


class LeaderLaw:
    """Algorithm 1 for one leader: its Problem 2 and Problem 1, built once."""

    def __init__(self, scenario: Scenario, model: LinearModel, agent_id: int) -> None:
        c = scenario.controller
        self.agent = scenario.agent(agent_id)
        self.neighbours = scenario.topology.neighbours(agent_id)
        self.N, self.model, self.c = c.N, model, c
        self.offset_z = np.concatenate([self.agent.offset, np.zeros(3)])
        self.obstacles = scenario.obstacles
        self.problem = LeaderProblem(
            model.G, model.H, c.N, c.alpha, c.rho, c.P_matrix, c.R,
            scenario.model.v_max, scenario.model.u_max, c.vo_steps, model.Ts,
            len(self.neighbours), [o.radius for o in scenario.obstacles],
        )
        self.terminal = TerminalProblem(model.G, model.H, c.P_matrix, c.alpha, c.rho)

    def data(
        self, k: int, z_k: np.ndarray, assumed: dict[int, np.ndarray],
        z_r: np.ndarray, u_r: np.ndarray,
    ) -> LeaderData:
        """Problem 2 data at step k: measured state, reference, exchanged plans."""
        N, Ts = self.N, self.model.Ts
        t = Ts * np.arange(k, k + N + 1)
        n_obs = len(self.obstacles)
        return LeaderData(
            z0=z_k.copy(),
            z_ref=z_r[k : k + N + 1] + self.offset_z,
            u_ref=u_r[k : k + N].copy(),
            z_hat=assumed[self.agent.id].copy(),
            z_hat_nb=np.array([assumed[j] for j in self.neighbours]).reshape(-1, N + 1, 6),
            obs_centre=np.array([o.centre(t) for o in self.obstacles]).reshape(n_obs, N + 1, 2),
            obs_velocity=np.array([o.velocity(t[-1]) for o in self.obstacles]).reshape(n_obs, 2),
        )

    def eta(
        self, data: LeaderData, u_plan: np.ndarray, z_plan: np.ndarray, u_r_N: np.ndarray
    ) -> tuple[float, str]:
        """eta_i(k) of eq. (21) and the status of Problem 1 solved for this plan."""
        dz = z_plan - data.z_ref
        du0 = u_plan[0] - data.u_ref[0]
        stage0 = self.c.alpha * dz[0] @ dz[0] + self.c.rho * du0 @ du0
        sol = self.terminal.solve(dz[-1], z_plan[-1, 3:6] - u_r_N, stage0)
        return sol.eta_closed_form, sol.status

    def step(
        self, data: LeaderData, candidate: tuple[np.ndarray, np.ndarray],
        u_r_N: np.ndarray, solve: bool,
    ) -> _StepResult:
        """Solve Problem 2 (or keep the candidate when ``solve`` is False)."""
        self.problem.set_data(data)
        diagnosis, status, elapsed = None, "initial_plan", 0.0
        u_plan, z_plan = candidate
        fallback = False
        if solve:
            sol = self.problem.solve()
            status, elapsed = sol.status, sol.solve_time
            if sol.usable:
                u_plan, z_plan = sol.u, sol.z
            else:
                fallback = True
                diagnosis = self.problem.diagnose()
        cost, _ = self.problem.evaluate(u_plan, z_plan)
        eta, p1_status = self.eta(data, u_plan, z_plan, u_r_N)
        return _StepResult(
            u_plan, z_plan, cost, eta, status, p1_status, fallback, elapsed, diagnosis
        )


def simulate(
    scenario: Scenario,
    steps: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> Trace:
    """Run Algorithm 1 for every agent of ``scenario`` and return the Trace.

    Parameters
    ----------
    scenario : Scenario
    steps : int, optional
        Number of sampling periods (default: ``scenario.simulation.steps``).
    progress : callable, optional
        Called with the step index after each step (for a progress bar).
    """
    K = int(steps if steps is not None else scenario.simulation.steps)
    model = build_model(scenario)
    c = scenario.controller
    N = c.N
    ids = scenario.agent_ids
    n = len(ids)
    z_r, u_r = reference_trajectory(scenario.reference, model, K + N + 1)
    laws = {i: LeaderLaw(scenario, model, i) for i in ids}

    z = np.empty((K + 1, n, 6))
    z[0] = [a.z0 for a in scenario.agents]
    shape = (K, n)
    rec = {
        "u_plan": np.empty(shape + (N, 3)), "z_plan": np.empty(shape + (N + 1, 6)),
        "u_assumed": np.empty(shape + (N, 3)), "z_assumed": np.empty(shape + (N + 1, 6)),
        "cost": np.empty(shape), "eta": np.empty(shape), "mu": np.empty(shape + (N + 1,)),
        "solve_time": np.zeros(shape), "fallback": np.zeros(shape, dtype=bool),
    }
    status = np.empty(shape, dtype="<U24")
    p1_status = np.empty(shape, dtype="<U24")
    data_rec: dict[str, list] = {}
    diagnoses = []

    # k = 0: the hold plan is the assumed trajectory everyone exchanges.
    assumed = {i: hold_plan(model, z[0, a], N) for a, i in enumerate(ids)}
    for k in range(K):
        z_hat = {i: assumed[i][1] for i in ids}
        solve = k > 0 or c.initial_plan == "solve"
        for a, i in enumerate(ids):
            law = laws[i]
            data = law.data(k, z[k, a], z_hat, z_r, u_r)
            res = law.step(data, assumed[i], u_r[k + N], solve)
            for f, v in vars(data).items():
                data_rec.setdefault(f"{f}@{i}", []).append(v)
            rec["u_plan"][k, a], rec["z_plan"][k, a] = res.u_plan, res.z_plan
            rec["u_assumed"][k, a], rec["z_assumed"][k, a] = assumed[i]
            rec["cost"][k, a], rec["eta"][k, a] = res.cost, res.eta
            rec["solve_time"][k, a], rec["fallback"][k, a] = res.solve_time, res.fallback
            status[k, a], p1_status[k, a] = res.status, res.p1_status
            nb = law.neighbours
            rec["mu"][k, a] = (
                pairwise_mu(z_hat[i][None, :, 0:3], np.array([z_hat[j][:, 0:3] for j in nb]),
                            c.R).min(axis=0)
                if nb else np.inf
            )
            if res.diagnosis is not None:
                diagnoses.append(Diagnosis(k, i, res.status, res.diagnosis))
        # Apply u(k) = u*(k|k) and exchange the shifted plans (one exchange per step).
        for a, i in enumerate(ids):
            z[k + 1, a] = model.step(z[k, a], rec["u_plan"][k, a, 0])
            assumed[i] = shift_plan(model, rec["u_plan"][k, a], rec["z_plan"][k, a])
        if progress is not None:
            progress(k)

    t = model.Ts * np.arange(K + 1)
    centres = np.array([o.centre(t) for o in scenario.obstacles]).reshape(
        len(scenario.obstacles), K + 1, 2
    ).transpose(1, 0, 2)
    return Trace(
        scenario_toml=export_toml(scenario),
        overrides=tuple(f"{k}={v}" for k, v in scenario.overrides),
        agent_ids=np.array(ids),
        neighbours={i: laws[i].neighbours for i in ids},
        t=t,
        z=z,
        u=rec["u_plan"][:, :, 0].copy(),
        status=status,
        p1_status=p1_status,
        z_r=z_r[: K + 1],
        obstacle_centres=centres,
        data={k: np.array(v) for k, v in data_rec.items()},
        diagnoses=tuple(diagnoses),
        **rec,
    )
