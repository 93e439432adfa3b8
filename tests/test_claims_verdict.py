"""gfc_verify.claims.verdict: the fold of margins into a verdict agrees with the one-margin rule."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from gfc_verify.claims.verdict import classify, summarise


@given(st.floats(1e-12, 1e3), st.floats(0.0, 1e3))
def test_summarise_agrees_with_classify_at_and_beyond_the_band_edges(tol, far):
    """One margin: summarise's verdict is classify's, at m = -tol and m = +tol exactly too."""
    for m in (-tol, tol, far, -far, -tol - far, tol + far, 0.0):
        r = summarise("c", "s", np.array([m]), tol)
        assert r.verdict == classify(m, tol), (m, tol)


def test_a_margin_of_exactly_minus_the_bound_is_within_precision_not_holds():
    """The boundary case the old |m| < b test got wrong: m = -b is inside the band."""
    r = summarise("c", "s", np.array([1.0, -1e-6]), 1e-6)
    assert r.verdict == "within_precision" and r.within_precision == 1 and r.violations == 0
    r = summarise("c", "s", np.array([1.0, -0.5]), 1e-6, error_bound=np.array([0.0, 0.5]))
    assert r.verdict == "within_precision"
    assert summarise("c", "s", np.array([1e-6]), 1e-6).verdict == "holds"


@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(0.0, 1e3)), min_size=1, max_size=8),
       st.floats(1e-9, 1.0))
def test_the_deciding_row_of_a_violated_claim_is_the_furthest_beyond_its_own_bound(rows, tol):
    """Violated: the reported row is violated, and no row is further beyond its own
    ``max(tol, e)``; not violated: it is the smallest margin.  A smaller margin inside
    its own bound is kept in ``extra["smallest_margin"]``."""
    m, e = (np.array(x) for x in zip(*rows, strict=True))
    r = summarise("c", "s", m, tol, [{"r": n} for n in range(len(m))], error_bound=e)
    b = np.maximum(tol, e)
    n = r.where["r"]
    if r.verdict == "violated":
        assert m[n] < -b[n] and m[n] + b[n] == np.min(np.where(m < -b, m + b, np.inf))
        assert r.extra.get("smallest_margin", m[n]) == np.min(m)
    else:
        assert m[n] == np.min(m) and "smallest_margin" not in r.extra
