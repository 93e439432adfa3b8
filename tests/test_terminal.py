"""Properties of the terminal ingredients, eq. (16)-(20) (gfc_verify.terminal)."""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gfc_verify.model import discretise
from gfc_verify.terminal import (
    analyse_terminal,
    dare_terminal,
    lambda_matrix,
    sdp_certificate,
    velocity_hold_gain,
)

# The paper's data (Section 4): tau_v = 3, Ts = 0.2, alpha = 1, rho = 0.1.
TAU_V, TS, ALPHA, RHO = 3.0, 0.2, 1.0, 0.1
G, H = discretise(TAU_V, TS)
P_LEADER = np.diag([100.0] * 3 + [20.0] * 3)
P_FOLLOWER = np.diag([120.0] * 3 + [20.0] * 3)
I3, Z3 = np.eye(3), np.zeros((3, 3))

entries = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
weights = st.floats(0.01, 10.0)
gains = arrays(np.float64, (3, 6), elements=entries)
squares = arrays(np.float64, (6, 6), elements=entries)


def spd(M: np.ndarray) -> np.ndarray:
    """An SPD matrix by construction: M M^T + I."""
    return M @ M.T + np.eye(M.shape[0])


@functools.cache
def hold_certificate():
    """The SDP for K_hold on the paper's data (solved once for several tests)."""
    return sdp_certificate(G, H, ALPHA, RHO, velocity_hold_gain())


@functools.cache
def paper_dare():
    return dare_terminal(G, H, ALPHA, RHO)


@settings(deadline=None, max_examples=30)
@given(K=gains, M=squares, alpha=weights, rho=weights, extra=st.floats(0.0, 5.0))
def test_lambda_matches_explicit_expansion(K, M, alpha, rho, extra):
    P = spd(M)
    expanded = (
        (alpha + extra) * np.eye(6)
        + rho * K.T @ K
        + G.T @ P @ G
        + G.T @ P @ H @ K
        + K.T @ H.T @ P @ G
        + K.T @ H.T @ P @ H @ K
        - P
    )
    lam = lambda_matrix(G, H, K, P, alpha, rho, extra_diagonal=extra)
    scale = 1.0 + np.abs(expanded).max()
    np.testing.assert_allclose(lam, expanded, rtol=0, atol=1e-12 * scale)
    np.testing.assert_array_equal(lam, lam.T)


@settings(deadline=None, max_examples=30)
@given(tau_v=st.floats(0.1, 20.0), Ts=st.floats(0.01, 1.0))
def test_velocity_hold_closed_loop_is_exact(tau_v, Ts):
    Gd, Hd = discretise(tau_v, Ts)
    expected = np.block([[I3, Ts * I3], [Z3, I3]])
    np.testing.assert_allclose(Gd + Hd @ velocity_hold_gain(), expected, rtol=0, atol=1e-12)


def test_velocity_hold_gain_reads_velocity():
    dz = np.arange(1.0, 7.0)
    np.testing.assert_array_equal(velocity_hold_gain() @ dz, dz[3:])


@settings(deadline=None, max_examples=30)
@given(M=squares, alpha=weights, rho=weights, extra=st.floats(0.0, 5.0))
def test_position_block_under_hold_is_alpha_for_every_P(M, alpha, rho, extra):
    P = spd(M)
    lam = lambda_matrix(G, H, velocity_hold_gain(), P, alpha, rho, extra_diagonal=extra)
    np.testing.assert_allclose(
        lam[:3, :3], (alpha + extra) * I3, rtol=0, atol=1e-12 * np.abs(P).max()
    )
    # Rayleigh quotient on the position block: lambda_max >= alpha + extra.
    assert np.linalg.eigvalsh(lam)[-1] >= (alpha + extra) * (1 - 1e-9)


@pytest.mark.parametrize("P", [P_LEADER, P_FOLLOWER], ids=["P100", "P120"])
def test_paper_P_makes_lambda_indefinite_under_hold(P):
    eig = analyse_terminal(G, H, P, ALPHA, RHO).lambda_eig_hold
    # Per axis Lambda = [[alpha, Ts p], [Ts p, alpha + rho + Ts^2 p]] (p = P_pos).
    p = P[0, 0]
    block = np.array([[ALPHA, TS * p], [TS * p, ALPHA + RHO + TS**2 * p]])
    np.testing.assert_allclose(eig, np.repeat(np.linalg.eigvalsh(block), 3), rtol=1e-12)
    assert eig[0] < 0 < eig[-1]


@settings(deadline=None, max_examples=15)
@given(alpha=weights, rho=weights, extra=st.floats(0.0, 5.0))
def test_dare_residual_and_lambda_vanish(alpha, rho, extra):
    d = dare_terminal(G, H, alpha, rho, extra_diagonal=extra)
    scale = np.abs(d.P).max()
    assert d.dare_residual <= 1e-9 * scale
    lam = lambda_matrix(G, H, d.K, d.P, alpha, rho, extra_diagonal=extra)
    np.testing.assert_allclose(lam, 0.0, atol=1e-9 * scale)
    assert np.all(np.abs(d.lambda_eig_lqr) <= 1e-9 * scale)
    assert np.max(np.abs(np.linalg.eigvals(G + H @ d.K))) < 1.0


@settings(deadline=None, max_examples=10)
@given(alpha=weights, rho=weights)
def test_dare_equals_python_controls(alpha, rho):
    import control

    d = dare_terminal(G, H, alpha, rho)
    X, _, F = control.dare(G, H, alpha * np.eye(6), rho * np.eye(3))
    scale = np.abs(d.P).max()
    np.testing.assert_allclose(d.P, X, atol=1e-9 * scale)
    np.testing.assert_allclose(d.K, -np.asarray(F), atol=1e-8 * max(1.0, np.abs(F).max()))


@settings(deadline=None, max_examples=30)
@given(K=gains)
def test_lambda_at_dare_is_gain_regret(K):
    # Completing the square in the DARE: Lambda(P_dare, K) = dK^T (R + H^T P H) dK.
    d = paper_dare()
    dK = K - d.K
    regret = dK.T @ (RHO * I3 + H.T @ d.P @ H) @ dK
    lam = lambda_matrix(G, H, K, d.P, ALPHA, RHO)
    np.testing.assert_allclose(lam, regret, rtol=0, atol=1e-9 * (1 + np.abs(regret).max()))


def test_dare_lambda_under_hold_is_psd_rank_three():
    eig = paper_dare().lambda_eig_hold
    assert np.all(eig >= -1e-12)
    np.testing.assert_allclose(eig[:3], 0.0, atol=1e-12)
    assert np.all(eig[3:] > 1.0)


def test_sdp_certifies_alpha_for_hold_on_paper_data():
    cert = hold_certificate()
    assert cert.lower_bound_status == "optimal"
    assert abs(cert.lower_bound - ALPHA) <= 1e-5
    assert cert.status in ("optimal", "optimal_inaccurate")
    # The primal approaches the same infimum from above but cannot attain it
    # (P_star grows without bound), so it stops slightly above alpha.
    assert ALPHA - 1e-6 <= cert.s_star <= ALPHA + 1e-2
    assert abs(cert.witness_lambda_max - cert.s_star) <= 1e-5
    assert cert.spectral_radius == pytest.approx(1.0, abs=1e-12)
    assert cert.answer.startswith("No")


def test_sdp_bound_moves_with_extra_diagonal():
    cert = sdp_certificate(G, H, ALPHA, RHO, velocity_hold_gain(), extra_diagonal=2.0)
    assert abs(cert.lower_bound - (ALPHA + 2.0)) <= 1e-5


@settings(deadline=None, max_examples=30)
@given(M=squares)
def test_sdp_lower_bound_holds_for_random_P(M):
    P = spd(M)
    lam_max = np.linalg.eigvalsh(lambda_matrix(G, H, velocity_hold_gain(), P, ALPHA, RHO))[-1]
    assert lam_max >= hold_certificate().lower_bound - 1e-6


@pytest.mark.parametrize("b", [1e1, 1e2, 1e3, 1e4])
def test_documented_sequence_approaches_alpha(b):
    # P = [[2, -b], [-b, b^2 + 1]] per axis satisfies P >= I and drives
    # lambda_max(Lambda(P, K_hold)) down to alpha: the infimum is alpha.
    P = np.kron(np.array([[2.0, -b], [-b, b * b + 1.0]]), I3)
    assert np.linalg.eigvalsh(P - np.eye(6))[0] >= -1e-9 * b * b
    lam_max = np.linalg.eigvalsh(lambda_matrix(G, H, velocity_hold_gain(), P, ALPHA, RHO))[-1]
    # Per axis Lambda = [[alpha, c], [c, d]] with c = 2 Ts, d = alpha + rho + 2 Ts^2 - 2 Ts b,
    # so alpha <= lambda_max <= alpha + c^2 / (alpha - d).
    c, d = 2 * TS, ALPHA + RHO + 2 * TS**2 - 2 * TS * b
    assert ALPHA <= lam_max <= ALPHA + c * c / (ALPHA - d) + 1e-12


def test_sdp_finds_witness_for_lqr_gain():
    d = paper_dare()
    # Solver-free witness: Lambda(cP_dare) = Q + c L(P_dare) = (1 - c) Q <= -alpha I
    # for c >= 2, and c >= 1/lambda_min(P_dare) gives c P_dare >= I.
    c = max(2.0, 1.0 / np.linalg.eigvalsh(d.P)[0])
    assert np.linalg.eigvalsh(c * d.P)[0] >= 1.0 - 1e-12
    assert np.linalg.eigvalsh(lambda_matrix(G, H, d.K, c * d.P, ALPHA, RHO))[-1] <= -ALPHA + 1e-9

    cert = sdp_certificate(G, H, ALPHA, RHO, d.K)
    assert cert.status == "optimal"
    assert cert.s_star == pytest.approx(-ALPHA, abs=1e-6)
    assert cert.P_star is not None
    assert np.linalg.eigvalsh(cert.P_star)[0] >= 1.0 - 1e-6
    assert cert.witness_lambda_max <= 1e-6
    assert cert.lower_bound == -np.inf
    assert cert.spectral_radius < 1.0
    assert cert.answer.startswith("Yes")


def test_sdp_rejects_nonpositive_weight():
    with pytest.raises(ValueError):
        sdp_certificate(G, H, 0.0, RHO, velocity_hold_gain())


def _builtin_only(x) -> bool:
    if isinstance(x, dict):
        return all(isinstance(k, str) and _builtin_only(v) for k, v in x.items())
    if isinstance(x, list):
        return all(_builtin_only(v) for v in x)
    return type(x) in (float, str)


def test_analysis_to_dict_is_json():
    analysis = analyse_terminal(G, H, P_LEADER, ALPHA, RHO)
    d = analysis.to_dict()
    assert _builtin_only(d)
    json.dumps(d, allow_nan=False)
    assert d["sdp_hold"]["lower_bound"] == pytest.approx(ALPHA, abs=1e-5)
    assert d["lambda_max_position_block_hold"] == pytest.approx(ALPHA, rel=1e-12)
    np.testing.assert_allclose(d["closed_loop_moduli_hold"], 1.0, atol=1e-12)
