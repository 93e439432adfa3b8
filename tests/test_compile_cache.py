"""One compile per structure: identical problems share a conic map, and it solves them alike."""

from __future__ import annotations

import numpy as np
import pytest

from gfc_verify.dmpc import make_law
from gfc_verify.laws.common import build_model
from gfc_verify.problems import compile_cache
from gfc_verify.problems.compile_cache import cache_info, compiled, conic_map, structure_key
from gfc_verify.problems.compiled import CompiledProblem, ConicMap
from gfc_verify.problems.solver import METHODS, solve_status
from gfc_verify.solve_methods import get_method
from tests.helpers import run, scenario


@pytest.fixture(autouse=True)
def _fresh_cache(monkeypatch):
    # these tests count CVXPY's compiles: no stored map (.map_store) stands in for one
    monkeypatch.setenv("GFC_VERIFY_CACHE_DIR", "")
    compile_cache.clear()
    yield
    compile_cache.clear()


def _leader(*overrides, agent_id=1):
    s = scenario("two_leaders", *overrides)
    return make_law(s, build_model(s), agent_id).problem


def test_identical_agents_share_one_compile():
    a, b = _leader(agent_id=1), _leader(agent_id=2)  # two leaders, one neighbour each
    assert structure_key(a.problem) == structure_key(b.problem)
    assert compiled(a.problem).map is compiled(b.problem).map
    assert cache_info()["misses"] == 1 and cache_info()["hits"] == 1
    # ... and an identical scenario built again (the next hunt example) too
    assert compiled(_leader(agent_id=1).problem).map is compiled(a.problem).map
    assert cache_info()["misses"] == 1


@pytest.mark.parametrize("override", [
    "controller.rho=0.2",                   # a constant weight
    'controller.drop=["(22.g)"]',           # a drop set
    "controller.N=4",                       # the horizon
])
def test_a_different_structure_or_constant_is_another_compile(override):
    a, b = _leader(), _leader(override)
    assert structure_key(a.problem) != structure_key(b.problem)
    assert compiled(a.problem).map is not compiled(b.problem).map


def test_parameter_values_are_no_part_of_the_key():
    prob = _leader()
    key = structure_key(prob.problem)
    for k in (1, 5, 9):
        prob.set_data(run("two_leaders").problem_data(k, 1))
        assert structure_key(prob.problem) == key


@pytest.mark.parametrize("method", [m for m in METHODS if m != "dpp"])
def test_cached_and_fresh_compiles_give_the_same_solutions(method):
    trace = run("two_leaders")
    a = _leader(agent_id=1)
    b = _leader(agent_id=2)
    shared = compiled(a.problem).map
    fresh = CompiledProblem(b.problem)  # b's own compile, not the cache's
    cached = CompiledProblem(b.problem, shared)
    assert fresh.map is not shared
    for k in range(1, trace.n_steps, 4):
        b.set_data(trace.problem_data(k, 2))
        sols = []
        for comp in (fresh, cached):
            status = comp.solve(method=get_method(method))
            sols.append((status, b.problem.value, None if b.u.value is None else b.u.value.copy()))
        (st_f, v_f, u_f), (st_c, v_c, u_c) = sols
        assert st_c == st_f
        if u_f is not None:
            # the same problem data up to CVXPY's ordering: equal to rounding
            assert v_c == pytest.approx(v_f, rel=1e-9)
            np.testing.assert_allclose(u_c, u_f, rtol=1e-7, atol=1e-7)


def test_a_map_refuses_a_problem_of_another_shape():
    a, b = _leader(), _leader("controller.N=4")
    with pytest.raises(ValueError, match="another structure"):
        CompiledProblem(b.problem, compiled(a.problem).map)


def test_the_cache_is_bounded(monkeypatch):
    monkeypatch.setattr(compile_cache, "MAX_ENTRIES", 2)
    for rho in ("0.1", "0.2", "0.3"):
        conic_map(_leader(f"controller.rho={rho}").problem, ConicMap)
    assert cache_info()["size"] == 2
    assert cache_info()["misses"] == 3
    # a solve through an evicted map still works: it is held by its problem
    prob = _leader("controller.rho=0.1")
    prob.set_data(run("two_leaders").problem_data(3, 1))
    assert solve_status(prob.problem)[0] == "optimal"
