"""gfc_verify.claims.accuracy and the error-bound part of summarise: identities and containment.

The bounds are checked against what they bound: on every solved row of two
pinned scenarios (a leader pair, a leader + member follower) the tight
re-solve of the same problem lies within the recorded value plus or minus
the bound derived from the default solve.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from gfc_verify.certify import tight_resolve
from gfc_verify.claims.accuracy import (
    Laws,
    cost_bounds,
    eta_bounds,
    eta_form,
    input_form,
    plan_residuals,
    solve_gaps,
)
from gfc_verify.claims.premises import solved
from gfc_verify.claims.verdict import summarise
from gfc_verify.dmpc import simulate
from gfc_verify.scenario import load_scenario
from gfc_verify.tolerances import SOLVER_SETTINGS, TIGHT_SOLVER_SETTINGS, tight_solves

COUNTEREXAMPLES = Path(__file__).parent / "counterexamples"


@functools.cache
def run(name: str, tight: bool = False):
    scenario = load_scenario(COUNTEREXAMPLES / name)
    with warnings.catch_warnings(), tight_solves(tight):
        warnings.simplefilter("ignore")
        return simulate(scenario), scenario


# ------------------------------------------------------------------ summarise
def test_summarise_without_a_bound_is_the_tolerance_verdict():
    r = summarise("c", "s", np.array([2.0, 5e-7, 3.0]), 1e-6)
    assert r.verdict == "within_precision" and r.error_bound == r.tolerance == 1e-6


def test_a_violation_must_exceed_its_bound():
    m = np.array([-0.5, 2.0])
    wide = summarise("c", "s", m, 1e-6, error_bound=np.array([1.0, 1.0]))
    assert wide.verdict == "within_precision" and wide.violations == 0
    assert wide.error_bound == 1.0 and wide.tolerance == 1e-6
    narrow = summarise("c", "s", m, 1e-6, error_bound=0.1)
    assert narrow.verdict == "violated" and narrow.violations == 1


def test_the_tolerance_is_the_floor_of_the_bound_and_nan_falls_back_to_it():
    m = np.array([-0.5, 2.0])
    r = summarise("c", "s", m, 1.0, error_bound=np.array([1e-9, np.nan]))
    assert r.verdict == "within_precision" and r.error_bound == 1.0
    held = summarise("c", "s", np.array([3.0]), 1.0, error_bound=2.5)
    assert held.verdict == "holds"
    assert summarise("c", "s", np.array([2.0]), 1.0, error_bound=2.5).verdict == \
        "within_precision"


# ---------------------------------------------------------- quadratic forms
@pytest.mark.parametrize("name", ["eta_nonpositive.toml", "formation_bound-member.toml"])
def test_input_form_and_eta_form_are_the_quadratic_parts(name):
    """J(u+d) + J(u-d) - 2J(u) = 2 d'Md (J priced by the CVXPY model), and eta's with Q."""
    trace, scenario = run(name)
    laws = Laws(trace, scenario)
    rng = np.random.default_rng(0)
    for i in trace.agent_ids.tolist():
        law = laws.law(i)
        k = 1
        law.problem.set_data(trace.problem_data(k, i))
        data = trace.problem_data(k, i)

        def J(u, law=law, data=data):
            return law.problem.evaluate(u, law.model.rollout(data.z0, u))[0]

        M = input_form(law)
        f = laws.eta_of_u(k, i)
        Q = eta_form(f, law.horizon)
        u = rng.normal(size=(law.horizon, 3))
        d = rng.normal(size=(law.horizon, 3))
        dd = d.ravel()
        assert math.isclose(J(u + d) + J(u - d) - 2 * J(u), 2 * dd @ M @ dd, rel_tol=1e-7)
        assert math.isclose(f(u + d) + f(u - d) - 2 * f(u), 2 * dd @ Q @ dd, rel_tol=1e-7,
                            abs_tol=1e-9)
        assert np.linalg.eigvalsh(M).min() >= law.problem.rho * (1 - 1e-12)


# ------------------------------------------------------------- containment
@pytest.mark.parametrize("name", ["eta_nonpositive.toml", "formation_bound-member.toml"])
def test_the_tight_resolve_lies_within_the_default_bounds(name):
    trace, scenario = run(name)
    laws = Laws(trace, scenario)
    ids = trace.agent_ids
    eb, cb = eta_bounds(trace, scenario, ids, laws), cost_bounds(trace)
    ok = solved(trace)
    n = 0
    for k, a in np.argwhere(ok):
        i = int(ids[a])
        law = laws.law(i)
        law.problem.set_data(trace.problem_data(k, i))
        t = tight_resolve(law.problem)
        if t.status != "optimal":  # 1e-10 not reached: refinement counts it as failed
            continue
        # the tight value is itself within its own stopping rule of the optimum
        own = TIGHT_SOLVER_SETTINGS["tol_gap_abs"] + TIGHT_SOLVER_SETTINGS["tol_gap_rel"] * abs(
            t.value)
        assert abs(t.value - trace.cost[k, a]) <= cb[k, a] + own
        eta_t = laws.eta_of_u(int(k), i)(t.u)
        assert abs(eta_t - trace.eta[k, a]) <= eb[k, a] + laws.eta_error(int(k), i, t.u, own)
        n += 1
    assert n >= 10


def test_the_recorded_gap_is_what_the_solve_reported_and_a_tight_run_reports_less():
    trace, _ = run("eta_nonpositive.toml")
    tight, _ = run("eta_nonpositive.toml", tight=True)
    ok = solved(trace)
    gap = solve_gaps(trace)[ok]
    stop = SOLVER_SETTINGS["tol_gap_abs"] + SOLVER_SETTINGS["tol_gap_rel"] * np.abs(
        trace.cost[ok])
    assert np.all(gap <= stop * (1 + 1e-9)) and np.all(gap >= 0)
    okt = solved(tight)
    stop_t = (TIGHT_SOLVER_SETTINGS["tol_gap_abs"]
              + TIGHT_SOLVER_SETTINGS["tol_gap_rel"] * np.abs(tight.cost[okt]))
    assert np.all(solve_gaps(tight)[okt] <= stop_t * (1 + 1e-9))
    assert np.all(np.isfinite(plan_residuals(trace, trace.agent_ids)[ok]))


def test_a_trace_without_the_record_falls_back_to_the_stopping_rule():
    trace, _ = run("eta_nonpositive.toml")
    old = dataclasses.replace(trace, solve_gap=np.zeros((0, 0)), solve_residual=np.zeros((0, 0)))
    ok = solved(old)
    stop = SOLVER_SETTINGS["tol_gap_abs"] + SOLVER_SETTINGS["tol_gap_rel"] * np.abs(old.cost)
    assert np.allclose(solve_gaps(old)[ok], stop[ok])
    assert np.all(plan_residuals(old, old.agent_ids)[ok] == SOLVER_SETTINGS["tol_feas"])


def _quadratic(f, u0):
    """Gradient g and form Q of a quadratic f at u0: f(u0 + d) = f(u0) + g.d + d'Qd."""
    n = u0.size
    e = np.eye(n)

    def fx(x):
        return float(f(x.reshape(u0.shape)))

    x0 = u0.ravel()
    g = np.array([(fx(x0 + e[a]) - fx(x0 - e[a])) / 2 for a in range(n)])
    Q = np.array([[(fx(x0 + e[a] + e[b]) - fx(x0 + e[a] - e[b]) - fx(x0 - e[a] + e[b])
                    + fx(x0 - e[a] - e[b])) / 8 for b in range(n)] for a in range(n)])
    return g, (Q + Q.T) / 2


@pytest.mark.parametrize("name", ["eta_nonpositive.toml", "eta_nonpositive-member.toml"])
def test_the_eta_error_bound_covers_every_pair_in_its_ellipsoid(name):
    # the bound's statement: d'Md <= gap  =>  |eta(u + d) - eta(u)| <= eta_error(u, gap),
    # for any u.  At a stationary point of eta only the quadratic term can pay for it.
    trace, scenario = run(name)
    laws = Laws(trace, scenario)
    rng = np.random.default_rng(0)
    ok = solved(trace)
    for a in range(trace.cost.shape[1]):
        k = int(np.flatnonzero(ok[:, a])[0])
        i = int(trace.agent_ids[a])
        f = laws.eta_of_u(k, i)
        M = laws.metric(i)[0]
        u_rec = trace.plan(k, i)[0]
        g, Q = _quadratic(f, u_rec)
        u_stat = u_rec - (0.5 * np.linalg.pinv(Q) @ g).reshape(u_rec.shape)
        pairs = [(u_stat, u_rec - u_stat)]
        pairs += [(u_rec, rng.normal(size=u_rec.shape)) for _ in range(5)]
        for u, d in pairs:
            gap = float(d.ravel() @ M @ d.ravel())
            diff = abs(float(f(u + d)) - float(f(u)))
            assert diff <= laws.eta_error(k, i, u, gap), (name, k, i)
        # the crafted pair: eta's gradient vanishes at u_stat, the change is all quadratic
        d = (u_rec - u_stat).ravel()
        assert abs(d @ Q @ d) > 1e3 * np.linalg.norm(_quadratic(f, u_stat)[0]) * np.linalg.norm(d)
