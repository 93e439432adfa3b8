"""Adversarial review of the variant certificates, the convergence outcomes and the families.

Each test is an attack on a claim the code makes.  ``xfail(strict=True)``: the
attack succeeded (the measured numbers are in the docstring; the marker goes
when the gap is closed).  Unmarked: the attack failed, the behaviour is kept.
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import numpy as np
import pytest

from gfc_verify.claims.convergence import _speed_towards, _unit, convergence
from gfc_verify.claims.spec import CheckContext
from gfc_verify.claims.terminal_invariance import (
    _references,
    certify_terminal_invariance,
    terminal_invariance,
)
from gfc_verify.claims.verdict import deciding_bound, summarise
from gfc_verify.dmpc import simulate
from gfc_verify.families import clearance_below
from gfc_verify.problems.exact_vo import STOPPED, moving, ray_clearance
from gfc_verify.problems.terminal_lqr import AXIS_STATES
from gfc_verify.scenario import loads_scenario
from tests.helpers import scenario

_ONE_LEADER = """
version = 1
name = "{name}"
description = "adversary probe"

[model]
tau_v = 3.0
Ts = 0.2
v_max = [5.0, 5.0, 5.0]
u_max = [5.0, 5.0, 5.0]

[controller]
N = 5
alpha = {alpha}
rho = {rho}
P = [100, 100, 100, 20, 20, 20]
R = 0.5
vo_steps = 5

[simulation]
steps = {steps}

[topology]
communication = "complete"

{reference}

[[agents]]
id = 1
role = "leader"
z0 = [{x0}, 0, 0, 0, 0, 0]
offset = [0, 0, 0]
{obstacles}
"""


def _one_leader(name, reference, steps, alpha=1.0, rho=0.1, x0=0.0, obstacles=""):
    return loads_scenario(_ONE_LEADER.format(name=name, reference=reference, steps=steps,
                                             alpha=alpha, rho=rho, x0=x0, obstacles=obstacles))


def _outrun(u: str, steps: int = 100):
    ref = f'[reference]\nkind = "input"\nz = [0, 0, 0, 0, 0, 0]\n\n[[reference.segments]]\nu = {u}'
    sc = _one_leader("outrun", ref, steps)
    return convergence(simulate(sc), sc)


# --- convergence: the speed limit along a direction -----------------------------------


def test_the_fastest_speed_along_a_direction_is_the_box_s():
    """The velocity box |v_a| <= 5 allows 5 / 0.894 = 5.590 m/s along (1, 0.5, 0)/|.|
    (the x bound binds); ``_speed_towards`` returns sum |d_a| v_max_a = 6.708 m/s, 20 %
    more.  Every allowance built on it (``travel_s``, ``reference_outruns``) is too small
    off the axes.
    """
    d = _unit(np.array([1.0, 0.5, 0.0]))
    v_max = np.array([5.0, 5.0, 5.0])
    on = d != 0
    true = float(np.min(v_max[on] / np.abs(d[on])))
    assert true == pytest.approx(5.0 * np.sqrt(1.25))
    assert float(_speed_towards(d, v_max)) == pytest.approx(true, rel=1e-9)


def test_a_reference_outrunning_the_box_along_an_axis_is_not_a_divergence():
    """Reference input u_r = (5.5, 0, 0) against v_max = 5: the UAV lags 0.5 m/s in x;
    at K = 100 the error is 9.833 m, explained by ``reference_outruns`` = 9.43 m:
    ``not_settled`` (within_precision) at every checkpoint."""
    res = _outrun("[5.5, 0, 0]")
    assert res.verdict == "within_precision", res.note
    assert res.extra["allowances"]["reference_outruns"] > 9.0


def test_a_reference_outrunning_the_box_off_axis_is_not_a_divergence():
    """Reference input u_r = (5.5, 2.75, 0): the y component is inside the box, x outruns
    it by 0.5 m/s exactly as in the axis case above, and the error is the same 9.833 m at
    K = 100 (all in x).  But ``reference_outruns`` = 0.0 (|step| 1.23 m < Ts x 6.708 m/s),
    so the claim says ``diverging``, **violated** at K/2 = 50, 3K/4 = 75 and K = 100
    (margin -9.833 m): a false alarm the axis-aligned twin does not raise.
    """
    res = _outrun("[5.5, 2.75, 0]")
    assert res.verdict != "violated", res.note


def test_a_reference_beyond_the_input_box_is_not_a_divergence():
    """u_max = 3 < v_max = 5 and reference input u_r = (4, 0, 0): the reference settles at
    4 m/s, inside the velocity box, but the UAV can hold no more than u_max = 3 m/s (v
    tends to u); it lags 1 m/s.  ``reference_outruns`` = 0.0 (the allowance reads v_max),
    so the claim says ``diverging``, violated at K/2, 3K/4 and K = 100 (margin -19.27 m).
    With u_r = (2.9, 0, 0) the same loop settles (holds): the loop is fine, the reference
    is out of reach, the case the allowance exists for.
    """
    ref = ('[reference]\nkind = "input"\nz = [0, 0, 0, 0, 0, 0]\n\n'
           '[[reference.segments]]\nu = [4, 0, 0]')
    text = _ONE_LEADER.format(name="input-box", reference=ref, steps=100, alpha=1.0, rho=0.1,
                              x0=0.0, obstacles="")
    sc = loads_scenario(text.replace("u_max = [5.0, 5.0, 5.0]", "u_max = [3.0, 3.0, 3.0]"))
    res = convergence(simulate(sc), sc)
    assert res.verdict != "violated", res.note


def test_a_slow_but_converging_loop_is_never_violated():
    """alpha = 0.01, rho = 100 (law_s long), 10 m to go: K/2 = 75 still_converging,
    3K/4 = 113 and K = 150 settled (margin 0.82 m); no checkpoint is violated."""
    sc = _one_leader("slow", '[reference]\nkind = "fixed"\nz = [10, 0, 0, 0, 0, 0]', 150,
                     alpha=0.01, rho=100.0)
    res = convergence(simulate(sc), sc)
    assert all(p["verdict"] != "violated" for p in res.extra["checkpoints"].values())
    assert res.verdict == "holds", res.note


def test_an_orbit_passing_near_the_slot_is_no_failure():
    """An obstacle (r_s = 1) orbiting (10, 4.6) at radius 3 m and 1.5 rad/s: it never covers
    the slot (10, 0) (closest 1.6 m > R + r_s = 1.5 m) but its extrapolated rays (15.c)
    do; the UAV is pushed (obstacle margin 0.126 m) and ends ``not_settled`` at K = 150
    (holds at K/2): within_precision, never violated, never not_checked."""
    obs = ('[[obstacles]]\nname = "orbit"\nx = "10 + 3*sin(1.5*t)"\ny = "4.6 + 3*cos(1.5*t)"\n'
           'radius = 1.0\nh_min = -5.0\nh_max = 5.0')
    sc = _one_leader("near-orbit", '[reference]\nkind = "fixed"\nz = [10, 0, 0, 0, 0, 0]', 150,
                     x0=10.0, obstacles=obs)
    res = convergence(simulate(sc), sc)
    assert "target_covered" not in res.extra
    assert res.verdict in ("holds", "within_precision"), res.note
    assert all(p["verdict"] != "violated" for p in res.extra["checkpoints"].values())


def test_two_leaders_almost_in_line_deadlock_at_every_length():
    """The deadlock fixture with the leaders 0.04 m off the line (y = +-0.02): nobody moves,
    ``deadlock`` (margin -2.5 m) at K/2 = 30, 3K/4 = 45 and K = 60."""
    sc = scenario("deadlock_leaders", "simulation.steps=60")
    sc = dataclasses.replace(sc, agents=tuple(
        dataclasses.replace(a, z0=np.array(a.z0, dtype=float) + [0, 0.02 * s, 0, 0, 0, 0])
        for a, s in zip(sc.agents, (1, -1), strict=True)))
    res = convergence(simulate(sc), sc)
    assert res.verdict == "violated" and res.extra["outcome"] == "deadlock", res.note
    assert all(p["outcome"] == "deadlock" for p in res.extra["checkpoints"].values())


# --- the deciding row -------------------------------------------------------------------


def test_the_deciding_row_of_a_violated_claim_is_itself_violated():
    """Rows (margin, bound): (-0.5, 1.0) within its bound, (-0.01, 1e-5) violated.
    ``summarise`` says violated (1 row) but reports the first row as the deciding one
    (worst_margin -0.5, error_bound 1.0), so every certifier that reads ``where`` and
    :func:`deciding_bound` tries the row that is *not* violated and must beat 1.0: the
    real violation (-0.01 beyond 1e-5) is never certified.  Ray clearance bounds grow with
    t* (residual x (1 + t*)), so rows with very different bounds are its normal case.
    """
    r = summarise("x", "s", np.array([-0.5, -0.01]), 1e-5, [{"k": 0}, {"k": 1}],
                  error_bound=np.array([1.0, 0.0]))
    assert r.verdict == "violated" and r.violations == 1
    assert r.worst_margin < -deciding_bound(r), (r.worst_margin, deciding_bound(r))


# --- terminal_invariance: the bound of a dimensionless margin ---------------------------


def test_a_terminal_state_within_its_cone_residual_is_not_a_certified_violation():
    """one_leader, terminal-lqr, 8 steps.  At k = 5 the terminal error is put on an ellipse
    axis of X_f at ||L^T dz_a|| = 1 + eps, eps = 3e-5, and the recorded residual of that
    solve set to eps: the solved row (Xf) ``||L^T dz_a|| <= 1`` is off by exactly what the
    solver may leave.  The claim's margin is 1 - level = 1 - (1 + eps)^2 = -6.0e-5, its
    bound eps + rounding = 3.0e-5: violated, and ``certify_terminal_invariance`` certifies
    it ("a term below -3e-05").  The margin is quadratic in the row's quantity; its error
    is ~2 eps (and ||K|| / u_max x eps for (u), ||A_cl^t|| for the tail), not eps.
    """
    sc = scenario("one_leader", "controller.variant=terminal-lqr", "simulation.steps=8")
    trace = simulate(sc)
    ctx = CheckContext.build(trace, sc)
    design = ctx.laws.law(1).design
    k, eps = 5, 3e-5
    N = int(trace.horizon[0])
    z_ref, _ = _references(trace, sc, 1, ctx.laws, N)
    a = [i for i, e in enumerate(design.equality_axes) if not e][0]
    cols = list(AXIS_STATES[a])
    zp = trace.z_plan.copy()
    dz = zp[k, 0, N] - z_ref[k]
    x = np.array([1.0, 0.0])
    dz[cols] = x * (1 + eps) / np.sqrt(float(x @ design.E_inv[a] @ x))
    zp[k, 0, N] = z_ref[k] + dz
    residual = np.asarray(trace.solve_residual, dtype=float).copy()
    residual[k, 0] = eps
    bad = dataclasses.replace(trace, z_plan=zp, solve_residual=residual)
    ctx = CheckContext.build(bad, sc)
    r = terminal_invariance(bad, sc, [1], "leaders", ctx.laws)
    certified = r.verdict == "violated" and certify_terminal_invariance(r, ctx)[0]
    assert not certified, (r.worst_margin, r.error_bound, r.where, r.extra)


# --- exact forms at the boundary, and the stopped-ray convention -----------------------


def test_clearance_exactly_at_the_level_is_not_below_it():
    """Rounding at the boundary: ||(3, 4)|| = 5 is not below 5, and is below 5 + 2^-40."""
    dq = [Fraction(3), Fraction(4)]
    for dw in ([Fraction(0), Fraction(0)], [Fraction(4), Fraction(-3)]):  # stopped; tangent
        assert not clearance_below(dq, dw, Fraction(5))
        assert clearance_below(dq, dw, Fraction(5) + Fraction(1, 2**40))


def test_a_ray_below_the_stopped_speed_counts_as_a_point():
    """Documented limit: a relative speed 0.9 STOPPED aimed straight at the obstacle from
    10 m is a point (clearance 10 m) though the ray itself reaches it (at t ~ 1.1e6 s);
    at 1.1 STOPPED the clearance is 0."""
    dq = np.array([[10.0, 0.0]])
    slow = ray_clearance(dq, moving(np.array([[-0.9 * STOPPED, 0.0]])))[0]
    fast = ray_clearance(dq, moving(np.array([[-1.1 * STOPPED, 0.0]])))[0]
    assert float(slow[0]) == pytest.approx(10.0) and float(fast[0]) == pytest.approx(0.0)


def test_a_slot_inside_the_group_leader_s_keep_out_is_outside_the_premise():
    """small_group with ``strategy = "group"`` and the pillar (r_s = 1) moved to (12, 3),
    3.0 m from the leader's slot (12, 0), 80 steps.  The slot is outside R + r_s = 1.5 m,
    so ``covered_samples`` finds nothing; but the group-level leader keeps R + r_s +
    max ||d_im|| = 4.33 m (``group_safety_radius``, the radius its problem and the
    ray_clearance claim use): no state its law admits tracks the slot.  It stops on that
    circle, 1.328 m off, and the claim says ``deadlock``, violated at K/2 = 40, 3K/4 = 60
    and K = 80 (margin -1.328 m), where the module's own argument ("while a target lies
    inside an obstacle's keep-out region no admissible state has zero tracking error")
    makes it ``not_checked``, as it does for a member-level slot inside R + r_s.
    """
    sc = scenario("small_group", "controller.strategy=group", "simulation.steps=80",
                  "obstacles[0].x=12", "obstacles[0].y=3.0")
    res = convergence(simulate(sc), sc)
    assert res.verdict != "violated", res.note


# --- recursive_feasibility: a floor violation caused by a neighbour's loose plan --------


def _neighbour_loose(dpos: float):
    """deadlock_leaders, 10 steps; agent 2's plan at k = 5 re-rolled from u(0) + du (du along
    -x, towards agent 1), its positions off the recorded ones by up to ``dpos``: dynamics
    exact, its compatibility rows (22.e)/(15.a) (mu = 0 at 2R) off by ~``dpos``, and its
    recorded residual set to ``dpos`` (honest).  The k = 6 data the law would build from it
    are rebuilt too: agent 2's realised state and own assumed plan, agent 1's view of it."""
    from gfc_verify.claims import check_all
    from gfc_verify.laws.common import build_model
    from tests.helpers import run

    sc = scenario("deadlock_leaders", "simulation.steps=10")
    trace = run("deadlock_leaders", "simulation.steps=10")
    k, i, j = 6, 1, 2
    b, N = trace.index(j), int(trace.horizon[trace.index(j)])
    model = build_model(sc)
    G, H = model.G, model.H
    hold = G + H @ np.hstack([np.zeros((3, 3)), np.eye(3)])  # the velocity-hold extension
    du = np.array([-1.0, 0.0, 0.0])
    D = [H @ du]
    for _ in range(N - 1):
        D.append(G @ D[-1])
    scale = dpos / np.abs(np.array(D)[:, 0]).max()
    zpl, upl, z = trace.z_plan.copy(), trace.u_plan.copy(), trace.z.copy()
    zpl[k - 1, b, 1:N + 1] += scale * np.array(D)
    upl[k - 1, b, 0] += scale * du
    z[k, b] = zpl[k - 1, b, 1]
    new = zpl[k - 1, b, :N + 1]
    hat = np.vstack([new[1:N + 1], hold @ new[N]])
    data = {key: v.copy() for key, v in trace.data.items()}
    data[f"z0@{j}"][k], data[f"z_hat@{j}"][k], data[f"z_hat_nb@{i}"][k, 0] = z[k, b], hat, hat
    residual = np.asarray(trace.solve_residual, dtype=float).copy()
    residual[k - 1, b] = dpos
    bad = dataclasses.replace(trace, z_plan=zpl, u_plan=upl, z=z, data=data,
                              solve_residual=residual)
    return {c.claim: c for c in check_all(bad, sc, refine=True)}["recursive_feasibility"]


def test_a_candidate_violation_from_a_neighbour_s_loose_plan_is_not_certified():
    """dpos = 1e-4 (residual recorded 1e-4): the clean run's worst candidate margin is
    -8.1e-9; crafted, the deciding row is agent 1's (15.a) at k = 6, margin -6.31e-5,
    decided at the floor (error bound = tolerance = 1e-5: agent 2's residual enters no
    bound of agent 1's rows), and certified "on the candidate of the tight re-solve at
    k - 1" (exact margin -6.317e-5).  Agent 1's plan is untouched: the violation is agent
    2's loose solve carried by the assumed plan, exactly what the refinement promises not
    to certify.  At dpos = 4e-5 the deciding row is agent 2's own (15.a) (-2.5e-5), also
    certified: its tight plan's candidate is compared with the realised state and assumed
    plan its loose plan produced.
    """
    r = _neighbour_loose(1e-4)
    assert r.verdict == "violated" and r.where["agent"] == 1 and r.where["k"] == 6
    assert r.certified is not True, r.certified_by


# --- cycling: a periodic J sampled off its period ----------------------------------------


def test_an_undamped_cycle_with_J_cycling_along_is_violated_whatever_its_period():
    """one_leader, 60 steps, agent 1 placed e(k) = 1.5 (1 - cos(2 pi k / 7.3)) / 2 m off its
    slot (no decay: the same cycle for ever) and J = 100 + 100 e(k)^2 cycling with it.
    Returns: 4, high 1.5 m; but the largest sampled J over the half's second part is below
    the first part's by more than COST_ATOL + COST_RTOL |J| (the peaks fall between
    samples at a different phase), so J_no_decrease is False and the outcome is
    ``still_converging`` (within_precision).  Over periods 6.0, 6.1, ..., 13.9 steps the
    cycle is missed in 22 of 80; with J held constant (the fast tests' craft) never.
    """
    from tests.helpers import run
    from tests.test_claims_convergence import _LONG, _cycle, _placed

    K = run("one_leader", *_LONG).n_steps
    e = _cycle(K, period=7.3)
    trace, s = _placed("one_leader", e, *_LONG, cost=(100.0 + 100.0 * e[:K] ** 2)[:, None])
    r = convergence(trace, s)
    assert r.extra["cycle"]["returns"] >= 2
    assert r.verdict == "violated", (r.extra["outcome"], r.extra["cycle"])
