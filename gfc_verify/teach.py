"""Self-checks for the lecture exercises: ``teach.check("L5.2", answer, ...)``.

No answer is stored in clear, here or in the student notebooks.  An
exercise whose answer is one fixed number or word is checked against its
keys (:data:`gfc_verify.teach_keys.KEYS`): a salted PBKDF2 digest of the
answer rounded to 7 significant digits, made from ``tests/teach_answers.py``
(the instructor's recomputation, not shipped in the wheel).  An exercise on
the student's own run recomputes the expected value from the run passed as
context; a design, derivation or implementation exercise is checked by the
property it must have.  Equivalent forms of a right answer are accepted
(arrays of size 1, 0-d arrays, integral floats, words in any case, one name
for a set of one).
A wrong answer is rejected with a message saying what was expected in form
(type, shape, units) and a hint about the method, never the answer itself
nor the direction in which it is off (that would let an answer be found by
bisection).

``check`` prints its verdict and returns ``True``/``False``; it never raises,
so a student notebook runs top to bottom with exercises left open.

The answer keys, their digests and the generated :data:`KEYS` literal are
:mod:`gfc_verify.teach_keys`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from gfc_verify.teach_keys import as_scalar, keyed

__all__ = ["CHECKS", "L6_2_WINDOWS", "L3_4_NORMAL", "check", "exercise"]

#: Statuses of a solved plan: :data:`gfc_verify.problems.solver.SOLVED`, copied because
#: that module imports CVXPY (``tests/test_teach.py`` keeps them equal).
_SOLVED = ("optimal", "optimal_inaccurate")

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
# Equivalent forms of one answer are accepted: a NumPy scalar, a 0-d array or
# an array of size 1 for a number; an integral float for an integer; any case
# and surrounding spaces for a word; a single name for a set of one name.
# A wrong answer gets a hint about the method, never the direction in which
# it is off: "too large / too small" lets an answer be found by bisection
# without doing the exercise.


def _number(answer, expected: float, rtol: float = 1e-3, atol: float = 0.0,
            what: str = "the value", hint: str = "") -> str | None:
    a = as_scalar(answer)
    if a is None:
        return f"expected a single real number for {what}, got {type(answer).__name__}."
    if not math.isfinite(a):
        return f"{what} should be a finite number, got {a}."
    if np.isclose(a, expected, rtol=rtol, atol=atol):
        return None
    return f"{what} is not right (tolerance: relative {rtol:g}).{' ' + hint if hint else ''}"


def _word(answer, choices: tuple[str, ...]) -> str | None:
    """``answer`` as one of ``choices`` (any case, spaces stripped), or None if it is none."""
    if not isinstance(answer, str):
        return None
    w = answer.strip().lower()
    return w if w in choices else None


def _array(answer, expected: np.ndarray, atol: float, what: str) -> str | None:
    a = np.asarray(answer, dtype=float)
    if a.shape != expected.shape and a.size == expected.size:
        a = a.reshape(expected.shape)  # a row for a column, (2,) for (2, 1): the same numbers
    if a.shape != expected.shape:
        return f"{what} should have shape {expected.shape}, got {a.shape}."
    if float(np.abs(a - expected).max()) <= atol:
        return None
    # not by how much: the size of the worst error finds each entry in two calls
    return f"{what} is not right in some entry (tolerance {atol:g})."


def _name_set(answer, expected: set[str], what: str, hint: str = "") -> str | None:
    """A set of names; the message never counts the names missing or extra (that would
    let the set be found one name at a time)."""
    if isinstance(answer, str):
        answer = {answer}  # one name for a set of one name
    if not hasattr(answer, "__iter__"):
        return f"expected a set of names for {what}, got {type(answer).__name__}."
    a = {str(x).strip() for x in answer}
    if a == expected:
        return None
    return f"{what}: not the right set.{' ' + hint if hint else ''}"


def _int_tuples(answer, width: int, what: str) -> set[tuple[int, ...]] | str:
    """``answer`` as a set of integer ``width``-tuples (a list, a set, an (n, width) array,
    or a single tuple for a set of one), or a message saying why it is not one."""
    a = np.asarray(list(answer) if isinstance(answer, set | frozenset) else answer, dtype=float)
    if a.ndim == 1 and a.size == width:
        a = a.reshape(1, width)  # one tuple for a set of one
    if a.size == 0:
        return set()
    if a.ndim != 2 or a.shape[1] != width:
        return f"expected {what}: a set of {width}-tuples of integers."
    if not np.all(np.isfinite(a)) or np.any(a != np.round(a)):
        return f"expected {what}: the entries should be integers."
    return {tuple(int(x) for x in row) for row in a}


def _int_set(answer, what: str) -> set[int] | str:
    """``answer`` as a set of integers (any iterable of integral numbers, one number for a
    set of one), or a message saying why it is not one."""
    one = as_scalar(answer)
    if one is not None:
        answer = [one]
    if isinstance(answer, str) or not hasattr(answer, "__iter__"):
        return f"expected {what}: a set of integers."
    values = [as_scalar(x) for x in answer]
    if any(v is None or not math.isfinite(v) or v != round(v) for v in values):
        return f"expected {what}: every entry an integer."
    return {int(v) for v in values}


# --------------------------------------------------------------------- L0
@exercise("L0.1")
def _l0_1(answer):
    from gfc_verify.claims import VERDICTS

    if isinstance(answer, str) or not isinstance(answer, tuple | list) or len(answer) != 5:
        return "expected a list of five verdicts, one per set of rows, in order."
    words = [_word(a, tuple(VERDICTS)) for a in answer]
    if None in words:
        return f"every entry is a verdict, one of {VERDICTS}."
    # one key for the five verdicts together: a single word is a choice among four
    return keyed("L0.1", ",".join(words), "the verdicts",
                  "fold each set on its own: one row below -tol decides; no rows is no check.")


@exercise("L0.2")
def _l0_2(answer):
    from gfc_verify.claims import VERDICTS, summarise

    if not callable(answer):
        return "expected a function fold(margins, tol) returning a verdict."
    tol = 1e-6
    cases = [  # (margins, what the case tests); no margin sits exactly on +-tol
        ([0.3, 2e-6, 0.1], "every row holds with room"),
        ([0.3, 2e-7, 0.1], "one row inside the tolerance"),
        ([0.3, -5e-7, 0.1], "a negative row inside the tolerance"),
        ([0.5, -3e-6, 1e-7, 2.0], "one row below -tol decides"),
        ([-4e-7, 3e-7, -9e-7], "every row inside the tolerance"),
        ([], "no rows"),
        ([0.5, float("nan")], "a NaN margin"),
        ([float("nan")], "a NaN margin alone"),
        ([1e-3] * 50 + [-2e-3], "a violation in the last row"),
    ]
    for margins, what in cases:
        m = np.array(margins, dtype=float)
        expected = summarise("ex", "demo", m, tol).verdict
        try:
            got = answer(m.copy(), tol)
        except Exception as err:  # noqa: BLE001 - a crash on one input is feedback
            return f"fold raised {type(err).__name__} on a crafted case ({what})."
        if _word(got, VERDICTS) != expected:
            return f"wrong on a crafted case ({what})."
    return None


# --------------------------------------------------------------------- L1
_TAU_V, _TS = 3.0, 0.2  # the paper's Section 4.1 values, as in lecture L1


@exercise("L1.1")
def _l1_1(answer):
    return keyed("L1.1", answer, "the pair (k, t_star)",
                  "between samples the error of (2) decays continuously at rate tau_v; "
                  "the samples are Ts apart.")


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
    return keyed("L1.3", answer, "the pair (n, distance)",
                  "(G + H K_hold)^n is the Jordan block's power: the position error moves "
                  "along a straight line; the distance is a Euclidean norm in 3-D.")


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
    return keyed("L3.2", answer, "lambda_max", "the largest eigenvalue of Lambda(P, K_hold).")


@exercise("L3.3")
def _l3_3(answer):
    P = np.asarray(answer, dtype=float)
    if P.shape != (6, 6):
        return f"P should be 6x6, got shape {P.shape}."
    if not np.allclose(P, P.T, atol=1e-9 * max(1.0, np.abs(P).max())):
        return "P should be symmetric."
    if np.linalg.eigvalsh(P - np.eye(6))[0] < -1e-9 * max(1.0, np.abs(P).max()):
        return "P should satisfy P >= I (the smallest eigenvalue of P - I is negative)."
    # not the value itself: a printed lambda_max would steer a blind search towards 1
    return None if _lambda_max(P) < 1.01 else "lambda_max(Lambda(P)) is not yet below 1.01."


#: exercise L3.4 asks for an e orthogonal to this w: no signed basis vector nor a
#: sum of two is, so the family of right e must be known, not stumbled on
L3_4_NORMAL = np.array([1.0, 2.0, 4.0, 0.0, 0.0, 0.0])


@exercise("L3.4")
def _l3_4(answer):
    from gfc_verify.model import discretise
    from gfc_verify.terminal import lambda_matrix, velocity_hold_gain

    e = np.ravel(np.asarray(answer, dtype=float))
    if e.shape != (6,):
        return f"expected a 6-vector, got {e.size} entries."
    if not np.isclose(np.linalg.norm(e), 1.0, rtol=1e-9):
        return "e should be a unit vector (the Rayleigh quotient needs e'e = 1)."
    if abs(e @ L3_4_NORMAL) > 1e-9:
        return f"e should be orthogonal to w = {tuple(L3_4_NORMAL.tolist())}."
    G, H = discretise(_TAU_V, _TS)
    rng = np.random.default_rng(7)
    for alpha in (1.0, 0.3):
        for _ in range(20):
            X = rng.normal(size=(6, 6)) * rng.choice([0.1, 1.0, 10.0])
            P = X @ X.T + np.eye(6)
            lam = lambda_matrix(G, H, velocity_hold_gain(), P, alpha, 0.1)
            if not np.isclose(e @ lam @ e, alpha, rtol=1e-9, atol=1e-9 * np.abs(P).max()):
                return ("e' Lambda(P) e is not alpha for some P: it must not depend on P. "
                        "What does G + H K_hold do to e?")
    return None


# --------------------------------------------------------------------- L7
@exercise("L7.1")
def _l7_1(answer, trace, scenario):
    solved = np.isin(trace.status, _SOLVED)
    both = solved[:-1].all(axis=1) & solved[1:].all(axis=1)
    expected = float(trace.eta[:-1].sum(axis=1)[both].max())
    return _number(answer, expected, rtol=1e-6, what="the largest sum of eta")


@exercise("L7.2")
def _l7_2(answer, trace, scenario):
    solved = np.isin(trace.status, _SOLVED)
    both = solved[:-1].all(axis=1) & solved[1:].all(axis=1)
    dJ = np.diff(trace.cost.sum(axis=1))
    # the error from each UAV's slot of the formation (the stage cost's Delta z)
    slot = np.zeros(trace.z.shape[1:])
    slot[:, :3] = [scenario.absolute_offset(int(i)) for i in trace.agent_ids]
    dz = trace.z[:-1] - trace.z_r[:-1, None, :] - slot
    err2 = np.sum(dz[:-1] ** 2, axis=(1, 2))
    expected = float((-dJ[both] / err2[both]).min())
    return _number(answer, expected, rtol=1e-6, what="c",
                   hint="the inequality must hold on every checked transition: the largest c "
                        "is a ratio taken at the transition where it is hardest to meet.")


# --------------------------------------------------------------------- L6
@exercise("L6.1")
def _l6_1(answer, trace, scenario):
    from gfc_verify.claims.theorem1 import shifted_candidates

    # the truth is the candidate's (22.c) margin at k + 1; the student works from the plans
    m = shifted_candidates(trace, scenario).margins["(22.c)"]
    solved = np.isin(trace.status[:-1], _SOLVED)
    m = np.where(solved, m, np.nan).min(axis=1)
    k = int(np.nanargmin(m))
    if not isinstance(answer, tuple | list) or len(answer) != 2:
        return "expected a pair (k, excess)."
    step, excess = as_scalar(answer[0]), as_scalar(answer[1])
    if step is None or excess is None or step != round(step):
        return "expected a pair (k, excess): an integer step and a number in m/s."
    if excess < 0:
        return "give the excess as a positive number (|v| - v_max)."
    if step != k:
        return ("not the step of the worst plan: k is the step at which the plan was solved "
                "(its last state becomes the candidate's last row at k + 1).")
    return _number(excess, -float(m[k]), rtol=1e-6, what="the excess",
                   hint="the last planned state's velocity, the largest axis, minus v_max.")


#: the window lengths of exercise L6.2
L6_2_WINDOWS = (2, 10, 40)


@exercise("L6.2")
def _l6_2(answer, scenario):
    from gfc_verify.claims.theorem1 import shifted_candidates
    from gfc_verify.dmpc import simulate
    from gfc_verify.scenario import export_toml, loads_scenario

    got = np.ravel(np.asarray(answer, dtype=float))
    if got.shape != (len(L6_2_WINDOWS),):
        return f"expected {len(L6_2_WINDOWS)} margins, one per window in {L6_2_WINDOWS}."
    expected = []
    for w in L6_2_WINDOWS:
        sc = loads_scenario(export_toml(scenario), source_name=scenario.name,
                            overrides=[f"controller.vo_steps={w}"])
        tr = simulate(sc)
        margins = shifted_candidates(tr, sc).margins
        solved = np.isin(tr.status[:-1], _SOLVED)
        rows = np.concatenate([np.where(solved, margins[f], np.nan).ravel()
                               for f in ("(15.a)", "(15.b)")])
        rows = rows[np.isfinite(rows)]
        expected.append(float(rows.min()) if rows.size else math.nan)  # NaN: no such rows
    return _array(got, np.array(expected), 1e-6 * max(1.0, np.abs(expected).max()),
                  "the margins") and ("some margin is not right: the worst of (15.a) and "
                                      "(15.b) on candidates from solved plans, one run per "
                                      "window.")


@exercise("L6.3")
def _l6_3(answer):
    if not callable(answer):
        return "expected a function speed_bound(v_max, u_max, tau_v, Ts)."
    grid = [(v, u, tau, ts) for v in (1.0, 5.0, 15.0) for u in (0.5 * v, v, 3.0 * v)
            for tau, ts in ((3.0, 0.2), (0.5, 0.1), (10.0, 1.0))]
    for v, u, tau, ts in grid:
        c = math.exp(-tau * ts)  # v(N) = c v(N-1) + (1 - c) u(N-1), both at their bounds
        got = as_scalar(answer(v, u, tau, ts))
        if got is None or not math.isclose(got, c * v + (1 - c) * u, rel_tol=1e-9):
            return ("not the tightest bound on some input: which v(N-1) and u(N-1) in "
                    "their boxes make |v(N)| largest?")
    return None


# --------------------------------------------------------------------- L8
@exercise("L8.1")
def _l8_1(answer):
    return keyed("L8.1", answer, "nu", "the positive root of a nu^2 + b nu = S / (N - 1).")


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
    return keyed("L5.1", answer, "mu_ij", "half of the clearance beyond 2R.")


@exercise("L5.2")
def _l5_2(answer, trace):
    d = np.linalg.norm(trace.z[:, 0, :3] - trace.z[:, 1, :3], axis=1)
    return _number(answer, float(d.min()), rtol=1e-6, what="the closest approach")


# --------------------------------------------------------------------- L4
@exercise("L4.1")
def _l4_1(answer):
    return keyed("L4.1", answer, "the distance",
                  "the hold plan applies u = v at every step of (3).")


@exercise("L4.2")
def _l4_2(answer, trace, scenario):
    from gfc_verify.laws.common import build_model, hold_plan

    model, N = build_model(scenario), scenario.controller.N
    worst = 0.0
    for a in range(trace.z.shape[1]):
        _, z_hold = hold_plan(model, trace.z[0, a], N)
        worst = max(worst, float(np.linalg.norm(trace.z_plan[0, a, :, :3] - z_hold[:, :3],
                                                axis=-1).max()))
    return _number(answer, worst, rtol=1e-6, what="the largest deviation",
                   hint="build each UAV's hold plan from its state z_i(0) and compare "
                        "positions step by step with its solved plan at k = 0.")


# --------------------------------------------------------------------- L2
@exercise("L2.1")
def _l2_1(answer):
    return keyed("L2.1", answer, "the terminal level c",
                  "the largest c for which the ellipsoid lies inside every constraint row.")


@exercise("L2.2")
def _l2_2(answer):
    return keyed("L2.2", answer, "lambda_max", "Lambda with the DARE P and K_hold, one axis.")


# --------------------------------------------------------------------- L9
@exercise("L9.1")
def _l9_1(answer, trace):
    ids = trace.agents_of("member")
    st = trace.status[:, [trace.index(int(i)) for i in ids]]
    ok = np.isin(st, _SOLVED)
    bad = ~ok & (st != "initial_plan")
    expected = {(int(k) + 1, int(ids[j])) for k, j in np.argwhere(ok[:-1] & bad[1:])}
    got = _int_tuples(answer, 2, "(k, uav) pairs")
    if isinstance(got, str):
        return got
    if got == expected:
        return None
    return ("not the right set of (k, uav) pairs: the step fails where a member solved at "
            "k - 1 and failed at k (an initial plan is neither).")


@exercise("L9.2")
def _l9_2(answer, trace):
    if not isinstance(answer, tuple | list) or len(answer) != 3:
        return "expected a triple (k, i, j): a step and two UAV ids."
    vals = [as_scalar(x) for x in answer]
    if any(v is None or v != round(v) for v in vals):
        return "expected a triple of integers (k, i, j)."
    p = trace.z[:, :, :3]
    d = np.linalg.norm(p[:, :, None] - p[:, None], axis=-1)
    n = d.shape[1]
    d[:, np.arange(n), np.arange(n)] = np.inf
    k, a, b = np.unravel_index(np.argmin(d), d.shape)
    ids = trace.agent_ids
    k_ans, pair = int(vals[0]), {int(vals[1]), int(vals[2])}
    if (k_ans, pair) == (int(k), {int(ids[a]), int(ids[b])}):
        return None
    return ("not the closest pair and step: the distance of every pair of UAVs at every "
            "recorded step, and where it is smallest.")


@exercise("L9.3")
def _l9_3(answer):
    if not callable(answer):
        return "expected a function first_failure(status, ids)."
    o, i, init = "optimal", "optimal_inaccurate", "initial_plan"
    cases = [  # (status rows, ids, expected, what the case tests)
        ([[init, init], [o, o], [o, "infeasible"]], [4, 7], (2, 7), "a failure"),
        ([[init, init], [i, o], [o, o]], [1, 2], None, "optimal_inaccurate is solved"),
        ([[init, init], [o, o]], [1, 2], None, "initial_plan is not a failure"),
        ([["infeasible", o], [o, o]], [3, 5], (0, 3), "a failure at k = 0"),
        ([[o, o], [o, "solver_error"], ["infeasible", o]], [9, 2], (1, 2),
         "the earliest step, not the first column"),
        ([[o, o], ["unbounded", "infeasible"]], [6, 1], (1, 6), "two at one step"),
    ]
    for rows, ids, expected, what in cases:
        got = answer(np.array(rows), np.array(ids))
        if expected is None:
            if got is not None:
                return f"wrong on a crafted table ({what}): expected no failure."
            continue
        if got is None or len(got) != 2 or (as_scalar(got[0]), as_scalar(got[1])) != expected:
            return f"wrong on a crafted table ({what})."
    return None


# -------------------------------------------------------------------- L10
@exercise("L10.1")
def _l10_1(answer, scenario):
    from gfc_verify.laws.common import group_safety_radius

    return _number(answer, group_safety_radius(scenario, 2), rtol=1e-9, what="R_m")


@exercise("L10.2")
def _l10_2(answer, trace):
    gc = [trace.index(int(i)) for i in trace.agents_of("group", group=2)]
    ok = np.isin(trace.status[:, gc], _SOLVED)
    both = ok[:-1].all(axis=1) & ok[1:].all(axis=1)
    dJ = np.diff(trace.cost[:, gc].sum(axis=1))
    eta = trace.eta[:-1, gc].sum(axis=1)
    steps = np.flatnonzero(both & (eta > 0) & ~(dJ > 0))
    expected = {int(k): float(eta[k] - dJ[k]) for k in steps}  # the margin of (26) at k
    form = "expected a dict {k: gain}: each step k with its re-optimisation gain."
    if not isinstance(answer, dict):
        return form
    got = _int_set(list(answer), "the steps k")
    if isinstance(got, str):
        return got
    gains = [as_scalar(v) for v in answer.values()]
    if any(g is None or not math.isfinite(g) for g in gains):
        return form
    got_map = {int(as_scalar(k)): g for k, g in zip(answer, gains, strict=True)}
    # one message for a wrong step and a wrong gain: either alone would find the other
    if set(got_map) == set(expected) and all(
            np.isclose(got_map[k], v, rtol=1e-3) for k, v in expected.items()):
        return None
    return ("not right: a transition k -> k+1 is checked when every agent of the group is "
            "solved at k and at k + 1; keep those with sum eta(k) > 0 on which "
            "J(k+1) <= J(k), and give each the gain sum eta(k) - (J(k+1) - J(k)) "
            "(relative tolerance 1e-3).")


@exercise("L10.3")
def _l10_3(answer):
    from decimal import Decimal, localcontext

    def exact_root(a: float, b: float, S: float, M: int) -> float:
        # in 50 digits, in the form without a subtraction
        with localcontext() as ctx:
            ctx.prec = 50
            a_, b_, c_ = Decimal(a), Decimal(b), Decimal(S) / Decimal(M)
            return float(2 * c_ / (b_ + (b_ * b_ + 4 * a_ * c_).sqrt())) if c_ else 0.0

    if not callable(answer):
        return "expected a function nu(a, b, S, M)."
    for a in (1e-3, 4.0):
        for b in (0.0, 3.0, 1e8):
            for S in (0.0, 1e-30, 1e-12, 1e-3, 1.0, 1e12):
                got = as_scalar(answer(a, b, S, 4))
                want = exact_root(a, b, S, 4)
                if got is None or not math.isfinite(got):
                    return f"nu({a}, {b}, {S}, 4) is not a finite number."
                if S == 0 and got != 0.0:
                    return "on the slot (S = 0) the root is exactly 0."
                if not math.isclose(got, want, rel_tol=1e-12):
                    return ("not accurate for some (a, b, S): a subtraction of nearly equal "
                            "numbers loses the digits; rewrite the root without one.")
    return None


# -------------------------------------------------------------------- L11
@exercise("L11.1")
def _l11_1(answer):
    return keyed("L11.1", answer, "the upper end",
                  "0 failures: p_hat = 0, and the interval's upper end is not 0.")


@exercise("L11.2")
def _l11_2(answer):
    from gfc_verify.hunt import HUNTABLE_CLAIMS
    from gfc_verify.steps import STEPS

    names = {answer} if isinstance(answer, str) else answer
    if not hasattr(names, "__iter__"):
        return "expected a set of claim names."
    names = {str(n).strip().lower() for n in names}  # claim names are lower case
    unknown = names - set(HUNTABLE_CLAIMS)
    if unknown:
        return f"not huntable claims: {', '.join(sorted(unknown))}."
    expected = {c for i in ("T1.C1", "T1.C2") for c in STEPS[i].claims}
    return _name_set(names, expected & set(HUNTABLE_CLAIMS), "the claims",
                     "each step of gfc_verify.steps names the claims that check it.")


# -------------------------------------------------------------------- L12
@exercise("L12.1")
def _l12_1(answer, scenario):
    from gfc_verify.claims import VERDICTS, check_all
    from gfc_verify.dmpc import simulate
    from gfc_verify.scenario import export_toml, loads_scenario

    def verdicts(sc) -> dict[str, str]:
        return {c.claim: c.verdict for c in check_all(simulate(sc), sc)}

    paper = verdicts(scenario)
    asked = {c for c, v in paper.items() if v != "not_checked"}
    form = ("expected a mapping {claim: verdict} (a dict or a list of (claim, verdict) "
            f"pairs) over the {len(asked)} claims the paper's run checks (its verdict is not "
            f"not_checked), each verdict one of {', '.join(VERDICTS)}.")
    pairs = answer.items() if isinstance(answer, dict) else answer
    if isinstance(pairs, str) or not hasattr(pairs, "__iter__"):
        return form
    got: dict[str, str] = {}
    for pair in pairs:
        if isinstance(pair, str) or not hasattr(pair, "__len__") or len(pair) != 2:
            return form
        claim, verdict = (str(x).strip().lower() for x in pair)
        if verdict not in VERDICTS or got.setdefault(claim, verdict) != verdict:
            return form
    if set(got) != asked:  # the claims asked for are on the student's table: not an oracle
        return form
    repaired = loads_scenario(export_toml(scenario), source_name=scenario.name,
                              overrides=['controller.variant="exact-vo"'])
    expected = {c: v for c, v in verdicts(repaired).items() if c in asked}
    if got == expected:
        return None
    # never which claim is off nor how many: either finds the mapping one claim at a time
    return ("not the right verdicts: for each claim, which step of the proof it checks, "
            "whether the repair changes that step, and whether the inequality is then "
            "strict on every checked row (holds) or tight somewhere (within_precision, L0).")
