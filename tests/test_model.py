"""eq. (1)-(3): the exact discretisation against its closed form."""

from __future__ import annotations

import control
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from gfc_verify.model import (
    BoxSets,
    LinearModel,
    continuous_matrices,
    discretise,
    zoh_closed_form,
)

taus = st.floats(0.05, 20.0)
periods = st.floats(0.01, 2.0)


@given(tau_v=taus, Ts=periods)
def test_discretisation_equals_closed_form(tau_v, Ts):
    G, H = discretise(tau_v, Ts)
    G_cf, H_cf = zoh_closed_form(tau_v, Ts)
    np.testing.assert_allclose(G, G_cf, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(H, H_cf, rtol=1e-10, atol=1e-12)


@given(tau_v=taus, Ts=periods)
def test_discretisation_equals_python_control_c2d(tau_v, Ts):
    # discretise computes the Van Loan exponential itself; python-control's
    # zoh c2d is the independent reference.
    A, B = continuous_matrices(tau_v)
    sys_d = control.c2d(control.ss(A, B, np.eye(6), np.zeros((6, 3))), Ts, method="zoh")
    G, H = discretise(tau_v, Ts)
    np.testing.assert_allclose(G, np.asarray(sys_d.A), atol=1e-10)
    np.testing.assert_allclose(H, np.asarray(sys_d.B), atol=1e-10)


@given(tau_v=taus, Ts=periods, v=st.floats(-15, 15))
def test_velocity_hold_is_an_equilibrium_of_the_velocity_loop(tau_v, Ts, v):
    # u = v keeps the velocity exactly and advances p by Ts*v: the terminal law (17).
    model = LinearModel.from_parameters(tau_v, Ts, (15.0,) * 3, (15.0,) * 3)
    z = np.array([1.0, 2.0, 3.0, v, -v, 0.5 * v])
    z1 = model.step(z, z[3:6])
    np.testing.assert_allclose(z1[3:6], z[3:6], atol=1e-12)
    np.testing.assert_allclose(z1[0:3], z[0:3] + Ts * z[3:6], atol=1e-9)


def test_rollout_matches_repeated_steps():
    model = LinearModel.from_parameters(3.0, 0.2, (15.0,) * 3, (15.0,) * 3)
    rng = np.random.default_rng(0)
    u = rng.normal(size=(7, 3))
    z = model.rollout(np.zeros(6), u)
    for k in range(7):
        np.testing.assert_allclose(z[k + 1], model.step(z[k], u[k]))


def test_box_sets_are_per_component():
    boxes = BoxSets((1.0, 2.0, 3.0), (1.0, 1.0, 1.0))
    assert boxes.contains_state(np.array([0, 0, 0, 1.0, -2.0, 3.0]))
    assert not boxes.contains_state(np.array([0, 0, 0, 1.0, -2.1, 0.0]))
    assert not boxes.contains_input(np.array([0.0, 1.5, 0.0]))
