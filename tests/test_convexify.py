"""The half-plane rule of gfc_verify.problems.convexify: inner approximation, no flip."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gfc_verify.problems.convexify import (
    ball_exclusion_rows,
    cylinder_exclusion_rows,
    tangent_normals,
)

coords = st.floats(-20, 20, allow_nan=False, allow_infinity=False)
points3 = arrays(np.float64, 3, elements=coords)
radii = st.floats(0.1, 10.0)
S3 = np.eye(3, 6)


def _row_margin(a, b, q):
    """Margin of the row a @ z >= b at the point q (z = [q; 0])."""
    return float(a @ np.concatenate([q, np.zeros(3)]) - b)


@given(points3, points3, points3, radii)
def test_normals_are_unit_vectors(q_hat, c, p_ref, r):
    n = tangent_normals(q_hat, c, np.float64(r), p_ref)
    assert abs(np.linalg.norm(n) - 1.0) < 1e-12


@given(points3, points3, points3, radii, points3)
def test_half_plane_is_an_inner_approximation(q_hat, c, p_ref, r, q):
    """Every point the half-plane admits is outside the ball: ||q - c|| >= r."""
    a, b = ball_exclusion_rows(q_hat, c, np.float64(r), S3, p_ref)
    n = a[:3]
    # Move q onto the half-plane's admitted side if needed, then check it.
    m = _row_margin(a, b, q)
    q_in = q + max(0.0, -m) * n
    assert _row_margin(a, b, q_in) >= -1e-9
    assert np.linalg.norm(q_in - c) >= r - 1e-9


@given(points3, points3, points3, radii)
def test_the_assumed_point_keeps_its_margin_when_it_is_outside(q_hat, c, p_ref, r):
    """Outside the ball the rule is the nearest-point one: the candidate keeps its true margin."""
    d = np.linalg.norm(q_hat - c)
    a, b = ball_exclusion_rows(q_hat, c, np.float64(r), S3, p_ref)
    if d >= r and d > 1e-9:
        assert abs(_row_margin(a, b, q_hat) - (d - r)) < 1e-9 * (1 + d)


@given(points3, st.floats(0.0, 0.999), points3, radii, st.floats(1.0001, 5.0))
def test_an_inside_assumed_point_gives_a_plane_on_the_current_positions_side(
    c, depth, direction, r, out
):
    """q_hat inside, p_ref outside: p_ref satisfies the row (the plane cannot flip)."""
    u = direction / max(np.linalg.norm(direction), 1e-9)
    if np.linalg.norm(direction) < 1e-6:
        u = np.array([1.0, 0.0, 0.0])
    p_ref = c + out * r * u
    # q_hat anywhere inside, including past the centre (negative multiples of u).
    q_hat = c - depth * r * u + 0.3 * depth * r * np.roll(u, 1)
    if np.linalg.norm(q_hat - c) >= r:
        return
    a, b = ball_exclusion_rows(q_hat, c, np.float64(r), S3, p_ref)
    assert _row_margin(a, b, p_ref) >= -1e-9 * (1 + r)
    # and the plane is tangent to the ball (inner approximation, tight somewhere)
    assert abs(a[:3] @ a[:3] - 1) < 1e-12


def test_the_pre_issue_9_rule_flips_past_the_centre():
    """Through the assumed point, a point past the centre puts the plane on the far side."""
    c, r = np.zeros(3), 3.5
    p_ref = np.array([-5.0, 0.01, 0.0])
    q_hat = np.array([2.3, 0.01, 0.0])  # inside, past the centre
    a_old, b_old = ball_exclusion_rows(q_hat, c, r, S3)
    a_new, b_new = ball_exclusion_rows(q_hat, c, r, S3, p_ref)
    assert _row_margin(a_old, b_old, p_ref) < -5  # the far side: p_ref excluded
    assert _row_margin(a_new, b_new, p_ref) >= 0  # the near side: p_ref admitted


def test_cylinder_rows_use_the_same_rule_in_the_plane():
    c = np.zeros((1, 2))
    q_hat = np.array([[2.3, 0.01]])
    p_ref = np.array([-5.0, 0.01])
    a, b = cylinder_exclusion_rows(q_hat, c, np.array([3.5]), np.eye(2, 6)[None], p_ref)
    assert float(a[0] @ np.array([-5.0, 0.01, 0, 0, 0, 0]) - b[0]) >= 0
    a0, b0 = cylinder_exclusion_rows(q_hat, c, np.array([3.5]), np.eye(2, 6)[None])
    assert float(a0[0] @ np.array([-5.0, 0.01, 0, 0, 0, 0]) - b0[0]) < 0


def test_agent_inside_the_region_gets_the_direction_it_would_leave_by():
    c, r = np.zeros(3), 3.0
    p_ref = np.array([1.0, 0.0, 0.0])  # inside
    q_hat = np.array([-0.5, 0.0, 0.0])  # inside, past the centre
    n = tangent_normals(q_hat, c, np.float64(r), p_ref)
    np.testing.assert_allclose(n, [1.0, 0.0, 0.0])
