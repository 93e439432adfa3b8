"""eta's gradient and form from the 9 directions of :func:`eta_basis` equal the full ones.

eta (21)/(35) depends on the inputs only through u(0) and z(N), so its
gradient and quadratic form are determined by 9 directions; the reduced
computation must agree with the 3N unit-vector differences (to rounding,
relative to the scale of the terms) on leaders and followers of the presets.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from gfc_verify.claims.accuracy import Laws, eta_basis, eta_form, eta_gradient
from gfc_verify.dmpc import simulate
from gfc_verify.scenario import load_preset


@pytest.mark.parametrize("preset", ["paper-4.1-leader", "paper-4.2-member", "paper-4.2-group"])
def test_reduced_eta_gradient_and_form_equal_the_full_ones(preset):
    scenario = load_preset(preset)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trace = simulate(scenario, steps=3)
    laws = Laws(trace, scenario)
    for i in trace.agent_ids.tolist()[:4]:
        law = laws.law(int(i))
        basis = eta_basis(law)
        assert basis is not None
        B, D = basis
        np.testing.assert_allclose(B @ D, np.eye(9), atol=1e-9)
        N = law.horizon
        f = laws.eta_of_u(1, int(i))
        Q_full = eta_form(f, N)
        Q = eta_form(f, N, basis)
        scale = np.abs(Q_full).max()
        np.testing.assert_allclose(Q, Q_full, atol=1e-8 * scale)
        u = trace.plan(1, int(i))[0]
        g_full = eta_gradient(f, u)
        g = eta_gradient(f, u, Q_full, basis)
        np.testing.assert_allclose(g, g_full, atol=1e-8 * max(np.abs(g_full).max(), 1.0))


def test_a_short_horizon_has_no_basis():
    class Law:
        horizon = 2

        class model:  # noqa: N801
            @staticmethod
            def rollout(z0, u):
                return np.zeros((u.shape[0] + 1, 6))

    assert eta_basis(Law()) is None
