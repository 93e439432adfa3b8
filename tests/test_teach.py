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
        ("L1.1", 3, "too small"),
        ("L1.1", 8.0, "expected an integer"),
        ("L1.2", (np.eye(2), np.array([0.2, 1.0])), "G_lim is off"),
        ("L1.2", np.eye(2), "expected a pair"),
        ("L1.3", 1000, "too large"),
        ("L2.1", 1.0, "too small"),
        ("L2.2", 0.0, "too small"),
        ("L3.2", 1.0, "too small"),
        ("L3.3", 100 * np.eye(6), "not yet below 1.01"),
        ("L3.3", np.zeros((6, 6)), "P >= I"),
        ("L3.3", np.eye(3), "6x6"),
        ("L4.1", 0.0, "too small"),
        ("L4.2", "hold", "solved at k = 0"),
        ("L5.1", 2.5, "too large"),
        ("L8.1", 1.0, "too large"),
        ("L11.1", 0.06, "too small"),
        ("L11.2", "lyapunov_decrease", "another step"),
        ("L11.2", "eta", "not a huntable claim"),
        ("L12.1", {"T1.F1"}, "missing"),
    ],
)
def test_wrong_answers_are_rejected_with_a_hint(ex, wrong, hint, capsys):
    assert teach.check(ex, wrong) is False
    out = capsys.readouterr().out
    assert f"{ex}: not yet." in out and hint in out


def test_a_malformed_answer_is_feedback_not_a_crash(capsys):
    assert teach.check("L1.2", ("a", "b")) is False
    assert "could not check" in capsys.readouterr().out



def test_every_exercise_of_the_lectures_has_a_checker():
    pytest.importorskip("jupytext")
    from gfc_verify import lectures
    from gfc_verify.lectures import exercise_id, tags

    ids = {exercise_id(c) for p in lectures.sources() for c in lectures.read_source(p).cells
           if "solution" in tags(c)}
    assert ids == set(teach.CHECKS)
