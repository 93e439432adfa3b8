"""gfc_verify.certify: brackets on J*, propagated intervals, exact re-checks."""

from __future__ import annotations

import functools
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from gfc_verify import certify
from gfc_verify.certify import (
    Interval,
    bracket,
    eta_interval,
    lyapunov_interval,
    tight_resolve,
    verdict_of,
)
from gfc_verify.model import LinearModel
from gfc_verify.problems.p1_terminal_leader import terminal_value_closed_form
from gfc_verify.problems.p2_leader import LeaderData, LeaderProblem
from gfc_verify.problems.p4_follower_member import FollowerData, FollowerProblem
from gfc_verify.problems.solver import SOLVED
from gfc_verify.tolerances import TIGHT_SOLVER_SETTINGS

N, W, TS, R = 3, 2, 0.2, 0.5
V_MAX = 5.0
MODEL = LinearModel.from_parameters(3.0, TS, [V_MAX] * 3, [V_MAX] * 3)
P = np.diag([100.0, 100, 100, 20, 20, 20])
ALPHA, RHO = 1.0, 0.1


@functools.cache
def leader_problem() -> LeaderProblem:
    """One Problem 2 (1 neighbour, 1 obstacle, 2 VO rows), built and compiled once."""
    return LeaderProblem(MODEL.G, MODEL.H, N, ALPHA, RHO, P, R, [V_MAX] * 3, [V_MAX] * 3, W,
                         TS, 1, [1.0])


@functools.cache
def follower_problem() -> FollowerProblem:
    """One Problem 4 (1 collision neighbour, 1 obstacle, 2 formation neighbours)."""
    return FollowerProblem(MODEL.G, MODEL.H, N, ALPHA, RHO, P, R, [V_MAX] * 3, [V_MAX] * 3, W,
                           TS, 1, [1.0], beta=1.0, gamma=0.9, n_formation=2)


def _hold(z0: np.ndarray) -> np.ndarray:
    return MODEL.rollout(z0, np.tile(z0[3:6], (N, 1)))


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 1e-6 else np.array([1.0, 0.0, 0.0])


finite = functools.partial(st.floats, allow_nan=False, allow_infinity=False)


@st.composite
def leader_data(draw) -> LeaderData:
    """Feasible by construction: the hold plan (the assumed one) meets every row.

    The neighbour flies parallel at a fixed separation > 2R; the obstacle sits
    off the agent's line of flight by more than R + r_s and moves with it, so
    the hold plan and its VO ray keep their distances.
    """
    p0 = np.array([draw(finite(-10, 10)) for _ in range(3)])
    v0 = np.array([draw(finite(-4, 4)) for _ in range(3)])
    z0 = np.concatenate([p0, v0])
    z_hat = _hold(z0)
    sep = _unit(np.array([draw(finite(-1, 1)) for _ in range(3)])) * draw(finite(1.5, 8))
    z_nb = z_hat + np.concatenate([sep, np.zeros(3)])
    side = np.array([-v0[1], v0[0]])
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-6 else np.array([0.0, 1.0])
    off = side * draw(finite(R + 1.0 + 0.5, 8)) * draw(st.sampled_from([-1.0, 1.0]))
    centre = z_hat[:, 0:2] + off
    # the target is >= 1 m away, so dz(k|k) != 0 and the nu of (30)-(32) is > 0
    target = p0 + _unit(np.array([draw(finite(-1, 1)) for _ in range(3)])) * draw(finite(1, 20))
    z_ref = np.tile(np.concatenate([target, np.zeros(3)]), (N + 1, 1))
    return LeaderData(z0=z0, z_ref=z_ref, u_ref=np.zeros((N, 3)), z_hat=z_hat,
                      z_hat_nb=z_nb[None], obs_centre=centre[None], obs_velocity=v0[None, 0:2])


@st.composite
def follower_data(draw) -> FollowerData:
    base = draw(leader_data())
    d_form = np.array([[draw(finite(-3, 3)) for _ in range(3)] for _ in range(2)])
    form = []
    for _ in range(2):
        zq = base.z0.copy()
        zq[0:3] += np.array([draw(finite(-4, 4)) for _ in range(3)])
        form.append(_hold(zq))
    return FollowerData(**vars(base), z_hat_form=np.array(form), d_form=d_form)


def _check_bracket(problem, data):
    problem.set_data(data)
    br = bracket(problem)
    assert br.status == "optimal"
    # the solver's own value is an estimate, not a bound; J* is in [lower, upper]
    assert -math.inf < br.lower <= br.upper < math.inf, br
    tight = tight_resolve(problem)
    assert tight.status in SOLVED
    # J* is in the bracket; the tight value is within its own gap tolerance of J*
    slack = TIGHT_SOLVER_SETTINGS["tol_gap_abs"] + TIGHT_SOLVER_SETTINGS["tol_gap_rel"] * abs(
        tight.value)
    assert br.lower - slack <= tight.value <= br.upper + slack, (br, tight.value)
    # a sanity bound on the width (measured widths: proofs/certification.md)
    assert br.width <= 1e-2 * (1 + abs(br.value))
    return br


@settings(max_examples=30)
@given(leader_data())
def test_tight_resolve_lies_in_the_default_bracket_problem_2(data):
    _check_bracket(leader_problem(), data)


@settings(max_examples=25)
@given(follower_data())
def test_tight_resolve_lies_in_the_default_bracket_problem_4(data):
    _check_bracket(follower_problem(), data)


def test_a_wrong_multiplier_only_loosens_the_lower_bound():
    """Any multipliers give a valid bound (weak duality); zero ones give a loose one."""
    prob = leader_problem()
    z0 = np.array([0.0, 0, 0, 1, 0, 0])
    z_hat = _hold(z0)
    data = LeaderData(z0=z0, z_ref=np.tile([5.0, 0, 0, 0, 0, 0], (N + 1, 1)),
                      u_ref=np.zeros((N, 3)), z_hat=z_hat,
                      z_hat_nb=(z_hat + [0, 3, 0, 0, 0, 0])[None],
                      obs_centre=(z_hat[:, 0:2] + [0, -4])[None],
                      obs_velocity=np.array([[1.0, 0.0]]))
    prob.set_data(data)
    br = bracket(prob)
    model = certify.row_model(prob)
    status, u, z, duals = certify._solve_with_duals(prob, certify.SOLVER_SETTINGS)
    zero = {k: np.zeros_like(v) for k, v in duals.items()}
    lower0, _, _ = certify._lower_bound(model, u, z, zero)
    assert lower0 <= br.lower <= br.value


# ---------------------------------------------------------------- eta, (26)
def test_eta_interval_contains_eta_at_the_tight_solution():
    prob = leader_problem()
    z0 = np.array([1.0, -2, 0.5, 2, -1, 0.5])
    z_hat = _hold(z0)
    data = LeaderData(z0=z0, z_ref=np.tile([8.0, 3, 1, 0, 0, 0], (N + 1, 1)),
                      u_ref=np.zeros((N, 3)), z_hat=z_hat,
                      z_hat_nb=(z_hat + [0, 0, 4, 0, 0, 0])[None],
                      obs_centre=(z_hat[:, 0:2] + [3, 6])[None],
                      obs_velocity=z0[None, 3:5])
    prob.set_data(data)
    u_r_N = np.zeros(3)

    def eta(u):
        z = MODEL.rollout(z0, u)
        dz = z - data.z_ref
        stage0 = ALPHA * dz[0] @ dz[0] + RHO * (u[0] - data.u_ref[0]) @ (u[0] - data.u_ref[0])
        return terminal_value_closed_form(MODEL.G, MODEL.H, P, ALPHA, RHO, dz[-1],
                                          z[-1, 3:6] - u_r_N) - stage0

    br = bracket(prob)
    iv = eta_interval(eta, br, RHO)
    tight = tight_resolve(prob)
    assert eta(tight.u) in iv
    # the bound scales with sqrt(bracket width / rho): a tighter solve narrows it
    iv_tight = eta_interval(eta, bracket(prob, TIGHT_SOLVER_SETTINGS), RHO)
    assert eta(tight.u) in iv_tight
    assert iv_tight.width < iv.width


@settings(max_examples=25)
@given(st.lists(st.floats(-1, 1), min_size=6, max_size=6), st.floats(1e-6, 10.0),
       st.floats(-3, 3))
def test_eta_interval_covers_eta_anywhere_in_the_ball_around_a_stationary_point(v, width, c):
    # eta(u) = c + ||u||^2 is stationary at u_upper = 0: every change within the radius
    # sqrt(width / rho) is quadratic, so only the interval's quadratic term contains it
    d = np.asarray(v, dtype=float)
    assume(np.linalg.norm(d) > 1e-3)
    rho = 1.0
    d *= math.sqrt(width / rho) / np.linalg.norm(d)  # on the sphere: the worst case
    br = certify.Bracket(status="optimal", value=0.0, lower=0.0, upper=width,
                         upper_source="crafted", u_upper=np.zeros((2, 3)))

    def eta(u):
        return c + float(np.sum(np.asarray(u) ** 2))

    iv = eta_interval(eta, br, rho)
    assert eta(d.reshape(2, 3)) in iv


def test_eta_function_reproduces_the_recorded_eta():
    from gfc_verify.dmpc import build_model, make_law
    from gfc_verify.reference import reference_trajectory
    from tests.helpers import run, scenario

    tr = run("two_leaders")
    sc = scenario("two_leaders")
    model = build_model(sc)
    law = make_law(sc, model, 1)
    _, u_r = reference_trajectory(sc.reference, model, tr.n_steps + law.horizon + 1)
    for k in (1, 4):
        u, _ = tr.plan(k, 1)
        eta = certify.eta_function(law, tr.problem_data(k, 1), u_r[k + law.horizon])
        assert eta(u) == pytest.approx(tr.eta[k, tr.index(1)], rel=1e-9, abs=1e-9)


def test_cost_interval_is_the_exact_cost():
    prob = leader_problem()
    z0 = np.array([0.5, 0, 0, 1, 0, 0])
    z_hat = _hold(z0)
    data = LeaderData(z0=z0, z_ref=np.tile([5.0, 1, 0, 0, 0, 0], (N + 1, 1)),
                      u_ref=np.zeros((N, 3)), z_hat=z_hat,
                      z_hat_nb=(z_hat + [0, 3, 0, 0, 0, 0])[None],
                      obs_centre=(z_hat[:, 0:2] + [0, -4])[None], obs_velocity=z0[None, 3:5])
    prob.set_data(data)
    u = np.tile(z0[3:6], (N, 1))
    iv = certify.cost_interval(prob, u, z_hat)
    cost, _ = prob.evaluate(u, z_hat)
    assert iv.lo <= iv.hi and iv.hi - iv.lo <= 4 * np.spacing(cost)
    assert cost == pytest.approx(iv.lo, rel=1e-12)
    assert certify.strong_convexity(certify.row_model(prob)) >= RHO * (1 - 1e-6)


def test_lyapunov_interval_is_interval_arithmetic():
    m = lyapunov_interval([Interval(9.0, 10.0)], [Interval(20.0, 21.0)], [Interval(-2.0, -1.0)])
    # sum eta - (J(k+1) - J(k)) in [-2 - 10 + 20, -1 - 9 + 21]
    assert m.lo <= 8.0 and m.hi >= 11.0 and m.lo > 7.99 and m.hi < 11.01
    assert verdict_of(m) == "holds"
    assert verdict_of(Interval(-1.0, -0.5)) == "violated"
    assert verdict_of(Interval(-1.0, 0.5)) == "within_precision"


def test_interval_addition_rounds_outward():
    iv = Interval(0.1, 0.1) + Interval(0.2, 0.2)
    assert Fraction(iv.lo) <= Fraction(0.1) + Fraction(0.2) <= Fraction(iv.hi)


@pytest.mark.slow
@settings(max_examples=200)
@given(leader_data())
def test_bracket_thorough_problem_2(data):
    _check_bracket(leader_problem(), data)
