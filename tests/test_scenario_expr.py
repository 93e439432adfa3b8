"""Tests of the safe expression language (gfc_verify.scenario.expr)."""

import dataclasses
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gfc_verify.scenario.expr import MAX_SOURCE_LENGTH, Expr, ExprError

T = np.linspace(-3.0, 3.0, 61)
T_POS = np.linspace(0.1, 5.0, 50)


@pytest.mark.parametrize(
    ("source", "closed_form"),
    [
        ("30", lambda t: np.full_like(t, 30.0)),
        ("30 + t", lambda t: 30 + t),
        ("-15 - t - sin(0.5*t)", lambda t: -15 - t - np.sin(0.5 * t)),
        ("10 + 3*t", lambda t: 10 + 3 * t),
        ("2*cos(pi*t)/3", lambda t: 2 * np.cos(np.pi * t) / 3),
        ("exp(-t**2)", lambda t: np.exp(-(t**2))),
        ("-t**2", lambda t: -(t**2)),
        ("2**-t", lambda t: 2.0**-t),
        ("+t - -t", lambda t: 2 * t),
        ("sqrt(1 + t*t)", lambda t: np.sqrt(1 + t * t)),
    ],
)
def test_values_match_numpy_closed_forms(source, closed_form):
    np.testing.assert_allclose(Expr.parse(source)(T), closed_form(T), rtol=1e-15, atol=0)


def test_evaluation_shapes_and_dtype():
    e = Expr.parse("sin(t)")
    assert e(0.5).shape == ()
    assert float(e(0.5)) == np.sin(0.5)
    grid = np.zeros((2, 3))
    assert Expr.parse("7")(grid).shape == (2, 3)
    assert Expr.parse("7")(grid).dtype == np.float64
    assert np.all(Expr.parse(7)(grid) == 7.0)


def test_non_finite_evaluation_returns_nan_or_inf_without_raising():
    with np.errstate(all="raise"):  # the expression must suppress them itself
        assert np.isnan(Expr.parse("sqrt(-1)")(0.0))
        assert np.isinf(Expr.parse("exp(1000*t)")(1.0))
        assert np.isinf(Expr.parse("1/t")(0.0))


def test_numbers_become_constants_with_repr_source():
    assert Expr.parse(30).source == "30"
    assert Expr.parse(-2.5).source == "-2.5"
    assert Expr.parse(np.float64(0.2)).source == "0.2"
    assert Expr.parse(30) == Expr.parse("30")
    assert Expr.parse(30).is_constant
    assert Expr.parse("pi*2").is_constant
    assert not Expr.parse("0*t").is_constant


def test_equality_and_hash_use_source_only():
    a, b = Expr.parse("1 + t"), Expr.parse("1 + t")
    assert a == b and hash(a) == hash(b)
    assert a != Expr.parse("t + 1")
    assert repr(a) == "Expr(source='1 + t')"


@pytest.mark.parametrize(
    ("source", "fragment"),
    [
        ("__import__('os')", "'__import__'"),
        ("t.real", ".real"),
        ("().__class__", ".__class__"),
        ("open('x')", "'open'"),
        ("os.system('ls')", ".system"),
        ("[1][0]", "subscript"),
        ("lambda: 1", "lambda"),
        ("1 if t else 2", "conditional"),
        ("t < 1", "comparison"),
        ("t and 1", "boolean operator"),
        ("'a'", "string"),
        ("True", "boolean"),
        ("1j", "complex"),
        ("sin(t, t)", "exactly one argument"),
        ("sin()", "exactly one argument"),
        ("sin(t=1)", "keyword"),
        ("sin(*t)", "exactly one argument"),
        ("sin", "must be called"),
        ("x", "unknown name 'x'"),
        ("nan", "unknown name 'nan'"),
        ("t // 2", "FloorDiv"),
        ("~t", "Invert"),
        ("1e999", "non-finite"),
        ("", "empty"),
        ("   ", "empty"),
        ("t +", "invalid syntax"),
        ("t\0", "invalid"),
        ("sin(" * 70 + "t" + ")" * 70, "nested"),
        ("-" * 70 + "t", "nested"),
        ("t + " * 130 + "t", "characters"),
    ],
)
def test_rejections_name_what_was_rejected(source, fragment):
    with pytest.raises(ExprError) as info:
        Expr.parse(source)
    assert fragment in str(info.value)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("value", [True, float("nan"), float("inf"), None, [1.0]])
def test_rejected_non_string_inputs(value):
    with pytest.raises(ExprError):
        Expr.parse(value)


def test_length_limit_is_exactly_the_documented_one():
    text = "1" + " " * (MAX_SOURCE_LENGTH - 1)
    assert Expr.parse(text).is_constant
    with pytest.raises(ExprError, match="characters"):
        Expr.parse(text + " ")


@pytest.mark.parametrize(
    ("source", "derivative"),
    [
        ("-15 - t - sin(0.5*t)", lambda t: -1 - 0.5 * np.cos(0.5 * t)),
        ("30 + t", lambda t: np.ones_like(t)),
        ("10 + 3*t", lambda t: np.full_like(t, 3.0)),
        ("45", lambda t: np.zeros_like(t)),
        ("t**3", lambda t: 3 * t**2),
        ("exp(2*t)", lambda t: 2 * np.exp(2 * t)),
        ("cos(t)**2", lambda t: -2 * np.cos(t) * np.sin(t)),
        ("t/(1 + t*t)", lambda t: (1 - t**2) / (1 + t**2) ** 2),
        ("sin(t)/2", lambda t: np.cos(t) / 2),
        ("2**t", lambda t: np.log(2) * 2.0**t),
        ("pi*t", lambda t: np.full_like(t, np.pi)),
        ("-(t*t)", lambda t: -2 * t),
    ],
)
def test_derivative_matches_closed_form(source, derivative):
    d = Expr.parse(source).derivative()
    np.testing.assert_allclose(d(T), derivative(T), rtol=1e-12, atol=1e-12)
    # the generated text is itself a valid expression with the same values
    np.testing.assert_allclose(Expr.parse(d.source)(T), d(T), rtol=0, atol=0)


def test_derivative_of_sqrt_on_positive_times():
    d = Expr.parse("sqrt(t)").derivative()
    np.testing.assert_allclose(d(T_POS), 0.5 / np.sqrt(T_POS), rtol=1e-14)


def test_derivative_of_constant_is_constant_zero():
    d = Expr.parse("sin(pi/3)").derivative()
    assert d.is_constant
    assert float(d(1.0)) == 0.0


@pytest.mark.parametrize("source", ["t**t", "(-2)**t"])
def test_derivative_needing_log_of_a_variable_is_refused(source):
    e = Expr.parse(source)  # parsing is fine; only the derivative needs log
    with pytest.raises(ExprError, match="cannot differentiate"):
        e.derivative()


# --- property tests ---------------------------------------------------------------
#
# Trees are built as strings by construction, using only smooth and bounded
# building blocks (denominators and sqrt arguments are kept >= 1), so that
# central differences are an accurate reference for the derivative.

_leaves = st.one_of(
    st.just("t"),
    st.just("pi"),
    st.integers(-3, 3).map(str),
    st.floats(-3, 3, allow_nan=False).map(repr),
)


def _extend(children):
    return st.one_of(
        st.tuples(children, st.sampled_from(["+", "-", "*"]), children).map(
            lambda p: f"({p[0]} {p[1]} {p[2]})"
        ),
        st.tuples(children, children).map(lambda p: f"{p[0]} / (2 + sin({p[1]}))"),
        st.tuples(st.sampled_from(["sin", "cos"]), children).map(lambda p: f"{p[0]}({p[1]})"),
        children.map(lambda c: f"exp(sin({c}))"),
        children.map(lambda c: f"sqrt(2 + cos({c}))"),
        children.map(lambda c: f"-{c}"),
        st.tuples(children, st.sampled_from(["2", "3"])).map(lambda p: f"({p[0]})**{p[1]}"),
    )


_expressions = st.recursive(_leaves, _extend, max_leaves=6)


@settings(deadline=None, max_examples=50)
@given(_expressions)
def test_source_round_trip_evaluates_equally(source):
    e = Expr.parse(source)
    again = Expr.parse(e.source)
    assert again == e
    np.testing.assert_array_equal(again(T), e(T))
    d = e.derivative()
    if len(d.source) > MAX_SOURCE_LENGTH:
        # a derivative can outgrow the length cap of user input: refused, never misread
        with pytest.raises(ExprError, match="characters long"):
            Expr.parse(d.source)
        return
    np.testing.assert_array_equal(Expr.parse(d.source)(T), d(T))


@settings(deadline=None, max_examples=50)
@given(_expressions, st.lists(st.floats(-2, 2), min_size=1, max_size=5))
def test_derivative_matches_central_differences(source, points):
    e = Expr.parse(source)
    t = np.array(points)
    h = 1e-5
    numeric = (e(t + h) - e(t - h)) / (2 * h)
    exact = e.derivative()(t)
    scale = 1 + np.abs(exact) + np.abs(e(t))
    assert np.all(np.abs(exact - numeric) <= 1e-4 * scale)


def test_long_derivatives_are_not_limited_like_user_text():
    source = "*".join(f"sin({k}*t)" for k in range(1, 40))
    assert len(source) <= MAX_SOURCE_LENGTH
    d = Expr.parse(source).derivative()
    assert len(d.source) > MAX_SOURCE_LENGTH
    t = np.array([0.3])
    h = 1e-6
    numeric = (Expr.parse(source)(t + h) - Expr.parse(source)(t - h)) / (2 * h)
    np.testing.assert_allclose(d(t), numeric, rtol=1e-5, atol=1e-9)


def test_replace_and_pickle_keep_source_and_compiled_form_together():
    e = Expr.parse("1 + t")
    changed = dataclasses.replace(e, source="2*t")
    assert float(changed(3.0)) == 6.0 and not changed.is_constant
    assert float(dataclasses.replace(e, source="5")(3.0)) == 5.0
    again = pickle.loads(pickle.dumps(e.derivative()))
    assert again == e.derivative() and float(again(2.0)) == 1.0


# --- interval enclosure (the intersample bound's obstacle velocities) ----------

ENCLOSED = ("-15 - t - sin(0.5*t)", "3*cos(2*t) + t", "(t - 3)**3", "(t - 3)**2 / (1 + t)",
            "sqrt(t) * exp(-t)", "2**t - t**0.5", "sin(t)", "-cos(t)**2", "1 / (t - 0.5)")


@given(src=st.sampled_from(ENCLOSED), lo=st.floats(0.0, 20.0), width=st.floats(0.0, 4.0))
def test_enclosure_contains_every_value_of_the_interval(src, lo, width):
    e = Expr(src)
    low, high = e.enclose(lo, lo + width)
    t = np.linspace(lo, lo + width, 2001)
    v = e(t)
    v = v[np.isfinite(v)]
    assert low.shape == () and low <= high
    if v.size:
        assert low <= v.min() and v.max() <= high


def test_enclosure_includes_the_extrema_of_sin_and_cos_inside_the_interval():
    # end points alone would give [sin(1), sin(2)] = [0.84, 0.91]: the maximum 1
    # at pi/2 lies between them
    low, high = Expr("sin(t)").enclose(1.0, 2.0)
    assert high == 1.0 and low <= np.sin(1.0)
    low, high = Expr("cos(t)").enclose(3.0, 3.5)
    assert low == -1.0


def test_enclosure_is_unbounded_where_the_expression_is():
    low, high = Expr("1 / (t - 0.5)").enclose(0.0, 1.0)
    assert low == -np.inf and high == np.inf
    low, high = Expr("sqrt(t - 1)").enclose(0.0, 2.0)
    assert high >= 1.0


def test_size_counts_what_one_evaluation_visits():
    """A flat product's derivative repeats its prefix products: ~n^2 nodes for n factors."""
    assert Expr("t").size == 1 and Expr("-15 - t - sin(0.5*t)").size == 9
    sizes = [Expr("*".join(["sin(t)"] * n)).derivative().size for n in (10, 20, 40)]
    assert 3.5 < sizes[2] / sizes[1] < 4.5 and 3.5 < sizes[1] / sizes[0] < 4.5
