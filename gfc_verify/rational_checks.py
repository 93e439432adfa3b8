"""Exact rational re-checks of recorded data: constraint rows, (11)/(12) distances, (40).

Every quantity here is a polynomial in recorded floats, or a comparison of
square roots of such polynomials, so its sign can be decided exactly: the
floats are read as :class:`fractions.Fraction` (exactly), linear rows are
evaluated exactly, second-order cones ``||w|| <= r`` by comparing ``||w||^2``
with ``r^2``, and sums of square roots by :func:`sign_sqrt_sum`.  The rows
are those of :func:`gfc_verify.certify.rows.row_model` (the problem the solver
received, half-planes with their float normals: a check of the problem as
solved); derivations in ``proofs/certification.md``.  The candidate rows
on the paper's own inequalities are decided by :mod:`gfc_verify.paper_rows`
through each family's exact form (:mod:`gfc_verify.families`), which uses
:func:`sign_sqrt_sum` (:mod:`gfc_verify.exact_signs`, re-exported here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from gfc_verify.certify.rows import (
    F0,
    cone_argument,
    equality_residual,
    exact_dot,
    fractions_of,
    round_up,
    row_model,
    sign_of,
)
from gfc_verify.exact_signs import sign_sqrt_sum
from gfc_verify.problems.p2_leader import LeaderProblem

__all__ = [
    "RowCheck",
    "row_check",
    "sign_sqrt_sum",
    "compatibility_signs",
    "pair_distance_signs",
    "formation_sides",
]


@dataclass(frozen=True)
class RowCheck:
    """Every row of one candidate, decided exactly (:func:`row_check`).

    ``sign[label]`` holds +1 (satisfied strictly), 0 (exactly on the
    boundary) or -1 (violated) per row, decided in rational arithmetic;
    ``margin[label]`` the float margin (positive: satisfied); ``error[label]``
    a bound on |float margin - exact margin|.  Equalities (22.a)-(22.b) are
    rows whose margin is minus the absolute residual.
    """

    sign: dict[str, np.ndarray]
    margin: dict[str, np.ndarray]
    error: dict[str, np.ndarray]

    def violated(self) -> dict[str, int]:
        return {k: int((v < 0).sum()) for k, v in self.sign.items() if (v < 0).any()}


def _sqrt_bounds(q: Fraction) -> tuple[Fraction, Fraction]:
    """Rationals lo <= sqrt(q) <= hi, q >= 0."""
    s = Fraction(math.sqrt(float(q)))
    lo, hi = s, s
    while lo * lo > q:
        lo *= 1 - Fraction(1, 2**50)
    while hi * hi < q:
        hi *= 1 + Fraction(1, 2**50)
    return lo, hi


def row_check(problem: LeaderProblem, u: np.ndarray, z: np.ndarray) -> RowCheck:
    """Decide every constraint row of ``(u, z)`` for ``problem``'s current data, exactly.

    Linear rows are compared exactly; a second-order cone ``||w|| <= r`` by
    comparing ``||w||^2`` with ``r^2`` (and the sign of r); the equalities by
    their exact residual.  The data are the problem's parameter values as
    floats, converted exactly.
    """
    model = row_model(problem)
    x = fractions_of(model.stack(u, z))
    sign: dict[str, list] = {}
    margin: dict[str, list] = {}
    error: dict[str, list] = {}

    def put(label, s, m, e):
        sign.setdefault(label, []).append(s)
        margin.setdefault(label, []).append(m)
        error.setdefault(label, []).append(e)

    for c in model.cones:
        w = cone_argument(c, x)
        ww, r = exact_dot(w, w), Fraction(c.r)
        s = -1 if r < 0 else sign_of(r * r - ww)
        lo, hi = _sqrt_bounds(ww)
        m_float = c.r - float(np.linalg.norm(c.F @ (np.asarray([float(v) for v in x])[c.idx]
                                                    - c.g) - c.h))
        exact_lo, exact_hi = r - hi, r - lo
        err = max(abs(Fraction(m_float) - exact_lo), abs(Fraction(m_float) - exact_hi))
        put(c.label, s, m_float, round_up(err))
    xf = np.asarray([float(v) for v in x])
    for row in model.linear:
        exact = exact_dot(fractions_of(row.a), [x[i] for i in row.idx]) - Fraction(row.b)
        m_float = float(row.a @ xf[row.idx] - row.b)
        put(row.label, sign_of(exact), m_float, round_up(abs(Fraction(m_float) - exact)))
    r0, dyn = equality_residual(model, x)
    for label, res in (("(22.a)", [r0]), ("(22.b)", dyn)):
        for vec in res:
            for v in vec:
                put(label, -1 if v != 0 else 0, -abs(float(v)),
                    round_up(abs(Fraction(float(v)) - v)))
    return RowCheck(
        {k: np.array(v, dtype=np.int8) for k, v in sign.items()},
        {k: np.array(v) for k, v in margin.items()},
        {k: np.array(v) for k, v in error.items()},
    )


def compatibility_signs(
    p: np.ndarray, p_hat: np.ndarray, p_hat_nb: np.ndarray, R: float, bound: float = 0.0,
) -> np.ndarray:
    """Exact sign of the margin of (11), ``mu_i(l) - ||p(l) - hat p_i(l)||``, plus ``bound``, per l.

    Parameters
    ----------
    p, p_hat : ndarray (L, 3)
        Planned and assumed positions of agent i.
    p_hat_nb : ndarray (n_nb, L, 3)
        Neighbours' assumed positions.
    R : float
    bound : float
        Added to the margin (a row's error bound: a sign -1 then says the
        margin lies below minus its bound).

    Returns
    -------
    ndarray of int8, shape (L,)
        With ``mu_i = min_j (||hat p_i - hat p_j|| - 2R)/2``:
        sign of ``min_j (||hat p_i - hat p_j|| - 2R - 2||p - hat p_i|| + 2 bound)``.
    """
    out = []
    shift = 2 * Fraction(float(bound)) - 2 * Fraction(float(R))
    for l in range(p.shape[0]):
        signs = [sign_sqrt_sum(shift, 1, _sq_diff(p_hat[l], q[l]), -2,
                               _sq_diff(p[l], p_hat[l])) for q in p_hat_nb]
        out.append(min(signs) if signs else 1)
    return np.array(out, dtype=np.int8)


def _sq_diff(x, y) -> Fraction:
    """||x - y||^2 exactly (the difference of the floats, not of their rounded difference)."""
    d = [a - b for a, b in zip(fractions_of(x), fractions_of(y), strict=True)]
    return exact_dot(d, d)


def pair_distance_signs(p_i: np.ndarray, p_j: np.ndarray, R: float,
                        bound: float = 0.0) -> np.ndarray:
    """Exact sign of ``||p_i - p_j|| - 2R + bound`` along the last axis but one ((12), (45)).

    ``bound`` (>= 0) is the row's error bound: -1 then says the distance is
    below 2R by more than it.
    """
    level = 2 * Fraction(float(R)) - Fraction(float(bound))
    pi, pj = np.atleast_2d(p_i), np.atleast_2d(p_j)
    if level < 0:  # a distance is never below a negative level
        return np.ones(len(pi), dtype=np.int8)
    return np.array([sign_of(_sq_diff(a, b) - level * level) for a, b in zip(pi, pj, strict=True)],
                    dtype=np.int8)


def formation_sides(
    beta: float, z_i: np.ndarray, z_j: np.ndarray, z_hat_j: np.ndarray, d_z: np.ndarray,
    S: float,
) -> tuple[Fraction, Fraction, int]:
    """The two sides of (40) for one agent, exactly, and the sign of ``rhs - lhs``.

    Parameters
    ----------
    beta : float
    z_i : ndarray (L, 6)
        Agent i's optimal states, l = 1..N-1.
    z_j, z_hat_j : ndarray (n_form, L, 6)
        Neighbours' optimal and assumed states.
    d_z : ndarray (n_form, 6)
        Desired offsets [d_ij, 0].
    S : float
        The recorded right-hand side gamma alpha ||dz_i(k|k)||^2.

    Returns
    -------
    lhs, rhs : Fraction
        ``beta sum_l sum_j (||z_i - z_j - d||^2 - ||z_i - hat z_j - d||^2)`` and ``S``.
    sign : int
        Exact sign of ``rhs - lhs`` (the margin of (40)).
    """
    total = F0
    for q in range(z_j.shape[0]):
        dq = fractions_of(d_z[q])
        for l in range(z_i.shape[0]):
            zi = fractions_of(z_i[l])
            a = [x - y - d for x, y, d in zip(zi, fractions_of(z_j[q, l]), dq, strict=True)]
            b = [x - y - d for x, y, d in zip(zi, fractions_of(z_hat_j[q, l]), dq, strict=True)]
            total += exact_dot(a, a) - exact_dot(b, b)
    lhs, rhs = Fraction(float(beta)) * total, Fraction(float(S))
    return lhs, rhs, sign_of(rhs - lhs)
