"""The flown path between samples: closed form of eq. (2) and the certified minimum clearance.

Truths independent of the code under test: scipy's matrix exponential and
ODE integration of eq. (2) for the state, and a dense evaluation of the
distance through that exponential for the minimum.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from hypothesis import assume, given
from hypothesis import strategies as st

from gfc_verify.intersample import (
    INTERSAMPLE_GAP,
    certify_obstacle_violation,
    certify_pair_violation,
    intersample_state,
    obstacle_clearance,
    pair_clearance,
)
from gfc_verify.model import continuous_matrices, discretise
from gfc_verify.scenario.expr import Expr
from gfc_verify.scenario.schema import ObstacleSpec

taus = st.floats(0.05, 20.0)
periods = st.floats(0.01, 2.0)
vec = st.lists(st.floats(-20.0, 20.0), min_size=3, max_size=3).map(np.array)


def _expm_state(z0, u, tau_v, s):
    """States at the instants s (one, or an even grid from 0) through the matrix exponential.

    The augmented exponential (Van Loan) of one grid step, applied step after
    step: the semigroup property, independent of the closed form.
    """
    A, B = continuous_matrices(tau_v)
    aug = np.block([[A, B], [np.zeros((3, 9))]])
    s = np.atleast_1d(np.asarray(s, dtype=float))
    if s.size == 1:
        M = scipy.linalg.expm(aug * s[0])
        return (M[:6, :6] @ z0 + M[:6, 6:] @ u)[None]
    M = scipy.linalg.expm(aug * (s[1] - s[0]))
    x = np.empty((s.size, 9))
    x[0] = np.concatenate([z0, u])
    for j in range(1, s.size):
        x[j] = M @ x[j - 1]
    return x[:, :6]


@given(tau_v=taus, Ts=periods, p=vec, v=vec, u=vec, frac=st.floats(0.0, 1.0))
def test_closed_form_equals_the_matrix_exponential(tau_v, Ts, p, v, u, frac):
    z0 = np.concatenate([p, v])
    s = frac * Ts
    np.testing.assert_allclose(intersample_state(z0, u, tau_v, s), _expm_state(z0, u, tau_v, s)[0],
                               rtol=0, atol=1e-9)


@given(tau_v=taus, Ts=periods, p=vec, v=vec, u=vec)
def test_closed_form_equals_ode_integration(tau_v, Ts, p, v, u):
    A, B = continuous_matrices(tau_v)
    z0 = np.concatenate([p, v])
    s = np.linspace(0.0, Ts, 7)
    sol = scipy.integrate.solve_ivp(lambda t, z: A @ z + B @ u, (0.0, Ts), z0, t_eval=s,
                                    method="DOP853", rtol=1e-13, atol=1e-13)
    assert sol.success
    np.testing.assert_allclose(intersample_state(z0, u, tau_v, s), sol.y.T, rtol=0, atol=1e-9)


@given(tau_v=taus, Ts=periods, p=vec, v=vec, u=vec)
def test_closed_form_at_Ts_is_the_discrete_step_3(tau_v, Ts, p, v, u):
    z0 = np.concatenate([p, v])
    G, H = discretise(tau_v, Ts)
    np.testing.assert_allclose(intersample_state(z0, u, tau_v, Ts), G @ z0 + H @ u,
                               rtol=0, atol=1e-9)


def _two_agents(pa, va, ua, pb, vb, ub, tau_v, Ts):
    z = np.zeros((2, 2, 6))
    z[0, 0], z[0, 1] = np.concatenate([pa, va]), np.concatenate([pb, vb])
    u = np.array([[ua, ub]])
    G, H = discretise(tau_v, Ts)
    z[1] = z[0] @ G.T + u[0] @ H.T
    return z, u


DENSE = 2001


@given(tau_v=st.floats(0.5, 10.0), Ts=st.floats(0.05, 1.5), pa=vec, va=vec, ua=vec,
       pb=vec, vb=vec, ub=vec, offset=st.floats(-0.5, 0.5))
def test_pair_lower_bound_is_below_the_dense_minimum(tau_v, Ts, pa, va, ua, pb, vb, ub, offset):
    z, u = _two_agents(pa, va, ua, pb, vb, ub, tau_v, Ts)
    s = np.linspace(0.0, Ts, DENSE)
    rel = _expm_state(z[0, 0], u[0, 0], tau_v, s) - _expm_state(z[0, 1], u[0, 1], tau_v, s)
    dense = np.linalg.norm(rel[:, 0:3], axis=1)
    speed = np.max(np.linalg.norm(rel[:, 3:6], axis=1))
    # the dense minimum is at most speed * h / 2 above the true one
    slack = speed * Ts / (DENSE - 1) / 2 + 1e-9
    # a threshold near the minimum forces the branch and bound to refine
    threshold = max(dense.min() + offset, 0.0)
    b = pair_clearance(z, u, tau_v, Ts, np.array([0]), np.array([1]), threshold)
    lower, upper = float(b.lower[0, 0]), float(b.upper[0, 0])
    assert lower <= dense.min() + 1e-9
    assert upper >= dense.min() - slack
    assert 0.0 <= b.s_at[0, 0] <= Ts
    # the evaluated minimum is a point of the path: the distance there is upper
    at = _expm_state(z[0, 0], u[0, 0], tau_v, b.s_at[0, 0]) - _expm_state(
        z[0, 1], u[0, 1], tau_v, b.s_at[0, 0])
    assert np.linalg.norm(at[0, 0:3]) == pytest.approx(upper, abs=1e-9)
    if lower < threshold + INTERSAMPLE_GAP:  # refined: the bracket is tight
        assert upper - lower <= INTERSAMPLE_GAP * 1.0001


MOVES = ("2.0", "-15 - t - sin(0.5*t)", "3*cos(2*t) + t", "5 - 4*t + t**2", "sqrt(1 + t)")


@given(tau_v=st.floats(0.5, 10.0), Ts=st.floats(0.05, 1.5), p=vec, v=vec, u=vec,
       x=st.sampled_from(MOVES), y=st.sampled_from(MOVES), k=st.integers(0, 30),
       h_min=st.floats(-5.0, 5.0), height=st.floats(0.0, 10.0), offset=st.floats(-0.5, 0.5))
def test_obstacle_lower_bound_is_below_the_dense_minimum(tau_v, Ts, p, v, u, x, y, k, h_min,
                                                         height, offset):
    obstacle = ObstacleSpec(name="o1", x=Expr.parse(x), y=Expr.parse(y), radius=1.0,
                            h_min=h_min, h_max=h_min + height)
    z, uu = _two_agents(p, v, u, p, v, u, tau_v, Ts)
    z_run = np.concatenate([np.repeat(z[:1], k, axis=0), z], axis=0)
    u_run = np.concatenate([np.repeat(uu, k, axis=0), uu], axis=0)
    s = np.linspace(0.0, Ts, DENSE)
    state = _expm_state(z[0, 0], uu[0, 0], tau_v, s)
    centre = obstacle.centre(k * Ts + s)
    d_xy = np.linalg.norm(state[:, 0:2] - centre, axis=1)
    d_h = np.maximum(np.maximum(h_min - state[:, 2], state[:, 2] - h_min - height), 0.0)
    dense = np.hypot(d_xy, d_h)
    rel_speed = np.linalg.norm(np.column_stack([state[:, 3:5] - obstacle.velocity(k * Ts + s),
                                                state[:, 5]]), axis=1)
    slack = np.max(rel_speed) * Ts / (DENSE - 1) / 2 + 1e-9
    threshold = max(dense.min() + offset, 0.0)
    b = obstacle_clearance(z_run, u_run, tau_v, Ts, (obstacle,), np.array([0]),
                           np.array([threshold]))
    lower, upper = float(b.lower[k, 0]), float(b.upper[k, 0])
    assert lower <= dense.min() + 1e-9
    assert upper >= dense.min() - slack
    if lower < threshold + INTERSAMPLE_GAP:
        assert upper - lower <= INTERSAMPLE_GAP * 1.0001


def test_a_bound_without_the_speed_term_misses_the_minimum():
    # The Lipschitz term is what makes the bound certified: sampled at the
    # interval's ends only, a head-on pass is invisible (12 m at both ends).
    z, u = _two_agents(np.array([-6.0, 0.3, 0]), np.array([15.0, 0, 0]), np.array([15.0, 0, 0]),
                       np.array([6.0, -0.3, 0]), np.array([-15.0, 0, 0]),
                       np.array([-15.0, 0, 0]), 3.0, 0.8)
    assert np.linalg.norm(z[0, 0, 0:3] - z[0, 1, 0:3]) > 12.0
    assert np.linalg.norm(z[1, 0, 0:3] - z[1, 1, 0:3]) > 12.0
    b = pair_clearance(z, u, 3.0, 0.8, np.array([0]), np.array([1]), 1.0)
    assert b.lower[0, 0] <= 0.6 <= b.upper[0, 0] <= 0.6 + INTERSAMPLE_GAP
    assert b.s_at[0, 0] == pytest.approx(0.4, abs=1e-6)


@given(t0=st.floats(0.01, 0.79), lateral=st.floats(0.0, 1e-3), speed=st.floats(1.0, 30.0))
def test_pair_lower_bound_holds_where_the_distance_has_a_kink(t0, lateral, speed):
    # Two UAVs at constant velocity (u = v) passing through each other at t0:
    # the distance is |speed (t - t0)| up to the lateral offset, so |d'| equals
    # the Lipschitz constant and any smaller constant gives a bound above the
    # true minimum (= lateral).
    assume(abs(t0 * 2**20 - round(t0 * 2**20)) > 1e-3)  # t0 not a dyadic grid point
    half = speed / 2
    z, u = _two_agents(np.array([-half * t0, lateral, 0]), np.array([half, 0, 0]),
                       np.array([half, 0, 0]), np.array([half * t0, 0, 0]),
                       np.array([-half, 0, 0]), np.array([-half, 0, 0]), 3.0, 0.8)
    b = pair_clearance(z, u, 3.0, 0.8, np.array([0]), np.array([1]), 1.0)
    assert b.lower[0, 0] <= lateral + 1e-12
    assert b.upper[0, 0] - b.lower[0, 0] <= INTERSAMPLE_GAP * 1.0001


@given(t0=st.floats(0.01, 0.79), lateral=st.floats(0.0, 1e-3), speed=st.floats(1.0, 30.0))
def test_obstacle_lower_bound_counts_the_obstacles_own_speed(t0, lateral, speed):
    # A UAV at rest and an obstacle sweeping through it at t0: all the relative
    # speed is the obstacle's (its expression's derivative, enclosed).
    assume(abs(t0 * 2**20 - round(t0 * 2**20)) > 1e-3)
    obstacle = ObstacleSpec(name="o", x=Expr(f"{speed!r} * (t - {t0!r})"), y=Expr.parse(0),
                            radius=1.0, h_min=0.0, h_max=10.0)
    z = np.zeros((2, 1, 6))
    z[:, 0, 1], z[:, 0, 2] = lateral, 5.0
    b = obstacle_clearance(z, np.zeros((1, 1, 3)), 3.0, 0.8, (obstacle,), np.array([0]),
                           np.array([1.5]))
    assert b.lower[0, 0] <= lateral + 1e-9
    assert b.upper[0, 0] - b.lower[0, 0] <= INTERSAMPLE_GAP * 1.0001


def test_pair_certificate_separates_inside_from_outside():
    z, u = _two_agents(np.array([-6.0, 0.3, 0]), np.array([15.0, 0, 0]), np.array([15.0, 0, 0]),
                       np.array([6.0, -0.3, 0]), np.array([-15.0, 0, 0]),
                       np.array([-15.0, 0, 0]), 3.0, 0.8)
    inside, _ = certify_pair_violation(z[0, 0], u[0, 0], z[0, 1], u[0, 1], 3.0, 0.4, 1.0)
    assert inside
    # 0.6 m apart at s = 0.4: not closer than 0.6 - 1e-12, and not at s = 0
    assert not certify_pair_violation(z[0, 0], u[0, 0], z[0, 1], u[0, 1], 3.0, 0.4,
                                      0.6 - 1e-12)[0]
    assert not certify_pair_violation(z[0, 0], u[0, 0], z[0, 1], u[0, 1], 3.0, 0.0, 1.0)[0]


def test_obstacle_certificate_follows_the_moving_centre():
    # the obstacle moves 1 m/s along y: at t = 0.4 its centre is at (0, 0.4),
    # 0.1 m from the UAV at (0, 0.5); a static reading (0, 0) would say 0.5 m
    obstacle = ObstacleSpec(name="o", x=Expr.parse(0), y=Expr.parse("t"), radius=1.0,
                            h_min=0.0, h_max=10.0)
    z0 = np.array([-6.0, 0.5, 3.0, 15.0, 0.0, 0.0])
    u = np.array([15.0, 0.0, 0.0])
    assert certify_obstacle_violation(z0, u, 3.0, 0.0, 0.4, obstacle, 0.1 + 1e-9)[0]
    assert not certify_obstacle_violation(z0, u, 3.0, 0.0, 0.4, obstacle, 0.1 - 1e-9)[0]
    assert not certify_obstacle_violation(z0, u, 3.0, 0.0, 0.0, obstacle, 1.0)[0]
