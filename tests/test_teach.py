"""Self-checks accept the right answer and reject wrong ones with a useful message."""

from __future__ import annotations

import numpy as np
import pytest

from gfc_verify import teach


def test_unanswered_and_unknown_exercises_are_reported_not_raised(capsys):
    assert teach.check("L1.1", ...) is False
    assert "not answered yet" in capsys.readouterr().out
    assert teach.check("L99.9", 1) is False
    assert "no such exercise" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("ex", "wrong", "hint"),
    [
        ("L0.1", "within_precision", "most negative"),
        ("L0.1", "maybe", "a verdict is one of"),
        ("L1.1", 3, "not right"),
        ("L1.1", 8.5, "expected an integer"),
        ("L1.1", "8", "expected an integer"),
        ("L1.2", (np.eye(2), np.array([0.2, 1.0])), "G_lim is off"),
        ("L1.2", np.eye(2), "expected a pair"),
        ("L1.3", 1000, "not right"),
        ("L2.1", 1.0, "not right"),
        ("L2.2", 0.0, "not right"),
        ("L3.2", 1.0, "not right"),
        ("L3.3", 100 * np.eye(6), "not yet below 1.01"),
        ("L3.3", np.zeros((6, 6)), "P >= I"),
        ("L3.3", np.eye(3), "6x6"),
        ("L4.1", 0.0, "not right"),
        ("L4.2", "hold", "solved at k = 0"),
        ("L5.1", 2.5, "not right"),
        ("L8.1", 1.0, "not right"),
        ("L11.1", 0.06, "upper end"),
        ("L11.2", "lyapunov_decrease", "another step"),
        ("L3.4", np.eye(6)[3], "must not depend on P"),  # a velocity direction
        ("L3.4", 2 * np.eye(6)[0], "unit vector"),
        ("L3.4", np.ones(5), "6-vector"),
        ("L6.3", lambda v, u, tau, ts: max(v, u), "tightest bound"),
        ("L6.3", 5.0, "expected a function"),
        # counts the k = 0 initial plan as a failure
        ("L9.3", lambda st, ids: next(((k, int(ids[j])) for k, row in enumerate(st)
                                       for j, x in enumerate(row) if x != "optimal"), None),
         "crafted table"),
        # the textbook root: right for moderate S, zero or noise just off the slot
        ("L10.3", lambda a, b, S, M: (-b + np.sqrt(b * b + 4 * a * S / M)) / (2 * a),
         "subtraction"),
        ("L11.2", "eta", "not a huntable claim"),
    ],
)
def test_wrong_answers_are_rejected_with_a_hint(ex, wrong, hint, capsys):
    assert teach.check(ex, wrong) is False
    out = capsys.readouterr().out
    assert f"{ex}: not yet." in out and hint in out


def test_a_malformed_answer_is_feedback_not_a_crash(capsys):
    assert teach.check("L1.2", ("a", "b")) is False
    assert "could not check" in capsys.readouterr().out


def _l1_1_expected() -> int:
    e, k = np.exp(-3.0 * 0.2), 0  # the velocity error's decay per step, tau_v = 3, Ts = 0.2
    while e**k >= 0.01:
        k += 1
    return k


def _wilson_upper(z: float, n: int = 50) -> float:
    return (z * z / (2 * n) + z * np.sqrt(z * z / (4 * n * n))) / (1 + z * z / n)


@pytest.mark.parametrize(
    ("ex", "answer"),
    [
        # one number in any of its NumPy or Python forms
        ("L1.1", "int"), ("L1.1", "float"), ("L1.1", "0-d"), ("L1.1", "1x1"), ("L1.1", "list"),
        # words in any case, with spaces
        ("L0.1", "Violated"), ("L0.1", " VIOLATED "), ("L4.2", "Solve"),
        ("L11.2", "Eta_Nonpositive"),
    ],
)
def test_equivalent_forms_of_a_right_answer_are_accepted(ex, answer, capsys):
    if ex == "L1.1":
        k = _l1_1_expected()
        answer = {"int": k, "float": float(k), "0-d": np.array(k), "1x1": np.array([[k]]),
                  "list": [k]}[answer]
    assert teach.check(ex, answer) is True, capsys.readouterr().out


def test_the_wilson_bound_with_the_exact_quantile_is_accepted():
    from statistics import NormalDist

    assert teach.check("L11.1", _wilson_upper(1.96)) is True
    assert teach.check("L11.1", _wilson_upper(NormalDist().inv_cdf(0.975))) is True
    assert teach.check("L11.1", _wilson_upper(1.645)) is False  # a 90 % interval is not it


def test_a_single_claim_name_stands_for_a_set_of_one():
    class Row:  # the three fields L0.2's checker reads
        def __init__(self, claim, verdict):
            self.claim, self.verdict, self.scope = claim, verdict, "leaders"

    claims = [Row("eta_nonpositive", "violated"), Row("lyapunov_decrease", "holds")]
    assert teach.check("L0.2", "eta_nonpositive", claims=claims) is True
    assert teach.check("L0.2", {"eta_nonpositive"}, claims=claims) is True
    assert teach.check("L0.2", "lyapunov_decrease", claims=claims) is False


@pytest.mark.parametrize(("ex", "expected"), [
    ("L1.1", _l1_1_expected()),
    ("L11.1", _wilson_upper(1.96)),
])
def test_a_wrong_answer_does_not_say_in_which_direction_it_is_off(ex, expected, capsys):
    """The message for an answer above the expected value equals the one for an answer below."""
    messages = []
    for wrong in (expected * 0.5, expected * 2):
        if ex == "L1.1":
            wrong = int(round(wrong))
        assert teach.check(ex, wrong) is False
        messages.append(capsys.readouterr().out)
    assert messages[0] == messages[1]
    for word in ("large", "small", "late", "early", "high", "low"):
        assert word not in messages[0]


def test_no_checker_answers_with_a_direction():
    """No message of teach.py says which way an answer is off."""
    import inspect

    src = inspect.getsource(teach)
    for phrase in ("too large", "too small", "too late", "too early"):
        assert src.count(phrase) <= 1, phrase  # once: the comment that forbids it



def test_every_exercise_of_the_lectures_has_a_checker():
    pytest.importorskip("jupytext")
    from gfc_verify import lectures
    from gfc_verify.lectures import exercise_id, tags

    ids = {exercise_id(c) for p in lectures.sources() for c in lectures.read_source(p).cells
           if "solution" in tags(c)}
    assert ids == set(teach.CHECKS)


def test_the_derivation_and_implementation_exercises_accept_every_right_answer():
    """Any unit position direction for L3.4; any exact implementation for L6.3 and L10.3."""
    for e in (np.eye(6)[0], -np.eye(6)[1], np.array([0.6, 0, 0.8, 0, 0, 0])):
        assert teach.check("L3.4", e) is True

    def speed_bound(v_max, u_max, tau_v, Ts):
        c = np.exp(-tau_v * Ts)
        return np.array([c * v_max + (1 - c) * u_max])  # a 1-vector is a number too

    assert teach.check("L6.3", speed_bound) is True

    def nu(a, b, S, M):
        c = S / M
        return 0.0 if c == 0 else 2 * c / (b + np.sqrt(b * b + 4 * a * c))

    assert teach.check("L10.3", nu) is True

    def first_failure(status, ids):
        failed = ~np.isin(status, ("optimal", "optimal_inaccurate")) & (status != "initial_plan")
        hits = np.argwhere(failed)
        return None if hits.size == 0 else (hits[0][0], ids[hits[0][1]])  # NumPy ints are fine

    assert teach.check("L9.3", first_failure) is True
    assert teach.check("L10.3", lambda a, b, S, M: nu(a, b, S, M) * (1 + 1e-9)) is False


def test_every_stored_key_matches_the_instructors_recomputation():
    """The keys of teach.KEYS accept the value tests/teach_answers.py computes, and only it."""
    from tests.teach_answers import ANSWERS

    assert set(ANSWERS) == set(teach.KEYS)
    for ex, (kind, values) in ANSWERS.items():
        for v in values():
            assert teach.check(ex, v) is True, (ex, v)
            if kind == "number":
                assert teach.check(ex, v * (1 + 1e-4)) is False, ex
                assert teach.check(ex, v * (1 - 1e-4)) is False, ex
            elif kind == "integer":
                assert teach.check(ex, v + 1) is False and teach.check(ex, v - 1) is False, ex


def test_a_keyed_answer_is_accepted_across_a_rounding_boundary():
    """An answer a hair from the expected value rounds to a neighbouring bucket: still right."""
    from tests.teach_answers import l2_1

    v = l2_1()
    q = 10.0 ** teach.KEYS["L2.1"][0].exponent
    for delta in (-0.6 * q, -0.2 * q, 0.2 * q, 0.6 * q):
        assert teach.check("L2.1", v + delta) is True, delta
    assert teach.check("L2.1", v + 5 * q) is False


def test_the_student_module_does_not_contain_the_keyed_answers():
    """No keyed answer appears in teach.py in clear (to 4 significant digits)."""
    import inspect

    from tests.teach_answers import ANSWERS

    src = inspect.getsource(teach)
    for ex, (kind, values) in ANSWERS.items():
        if kind != "number":
            continue
        for v in values():
            digits = f"{v:.4g}"
            if len(digits.replace("0", "").replace(".", "")) >= 3:  # skip round values (2.0)
                assert digits not in src, (ex, digits)


def test_a_fresh_key_verifies_the_same_answer():
    key = teach.make_key("L9.9", 3.14159265, "number")
    assert key.exponent == -6 and len(key.salt) == 16
    other = teach.make_key("L9.9", 3.14159265, "number")
    assert other.salt != key.salt and other.digest != key.digest  # salted
