"""Exact signs of rational expressions: ``sign_of`` and sums of square roots.

The bottom of the exact checks: every certificate that compares a distance
(a square root of a polynomial in recorded floats) with a level decides it
here, in :class:`fractions.Fraction`, without a square root ever being
taken in floating point.  Read by the constraint families' exact forms
(:mod:`gfc_verify.families`), :mod:`gfc_verify.rational_checks` and
:mod:`gfc_verify.certify.rows`.
"""

from __future__ import annotations

from fractions import Fraction

__all__ = ["sign_of", "sign_sqrt_sum"]


def sign_of(q) -> int:
    return (q > 0) - (q < 0)


def sign_sqrt_sum(a, b=0, B=0, c=0, C=0) -> int:
    """Exact sign of ``a + b sqrt(B) + c sqrt(C)`` for rationals (floats are read exactly).

    Squares away one root at a time; every comparison is between rationals.
    """
    a, b, B, c, C = (Fraction(v) if not isinstance(v, Fraction) else v for v in (a, b, B, c, C))
    if B < 0 or C < 0:
        raise ValueError("square roots of negative numbers")

    def one(a, b, B):  # sign(a + b sqrt(B))
        sb = sign_of(b) if B > 0 else 0
        sa = sign_of(a)
        if sb == 0 or sa == sb:
            return sa if sa else sb
        if sa == 0:
            return sb
        d = a * a - b * b * B
        return sa if d > 0 else (sb if d < 0 else 0)

    sx = one(a, b, B)
    sc = sign_of(c) if C > 0 else 0
    if sc == 0 or sx == sc:
        return sx if sx else sc
    if sx == 0:
        return sc
    # X = a + b sqrt(B) and c sqrt(C) have opposite signs: compare X^2 with c^2 C.
    d = one(a * a + b * b * B - c * c * C, 2 * a * b, B)
    return sx if d > 0 else (sc if d < 0 else 0)
