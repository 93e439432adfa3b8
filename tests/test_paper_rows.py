"""gfc_verify.paper_rows: candidate rows on the paper's own inequalities, decided exactly."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from gfc_verify import certify, paper_rows
from gfc_verify.dmpc import make_law, simulate
from gfc_verify.laws.common import build_model
from gfc_verify.paper_rows import EXACT_FAMILIES, REFUSED, ROW_UNITS, exact_beyond, paper_margins
from gfc_verify.problems.p2_leader import LeaderData
from gfc_verify.problems.p4_follower_member import FollowerData
from gfc_verify.rational_checks import row_check
from gfc_verify.scenario import load_preset
from gfc_verify.tolerances import TANGENT_SWITCH_TOL
from gfc_verify.variants.registry import BUILTIN
from tests.helpers import scenario
from tests.test_certify import (
    N,
    R,
    _hold,
    finite,
    follower_data,
    follower_problem,
    leader_data,
    leader_problem,
)

R_OBS = R + 1.0  # leader_problem's obstacle: r_s = 1


def _data(z0, z_hat, centre, nb_offset=(0.0, 0.0, 10.0)) -> LeaderData:
    """One obstacle at a fixed centre (every l), one neighbour far away."""
    nb = z_hat + np.concatenate([np.asarray(nb_offset), np.zeros(3)])
    return LeaderData(z0=z0, z_ref=np.tile(z0, (N + 1, 1)), u_ref=np.zeros((N, 3)),
                      z_hat=z_hat, z_hat_nb=nb[None],
                      obs_centre=np.tile(np.asarray(centre, float), (N + 1, 1))[None],
                      obs_velocity=np.zeros((1, 2)))


def _plain() -> LeaderData:
    """A hold plan at 2 m/s along x, the obstacle 5 m to its side."""
    z0 = np.array([0.0, 0.0, 0.0, 2.0, 0.0, 0.0])
    z_hat = _hold(z0)
    return _data(z0, z_hat, [0.0, 5.0])


def _rows(problem, data, u, z, boundary_tol=None):
    if boundary_tol is not None:
        problem.boundary_tol = boundary_tol
    try:
        problem.set_data(data)
        return paper_margins(problem, data, u, z)
    finally:
        vars(problem).pop("boundary_tol", None)  # back to the class default


def _grazing_case(depth: float):
    """A plan point inside the obstacle by ``depth`` whose segment from z(k) cuts through it.

    The tangent seen from z(k) (the rule's inside branch) then bounds the plan
    on the far side of the obstacle: the artifact of ``paper-4.2-group``, k = 17.
    """
    z0 = np.array([-2.0, -0.5, 0.0, 0.0, 0.0, 0.0])
    z_hat = np.array([[0.0, R_OBS + 1.0 + l, 0.0, 0.0, 0.0, 0.0] for l in range(N + 1)])
    z_hat[1, 0:2] = [0.0, R_OBS - depth]
    return z0, z_hat, _data(z0, z_hat, [0.0, 0.0])


def test_a_candidate_inside_by_its_residual_is_not_a_violation():
    """The (22.g) artifact: -0.54 m on the tangent, -4e-9 m on (13)."""
    depth = 3.6e-9
    z0, z_hat, data = _grazing_case(depth)
    u = np.zeros((N, 3))
    _, paper, solved_old = _rows(leader_problem(), data, u, z_hat, boundary_tol=0.0)
    assert solved_old["(22.g)"].min() < -0.5  # the old switch at 0: metres
    assert paper["(22.g)"].min() == pytest.approx(-depth, abs=1e-12)
    _, paper, solved = _rows(leader_problem(), data, u, z_hat)
    assert solved["(22.g)"].min() == pytest.approx(-depth, abs=1e-12)  # the switch's tolerance
    r = int(np.argmin(paper["(22.g)"]))
    ok, _ = exact_beyond(leader_problem(), data, u, z_hat, "(22.g)", r, 4.2e-9)
    assert ok is False
    # the same row 0.1 m inside is a real violation: violated beyond its bound, certified
    z0, z_hat, data = _grazing_case(0.1)
    _, paper, _ = _rows(leader_problem(), data, u, z_hat)
    assert paper["(22.g)"].min() == pytest.approx(-0.1, abs=1e-12)
    ok, _ = exact_beyond(leader_problem(), data, u, z_hat, "(22.g)", r, 1e-5)
    assert ok is True


def test_a_real_vo_violation_reads_its_true_size():
    """The (15.b) case of the demo: 5.6 mm on (15), 1.9 m on the tangent from z(k)."""
    gap = 2 * R - 0.0112  # the two rays 11.2 mm closer than 2R
    z0 = np.array([-0.5, 2.5, 0.0, 0.0, 0.0, 0.0])
    z_hat = np.zeros((N + 1, 6))
    z_hat[:, 1] = 10.0 + np.arange(N + 1)  # points l < N far from the neighbour
    z_hat[N] = 0.0  # at rest at the origin: its ray is the point itself
    nb = z_hat.copy()
    nb[:, 1] += gap
    data = LeaderData(z0=z0, z_ref=np.tile(z0, (N + 1, 1)), u_ref=np.zeros((N, 3)), z_hat=z_hat,
                      z_hat_nb=nb[None], obs_centre=np.full((1, N + 1, 2), 50.0),
                      obs_velocity=np.zeros((1, 2)))
    u = np.zeros((N, 3))
    _, paper, solved = _rows(leader_problem(), data, u, z_hat)
    assert paper["(15.b)"].min() == pytest.approx(-0.0056, abs=1e-12)
    assert solved["(15.b)"].min() < -1.0  # the half-plane seen from z(k): metres
    r = int(np.argmin(paper["(15.b)"]))
    assert exact_beyond(leader_problem(), data, u, z_hat, "(15.b)", r, 1e-5)[0] is True
    assert exact_beyond(leader_problem(), data, u, z_hat, "(15.b)", r, 0.0057)[0] is False


def test_a_certificate_must_beat_the_rows_bound():
    """A box row 1.3e-5 past its bound: certified against 1.2e-5, not against 1.31e-5."""
    data = _plain()
    problem = leader_problem()
    problem.set_data(data)
    u, z = np.zeros((N, 3)), data.z_hat.copy()
    z[1, 3] = problem.v_max[0] + 1.3e-5
    row = 1 * 3 + 0
    assert paper_margins(problem, data, u, z)[1]["(22.c)"][row] == pytest.approx(-1.3e-5)
    assert exact_beyond(problem, data, u, z, "(22.c)", row, 1.2e-5)[0] is True
    assert exact_beyond(problem, data, u, z, "(22.c)", row, 1.31e-5)[0] is False


def test_families_without_an_exact_model_refuse_with_a_reason():
    base = _plain()
    data = FollowerData(**vars(base), z_hat_form=base.z_hat[None] + 1.0,
                        d_form=np.ones((1, 3)))
    data = dataclasses.replace(data, z_hat_form=np.concatenate([data.z_hat_form] * 2),
                               d_form=np.ones((2, 3)))
    problem = follower_problem()
    problem.set_data(data)
    u, z = np.zeros((N, 3)), data.z_hat
    for label in ("(30)", "(31)", "(32)"):
        ok, why = exact_beyond(problem, data, u, z, label, 0, 1e-5)
        assert ok is None and why.startswith(f"no exact model for {label}") and "nu" in why
    ok, why = exact_beyond(problem, data, u, z, "(99)", 0, 1e-5)
    assert ok is None and "does not know" in why


def _candidate(draw, data):
    """The hold plan moved by up to 2 m per point: rows on both sides of zero."""
    z = data.z_hat.copy()
    z[:, 0:3] += np.array([[draw(finite(-2, 2)) for _ in range(3)] for _ in range(N + 1)])
    z[:, 3:6] += np.array([[draw(finite(-2, 2)) for _ in range(3)] for _ in range(N + 1)])
    u = np.array([[draw(finite(-6, 6)) for _ in range(3)] for _ in range(N)])
    return u, z


@given(data=st.data(), follower=st.booleans(), span=st.booleans(), bound=finite(0.0, 0.1))
def test_exact_decisions_agree_with_the_float_margins_away_from_the_threshold(
        data, follower, span, bound):
    """An independent truth for the exact path: the float margins, wherever they are clear.

    ``span``: the leader's obstacle is the finite segment h in [2, 5] m
    (points above, below and beside it), else unbounded.
    """
    problem = follower_problem() if follower else _span_problem() if span else leader_problem()
    d = data.draw(follower_data() if follower else leader_data())
    u, z = _candidate(data.draw, d)
    problem.set_data(d)
    _, paper, _ = paper_margins(problem, d, u, z)
    decided = 0
    for label, rows in paper.items():
        if label not in EXACT_FAMILIES:
            continue
        for r, m in enumerate(rows):
            if abs(m + bound) < 1e-9:
                continue  # too close to tell in floats: the exact path's own job
            ok, _ = exact_beyond(problem, d, u, z, label, r, bound)
            assert ok == bool(m < -bound), (label, r, m, bound)
            decided += 1
    assert decided > 0


@functools.cache
def _variant_steps(variant: str):
    """Laws and a 3-step trace of ``small_group`` under a variant (its own families)."""
    sc = scenario("small_group", f"controller.variant={variant}")
    trace = simulate(sc, steps=3)
    model = build_model(sc)
    return trace, {int(i): make_law(sc, model, int(i)) for i in trace.agent_ids}


def _crossing(f, lo: float, hi: float) -> float | None:
    """A point where ``f`` changes sign on [lo, hi] (bisection), None if it does not."""
    f_lo, f_hi = f(lo), f(hi)
    if (f_lo < 0) == (f_hi < 0):
        return None
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if (f(mid) < 0) == (f_lo < 0):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _violating(problem, d, z0, label, noise):
    """A plan that violates ``label`` by far: its terminal point at the keep-out centre, etc."""
    z = z0.copy()
    N_ = problem.N
    if label == "(Xf)":
        z[N_] = d.z_ref[N_] + 10.0 + noise
    elif label == "(X22.c)":
        z[N_, 3:6] = 2.0 * np.minimum(problem.v_max, problem.u_max) + noise[3:6]
    elif label == "(X15.b)":
        z[N_, 0:3] = (d.z_hat[N_, 0:3] + d.z_hat_nb[0, N_, 0:3]) / 2 + 0.1 * noise[0:3]
    elif label == "(X15.c)":
        z[N_, 0:2] = d.obs_centre[0, N_] + 0.1 * noise[0:2]
    else:  # (14.c+): the terminal law's next point at the obstacle's centre
        A = problem.design.A_cl
        off = problem.G @ d.z_ref[N_] + problem.H @ d.u_ref[N_] - A @ d.z_ref[N_]
        target = A @ z0[N_] + off
        target[0:2] = d.obs_centre[0, N_] + problem.Ts * d.obs_velocity[0] + 0.1 * noise[0:2]
        z[N_] = np.linalg.solve(A, target - off)
    return z


@given(data=st.data(), variant=st.sampled_from(["terminal-lqr", "exact-vo"]),
       bound=finite(0.0, 0.01))
def test_exact_decisions_of_the_variants_families_agree_with_the_floats(data, variant, bound):
    """(Xf), (14.c+), (X15.b), (X15.c), (X22.c): the same independent check, at the threshold.

    The recorded plan is moved towards one that violates the family by far to
    where a row crosses ``-bound`` (bisection on the float margins), and
    every row is decided exactly just before and just after the crossing.
    """
    trace, laws = _variant_steps(variant)
    i = data.draw(st.sampled_from(sorted(laws)))
    k = data.draw(st.integers(1, 2))
    problem, d = laws[i].problem, trace.problem_data(k, i)
    u, z0 = trace.plan(k, i)
    noise = np.array([data.draw(finite(-1, 1)) for _ in range(6)])
    problem.set_data(d)
    own = [lbl for lbl in paper_margins(problem, d, u, z0)[1]
           if lbl in ("(Xf)", "(14.c+)", "(X15.b)", "(X15.c)", "(X22.c)")]
    assert own
    crossed = 0
    for label in own:
        step = _violating(problem, d, z0, label, noise) - z0

        def f(s, label=label, step=step):
            return paper_margins(problem, d, u, z0 + s * step)[1][label].min() + bound

        s_star = _crossing(f, 0.0, 1.0)
        if s_star is None:
            continue
        crossed += 1
        for s in (s_star * (1 - 1e-4), s_star * (1 + 1e-4)):
            z = z0 + s * step
            for r, m in enumerate(paper_margins(problem, d, u, z)[1][label]):
                if abs(m + bound) < 1e-9:
                    continue
                ok, _ = exact_beyond(problem, d, u, z, label, r, bound)
                assert ok == bool(m < -bound), (variant, label, r, m, bound)
    assert crossed


@given(dq=st.lists(finite(-3, 3), min_size=2, max_size=3), w=st.lists(finite(-3, 3), min_size=3,
       max_size=3), level=finite(0.01, 3))
def test_ray_clearance_exactly_against_the_closed_form(dq, w, level):
    """min_{t >= 0} ||dq + t dw|| < level, squared in rationals, against exact_vo's floats."""
    from fractions import Fraction

    from gfc_verify.families import clearance_below as _clearance_below
    from gfc_verify.problems.exact_vo import ray_clearance

    dw = w[: len(dq)]
    # below 1e-6 m/s the float closed form underflows (ww ~ 0); exact_vo.moving zeroes it
    assume(not any(dw) or np.linalg.norm(dw) > 1e-6)
    d, _ = ray_clearance(np.array(dq), np.array(dw))
    assume(abs(float(d) - level) > 1e-9)
    below = _clearance_below([Fraction(v) for v in dq], [Fraction(v) for v in dw],
                             Fraction(level))
    assert below == bool(d < level)


@given(data=leader_data(), l0=st.integers(0, N), direction=finite(0, 2 * np.pi),
       nb_dir=st.lists(finite(-1, 1), min_size=3, max_size=3),
       depth=st.one_of(st.just(0.0), finite(0.0, 1.0)),
       residual=st.sampled_from([1e-10, 1e-9, 4.2e-9, 1e-8, 1e-6, TANGENT_SWITCH_TOL]))
def test_an_active_candidate_perturbed_by_its_residual_is_never_certified_violated(
        data, l0, direction, nb_dir, depth, residual):
    """The candidate = the assumed plan, on active rows, inside them by at most eps.

    eps is the plan's residual (what the solve at k allows).  One point sits
    on the obstacle's boundary, inside by <= eps; the neighbour flies parallel
    2R - 2 eps' away (every (22.f), (14.b), (15.b) row inside by eps' <= eps).
    Every such row must stay within its bound, on the paper's inequality
    (never certified) and on the half-plane as solved.
    """
    inside = depth * residual
    p = data.z_hat[l0, 0:2]
    centre = p - (R_OBS - inside) * np.array([np.cos(direction), np.sin(direction)])
    sep = np.asarray(nb_dir)
    assume(np.linalg.norm(sep) > 0.1)
    sep = sep / np.linalg.norm(sep) * (2 * R - 2 * inside)
    d = dataclasses.replace(data, obs_centre=np.tile(centre, (N + 1, 1))[None],
                            obs_velocity=np.zeros((1, 2)),
                            z_hat_nb=(data.z_hat + np.concatenate([sep, np.zeros(3)]))[None])
    problem = leader_problem()
    problem.set_data(d)
    u = np.tile(d.z0[3:6], (N, 1))
    _, paper, solved = paper_margins(problem, d, u, d.z_hat)
    active = [("(22.g)", l0) if l0 < N else ("(14.c)", 0)]
    active += [(lbl, r) for lbl in ("(22.f)", "(14.b)", "(15.b)") for r in range(paper[lbl].size)]
    for label, r in active:
        assert paper[label][r] >= -residual - 1e-12, (label, r)
        assert solved[label][r] >= -residual - 1e-9, (label, r)
        ok, _ = exact_beyond(problem, d, u, d.z_hat, label, r, residual + 1e-12)
        assert ok is False, (label, r)


def test_row_units_follow_the_family():
    assert paper_rows.row_unit("(22.c)") == "m/s"
    assert paper_rows.row_unit("(X22.c)") == "m/s"
    assert paper_rows.row_unit("(15.b)") == "m"
    assert paper_rows.row_unit("(Xf)") == "1"


@functools.cache
def _laws(variant: str, preset: str):
    sc = load_preset(preset, [f"controller.variant={variant}"])
    model = build_model(sc)
    return [make_law(sc, model, a.id) for a in sc.agents]


@pytest.mark.parametrize("variant", sorted(BUILTIN))
@pytest.mark.parametrize("preset", ["paper-4.1", "paper-4.2-group"])
def test_every_family_of_every_variant_has_an_exact_model_or_a_refusal(variant, preset):
    seen = set()
    for law in _laws(variant, preset):
        for label in law.problem.constraints:
            seen.add(label)
            assert label in EXACT_FAMILIES or REFUSED.get(label), (variant, label)
            assert label in ROW_UNITS, (variant, label)
    assert {"(22.a)", "(22.c)"} <= seen


@pytest.mark.parametrize("variant", ["terminal-lqr", "exact-vo", "terminal-repair"])
def test_row_model_has_every_family_of_the_variants(variant):
    """row_model's rows reproduce the solved problem's margins family by family."""
    sc = scenario("small_group", f"controller.variant={variant}")
    trace = simulate(sc, steps=2)
    model = build_model(sc)
    for i in trace.agent_ids:
        law = make_law(sc, model, int(i))
        law.problem.set_data(trace.problem_data(1, int(i)))
        u, z = trace.plan(1, int(i))
        rm = certify.row_model(law.problem)
        labels = set(rm.labels()) | {"(22.a)", "(22.b)"}
        assert labels == set(law.problem.constraints)
        rc = row_check(law.problem, u, z)
        _, margins = law.problem.evaluate(u, z)
        for label, m in margins.items():
            np.testing.assert_allclose(np.sort(rc.margin[label]), np.sort(m), atol=1e-9)


def test_row_model_refuses_a_family_it_does_not_know():
    problem = leader_problem()
    problem.set_data(_plain())
    problem.constraints["(99)"] = []
    try:
        with pytest.raises(ValueError, match=r"no row model for \(99\)"):
            certify.row_model(problem)
    finally:
        del problem.constraints["(99)"]



@functools.cache
def _claims(preset: str, steps: int | None):
    from gfc_verify.pipeline import run_scenario

    out = run_scenario(load_preset(preset), steps=steps, plots=False)
    return {(c.scope, c.claim): c for c in out.claims}


@pytest.mark.slow
def test_section_42_leaders_candidate_on_the_obstacle_is_within_precision():
    """paper-4.2-group, k = 17, agent 2: -0.54 m on the tangent, -3.6e-9 m on (13)."""
    c = _claims("paper-4.2-group", 30)["leaders", "recursive_feasibility"]
    worst_22g = c.extra["worst_margin_per_label"]["(22.g)"]
    assert abs(worst_22g) < 1e-7
    assert c.where.get("label") != "(22.g)"
    # what stays violated is real: the last VO row (15.c), metres past its bound, certified
    assert c.verdict == "violated" and c.certified is True and c.worst_margin < -0.1


@pytest.mark.slow
def test_section_41_follower_candidate_violation_reads_millimetres():
    """The demo's group 4 (15.b) row: -1.856 m on the tangent, -5.6 mm on (15)."""
    c = _claims("paper-4.1", None)["group 4", "recursive_feasibility"]
    assert c.verdict == "violated" and c.certified is True
    assert -0.01 < c.worst_margin < -1e-3
    assert c.where["label"] == "(15.b)"


# ------------------------------------------------------------- finite obstacles
SPAN = (2.0, 5.0)  # an obstacle that starts 2 m above the ground and ends at 5 m


@functools.cache
def _span_problem():
    from gfc_verify.problems.p2_leader import LeaderProblem
    from tests.test_certify import ALPHA, MODEL, RHO, TS, V_MAX, W
    from tests.test_certify import P as P_W

    return LeaderProblem(MODEL.G, MODEL.H, N, ALPHA, RHO, P_W, R, [V_MAX] * 3, [V_MAX] * 3, W,
                         TS, 1, [1.0], obstacle_heights=[SPAN])


def _segment_distance(p, lo, hi):
    """Distance from p to the axis segment {(0, 0, h) : h in [lo, hi]}, independently."""
    h = min(max(p[2], lo), hi)
    return float(np.linalg.norm(np.asarray(p) - [0.0, 0.0, h]))


@pytest.mark.parametrize(("where", "point", "violates"), [
    ("beside, within the heights", (1.0, 0.0, 3.0), True),
    ("under the bottom, within R + r_s of its end", (0.5, 0.0, 1.2), True),
    ("over the top, within R + r_s of its end", (0.0, 0.3, 6.0), True),
    ("under the bottom, clear of it", (0.0, 0.0, 0.4), False),
    ("over the top, clear of it", (0.5, 0.0, 6.5), False),
    ("beside, clear of the axis", (1.6, 0.0, 3.0), False),
])
def test_obstacle_rows_are_the_distance_to_the_axis_segment(where, point, violates):
    """(22.g) on the paper's (13): the finite segment of Section 4.1, float and exact."""
    z0 = np.array([5.0, 5.0, 3.0, 0.0, 0.0, 0.0])
    z = np.tile(z0, (N + 1, 1))
    z[1, 0:3] = point
    data = _data(z0, z, [0.0, 0.0])
    problem = _span_problem()
    u = np.zeros((N, 3))
    _, paper, _ = _rows(problem, data, u, z)
    row = 1  # obstacle 0, l = 1
    expected = _segment_distance(point, *SPAN) - R_OBS
    assert paper["(22.g)"][row] == pytest.approx(expected, abs=1e-12)
    assert (expected < 0) is violates
    ok, how = exact_beyond(problem, data, u, z, "(22.g)", row, 1e-9)
    assert ok is violates, how
    assert "segment" in how


def test_the_over_the_obstacle_case_solves_and_is_safe_on_the_finite_obstacle():
    """A UAV at h = 8 m over a stump (h <= 0.5 m): the infinite cylinder made it fall back.

    On the cylinder, 29 of its 30 steps fell back and (22.g) read -1.5 m; on
    the paper's segment every step solves and the obstacle claims hold.
    """
    from gfc_verify.pipeline import run_scenario
    from gfc_verify.scenario.load import load_scenario

    out = run_scenario(load_scenario("tests/adversary/adv_over_low_obstacle.toml"), plots=False)
    verdicts = {(c.claim, c.scope): c for c in out.claims}
    for name in ("obstacle_safety", "intersample_obstacle_safety", "recursive_feasibility"):
        assert verdicts[(name, "leaders")].holds, name
    assert not np.asarray(out.trace.fallback).any()
    assert verdicts[("obstacle_safety", "leaders")].worst_margin == pytest.approx(
        (8.0 - 0.5) - (0.5 + 1.0), abs=1e-6)  # 7.5 m above the top, less R + r_s
