"""Claim ``terminal_invariance``: the terminal state is in X_f, and the terminal law keeps it there.

For a variant with a terminal set (``terminal-lqr``,
``proofs/variant-terminal-lqr.md``, steps TV.F2-TV.F3), at every solved
agent-step k with terminal error ``dz_N = z*(k+N|k) - z_r(k+N)``:

* ``(Xf)``: ``dz_N`` is in X_f, margin ``1 - max_a x_a^T E_a^{-1} x_a``;
* ``(Xf+)``: ``A_cl^t dz_N`` is in X_f for t = 1..:data:`TAIL_STEPS` (the
  invariance the candidate's tail relies on);
* ``(v)``, ``(u)``: the terminal velocity and the appended input
  ``u_r(k+N) + K dz_N`` are inside the boxes (22.c)-(22.d), margins
  ``1 - |v| / v_max`` and ``1 - |u| / u_max``;
* ``(v+)``, ``(u+)``: along the tail, ``|Delta v| <= v_slack`` and
  ``|K Delta z| <= u_slack``, the tightened boxes X_f was built inside,
  margins relative to the slacks.

Every margin is dimensionless.  The reference is rebuilt from the scenario
(and, for group-level followers, from the leader's realised states), not
read from what the law recorded; the gain and the set are the law's, which
is what the claim is about.  A plan whose terminal state leaves X_f, or a
set that is not invariant, fails it (``tests/test_variant_terminal_lqr.py``).

Premise: the agent solved at k (the terminal constraint binds optimal plans).

Error bounds (:func:`row_margins`): the solve's residual carried through
each row's own function (a level is quadratic in the state; the gain and
the closed-loop powers scale the input and the tail), not the raw residual.

Certificate (:func:`certify_terminal_invariance`): the deciding row's
inequality evaluated exactly in rationals on the recorded plan, the rebuilt
reference and the law's design (``E_a^{-1}``, ``A_cl``, ``K``, the slacks,
all floats read exactly; ``A_cl^t dz_N`` by exact matrix-vector products),
certified when some term of the row lies below ``-bound``.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from gfc_verify.claims.accuracy import Laws, plan_residuals, rounding
from gfc_verify.claims.cases import plans, small_group
from gfc_verify.claims.premises import solved
from gfc_verify.claims.spec import CheckContext, ClaimSpec
from gfc_verify.claims.verdict import ClaimResult, deciding_bound, summarise
from gfc_verify.problems.terminal_lqr import AXIS_STATES
from gfc_verify.reference import reference_trajectory
from gfc_verify.scenario.schema import Scenario
from gfc_verify.tolerances import GEOMETRY_ATOL, TERMINAL_TAIL_STEPS
from gfc_verify.trace import Trace

__all__ = [
    "SPEC", "TAIL_STEPS", "certify_terminal_invariance", "row_margins", "terminal_invariance",
]

#: The premise of ``terminal_invariance``, in words.
PREMISE = "the agent solved its problem at k (X_f binds optimal plans)"

#: Steps of the terminal law's tail checked against X_f and the tightened boxes
#: (a tolerance: :data:`gfc_verify.tolerances.TERMINAL_TAIL_STEPS`).
TAIL_STEPS = TERMINAL_TAIL_STEPS


def _references(trace: Trace, scenario: Scenario, i: int, laws: Laws, N: int):
    """(K, 6) z_r(k+N) and (K, 3) u_r(k+N) of agent i, rebuilt from the scenario."""
    K = trace.n_steps
    spec = scenario.agent(i)
    if spec.role == "follower" and scenario.controller.strategy == "group":
        # z_m(k+N-N_f) + d_im, realised by step k (N = N_f); target_states stops at K
        lead = trace.index(scenario.leader_of(spec.group))
        back = np.maximum(np.arange(K) + N - scenario.controller.follower_horizon, 0)
        z_ref = trace.z[back, lead] + np.concatenate([spec.offset, np.zeros(3)])
    else:
        z_r, _ = reference_trajectory(scenario.reference, laws.model, K + N + 1)
        z_ref = z_r[np.arange(K) + N] + np.concatenate([scenario.absolute_offset(i), np.zeros(3)])
    u_ref = np.array([laws.u_r_N(k, i) for k in range(K)])
    return z_ref, u_ref


def _set_margin(design, dz: np.ndarray) -> np.ndarray:
    """1 - level on the ellipse axes; minus the residual on the axes where X_f = {0}."""
    levels = design.levels(dz)
    parts = []
    for a, eq in enumerate(design.equality_axes):
        x = dz[..., list(AXIS_STATES[a])]
        parts.append(-np.abs(x).max(axis=-1) if eq else 1.0 - levels[..., a])
    return np.min(parts, axis=0)


def _box_margin(x: np.ndarray, bound: np.ndarray) -> np.ndarray:
    """1 - |x|/bound, or minus |x| where the bound is 0 (an equality axis)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(bound > 0, 1.0 - np.abs(x) / np.where(bound > 0, bound, 1.0), -np.abs(x))
    return rel.min(axis=-1)


def _inf_to_2(E_inv: np.ndarray) -> float:
    """``||M||_{inf->2}`` for ``M^T M = E_inv`` (2 x 2): ``max_{|d|_inf <= 1} sqrt(d' E_inv d)``.

    A convex function of ``d`` peaks at a vertex of the box; the vertices
    (1, 1), (1, -1) (and their negatives) give ``E11 + E22 + 2 |E12|``.
    """
    return float(np.sqrt(max(E_inv[0, 0] + E_inv[1, 1] + 2.0 * abs(E_inv[0, 1]), 0.0)))


#: ``||(w, t) - s||_inf <= eps`` with ``s`` in the second-order cone bounds
#: ``||w|| <= t + eps + sqrt(2) eps``: how far the solved (Xf) row's norm may lie
#: beyond 1 in units of the recorded residual (two components per axis).
_CONE_SLOPE = 1.0 + float(np.sqrt(2.0))


def _set_margin_bound(design, x_rows: list[np.ndarray], err: list[np.ndarray],
                      cone: np.ndarray, pull: np.ndarray) -> np.ndarray:
    """Bound on |d (1 - level)| per axis, maximised over the axes (see :func:`row_margins`).

    ``x_rows[a]`` is the axis's (K, 2) recorded vector and ``err[a]`` (K,) the bound on
    its coordinates' error; ``cone`` (K,) bounds ``||M x||``'s own error (the solved
    row's residual) and ``pull`` (K,) the radial pull back into X_f as a fraction of
    the value.  A level ``||M x||^2`` moves by at most ``2 ||M x|| delta + delta^2``
    when ``||M x||`` moves by ``delta = ||M||_{inf->2} err + cone + pull ||M x||``; an
    equality axis's margin ``-|x|_inf`` by ``err + cone + pull |x|_inf``.
    """
    out = np.zeros(len(err[0]))
    for a, eq in enumerate(design.equality_axes):
        if eq:
            out = np.maximum(out, err[a] + cone + pull * np.abs(x_rows[a]).max(axis=-1))
            continue
        level = np.einsum("ki,ij,kj->k", x_rows[a], design.E_inv[a], x_rows[a])
        norm = np.sqrt(np.maximum(level, 0.0))
        delta = _inf_to_2(design.E_inv[a]) * err[a] + cone + pull * norm
        out = np.maximum(out, 2.0 * norm * delta + delta**2)
    return out


def _box_bound(value: np.ndarray, err: np.ndarray, s: np.ndarray, bound) -> np.ndarray:
    """Bound on |d (1 - |x|/bound)|: ``(err + s |x|) / bound`` (the numerator at bound 0)."""
    bound = np.asarray(bound, dtype=float)
    num = err + s[:, None] * np.abs(value)
    return np.where(bound > 0, num / np.where(bound > 0, bound, 1.0), num).max(axis=-1)


def row_margins(
    trace: Trace, scenario: Scenario, i: int, laws: Laws, residual: np.ndarray
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Per-label (K,) margins of agent ``i`` and the bound each carries from the residual.

    ``residual`` (K,) is the solve's primal residual ``eps`` in the rows' units
    (:func:`gfc_verify.claims.accuracy.plan_residuals`).  It enters twice, and
    the bounds add both (``proofs/variant-terminal-lqr.md``, TL.F2-TL.F3):

    * the recorded terminal state is known to ``eps`` in every coordinate
      (the dynamics rows), so ``dz_N`` is known to ``eps`` in the inf-norm;
    * the solved (Xf) row ``||M_a x_a|| <= 1`` (``E_a^{-1} = M_a^T M_a``) may be
      exceeded by ``s = (1 + sqrt 2) eps`` (a cone residual), so the point of
      X_f the exact solve would return may be ``dz_N / (1 + s)``: every row
      linear in ``dz_N`` moves by ``s`` times its own value.

    Through each row's function:

    * ``(Xf)``: ``|d level_a| <= 2 ||M_a x_a|| delta + delta^2``,
      ``delta = ||M_a||_{inf->2} eps + s``;
    * ``(v)``: ``(eps + s |dv|) / v_max``; ``(u)``:
      ``(||K_c||_1 eps + s |(K dz)_c|) / u_max_c``;
    * ``(Xf+)``, ``(v+)``, ``(u+)``: the same through ``A_cl^t``
      (coordinate errors ``||(A_cl^t)_{rows}||_1 eps`` row by row, ``||(K
      A_cl^t)_c||_1 eps``; the pull-back ``s`` times the value, in the level
      ``s ||M_a x_a||``), maximised over t = 1..:data:`TAIL_STEPS`.

    A margin that is a minimum of terms moves by at most the largest term's
    bound.  The level's bound carries its exact quadratic term, so it holds
    for every perturbation inside the box, not only infinitesimal ones
    (``tests/test_variant_terminal_lqr.py`` perturbs the state adversarially
    and scales it back, and checks both against these bounds).
    """
    design = laws.law(int(i)).design
    v_max = np.asarray(scenario.model.v_max, dtype=float)
    u_max = np.asarray(scenario.model.u_max, dtype=float)
    a = trace.index(int(i))
    N = int(trace.horizon[a])
    z_ref, u_ref = _references(trace, scenario, int(i), laws, N)
    z_N = trace.z_plan[:, a, N]  # (K, 6)
    dz = z_N - z_ref
    eps = np.asarray(residual, dtype=float)
    s = _CONE_SLOPE * eps
    col = eps[:, None]
    axes = [list(AXIS_STATES[b]) for b in range(len(design.equality_axes))]
    K = np.asarray(design.K, dtype=float)
    margins = {
        "(Xf)": _set_margin(design, dz),
        "(v)": (1.0 - np.abs(z_N[:, 3:6]) / v_max).min(axis=-1),
        "(u)": (1.0 - np.abs(u_ref + dz @ K.T) / u_max).min(axis=-1),
    }
    bounds = {
        "(Xf)": _set_margin_bound(design, [dz[:, c] for c in axes], [eps] * len(axes), s, 0 * s),
        "(v)": _box_bound(dz[:, 3:6], col * np.ones(3), s, v_max),
        "(u)": _box_bound(dz @ K.T, col * np.abs(K).sum(axis=1), s, u_max),
    }
    tail, power = dz, np.eye(6)
    terms = {"(Xf+)": [], "(v+)": [], "(u+)": []}
    err = {"(Xf+)": [], "(v+)": [], "(u+)": []}
    for _ in range(TAIL_STEPS):
        tail, power = tail @ design.A_cl.T, design.A_cl @ power
        terms["(Xf+)"].append(_set_margin(design, tail))
        terms["(v+)"].append(_box_margin(tail[:, 3:6], design.v_slack))
        terms["(u+)"].append(_box_margin(tail @ K.T, design.u_slack))
        gains = [np.abs(power[c]).sum(axis=1).max() * eps for c in axes]
        err["(Xf+)"].append(_set_margin_bound(design, [tail[:, c] for c in axes], gains,
                                              0 * s, s))
        err["(v+)"].append(_box_bound(tail[:, 3:6], col * np.abs(power[3:6]).sum(axis=1), s,
                                      design.v_slack))
        err["(u+)"].append(_box_bound(tail @ K.T, col * np.abs(K @ power).sum(axis=1), s,
                                      design.u_slack))
    for label in terms:
        margins[label] = np.min(terms[label], axis=0)
        bounds[label] = np.max(err[label], axis=0)
    return margins, bounds


def terminal_invariance(
    trace: Trace, scenario: Scenario, ids, scope: str, laws: Laws | None = None
) -> ClaimResult:
    """``terminal_invariance`` for the agents ``ids`` (see the module docstring).

    Each row's error bound is the residual carried through the row's function
    (:func:`row_margins`) plus float rounding: the margins are dimensionless
    and quadratic in what the solver constrains, so the raw residual is no
    bound on them.
    """
    laws = laws or Laws(trace, scenario)
    ok = solved(trace)
    residual = np.nan_to_num(plan_residuals(trace, trace.agent_ids), nan=0.0)
    margins, where, premise, bound = [], [], [], []
    for i in np.asarray(ids).tolist():
        if getattr(laws.law(int(i)), "design", None) is None:
            continue
        a = trace.index(int(i))
        rows, bounds = row_margins(trace, scenario, int(i), laws, residual[:, a])
        for label, m in rows.items():
            for k in range(trace.n_steps):
                margins.append(m[k])
                premise.append(ok[k, a])
                bound.append(bounds[label][k])
                where.append({"k": k, "agent": int(i), "label": label})
    m = np.array(margins, dtype=float)
    return summarise(
        "terminal_invariance", scope, m, GEOMETRY_ATOL, where,
        note="terminal error in X_f and A_cl^t of it (t = 1..20) in X_f; terminal velocity "
        "and appended input inside the boxes; margins dimensionless (1 - level, 1 - |x|/bound)",
        premise=np.array(premise, dtype=bool), premise_text=PREMISE,
        empty_reason="no agent has a terminal set",
        error_bound=np.array(bound) + rounding(m) if len(m) else None,
    )


def _check(ctx: CheckContext, scope: str) -> ClaimResult:
    return terminal_invariance(ctx.trace, ctx.scenario, ctx.ids(scope), scope, ctx.laws)


def _terminal_out(trace: Trace, scenario: Scenario) -> Trace:
    """Agent 2's terminal planned state moved 100 m out of X_f, every step."""
    N = int(trace.horizon[trace.index(2)])
    return plans(trace, 2, slice(N, N + 1), 100.0)
def _q(a) -> list[Fraction]:
    return [Fraction(float(x)) for x in np.ravel(a)]


def _matvec(M: list, x: list) -> list[Fraction]:
    return [sum((m * v for m, v in zip(row, x, strict=True)), Fraction(0)) for row in M]


def _set_beyond(design, dz: list, b: Fraction) -> bool:
    """Exact: some axis of ``dz`` has ``1 - x' E^-1 x < -b`` (``-|x| < -b`` where X_f = {0})."""
    for a, eq in enumerate(design.equality_axes):
        x = [dz[j] for j in AXIS_STATES[a]]
        if eq:
            if max(abs(v) for v in x) > b:
                return True
            continue
        E = [_q(r) for r in design.E_inv[a]]
        if sum((x[p] * E[p][q] * x[q] for p in range(2) for q in range(2)), Fraction(0)) > 1 + b:
            return True
    return False


def _box_beyond(x: list, bound, b: Fraction) -> bool:
    """Exact: some ``1 - |x|/bound < -b`` (``-|x| < -b`` where the bound is 0)."""
    return any(abs(v) > ((1 + b) * c if c > 0 else b) for v, c in zip(x, _q(bound), strict=True))


def certify_terminal_invariance(res: ClaimResult, ctx: CheckContext) -> tuple[bool, str]:
    """Is the deciding row's margin below minus its bound, exactly?

    The row's margin is a minimum of terms (axes of X_f, components of a
    box, steps of the tail); it lies below ``-bound`` exactly when one term
    does, so each term is decided in rationals: ``x' E^-1 x > 1 + bound``,
    ``|x| > (1 + bound) x_max`` (``|x| > bound`` on a zero bound), with
    ``dz_N = z*(k+N|k) - z_r(k+N)`` from the recorded plan and the reference
    the checker rebuilds, ``u = u_r(k+N) + K dz_N`` and the tail
    ``A_cl^t dz_N`` (t = 1..:data:`TAIL_STEPS`) by exact products.
    """
    trace, scenario, w = ctx.trace, ctx.scenario, res.where
    k, i, label = int(w["k"]), int(w["agent"]), w["label"]
    design = ctx.laws.law(i).design
    a = trace.index(i)
    N = int(trace.horizon[a])
    z_ref, u_ref = _references(trace, scenario, i, ctx.laws, N)
    z_N = _q(trace.z_plan[k, a, N])
    dz = [x - y for x, y in zip(z_N, _q(z_ref[k]), strict=True)]
    K, A = [_q(r) for r in design.K], [_q(r) for r in design.A_cl]
    b = Fraction(deciding_bound(res))
    if label == "(Xf)":
        beyond = _set_beyond(design, dz, b)
    elif label == "(v)":
        beyond = _box_beyond(z_N[3:6], scenario.model.v_max, b)
    elif label == "(u)":
        u = [x + y for x, y in zip(_q(u_ref[k]), _matvec(K, dz), strict=True)]
        beyond = _box_beyond(u, scenario.model.u_max, b)
    else:
        beyond, tail = False, dz
        for _ in range(TAIL_STEPS):
            tail = _matvec(A, tail)
            beyond = (_set_beyond(design, tail, b) if label == "(Xf+)"
                      else _box_beyond(tail[3:6], design.v_slack, b) if label == "(v+)"
                      else _box_beyond(_matvec(K, tail), design.u_slack, b))
            if beyond:
                break
    return beyond, (f"exact rational evaluation of {label} at k={k}, agent {i} (the recorded "
                    f"plan, the rebuilt reference, the law's design): a term below "
                    f"-{float(b):.2g}")


#: ``terminal_invariance`` as ``terminal-lqr`` adds it (steps TL.F2-TL.F3 of its proof);
#: ``terminal-repair`` adds it with its own proof link.
SPEC = ClaimSpec(
    name="terminal_invariance", scopes=("leaders", "group"), premise=PREMISE,
    unit="1",  # every margin is relative (X_f's level, the boxes)
    check=_check,
    certifier=certify_terminal_invariance,
    proof=("proofs/variant-terminal-lqr.md#TL.F3", "proofs/variant-terminal-lqr.md#TL.F2"),
    holds=small_group(), violated=small_group(_terminal_out))
