"""gfc_verify.solve_methods: every registered solve method, walked.

Each available method solves the same Problem 2 instances to CVXPY's own
optimum (the ``"dpp"`` method, an independent path through CVXPY's chain)
within the solver's tolerance, reports an infeasible instance as a status,
and the names every other module lists are the registry's.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gfc_verify import bench
from gfc_verify import solve_methods as methods
from gfc_verify.problems import solver
from gfc_verify.scenario import schema
from tests.test_certify import _fixed_data, leader_problem

AVAILABLE = [m for m in methods.METHODS.values() if m.available()]


def _reference(prob, data) -> tuple[str, float, np.ndarray]:
    prob.set_data(data)
    status, _ = solver.solve_status(prob.problem, warm_start=False, method="dpp")
    return status, float(prob.problem.value), prob.u.value.copy()


@pytest.mark.parametrize("method", AVAILABLE, ids=lambda m: m.name)
def test_every_method_solves_problem_2_to_the_same_optimum(method):
    prob = leader_problem()
    for shift in (0.0, 0.5, -1.0):
        base = _fixed_data()
        data = dataclasses.replace(base, z_ref=base.z_ref + [shift, shift, 0, 0, 0, 0])
        st_ref, value_ref, _ = _reference(prob, data)
        prob.set_data(data)
        status = method.solve(prob.problem, warm_start=False)
        assert isinstance(status, str) and status == st_ref == "optimal"
        # the same optimum to the stopping rule (1e-8 gap) of both solves
        assert float(prob.problem.value) == pytest.approx(value_ref, rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("method", AVAILABLE, ids=lambda m: m.name)
def test_every_method_reports_infeasibility_as_a_status(method):
    """The obstacle sits on the initial position: (22.g) cannot hold; a status, no raise."""
    prob = leader_problem()
    base = _fixed_data()
    data = dataclasses.replace(base, obs_centre=base.z_hat[None, :, 0:2].copy())
    prob.set_data(data)
    status, _ = solver.solve_status(prob.problem, warm_start=False, method=method.name)
    assert status in ("infeasible", "infeasible_inaccurate", "solver_error")


def test_the_names_are_the_registrys_everywhere():
    assert schema.SOLVE_METHODS == solver.METHODS == methods.NAMES
    assert tuple(methods.METHODS) == methods.NAMES  # the leaf names the registry, in order
    assert set(methods.NAMES) <= set(bench.METHODS)
    default = {f.name: f.default for f in dataclasses.fields(schema.ControllerSpec)}
    assert default["solve_method"] == methods.DEFAULT_METHOD == solver.DEFAULT_METHOD
    assert methods.DEFAULT_METHOD in methods.NAMES
    for name, m in methods.METHODS.items():
        assert m.name == name and isinstance(m, methods.SolveMethod)


def test_an_unknown_or_unavailable_method_is_refused(monkeypatch):
    with pytest.raises(ValueError, match="solve method must be one of"):
        methods.get_method("fast")
    monkeypatch.setattr(methods, "find_spec", lambda name: None)
    qoco = [m.name for m in methods.METHODS.values() if m.qoco]
    assert qoco
    for name in qoco:
        with pytest.raises(ValueError, match="pip install qoco"):
            methods.get_method(name)
