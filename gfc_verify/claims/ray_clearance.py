"""Claim ``ray_clearance`` of variant ``exact-vo``: the planned rays against the true geometry.

``proofs/variant-exact-vo.md``, steps X6-X7: (X15.b)-(X15.c) are inner
approximations of the true clearance of the velocity-hold rays from k+N, so
this claim can fail only through the solver's residual or a wrong row; the
paper's own plans violate it (the checker can fail).

Certificate (:func:`certify_ray_clearance`): the deciding row's inequality
on the recorded plans, exactly: ``min_{t >= 0} ||dq + t dw||`` against the
radius less the row's error bound, squared and in rationals
(:func:`gfc_verify.families.clearance_below`), with the same stopped-ray
convention as the checker.
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import numpy as np

from gfc_verify.claims.cases import small_group
from gfc_verify.claims.premises import solved
from gfc_verify.claims.spec import CheckContext, ClaimSpec
from gfc_verify.claims.verdict import ClaimResult, deciding_bound, summarise
from gfc_verify.families import clearance_below
from gfc_verify.problems.exact_vo import moving, ray_clearance
from gfc_verify.tolerances import FLOAT_ROUNDING, GEOMETRY_ATOL

__all__ = ["PREMISE", "SPEC", "ray_clearance_claim", "certify_ray_clearance"]

#: The premise of ``ray_clearance``, in words.
PREMISE = "the agent (and, for a pair, the other agent) solved at k"


def ray_clearance_claim(trace, scenario, laws) -> ClaimResult:
    """Every planned velocity-hold ray against the true geometry, for every t >= 0.

    For each solved agent-step: ``min_t ||ray_i(t) - ray_j(t)|| - 2R`` for
    every j of its collision set that solved too (both optimal plans, both
    rays from k+N), and ``min_t ||ray_i(t) - (p_s + t v_s)|| - (R + r_s)``
    (horizontal, plus the group radius for a group-level leader) for every
    obstacle in its problem, with ``p_s``, ``v_s`` the obstacle's axis and
    velocity at k+N taken from the scenario, not from the problem data.
    (X15.b)-(X15.c) are inner approximations of these, so the claim can fail
    only through the solver's residual or a wrong row.  A relative speed
    below :data:`~gfc_verify.problems.exact_vo.STOPPED` counts as zero, as in
    the rows: such a ray is a point to the solver's precision (its noise
    would put the nearest point ~1e7 s ahead and the error bound with it).
    """
    ok = solved(trace)
    Ts = scenario.model.Ts
    R = scenario.controller.R
    residual = np.nan_to_num(np.asarray(trace.solve_residual, dtype=float), nan=0.0)
    rows, where, premise, bound = [], [], [], []

    def add(d, t_star, eps, prem, at):
        # a row violated by eps lets the ray drift eps per second: the bound grows with t*
        for k in range(trace.n_steps):
            rows.append(d[k])
            bound.append(eps[k] * (1.0 + t_star[k]) + FLOAT_ROUNDING * abs(d[k]))
            premise.append(bool(prem[k]))
            where.append({"k": k, **at})

    for i in trace.agent_ids.tolist():
        a = trace.index(i)
        law = laws.law(i)
        N = int(trace.horizon[a])
        z_N = trace.z_plan[:, a, N]  # (K, 6)
        for j in trace.neighbours[i]:
            b = trace.index(j)
            if int(trace.horizon[b]) != N or j < i:
                continue  # each pair once; rays compared at one instant k+N
            zj = trace.z_plan[:, b, N]
            d, t_star = ray_clearance(z_N[:, 0:3] - zj[:, 0:3], moving(z_N[:, 3:6] - zj[:, 3:6]))
            add(d - 2 * R, t_star, residual[:, a] + residual[:, b], ok[:, a] & ok[:, b],
                {"agent": i, "other": int(j), "label": "(X15.b)"})
        for o in law.obstacles:
            t = Ts * (np.arange(trace.n_steps) + N)
            c, v = o.centre(t), o.velocity(t)  # (K, 2), from the scenario
            d, t_star = ray_clearance(z_N[:, 0:2] - c, moving(z_N[:, 3:5] - v))
            add(d - (R + o.radius + law.extra_radius), t_star, residual[:, a], ok[:, a],
                {"agent": i, "obstacle": o.name, "label": "(X15.c)"})
    return summarise(
        "ray_clearance", "all agents", np.array(rows, dtype=float), GEOMETRY_ATOL,
        lambda r: where[r],
        note="true distance of the planned velocity-hold rays, min over t >= 0 (closed form), "
        "margin = d - 2R (pairs) or d - (R + r_s) (obstacles, horizontal); error bound "
        "= solve residual x (1 + t*), the drift of a ray whose rows hold to the residual",
        premise=np.array(premise, dtype=bool),
        premise_text=PREMISE,
        empty_reason="no collision pairs and no obstacles",
        error_bound=np.array(bound) if bound else None,
    )


def _rays_meet(trace, scenario):
    """Agent 3's terminal planned state on agent 2's, every step: their rays meet."""
    z = trace.z_plan.copy()
    a, b = trace.index(2), trace.index(3)
    N = int(trace.horizon[a])
    z[:, b, N] = z[:, a, N]
    return dataclasses.replace(trace, z_plan=z)
def _exact(v) -> list[Fraction]:
    return [Fraction(float(x)) for x in np.ravel(v)]


def certify_ray_clearance(res: ClaimResult, ctx: CheckContext) -> tuple[bool, str]:
    """Is the deciding ray's exact clearance below its radius by more than the row's bound?

    The data are the ones the checker reads: both recorded plans' states
    at k+N (a pair) or the plan and the obstacle's axis and velocity at k+N
    from the scenario (an obstacle), as floats, then exact: the relative
    ray ``dq + t dw`` (``dw`` zero where the float relative speed is below
    :data:`~gfc_verify.problems.exact_vo.STOPPED`, the checker's convention)
    and the level ``radius - bound``; certified when the squared clearance
    over t >= 0 is below the level squared (no root, no division).
    """
    trace, scenario, w = ctx.trace, ctx.scenario, res.where
    k, i = int(w["k"]), int(w["agent"])
    a = trace.index(i)
    N = int(trace.horizon[a])
    z = trace.z_plan[k, a, N]
    b = Fraction(deciding_bound(res))
    R = Fraction(float(scenario.controller.R))
    if w["label"] == "(X15.b)":
        zj = trace.z_plan[k, trace.index(int(w["other"])), N]
        dq = [x - y for x, y in zip(_exact(z[0:3]), _exact(zj[0:3]), strict=True)]
        dw_f = z[3:6] - zj[3:6]
        dw = [x - y for x, y in zip(_exact(z[3:6]), _exact(zj[3:6]), strict=True)]
        radius, what = 2 * R, f"agents {i} and {w['other']}: 2R"
    else:
        law = ctx.laws.law(i)
        o = next(o for o in law.obstacles if o.name == w["obstacle"])
        t = scenario.model.Ts * (np.arange(trace.n_steps) + N)
        c, v = o.centre(t)[k], o.velocity(t)[k]  # the checker's floats
        dq = [x - y for x, y in zip(_exact(z[0:2]), _exact(c), strict=True)]
        dw_f = z[3:5] - v
        dw = [x - y for x, y in zip(_exact(z[3:5]), _exact(v), strict=True)]
        radius = R + Fraction(float(o.radius)) + Fraction(float(law.extra_radius))
        what = f"agent {i} and obstacle {o.name}: R + r_s"
    if not moving(dw_f[None])[0].any():  # the checker's stopped-ray convention
        dw = [Fraction(0)] * len(dw)
    level = radius - b
    below = bool(level > 0 and clearance_below(dq, dw, level))
    return below, (f"exact: squared clearance of the relative ray (t >= 0, k={k}, {what}) "
                   f"< ({what.rsplit(': ', 1)[1]} - {float(b):.2g})^2 in rationals")


#: ``ray_clearance``, over every agent at once.
SPEC = ClaimSpec(
    name="ray_clearance", scopes=("all agents",), unit="m",
    premise=PREMISE,
    check=lambda ctx, scope: ray_clearance_claim(ctx.trace, ctx.scenario, ctx.laws),
    certifier=certify_ray_clearance,
    proof=("proofs/variant-exact-vo.md#X7", "proofs/variant-exact-vo.md#X6"),
    holds=small_group(scope="all agents"), violated=small_group(_rays_meet, "all agents"))
