"""gfc_verify.families: every constraint family declared once, and its forms agreeing.

The registry is walked through the problems themselves: every variant's
laws are built on ``small_group`` (member-level followers, Problems 2 and
4) and on the same scenario with group-level followers (Problem 5), and
every label of every ``problem.constraints`` must be a declared family
whose ``problems`` name a class of that problem.  On random points around
the recorded plans, each family's forms must agree: the numpy margin on the
paper's inequality with the exact decision (away from the threshold), the
certification rows with the solved numpy margins (and, for the convex
families, with the paper's and with the CVXPY constraint's own
``violation()``); for the reverse-convex families the certification rows
are half-planes, which must admit only points the paper's inequality
admits.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gfc_verify import certify
from gfc_verify.dmpc import make_law, simulate
from gfc_verify.families import FAMILIES, KINDS, Family, family
from gfc_verify.laws.common import build_model
from gfc_verify.paper_rows import exact_beyond, paper_margins
from gfc_verify.variants.registry import BUILTIN
from tests.helpers import scenario

STRATEGIES = ("member", "group")
CASES = [(v, s) for v in sorted(BUILTIN) for s in STRATEGIES]
CONVEX = ("affine", "box", "cone")
#: Relative float error within which the exact value of a violated row must enclose its
#: numpy margin (every form is a few roundings of the recorded floats).
ENCLOSE = 1e-8


@functools.cache
def _steps(variant: str, strategy: str):
    """A 3-step run of ``small_group`` under ``variant`` and its laws, one per agent."""
    # unequal boxes per axis, so that a velocity cap read as an input cap (or an axis for
    # another) shows
    sc = scenario("small_group", f"controller.variant={variant}",
                  f"controller.strategy={strategy}", "model.v_max=[5.0, 3.0, 4.0]",
                  "model.u_max=[4.0, 4.5, 3.5]")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trace = simulate(sc, steps=3)
    model = build_model(sc)
    return trace, {int(i): make_law(sc, model, int(i)) for i in trace.agent_ids}


def undeclared(problem) -> list[str]:
    """Labels of ``problem.constraints`` no family declares for a class of ``problem``."""
    classes = {c.__name__ for c in type(problem).__mro__}
    return [label for label in problem.constraints
            if label not in FAMILIES or not classes & set(FAMILIES[label].problems)]


# ---------------------------------------------------------------- declarations
@pytest.mark.parametrize(("variant", "strategy"), CASES)
def test_every_label_of_every_problem_of_every_variant_is_declared(variant, strategy):
    _, laws = _steps(variant, strategy)
    seen = set()
    for law in laws.values():
        assert undeclared(law.problem) == [], (variant, strategy, type(law.problem).__name__)
        seen |= set(law.problem.constraints)
    assert {"(22.a)", "(22.b)", "(22.c)"} <= seen


def test_the_walk_sees_an_undeclared_label():
    """A problem that builds a family nobody declared fails the walk (and the row model)."""
    _, laws = _steps("paper", "member")
    problem = laws[1].problem
    problem.constraints["(99)"] = []
    try:
        assert undeclared(problem) == ["(99)"]
        with pytest.raises(KeyError, match=r"no constraint family \(99\)"):
            family("(99)")
    finally:
        del problem.constraints["(99)"]


def test_a_label_declared_for_another_problem_class_is_undeclared_here():
    """(Xf) is terminal-lqr's: a Problem 2 that builds it is not covered by the declaration."""
    _, laws = _steps("paper", "member")
    problem = laws[1].problem
    problem.constraints["(Xf)"] = []
    try:
        assert undeclared(problem) == ["(Xf)"]
    finally:
        del problem.constraints["(Xf)"]


def test_every_family_is_used_by_some_variant():
    used = set()
    for variant, strategy in CASES:
        for law in _steps(variant, strategy)[1].values():
            used |= set(law.problem.constraints)
    assert used == set(FAMILIES)


def test_a_declaration_states_its_forms_or_why_not():
    assert all(f.kind in KINDS for f in FAMILIES.values())
    for f in FAMILIES.values():
        assert (f.exact is None) == bool(f.refused), f.label
    with pytest.raises(ValueError, match="exactly one of exact and refused"):
        Family(label="(0)", equation="x >= 0", kind="box", unit="m", problems=("P",),
               rows=lambda *a: None)
    with pytest.raises(ValueError, match="needs its paper margin"):
        Family(label="(0)", equation="x >= 0", kind="keep-out", unit="m", problems=("P",),
               refused="no", rows=lambda *a: None)
    with pytest.raises(ValueError, match="no certification rows"):
        Family(label="(0)", equation="x >= 0", kind="cone", unit="m", problems=("P",),
               refused="no")


def test_a_refused_family_refuses_with_its_reason():
    _, laws = _steps("follower-repair", "member")
    trace, _ = _steps("follower-repair", "member")
    problem = laws[2].problem
    data = trace.problem_data(1, 2)
    problem.set_data(data)
    u, z = trace.plan(1, 2)
    for label in ("(30)", "(31)", "(32)"):
        ok, why = exact_beyond(problem, data, u, z, label, 0, 1e-5)
        assert ok is None and why == f"no exact model for {label}: {FAMILIES[label].refused}"


# ---------------------------------------------------------------- the forms agree
def _row_margins(model, x: np.ndarray) -> dict[str, list[float]]:
    """Float margins of the certification rows, per family, in the row model's order."""
    out: dict[str, list[float]] = {}
    for c in model.cones:
        out.setdefault(c.label, []).append(c.r - float(np.linalg.norm(c.F @ (x[c.idx] - c.g)
                                                                      - c.h)))
    for r in model.linear:
        out.setdefault(r.label, []).append(float(r.a @ x[r.idx] - r.b))
    return out


def _cvxpy_violation(problem, label: str) -> np.ndarray:
    return np.concatenate([np.ravel(np.asarray(c.violation(), dtype=float))
                           for c in problem.constraints[label]])


def _points(rng, trace, i, k, scale):
    u, z = trace.plan(k, i)
    return (u + scale * rng.standard_normal(u.shape), z + scale * rng.standard_normal(z.shape))


@pytest.mark.parametrize(("variant", "strategy"), CASES)
@given(seed=st.integers(0, 2**32 - 1), scale=st.sampled_from([1e-4, 0.3, 3.0, 10.0]),
       bound=st.sampled_from([0.0, 1e-6, 0.05]))
def test_the_forms_of_every_family_agree_on_random_points(variant, strategy, seed, scale, bound):
    trace, laws = _steps(variant, strategy)
    rng = np.random.default_rng(seed)
    decided = enclosed = 0
    for i, law in laws.items():
        problem = law.problem
        k = int(rng.integers(1, 3))
        data = trace.problem_data(k, i)
        problem.set_data(data)
        u, z = _points(rng, trace, i, k, scale)
        _, paper, solved = paper_margins(problem, data, u, z)
        model = certify.row_model(problem)
        rows = _row_margins(model, model.stack(u, z))
        for label in problem.constraints:
            f = FAMILIES[label]
            # numpy (paper's inequality) against exact, wherever the floats can tell
            if f.exact is not None:
                for r, m in enumerate(paper[label]):
                    if abs(m + bound) < 1e-9 * max(1.0, abs(m)):
                        continue
                    ok, how = exact_beyond(problem, data, u, z, label, r, bound)
                    assert ok == bool(m < -bound), (variant, label, r, m, bound, how)
                    decided += 1
                    if m < -ENCLOSE * max(1.0, abs(m)):
                        # the exact value is m to float error: beyond -m - d, not beyond -m + d
                        d = ENCLOSE * max(1.0, abs(m))
                        assert exact_beyond(problem, data, u, z, label, r, -m - d)[0], (
                            variant, label, r, m)
                        assert not exact_beyond(problem, data, u, z, label, r, -m + d)[0], (
                            variant, label, r, m)
                        enclosed += 1
            if f.rows is None:
                continue
            # certification rows against the solved numpy rows, row for row
            np.testing.assert_allclose(rows[label], solved[label], rtol=1e-9, atol=1e-9,
                                       err_msg=f"{variant} {label}")
            if f.kind in CONVEX:
                # a convex family's certification row is the paper's row and CVXPY's own
                np.testing.assert_allclose(rows[label], paper[label], rtol=1e-9, atol=1e-9,
                                           err_msg=f"{variant} {label}")
                np.testing.assert_allclose(np.maximum(-np.asarray(rows[label]), 0.0),
                                           _cvxpy_violation(problem, label), rtol=1e-7,
                                           atol=1e-9, err_msg=f"{variant} {label}")
            else:
                # a half-plane admits only what the paper's inequality admits
                per = len(rows[label]) // len(paper[label])
                admitted = np.asarray(rows[label]).reshape(-1, per).min(axis=1) >= 0
                assert (paper[label][admitted] >= -1e-9).all(), (variant, label)
        for label in ("(22.a)", "(22.b)"):  # the row model's equalities, against CVXPY's
            np.testing.assert_allclose(solved[label], -_cvxpy_violation(problem, label),
                                       atol=1e-9)
    assert decided > 0
    if scale >= 3.0:  # far from the plan some row is violated
        assert enclosed > 0


def test_the_exact_form_decides_a_box_row_one_ulp_past_its_bound():
    """One ulp past v_max: beyond a zero bound, not beyond 1e-12."""
    trace, laws = _steps("paper", "member")
    problem = laws[1].problem
    data = trace.problem_data(1, 1)
    problem.set_data(data)
    u, z = trace.plan(1, 1)
    z = z.copy()
    z[0, 3] = math.nextafter(float(problem.v_max[0]), math.inf)
    ok, _ = exact_beyond(problem, data, u, z, "(22.c)", 0, 0.0)
    assert ok is True
    ok, _ = exact_beyond(problem, data, u, z, "(22.c)", 0, 1e-12)
    assert ok is False


def test_the_walk_fails_on_a_wrong_form():
    """A certification row builder off by 1 m is caught by comparing it with the solved rows."""
    trace, laws = _steps("paper", "member")
    problem = laws[1].problem
    data = trace.problem_data(1, 1)
    problem.set_data(data)
    u, z = trace.plan(1, 1)
    model = certify.row_model(problem)
    wrong = dataclasses.replace(model, cones=tuple(
        c if c.label != "(22.c)" else dataclasses.replace(c, r=c.r + 1.0) for c in model.cones))
    rows = _row_margins(wrong, wrong.stack(u, z))
    with pytest.raises(AssertionError):
        np.testing.assert_allclose(rows["(22.c)"], problem.evaluate(u, z)[1]["(22.c)"],
                                   atol=1e-9)


def test_the_problems_tables_of_meanings_name_exactly_the_declared_families():
    """Each problem module's label -> meaning table covers the registry, and nothing else."""
    from gfc_verify.problems.exact_vo import EXACT_VO_LABELS
    from gfc_verify.problems.p2_leader import LABELS
    from gfc_verify.problems.p4_follower_member import FOLLOWER_LABELS
    from gfc_verify.problems.terminal_lqr import TERMINAL_LABELS

    tables = (LABELS, FOLLOWER_LABELS, TERMINAL_LABELS, EXACT_VO_LABELS)
    assert set().union(*tables) == set(FAMILIES)
    assert sum(len(t) for t in tables) == len(FAMILIES)  # each family's meaning stated once
