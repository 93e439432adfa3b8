"""Self-checks for the lecture exercises: ``teach.check("L5.2", answer, ...)``.

Each exercise has a checker that *recomputes* the expected value from the
toolkit (or from the run passed as context) and compares the student's answer
by value and tolerance; no answer is stored here as a literal, so the student
notebooks carry none.  A wrong answer is rejected with a message saying what
was expected in form (type, shape, units) and, where it helps, in which
direction the answer is off, never the answer itself.

``check`` prints its verdict and returns ``True``/``False``; it never raises,
so a student notebook runs top to bottom with exercises left open.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

__all__ = ["CHECKS", "check", "exercise"]

#: exercise id -> ``checker(answer, **context)`` returning None (right) or a message (wrong)
CHECKS: dict[str, Callable[..., str | None]] = {}


def exercise(ex_id: str):
    """Register the checker of exercise ``ex_id``."""

    def register(fn):
        if ex_id in CHECKS:
            raise ValueError(f"exercise {ex_id} registered twice")
        CHECKS[ex_id] = fn
        return fn

    return register


def check(ex_id: str, answer, **context) -> bool:
    """Check ``answer`` to exercise ``ex_id``; print the verdict, return whether it is right."""
    if ex_id not in CHECKS:
        print(f"{ex_id}: no such exercise (known: {', '.join(sorted(CHECKS))})")
        return False
    if answer is ... or answer is None:
        print(f"{ex_id}: not answered yet (set `answer` and run the cell again).")
        return False
    try:
        msg = CHECKS[ex_id](answer, **context)
    except Exception as err:  # a malformed answer is feedback, not a crash
        msg = f"could not check this answer ({type(err).__name__}: {err})."
    if msg is None:
        print(f"{ex_id}: correct.")
        return True
    print(f"{ex_id}: not yet. {msg}")
    return False


# ----------------------------------------------------------------- helpers
def _number(answer, expected: float, rtol: float = 1e-3, atol: float = 0.0,
            what: str = "the value") -> str | None:
    if isinstance(answer, bool) or not np.isscalar(answer) or not np.isreal(answer):
        return f"expected a single real number for {what}, got {type(answer).__name__}."
    a = float(answer)
    if np.isclose(a, expected, rtol=rtol, atol=atol):
        return None
    side = "too large" if a > expected else "too small"
    return f"{what} is {side} (tolerance: relative {rtol:g})."


def _integer(answer, expected: int, what: str) -> str | None:
    if isinstance(answer, bool) or not isinstance(answer, int | np.integer):
        return f"expected an integer for {what}, got {type(answer).__name__}."
    if int(answer) == expected:
        return None
    return f"{what} is {'too large' if answer > expected else 'too small'}."


def _array(answer, expected: np.ndarray, atol: float, what: str) -> str | None:
    a = np.asarray(answer, dtype=float)
    if a.shape != expected.shape:
        return f"{what} should have shape {expected.shape}, got {a.shape}."
    err = float(np.abs(a - expected).max())
    if err <= atol:
        return None
    return f"{what} is off by up to {err:.3g} in some entry (tolerance {atol:g})."


def _name_set(answer, expected: set[str], what: str) -> str | None:
    if isinstance(answer, str) or not hasattr(answer, "__iter__"):
        return f"expected a set of names for {what}, got {type(answer).__name__}."
    a = {str(x) for x in answer}
    if a == expected:
        return None
    missing, extra = len(expected - a), len(a - expected)
    return f"{what}: {missing} name(s) missing, {extra} name(s) that do not belong."


def _verdicts(claims, scope: str, verdict: str) -> set[str]:
    return {c.claim for c in claims if c.scope == scope and c.verdict == verdict}


# --------------------------------------------------------------------- L0
@exercise("L0.1")
def _l0_1(answer):
    from gfc_verify.claims import VERDICTS, summarise

    if answer not in VERDICTS:
        return f"a verdict is one of {VERDICTS}."
    expected = summarise("ex", "demo", np.array([0.5, -3e-6, 1e-7, 2.0]), 1e-6).verdict
    return None if answer == expected else "look for the row that decides: the most negative."


@exercise("L0.2")
def _l0_2(answer, claims):
    return _name_set(answer, _verdicts(claims, "leaders", "violated"), "the violated claims")


# --------------------------------------------------------------------- L1
_TAU_V, _TS = 3.0, 0.2  # the paper's Section 4.1 values, as in lecture L1


@exercise("L1.1")
def _l1_1(answer):
    e = np.exp(-_TAU_V * _TS)
    k = 0
    while e**k >= 0.01:
        k += 1
    return _integer(answer, k, "the number of steps")


@exercise("L1.2")
def _l1_2(answer):
    from gfc_verify.model import discretise

    if not isinstance(answer, tuple | list) or len(answer) != 2:
        return "expected a pair (G_lim, H_lim): a 2x2 matrix and a 2-vector for one axis."
    G, H = discretise(1e7, _TS)  # tau_v -> infinity, numerically
    axis = [0, 3]
    return (_array(answer[0], G[np.ix_(axis, axis)], 1e-5, "G_lim")
            or _array(np.ravel(answer[1]), H[axis, 0], 1e-5, "H_lim"))


@exercise("L1.3")
def _l1_3(answer):
    from gfc_verify.model import discretise
    from gfc_verify.terminal import velocity_hold_gain

    G, H = discretise(_TAU_V, _TS)
    A = G + H @ velocity_hold_gain()
    z, n = np.array([0, 0, 0, 0.5, 0, 0]), 0
    while abs(z[0]) < 10.0 - 1e-9:
        z, n = A @ z, n + 1
    return _integer(answer, n, "the number of steps")


# --------------------------------------------------------------------- L3
def _lambda_max(P: np.ndarray, alpha: float = 1.0, rho: float = 0.1) -> float:
    from gfc_verify.model import discretise
    from gfc_verify.terminal import lambda_matrix, velocity_hold_gain

    G, H = discretise(_TAU_V, _TS)
    lam = lambda_matrix(G, H, velocity_hold_gain(), P, alpha, rho)
    return float(np.linalg.eigvalsh(lam)[-1])


@exercise("L3.1")
def _l3_1(answer, G, H, P, alpha, rho, dz_N, w, stage_0):
    from gfc_verify.problems.p1_terminal_leader import terminal_value_closed_form

    expected = terminal_value_closed_form(G, H, 10 * P, alpha, rho, dz_N, w) - stage_0
    return _number(answer, expected, rtol=1e-6, atol=1e-9, what="eta with 10 P")


@exercise("L3.2")
def _l3_2(answer):
    expected = _lambda_max(np.diag([120.0, 120, 120, 20, 20, 20]))
    return _number(answer, expected, rtol=1e-4, what="lambda_max")


@exercise("L3.3")
def _l3_3(answer):
    P = np.asarray(answer, dtype=float)
    if P.shape != (6, 6):
        return f"P should be 6x6, got shape {P.shape}."
    if not np.allclose(P, P.T, atol=1e-9 * max(1.0, np.abs(P).max())):
        return "P should be symmetric."
    if np.linalg.eigvalsh(P - np.eye(6))[0] < -1e-9 * max(1.0, np.abs(P).max()):
        return "P should satisfy P >= I (the smallest eigenvalue of P - I is negative)."
    lam = _lambda_max(P)
    return None if lam < 1.01 else f"lambda_max(Lambda(P)) = {lam:.4g}, not yet below 1.01."


# --------------------------------------------------------------------- L7
@exercise("L7.1")
def _l7_1(answer, trace, scenario):
    solved = np.isin(trace.status, ("optimal", "optimal_inaccurate"))
    both = solved[:-1].all(axis=1) & solved[1:].all(axis=1)
    expected = float(trace.eta[:-1].sum(axis=1)[both].max())
    return _number(answer, expected, rtol=1e-6, what="the largest sum of eta")


@exercise("L7.2")
def _l7_2(answer, ratio):
    if not isinstance(answer, bool | np.bool_):
        return "expected True or False."
    return None if bool(answer) == bool(np.min(ratio) > 0) else "look at the sign of the minimum."


# --------------------------------------------------------------------- L6
@exercise("L6.1")
def _l6_1(answer, trace, scenario):
    from gfc_verify.claims.theorem1 import shifted_candidates

    m = shifted_candidates(trace, scenario).margins["(22.c)"]
    solved = np.isin(trace.status[:-1], ("optimal", "optimal_inaccurate"))
    expected = -float(np.nanmin(np.where(solved, m, np.nan)))
    if np.isscalar(answer) and float(answer) < 0:
        return "give the excess as a positive number (minus the margin)."
    return _number(answer, expected, rtol=1e-3, what="the excess over v_max")


@exercise("L6.2")
def _l6_2(answer, trace):
    if not isinstance(answer, str) or not answer.startswith("("):
        return 'expected a family label such as "(22.c)".'
    expected = trace.diagnoses[0].worst()[0][0]
    return None if answer == expected else "read the first diagnosis: the largest slack first."


# --------------------------------------------------------------------- L8
@exercise("L8.1")
def _l8_1(answer):
    from gfc_verify.problems.p4_follower_member import nu_root

    expected = float(nu_root(4.0, np.array([3.0]), 0.02, np.array([5 - 1]))[0])
    return _number(answer, expected, rtol=1e-9, what="nu")


@exercise("L8.2")
def _l8_2(answer, alpha, beta):
    from gfc_verify.model import discretise
    from gfc_verify.terminal import sdp_certificate, velocity_hold_gain

    G, H = discretise(_TAU_V, _TS)
    kappa = 2 * 2 * (beta + beta)  # two neighbours
    bound = sdp_certificate(G, H, alpha, 0.1, velocity_hold_gain(), extra_diagonal=kappa)
    return _number(answer, bound.lower_bound, rtol=1e-4, what="the lower bound")


# --------------------------------------------------------------------- L5
@exercise("L5.1")
def _l5_1(answer):
    p_i, p_j, R = np.zeros(3), np.array([3.0, 4.0, 0.0]), 0.5
    return _number(answer, (np.linalg.norm(p_i - p_j) - 2 * R) / 2, rtol=1e-9, what="mu_ij")


@exercise("L5.2")
def _l5_2(answer, trace):
    d = np.linalg.norm(trace.z[:, 0, :3] - trace.z[:, 1, :3], axis=1)
    return _number(answer, float(d.min()), rtol=1e-6, what="the closest approach")


# --------------------------------------------------------------------- L4
@exercise("L4.1")
def _l4_1(answer):
    from gfc_verify.dmpc import hold_plan
    from gfc_verify.model import LinearModel

    model = LinearModel.from_parameters(_TAU_V, _TS, v_max=(15.0,) * 3, u_max=(15.0,) * 3)
    _, z = hold_plan(model, np.array([0.0, 0, 0, 2, 0, 0]), 5)
    return _number(answer, float(z[-1, 0]), rtol=1e-9, what="the final x position")


@exercise("L4.2")
def _l4_2(answer):
    if answer not in ("hold", "solve"):
        return 'expected "hold" or "solve".'
    # Only a solved plan at k = 0 says anything about feasibility of Problem 2 there.
    return None if answer == "solve" else "under that rule, is Problem 2 solved at k = 0?"


# --------------------------------------------------------------------- L2
def _dare_axis(alpha: float = 1.0, rho: float = 0.1):
    import control

    from gfc_verify.model import discretise

    G6, H6 = discretise(_TAU_V, _TS)
    G, H = G6[np.ix_([0, 3], [0, 3])], H6[[0, 3], :1]
    P, _, _ = control.dare(G, H, alpha * np.eye(2), rho * np.eye(1))
    K = -np.linalg.solve(rho * np.eye(1) + H.T @ P @ H, H.T @ P @ G)
    return G, H, P, K


@exercise("L2.1")
def _l2_1(answer):
    _, _, P, K = _dare_axis()
    P_inv = np.linalg.inv(P)
    rows = [(np.array([0.0, 1.0]), 5.0), (K.ravel(), 2.0)]
    expected = min(b * b / (a @ P_inv @ a) for a, b in rows)
    return _number(answer, expected, rtol=1e-6, what="the terminal level c")


@exercise("L2.2")
def _l2_2(answer):
    from gfc_verify.terminal import lambda_matrix

    G, H, P, _ = _dare_axis()
    lam = lambda_matrix(G, H, np.array([[0.0, 1.0]]), P, 1.0, 0.1)
    return _number(answer, float(np.linalg.eigvalsh(lam).max()), rtol=1e-6, what="lambda_max")


# --------------------------------------------------------------------- L9
@exercise("L9.1")
def _l9_1(answer, trace):
    if not isinstance(answer, tuple | list) or len(answer) != 2:
        return "expected a pair (k, uav)."
    ids = trace.agents_of("member")
    st = trace.status[:, [trace.index(int(i)) for i in ids]]
    bad = ~np.isin(st, ("optimal", "optimal_inaccurate")) & (st != "initial_plan")
    k, j = np.argwhere(bad)[0]
    if int(answer[0]) != int(k):
        return f"the step is {'too late' if int(answer[0]) > k else 'too early'}."
    return None if int(answer[1]) == int(ids[j]) else "right step, other UAV."


@exercise("L9.2")
def _l9_2(answer, d_min, R):
    if not isinstance(answer, bool | np.bool_):
        return "expected True or False."
    return None if bool(answer) == bool(d_min >= 2 * R) else "compare d_ij_min with 2R."


# -------------------------------------------------------------------- L10
@exercise("L10.1")
def _l10_1(answer, scenario):
    from gfc_verify.dmpc import group_safety_radius

    return _number(answer, group_safety_radius(scenario, 2), rtol=1e-9, what="R_m")


@exercise("L10.2")
def _l10_2(answer, trace):
    gc = [trace.index(int(i)) for i in trace.agents_of("group", group=1)]
    ok = np.isin(trace.status[:, gc], ("optimal", "optimal_inaccurate"))
    both = ok[:-1].all(axis=1) & ok[1:].all(axis=1)
    expected = int((np.diff(trace.cost[:, gc].sum(axis=1))[both] > 0).sum())
    return _integer(answer, expected, "the number of rising transitions")


# -------------------------------------------------------------------- L11
@exercise("L11.1")
def _l11_1(answer):
    n, z = 50, 1.96
    expected = (z * z / (2 * n) + z * math.sqrt(z * z / (4 * n * n))) / (1 + z * z / n)
    return _number(answer, expected, rtol=1e-6, what="the upper end")


@exercise("L11.2")
def _l11_2(answer):
    from gfc_verify.hunt import HUNTABLE_CLAIMS

    if answer not in HUNTABLE_CLAIMS:
        return f"not a huntable claim; they are {', '.join(HUNTABLE_CLAIMS)}."
    from gfc_verify.steps import STEPS

    return None if answer in STEPS["T1.S3"].claims else "that claim checks another step."


# -------------------------------------------------------------------- L12
@exercise("L12.1")
def _l12_1(answer):
    from gfc_verify.steps import STEPS

    expected = {i for i, s in STEPS.items()
                if i.startswith("T1.") and "recursive_feasibility" in s.claims}
    return _name_set(answer, expected, "the step ids")
