"""gfc_verify.claims.refine: refinement order and counts, certification that can fail.

Each certificate is shown to fail on a crafted row that is not violated
(a "violated" result pointing at a row where the claim holds), so that a
``certified = True`` means the re-check looked at the row and found it
violated, not that it could not fail.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from gfc_verify import certify
from gfc_verify.claims import check_all
from gfc_verify.claims.premises import solved
from gfc_verify.claims.refine import Refiner, refine_deciding, refine_rows
from gfc_verify.claims.registry import certify_result
from gfc_verify.claims.theorem2 import state_compatibility
from gfc_verify.claims.verdict import ClaimResult
from gfc_verify.cli import main
from gfc_verify.dmpc import simulate
from gfc_verify.hunt import worst_of
from gfc_verify.scenario import load_scenario

COUNTEREXAMPLES = Path(__file__).parent / "counterexamples"


@functools.cache
def run(name: str):
    scenario = load_scenario(COUNTEREXAMPLES / name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate(scenario), scenario


def test_refinement_takes_the_deciding_row_first_and_respects_the_limit():
    margins = np.array([-5.0, 0.5, -0.2, 3.0, -8e-4, 1e-6])
    # rows 1, 2: the solve's bound dominates; row 4: floor-only but near its edge;
    # row 5: |m| + 2 bound inside the floor, so no re-solve can move it
    bound = np.array([0.1, 1.0, 1.0, 0.1, 2e-4, 1e-9])
    seen = []

    def resolve(r):
        seen.append(r)
        return {0: (-5.0, 0.01), 1: (0.6, 0.01), 2: (-0.2, 1.0)}.get(r)

    m, b, info = refine_rows(margins, 1e-3, bound, None, resolve, limit=3)
    assert seen == [0, 1, 2]  # deciding, then derived-bound rows by |m| / bound
    assert info["refined"] == 3 and info["changed_class"] == 1  # row 1 -> holds
    assert m[1] == 0.6 and b[1] == 0.01 and margins[1] == 0.5  # copies
    seen.clear()
    m, b, info = refine_rows(margins, 1e-3, bound, None, resolve, limit=5)
    assert seen == [0, 1, 2, 4]  # row 3 holds; row 4 floor-only: last; row 5 skipped
    assert info["refine_failed"] == 1 and info["refined"] == 3  # row 4's re-solve failed


def test_premise_rows_only_are_refined():
    seen = []
    refine_rows(np.array([-1.0, -2.0]), 1e-3, 0.0, np.array([True, False]),
                lambda r: seen.append(r), limit=5)
    assert seen == [0]


def test_a_loose_solve_leaves_its_row_undecided_until_refined():
    """A solve that reported a gap of 1e3 cannot decide eta's sign; the tight re-solve can."""
    trace, scenario = run("eta_nonpositive.toml")
    base = worst_of(check_all(trace, scenario), "eta_nonpositive")
    k, a = base.where["k"], trace.index(base.where["agent"])
    gap, err = trace.solve_gap.copy(), trace.solve_cost_error.copy()
    gap[k, a] = err[k, a] = 1e3
    loose = dataclasses.replace(trace, solve_gap=gap, solve_cost_error=err)
    plain = worst_of(check_all(loose, scenario), "eta_nonpositive")
    assert plain.violations == base.violations - 1
    refined = worst_of(check_all(loose, scenario, refine=True), "eta_nonpositive")
    assert refined.extra["refined"] >= 1 and refined.extra["changed_class"] >= 1
    assert refined.violations == base.violations
    row = refined.extra["refined_rows"][0]
    assert (row["k"], row["agent"], row["before"], row["after"]) == (
        k, base.where["agent"], "within_precision", "violated")
    assert refined.certified is True


def _crafted(trace, claim, where, scope="leaders"):
    return ClaimResult(claim=claim, scope=scope, holds=False, verdict="violated",
                       worst_margin=-1.0, where=where, violations=1, tolerance=1e-5, n_checked=1)


def test_certificates_fail_where_the_row_is_not_violated():
    trace, scenario = run("eta_nonpositive.toml")
    ref = Refiner(trace, scenario)
    ok = solved(trace)
    k, a = np.argwhere(ok & (trace.eta < 0))[0]
    i = int(trace.agent_ids[a])
    cases = [
        ("eta_nonpositive", {"k": int(k), "agent": i}),
        ("collision_safety", {"k": 0, "agent": 1, "other": 2}),
        ("recursive_feasibility", {"k": 3, "agent": 1, "label": "(22.d)"}),
        ("position_compatibility", {"k": 3, "agent": 1, "l": 1, "label": "(12)", "other": 2}),
    ]
    for claim, where in cases:
        r = certify_result(_crafted(trace, claim, where), trace, scenario, ref)
        assert r.certified is False, (claim, r.certified_by)
        assert r.certified_by


def test_a_violated_claim_of_the_pinned_files_is_certified_and_holds_is_left_alone():
    trace, scenario = run("collision_safety.toml")
    results = check_all(trace, scenario, refine=True)
    col = worst_of(results, "collision_safety")
    assert col.verdict == "violated" and col.certified is True
    assert all(r.certified is None for r in results if r.verdict != "violated")
    assert all("refined" in r.extra and "changed_class" in r.extra for r in results)


def test_run_table_marks_certified_violations_and_no_refine_skips_them(tmp_path, capsys):
    path = str(COUNTEREXAMPLES / "collision_safety.toml")
    assert main(["run", path, "--no-plots", "--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert "err. bound" in out and "violated*" in out and "* certified" in out
    report = json.loads((tmp_path / "a" / "report.json").read_text())
    claims = {c["claim"]: c for c in report["claims"]}
    assert claims["collision_safety"]["certified"] is True
    assert all("error_bound" in c for c in report["claims"])
    assert main(["run", path, "--no-plots", "--no-refine", "--quiet",
                 "--out", str(tmp_path / "b")]) == 0
    plain = json.loads((tmp_path / "b" / "report.json").read_text())
    cb = {c["claim"]: c for c in plain["claims"]}["collision_safety"]
    assert cb["certified"] is None and "refined" not in cb["extra"]
    assert plain["solver"]["refine"] is False and report["solver"]["settings"] == "default"


def test_a_certificate_that_cannot_be_computed_is_reported_not_raised():
    trace, scenario = run("obstacle_safety.toml")
    bad = _crafted(trace, "obstacle_safety", {"k": 1, "agent": 1, "obstacle": "no-such"})
    r = certify_result(bad, trace, scenario, Refiner(trace, scenario))
    assert r.certified is None and r.certified_by.startswith("certification failed: ValueError")


# ------------------------------------------- constraint rows decided at the floor
def test_refine_deciding_follows_the_deciding_row_while_it_is_violated():
    margins = np.array([-5.0, -3.0, -1.0, 2.0])
    seen = []

    def resolve(r):
        seen.append(r)
        return {0: (1.0, 0.0), 1: (-2.5, 0.0), 2: (-1.0, 0.0)}[r]

    m, _, info = refine_deciding(margins, 1e-3, 0.0, None, resolve, limit=5)
    # row 0 re-solves to 1.0, row 1 then decides and stays violated once re-solved
    assert seen == [0, 1] and m[0] == 1.0 and m[1] == -2.5
    assert info["refined"] == 2 and info["changed_class"] == 1
    seen.clear()
    _, _, info = refine_deciding(margins, 1e-3, 0.0, None,
                                 lambda r: (seen.append(r), (1.0, 0.0))[1], limit=2)
    assert seen == [0, 1] and info["unrefined_deciding"] is True  # row 2 left as solved


def _state_fixture():
    """A member-follower trace and one solved follower row of (30) to push out of its cone."""
    trace, scenario = run("formation_bound-member.toml")
    ok = solved(trace)
    followers = [int(i) for i in trace.agent_ids
                 if trace.law[trace.index(int(i))] != "leader"
                 and trace.data[f"z_hat_form@{int(i)}"].shape[1]]
    i = followers[0]
    a = trace.index(i)
    k = int(np.flatnonzero(ok[:, a] & (trace.compat["nu"][:, a, 0] > 1e-3))[1])
    return trace, scenario, i, a, k


def _pushed_out(trace, a, k, excess):
    """The recorded plan at (k, a) moved so that its (30) row l = 1 is violated by ``excess``."""
    zp = trace.z_plan.copy()
    dev = zp[k, a, 1] - trace.z_assumed[k, a, 1]
    n = np.linalg.norm(dev)
    unit = dev / n if n > 0 else np.eye(6)[0]
    zp[k, a, 1] = trace.z_assumed[k, a, 1] + unit * (trace.compat["nu"][k, a, 0] + excess)
    return dataclasses.replace(trace, z_plan=zp)


def test_a_floor_violation_of_a_sloppy_plan_is_refined_away_and_not_certified():
    """A plan 2e-5 outside (30) (twice the floor, a solver's residual): violated unrefined,
    not once the row is re-solved tightly, and never certified on the sloppy plan."""
    trace, scenario, i, a, k = _state_fixture()
    sloppy = _pushed_out(trace, a, k, 2e-5)
    plain = state_compatibility(sloppy, scenario, [i], "group x")
    assert plain.verdict == "violated" and plain.where["k"] == k
    ref = Refiner(sloppy, scenario)
    refined = state_compatibility(sloppy, scenario, [i], "group x", ref)
    assert refined.verdict != "violated", refined
    assert refined.extra["refined"] >= 1
    row = refined.extra["refined_rows"][0]
    assert (row["k"], row["agent"], row["before"]) == (k, i, "violated")
    assert row["after"] != "violated" and row["tight_margin"] > -1e-6
    # certifying the unrefined verdict looks at the tight plan, which is not violated
    r = certify_result(plain, sloppy, scenario, ref)
    assert r.certified is False, r.certified_by



def test_a_candidate_violation_at_the_floor_is_certified_on_the_tight_plan_only(monkeypatch):
    """recursive_feasibility: a plan at k = 5 off its dynamics by 2e-5 (twice the floor, its
    recorded residual small) makes the k = 6 candidate violate (22.b) at the floor; the
    certificate rebuilds the candidate from the tight re-solve and refuses.  On the sloppy
    plan itself (the refinement skipped) the same row would be certified."""
    from gfc_verify.claims import refine
    from tests.helpers import run as fixture_run
    from tests.helpers import scenario as fixture_scenario

    trace, sc = fixture_run("one_leader"), fixture_scenario("one_leader")
    zp = trace.z_plan.copy()
    zp[5, 0, 2, 0] += 2e-5
    sloppy = dataclasses.replace(trace, z_plan=zp)
    r = {c.claim: c for c in check_all(sloppy, sc, refine=True)}["recursive_feasibility"]
    assert r.verdict == "violated" and r.where["k"] == 6 and r.where["label"] == "(22.b)"
    assert r.error_bound <= r.tolerance  # decided at the floor
    assert r.certified is False and "tight re-solve at k - 1" in r.certified_by
    monkeypatch.setattr(refine, "_at_floor", lambda res: False)
    unrefined = certify_result(dataclasses.replace(r, certified=None, certified_by=""),
                               sloppy, sc, Refiner(sloppy, sc))
    assert unrefined.certified is True, unrefined.certified_by

def test_a_violation_the_tight_plan_keeps_stays_violated():
    """The checker can fail: a law that records a smaller nu than it solved with."""
    trace, scenario, i, a, k = _state_fixture()
    compat = {key: v.copy() for key, v in trace.compat.items()}
    compat["nu"][k, a, 0] *= 0.5
    nu_full = trace.compat["nu"][k, a, 0]
    dev = np.linalg.norm(trace.z_plan[k, a, 1:int(trace.horizon[a])]
                         - trace.z_assumed[k, a, 1:int(trace.horizon[a])], axis=-1)
    assert dev.max() > 0.5 * nu_full + 1e-4  # the plan uses more than the recorded radius
    bad = dataclasses.replace(trace, compat=compat)
    refined = state_compatibility(bad, scenario, [i], "group x", Refiner(bad, scenario))
    assert refined.verdict == "violated" and refined.where["k"] == k
    assert refined.extra["refined_rows"][0]["after"] == "violated"


@pytest.mark.slow
def test_paper_4_2_group_state_compatibility_is_not_a_certified_violation():
    """The full paper-4.2-group run: group 1's (32) row at k = 50 was violated* at -1.557e-5
    (the default solve's residual); its tight re-solve is -3.2e-8."""
    from gfc_verify.scenario.presets import load_preset

    scenario = load_preset("paper-4.2-group")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trace = simulate(scenario)
    results = check_all(trace, scenario, refine=True)
    for r in results:
        if r.claim == "state_compatibility":
            assert not (r.verdict == "violated" and r.certified), (r.scope, r.worst_margin)
    g1 = next(r for r in results if r.claim == "state_compatibility" and r.scope == "group 1")
    row = next(x for x in g1.extra["refined_rows"] if (x["k"], x["agent"]) == (50, 4))
    assert row["margin"] < -1e-5 < row["tight_margin"]

class _Brackets:
    """A stand-in for :class:`Refiner` whose brackets are given: J* and eta per (k, agent)."""

    def __init__(self, table):
        self.table = table

    def bracket(self, k, i):
        return self.table[(k, i)]

    def cost_bracket(self, k, i):
        return self.table[(k, i)][0]


def _iv(lo, hi):
    return certify.Interval(lo, hi)


def test_an_eta_interval_that_reaches_zero_certifies_nothing():
    # eta_nonpositive is violated at a row only if the whole interval of eta(u*) is > 0
    trace, scenario = run("eta_nonpositive.toml")
    res = _crafted(trace, "eta_nonpositive", {"k": 1, "agent": 1})
    for (lo, hi), want in [((-1.0, 2.0), False), ((0.0, 1.0), False), ((-2.0, -1.0), False),
                           ((1e-9, 1.0), True)]:
        ref = _Brackets({(1, 1): (_iv(0.0, 1.0), _iv(lo, hi))})
        r = certify_result(res, trace, scenario, ref)
        assert r.certified is want, ((lo, hi), r.certified_by)


def test_a_decrease_interval_that_reaches_zero_certifies_nothing():
    # lyapunov_decrease is violated only if J(k) - J(k+1) < 0 on the whole bracket
    trace, scenario = run("eta_nonpositive.toml")
    res = _crafted(trace, "lyapunov_decrease", {"k": 2, "agent": "all"})
    ids = trace.agents_of("leader").tolist()
    for now, nxt, want in [((0.0, 2.0), (1.0, 1.5), False), ((0.0, 1.0), (2.0, 3.0), True)]:
        table = {}
        for i in ids:
            table[(2, i)] = (_iv(*now), _iv(0.0, 0.0))
            table[(3, i)] = (_iv(*nxt), _iv(0.0, 0.0))
        r = certify_result(res, trace, scenario, _Brackets(table))
        assert r.certified is want, (now, nxt, r.certified_by)


def test_a_recovered_step_is_re_solved_and_bracketed_on_the_problem_it_solved():
    """fast_large_obstacle (iterated): agent 1's solve at k=6 is infeasible and re-linearised.

    The refiner rebuilds the re-linearised problem (the trace's point), not
    ``set_data``'s, which is the one that failed: its tight re-solve is
    optimal, its bracket holds the recorded J (within that solve's cost
    bound) and the optimum of an independent tight CVXPY solve of the same
    problem, and eta at that optimum lies in the eta interval, which
    certifies eta > 0 there.
    """
    import cvxpy as cp

    from gfc_verify.dmpc import build_model, make_law
    from gfc_verify.problems.solver import SOLVED
    from tests.helpers import run as run_fixture
    from tests.helpers import scenario as fixture

    sc = fixture("fast_large_obstacle")
    tr = run_fixture("fast_large_obstacle")
    (rec,) = tr.recoveries
    k, i = rec.k, rec.agent
    a = tr.index(i)
    ref = Refiner(tr, sc)
    assert ref._tight_solve(k, i)[0].status in SOLVED
    J, eta = ref.bracket(k, i)
    e = tr.solve_cost_error[k, a]
    assert J.lo - e <= tr.cost[k, a] <= J.hi + e and J.width < 1e-6 * abs(J.hi)
    law = make_law(sc, build_model(sc), i)
    data = tr.problem_data(k, i)
    law.problem.set_data(data)
    assert law.problem.solve().status == "infeasible"  # what set_data alone would rebuild
    law.problem.relinearise(data, tr.linearisation(k, i))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        law.problem.problem.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-13,
                                  tol_feas=1e-12, max_iter=500)
    assert law.problem.problem.status == "optimal"
    value = float(law.problem.problem.value)
    assert J.lo - 1e-9 * abs(value) <= value <= J.hi + 1e-9 * abs(value)
    own_eta = float(ref.laws.eta_of_u(k, i)(law.problem.u.value.copy()))
    assert eta.lo - 1e-6 * abs(eta.lo) <= own_eta <= eta.hi + 1e-6 * abs(eta.hi)
    assert eta.lo > 0


@pytest.mark.parametrize("dpos", [4e-5, 1e-4])
def test_a_candidate_violation_a_neighbour_s_loose_plan_explains_is_refused_by_name(dpos):
    """Agent 2's plan at k = 5 offset by ``dpos`` (residual recorded honestly): the k = 6
    violation it carries into agent 1's data is refused naming agent 2; the same rows,
    violated by 1 m instead (beyond any residual x Lipschitz), are not refused."""
    from gfc_verify.claims.refine import _loose_source
    from gfc_verify.claims.spec import CheckContext
    from gfc_verify.claims.verdict import deciding_bound
    from tests.adversary.test_adv_w4 import _neighbour_loose
    from tests.helpers import run as run_preset
    from tests.helpers import scenario

    r = _neighbour_loose(dpos)
    assert r.verdict == "violated" and r.certified is None
    assert "agent 2's plan at k = 5" in r.certified_by
    sc = scenario("deadlock_leaders", "simulation.steps=10")
    ctx = CheckContext.build(run_preset("deadlock_leaders", "simulation.steps=10"), sc,
                             refine=True)
    far = dataclasses.replace(r, worst_margin=-1.0)
    assert _loose_source(far, ctx, r.where["k"], r.where["agent"], deciding_bound(far)) is None
