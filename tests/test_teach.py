"""Self-checks accept the right answer and reject wrong ones with a useful message."""

from __future__ import annotations

import numpy as np
import pytest

from gfc_verify import teach, teach_keys


def test_unanswered_and_unknown_exercises_are_reported_not_raised(capsys):
    assert teach.check("L1.1", ...) is False
    assert "not answered yet" in capsys.readouterr().out
    assert teach.check("L99.9", 1) is False
    assert "no such exercise" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("ex", "wrong", "hint"),
    [
        ("L0.1", ["violated"] * 5, "fold each set"),
        ("L0.1", "violated", "a list of five verdicts"),
        ("L0.1", ["violated", "holds", "holds", "holds", "maybe"], "every entry is a verdict"),
        # a fold that forgets NaN (np.min of an array with a NaN is NaN: no row "< -tol")
        ("L0.2", lambda m, tol: ("not_checked" if m.size == 0 else "violated"
                                 if np.min(m) < -tol else "within_precision"
                                 if np.min(np.abs(m)) < tol else "holds"), "a NaN margin"),
        ("L0.2", lambda m, tol: "holds", "crafted case"),
        ("L0.2", lambda m, tol: ("holds",)[m.size], "raised IndexError"),
        ("L0.2", "violated", "expected a function"),
        ("L1.1", (3, 1.5), "not right"),
        ("L1.1", (8.5, 1.5), "expected a tuple (an integer, a single real number)"),
        ("L1.1", 8, "expected a tuple"),
        ("L1.1", "8", "expected a tuple"),
        ("L1.1", (8, 1.5, 0.0), "expected a tuple"),
        ("L1.2", (np.eye(2), np.array([0.2, 1.0])), "G_lim is not right in some entry"),
        ("L1.2", np.eye(2), "expected a pair"),
        ("L1.3", (100, 10.0), "not right"),
        ("L1.3", 100, "expected a tuple"),
        ("L2.1", 1.0, "not right"),
        ("L2.2", 0.0, "not right"),
        ("L3.2", 1.0, "not right"),
        ("L3.3", 100 * np.eye(6), "not yet below 1.01"),
        ("L3.3", np.zeros((6, 6)), "P >= I"),
        ("L3.3", np.eye(3), "6x6"),
        ("L4.1", 0.0, "not right"),
        ("L5.1", 2.5, "not right"),
        ("L8.1", 1.0, "not right"),
        ("L11.1", 0.06, "upper end"),
        ("L11.2", "collision_safety", "not the right set"),
        ("L11.2", {"collision_safety", "obstacle_safety", "lyapunov_decrease"},
         "not the right set"),
        ("L3.4", np.eye(6)[3], "must not depend on P"),  # a velocity direction
        ("L3.4", 2 * np.eye(6)[0], "unit vector"),
        ("L3.4", np.eye(6)[0], "orthogonal to w"),  # right direction, not the one asked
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
        ("L11.2", {"eta", "collision_safety"}, "not huntable claims: eta"),
    ],
)
def test_wrong_answers_are_rejected_with_a_hint(ex, wrong, hint, capsys):
    assert teach.check(ex, wrong) is False
    out = capsys.readouterr().out
    assert f"{ex}: not yet." in out and hint in out


def test_a_malformed_answer_is_feedback_not_a_crash(capsys):
    assert teach.check("L1.2", ("a", "b")) is False
    assert "could not check" in capsys.readouterr().out


def _l1_1_expected() -> tuple[int, float]:
    from tests.teach_answers import l1_1

    return l1_1()


def _wilson_upper(z: float, n: int = 50) -> float:
    return (z * z / (2 * n) + z * np.sqrt(z * z / (4 * n * n))) / (1 + z * z / n)


@pytest.mark.parametrize(
    ("ex", "answer"),
    [
        # one number in any of its NumPy or Python forms
        ("L1.1", "int"), ("L1.1", "float"), ("L1.1", "0-d"), ("L1.1", "1x1"), ("L1.1", "list"),
        ("L1.1", "array"),
        # words in any case, with spaces; a tuple for a list
        ("L0.1", "cased"), ("L0.1", "tuple"), ("L11.2", "cased"), ("L11.2", "list"),
    ],
)
def test_equivalent_forms_of_a_right_answer_are_accepted(ex, answer, capsys):
    if ex == "L1.1":
        k, t = _l1_1_expected()
        answer = {"int": (k, t), "float": (float(k), t), "0-d": (np.array(k), np.array(t)),
                  "1x1": [np.array([[k]]), np.array([[t]])], "list": [k, t],
                  "array": np.array([k, t])}[answer]
    elif ex == "L0.1":
        words = ["Violated", " WITHIN_PRECISION", "holds ", "Not_Checked", "within_precision"]
        answer = words if answer == "cased" else tuple(w.strip().lower() for w in words)
    else:
        names = ["Position_Compatibility", "collision_safety ", "OBSTACLE_SAFETY"]
        answer = set(names) if answer == "cased" else [n.strip().lower() for n in names]
    assert teach.check(ex, answer) is True, capsys.readouterr().out


def test_the_wilson_bound_with_the_exact_quantile_is_accepted():
    from statistics import NormalDist

    assert teach.check("L11.1", _wilson_upper(1.96)) is True
    assert teach.check("L11.1", _wilson_upper(NormalDist().inv_cdf(0.975))) is True
    assert teach.check("L11.1", _wilson_upper(1.645)) is False  # a 90 % interval is not it


def test_a_single_name_or_tuple_stands_for_a_set_of_one():
    assert teach._name_set("eta_nonpositive", {"eta_nonpositive"}, "x") is None
    assert teach._name_set({"eta_nonpositive"}, {"eta_nonpositive"}, "x") is None
    assert teach._name_set("lyapunov_decrease", {"eta_nonpositive"}, "x") is not None
    assert teach._int_tuples((3, 4), 2, "x") == {(3, 4)}
    assert teach._int_tuples(np.array([[3, 4], [5, 6]]), 2, "x") == {(3, 4), (5, 6)}
    assert teach._int_tuples([(3.0, 4)], 2, "x") == {(3, 4)}  # integral floats
    assert teach._int_set(np.int64(7), "x") == {7} and teach._int_set([7.0, 2], "x") == {2, 7}
    assert isinstance(teach._int_tuples([(3.5, 4)], 2, "x"), str)
    assert isinstance(teach._int_set("7", "x"), str)


def test_a_set_answer_does_not_count_what_is_missing_or_extra(capsys):
    """One name too many and one too few get the same message: no set found name by name."""
    right = {"position_compatibility", "collision_safety", "obstacle_safety"}
    messages = []
    for wrong in (right - {"obstacle_safety"}, right | {"lyapunov_bound"}):
        assert teach.check("L11.2", wrong) is False
        messages.append(capsys.readouterr().out)
    assert messages[0] == messages[1]


@pytest.mark.parametrize(("ex", "expected"), [
    ("L1.1", _l1_1_expected()),
    ("L11.1", _wilson_upper(1.96)),
])
def test_a_wrong_answer_does_not_say_in_which_direction_it_is_off(ex, expected, capsys):
    """The message for an answer above the expected value equals the one for an answer below."""
    messages = []
    for scale in (0.5, 2):
        wrong = (expected[0], expected[1] * scale) if ex == "L1.1" else expected * scale
        assert teach.check(ex, wrong) is False
        messages.append(capsys.readouterr().out)
    assert messages[0] == messages[1]
    for word in ("large", "small", "late", "early", "high", "low"):
        assert word not in messages[0]


def test_no_checker_answers_with_a_direction():
    """No message of teach.py says which way an answer is off."""
    import inspect

    src = inspect.getsource(teach) + inspect.getsource(teach_keys)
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
    for e in (np.array([2.0, -1, 0, 0, 0, 0]), np.array([0.0, -2, 1, 0, 0, 0]),
              np.array([4.0, 0, -1, 0, 0, 0]), np.array([2.0, 1, -1, 0, 0, 0])):
        assert teach.check("L3.4", e / np.linalg.norm(e)) is True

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
    """The keys of teach_keys.KEYS accept the value tests/teach_answers.py computes, and only it."""
    from tests.teach_answers import ANSWERS

    assert set(ANSWERS) == set(teach_keys.KEYS)
    for ex, (kind, values) in ANSWERS.items():
        for v in values():
            assert teach.check(ex, v) is True, (ex, v)
            if kind == "number":
                assert teach.check(ex, v * (1 + 1e-4)) is False, ex
                assert teach.check(ex, v * (1 - 1e-4)) is False, ex
            elif kind == "integer":
                assert teach.check(ex, v + 1) is False and teach.check(ex, v - 1) is False, ex
            elif isinstance(kind, tuple):  # every entry matters, none alone is the answer
                for i, part in enumerate(kind):
                    for d in ((-1, 1) if part == "integer" else (-1e-4 * v[i], 1e-4 * v[i])):
                        wrong = list(v)
                        wrong[i] = v[i] + d
                        assert teach.check(ex, tuple(wrong)) is False, (ex, wrong)


def test_a_keyed_answer_is_accepted_across_a_rounding_boundary():
    """An answer a hair from the expected value rounds to a neighbouring bucket: still right."""
    from tests.teach_answers import l2_1

    v = l2_1()
    q = 10.0 ** teach_keys.KEYS["L2.1"][0].exponent
    for delta in (-0.6 * q, -0.2 * q, 0.2 * q, 0.6 * q):
        assert teach.check("L2.1", v + delta) is True, delta
    assert teach.check("L2.1", v + 5 * q) is False


def test_the_student_module_does_not_contain_the_keyed_answers():
    """No keyed answer appears in teach.py or teach_keys.py in clear (to 4 significant digits)."""
    import inspect

    from tests.teach_answers import ANSWERS

    src = inspect.getsource(teach) + inspect.getsource(teach_keys)
    for ex, (kind, values) in ANSWERS.items():
        numbers = [v for v in values() if kind == "number"]
        if isinstance(kind, tuple):  # the number parts of a tuple answer
            numbers = [x for v in values() for k, x in zip(kind, v, strict=True) if k == "number"]
        for v in numbers:
            digits = f"{v:.4g}"
            if len(digits.replace("0", "").replace(".", "")) >= 3:  # skip round values (2.0)
                assert digits not in src, (ex, digits)


def test_a_fresh_key_verifies_the_same_answer():
    key = teach_keys.make_key("L9.9", 3.14159265, "number")
    assert key.exponent == -6 and len(key.salt) == 16
    other = teach_keys.make_key("L9.9", 3.14159265, "number")
    assert other.salt != key.salt and other.digest != key.digest  # salted


# ------------------------------------------------ exercises on a run, on crafted runs
# Each checker reads a few fields of a trace; a crafted one with a known answer
# tests it against that answer (not against its own formula), and a wrong answer
# on either side of the right one must get the same message (no direction).
SOLVED, INIT, BAD = "optimal", "initial_plan", "infeasible"


class _Trace:
    """The fields of a gfc_verify Trace the run exercises read."""

    def __init__(self, **fields):
        self.__dict__.update(fields)
        self.agent_ids = np.asarray(fields.get("agent_ids", []))
        self.groups = fields.get("groups", {})

    def index(self, i):
        return int(np.flatnonzero(self.agent_ids == i)[0])

    def agents_of(self, role, group=None):
        return np.asarray(self.groups[role if group is None else (role, group)])


def _same_message_either_side(ex, right, wrong_low, wrong_high, capsys, **context):
    assert teach.check(ex, right, **context) is True, capsys.readouterr().out
    capsys.readouterr()
    outs = []
    for wrong in (wrong_low, wrong_high):
        assert teach.check(ex, wrong, **context) is False
        outs.append(capsys.readouterr().out)
    assert outs[0] == outs[1], outs
    return outs[0]


def test_l7_2_is_the_tightest_ratio_with_the_error_taken_from_the_slot(capsys):
    class Scenario:
        @staticmethod
        def absolute_offset(i):
            return (1.0, 2.0, 0.0)

    z = np.zeros((5, 1, 6))
    z[:, 0, :3] = (2.0, 2.0, 0.0)  # 1 m off its slot (1, 2, 0) at every step: err2 = 1
    trace = _Trace(status=np.full((4, 1), SOLVED), cost=np.array([[10.0], [8.0], [7.0], [6.5]]),
                   z=z, z_r=np.zeros((5, 6)), agent_ids=[3])
    # -dJ / err2 = 2, 1, 0.5: the largest c is 0.5 (ignoring the slot would give 0.1)
    msg = _same_message_either_side("L7.2", 0.5, 0.25, 1.0, capsys, trace=trace,
                                    scenario=Scenario())
    assert "hardest" in msg
    assert teach.check("L7.2", np.array([[0.5]]), trace=trace, scenario=Scenario()) is True
    assert teach.check("L7.2", 0.1, trace=trace, scenario=Scenario()) is False


def test_l9_1_is_every_failed_induction_step(capsys):
    status = np.array([[INIT, INIT], [SOLVED, SOLVED], [BAD, SOLVED], [BAD, SOLVED],
                       [SOLVED, BAD], [SOLVED, "optimal_inaccurate"], [BAD, SOLVED]])
    trace = _Trace(status=status, agent_ids=[2, 5], groups={"member": [2, 5]})
    right = {(2, 2), (4, 5), (6, 2)}  # (3, 2) is an episode's second step, k = 0 no step
    assert teach.check("L9.1", right, trace=trace) is True
    assert teach.check("L9.1", np.array(sorted(right)), trace=trace) is True
    msg = _same_message_either_side("L9.1", right, right - {(4, 5)}, right | {(3, 2)}, capsys,
                                    trace=trace)
    assert "solved at k - 1 and failed at k" in msg
    one = _Trace(status=status[:3], agent_ids=[2, 5], groups={"member": [2, 5]})
    assert teach.check("L9.1", (2, 2), trace=one) is True  # one pair for a set of one


def test_l9_2_is_the_closest_pair_and_step_in_either_order():
    z = np.zeros((4, 3, 6))
    z[:, 0, 0], z[:, 1, 0], z[:, 2, 0] = 0.0, [5.0, 4.0, 1.5, 3.0], 10.0
    trace = _Trace(z=z, agent_ids=[1, 3, 7])
    assert teach.check("L9.2", (2, 1, 3), trace=trace) is True
    assert teach.check("L9.2", [np.int64(2), 3.0, 1], trace=trace) is True
    for wrong in ((1, 1, 3), (3, 1, 3), (2, 3, 7), (2, 1)):
        assert teach.check("L9.2", wrong, trace=trace) is False


def test_l10_2_is_the_permitted_rises_that_did_not_happen(capsys):
    status = np.full((6, 3), SOLVED)
    status[3, 2] = BAD  # transitions 2 -> 3 and 3 -> 4 are not checked
    cost = np.zeros((6, 3))
    cost[:, 1:] = np.array([[5, 5], [6, 5], [5, 5], [4, 4], [9, 9], [8, 8]], dtype=float)
    eta = np.zeros((6, 3))
    eta[:, 1] = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    eta[0, 1] = -2.0  # 0 -> 1 rises without permission: not asked for
    trace = _Trace(status=status, cost=cost, eta=eta, agent_ids=[1, 4, 6],
                   groups={("group", 2): [4, 6]})
    # checked: 0, 1, 4; permitted: 1, 4 (sum eta > 0); fell: 1 (11 -> 10), 4 (18 -> 16);
    # gains: 1 - (-1) = 2 at k = 1, 1 - (-2) = 3 at k = 4
    right = {1: 2.0, 4: 3.0}
    assert teach.check("L10.2", {np.int64(4): 3.0 * (1 + 1e-5), 1.0: 2}, trace=trace) is True
    assert teach.check("L10.2", {1, 4}, trace=trace) is False  # the steps without their gains
    msg = _same_message_either_side("L10.2", right, {1: 2.0}, {1: 2.0, 4: 3.1}, capsys,
                                    trace=trace)
    assert "sum eta(k) > 0" in msg
    assert msg == _probe("L10.2", {1: 2.0, 2: 1.0, 4: 3.0}, trace=trace)[1]


def test_l12_1_is_the_repairs_verdict_on_every_claim_the_paper_checks(capsys):
    """The lecture's scenario: both forms accepted, one wrong verdict rejected with the
    message a wrong verdict elsewhere gets (which claim is off is not told)."""
    import re
    from pathlib import Path

    from gfc_verify import lectures
    from gfc_verify.scenario import loads_scenario

    src = (Path(lectures.LECTURES) / "L12_capstone.py").read_text(encoding="utf-8")
    sc = loads_scenario(re.search(r'FAST = """(.*?)"""', src, flags=re.S).group(1),
                        source_name="fast-commands")
    right = {"recursive_feasibility": "within_precision", "lyapunov_bound": "within_precision",
             "eta_nonpositive": "holds", "lyapunov_decrease": "holds",
             "convergence": "within_precision"}
    msg = _same_message_either_side("L12.1", right, dict(right, lyapunov_bound="holds"),
                                    dict(right, convergence="violated"), capsys, scenario=sc)
    assert "within_precision" in msg
    assert teach.check("L12.1", [(c.upper(), f" {v} ") for c, v in right.items()],
                       scenario=sc) is True
    for wrong in ({"recursive_feasibility", "lyapunov_bound"},
                  dict(right, obstacle_safety="not_checked"), dict(right, convergence="fine")):
        assert teach.check("L12.1", wrong, scenario=sc) is False


def test_l4_2_is_the_largest_distance_from_the_hold_plan(capsys):
    from gfc_verify.laws.common import build_model, hold_plan
    from gfc_verify.scenario import load_preset

    sc = load_preset("paper-4.1-leader")
    model, N = build_model(sc), sc.controller.N
    z0 = np.zeros((1, 7, 6))
    z0[0, :, 3] = 1.0
    plans = np.stack([hold_plan(model, z0[0, a], N)[1] for a in range(7)])[None]
    plans[0, 4, 2, :3] += (0.3, 0.4, 0.0)  # UAV 5 moves 0.5 m off its hold plan at l = 2
    plans[0, 1, 3, 2] += 0.2
    trace = _Trace(z=z0, z_plan=plans)
    msg = _same_message_either_side("L4.2", 0.5, 0.25, 1.0, capsys, trace=trace, scenario=sc)
    assert "hold plan" in msg


def _lecture_toml(name):
    """A scenario TOML of lecture L6 (the lecture is its one source)."""
    import re
    from pathlib import Path

    from gfc_verify import lectures

    src = (Path(lectures.LECTURES) / "L06_recursive_feasibility.py").read_text(encoding="utf-8")
    return re.search(rf'{name} = """(.*?)"""', src, flags=re.S).group(1)


def test_l6_1_agrees_with_the_last_planned_velocity(capsys):
    """The plans' last velocity (the student's route) against the candidate (the checker's)."""
    from gfc_verify.dmpc import simulate
    from gfc_verify.scenario import loads_scenario

    sc = loads_scenario(_lecture_toml("FAST"), source_name="fast-commands")
    tr = simulate(sc, steps=25)
    solved = np.isin(tr.status[:-1, 0], (SOLVED, "optimal_inaccurate"))
    excess = np.abs(tr.z_plan[:-1, 0, -1, 3:6]).max(axis=1) - sc.model.v_max[0]
    excess[~solved] = -np.inf
    k = int(np.argmax(excess))
    assert excess[k] > 0  # the run does break the box
    right = (k, float(excess[k]))
    assert teach.check("L6.1", right, trace=tr, scenario=sc) is True
    msg = _same_message_either_side("L6.1", right, (k, right[1] * (1 - 1e-4)),
                                    (k, right[1] * (1 + 1e-4)), capsys, trace=tr, scenario=sc)
    assert "minus v_max" in msg
    assert teach.check("L6.1", (k + 1, right[1]), trace=tr, scenario=sc) is False
    assert teach.check("L6.1", (k, -right[1]), trace=tr, scenario=sc) is False


def test_l6_2_is_the_worst_compatibility_margin_per_window(capsys):
    """Two head-on leaders, as in L6: one margin per window, the worst of (15.a)/(15.b)."""
    from gfc_verify.claims.theorem1 import shifted_candidates
    from gfc_verify.dmpc import simulate
    from gfc_verify.scenario import loads_scenario

    toml = (_lecture_toml("FAST").replace("u_max = [15.0, 15.0, 15.0]", "u_max = [5.0, 5.0, 5.0]")
            .replace("z = [100, 0, 0, 0, 0, 0]", "z = [10, 0, 0, 0, 0, 0]")
            .replace("z0 = [8, 0, 0, 0, 0, 0]", "z0 = [0, 0, 0, 0, 0, 0]")
            .replace("[simulation]\nsteps = 30", "[simulation]\nsteps = 4")
            .replace("vo_steps = 5", 'vo_steps = 5\ninitial_plan = "solve"')
            + '[[agents]]\nid = 2\nrole = "leader"\nz0 = [10, 0, 0, 0, 0, 0]\n'
              "offset = [-10, 0, 0]\n")
    sc = loads_scenario(toml, source_name="head-on")
    assert teach.check("L6.2", [0.0, 1.0], scenario=sc) is False
    assert "one per window" in capsys.readouterr().out
    right = []
    for w in teach.L6_2_WINDOWS:
        sc_w = loads_scenario(toml, source_name="head-on", overrides=[f"controller.vo_steps={w}"])
        tr = simulate(sc_w)
        m = shifted_candidates(tr, sc_w).margins
        ok = np.isin(tr.status[:-1], (SOLVED, "optimal_inaccurate"))
        right.append(min(np.nanmin(np.where(ok, m[f], np.nan)) for f in ("(15.a)", "(15.b)")))
    assert min(right) < 0  # the head-on pair breaks the window's compatibility rows
    low, high = list(right), list(right)
    low[1], high[1] = right[1] - 1e-3, right[1] + 1e-3
    msg = _same_message_either_side("L6.2", right, low, high, capsys, scenario=sc)
    assert "one run per window" in msg


def test_no_exercise_is_a_choice_between_two_answers():
    """A binary answer is found in two calls whatever the hints say: none is left."""
    import inspect

    from tests.teach_answers import ANSWERS

    src = inspect.getsource(teach) + inspect.getsource(teach_keys)
    assert "True or False" not in src and "_boolean" not in src
    assert all(kind != "word" or ex == "L0.1" for ex, (kind, _) in ANSWERS.items())


# ------------------------------------------------------------------ blind search
# A blind search calls a self-check with answers chosen without doing the
# exercise and reads nothing but its messages.  Two attacks run for real on
# every self-check that needs no run, bounded at BLIND_CALLS calls each, and
# must fail: counting (0, 1, 2, ... in the accepted forms, alone and paired
# with natural companions, or the natural small candidates of a set, a vector
# or a function) and bisection on the message (a direction word, or any change
# of the message, taken as the bit).  For a self-check on a run, the calls a
# blind search needs are estimated from the accepted set's size in the
# natural answer space (a number known to a decade, a subset of the steps
# and UAVs of the lecture's run).
BLIND_CALLS = 300
_UP = ("too large", "too high", "too late", "above", "greater", "more than")
_DOWN = ("too small", "too low", "too early", "below", "less than")


@pytest.fixture
def cheap_keys(monkeypatch):
    """The keys of tests/teach_answers.py made again with one PBKDF2 round: the same
    accepted set (the rounding decides it), a thousandth of the cost per call."""
    from tests.teach_answers import ANSWERS

    monkeypatch.setattr(teach_keys, "KEY_ITERATIONS", 1)
    keys = {ex: tuple(teach_keys.make_key(ex, v, "tuple", parts=kind) if isinstance(kind, tuple)
                      else teach_keys.make_key(ex, v, kind) for v in values())
            for ex, (kind, values) in ANSWERS.items()}
    monkeypatch.setattr(teach_keys, "KEYS", keys)
    assert all(teach.check(ex, v) for ex, (_, values) in ANSWERS.items() for v in values())
    return ANSWERS


def _probe(ex, answer, **context) -> tuple[bool, str]:
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        ok = teach.check(ex, answer, **context)
    return ok, out.getvalue()


def _first_pass(ex, candidates, **context) -> int | None:
    """The call (1-based) at which one of the first BLIND_CALLS candidates passes, or None."""
    import itertools

    for call, answer in enumerate(itertools.islice(candidates, BLIND_CALLS), start=1):
        if _probe(ex, answer, **context)[0]:
            return call
    return None


def _counting(width: int = 1, companions=()):
    """0, 1, 2, ...: alone (width 1), or as (k, f(k)) for each companion f."""
    import itertools

    for k in itertools.count():
        if width == 1:
            yield k
            yield float(k)
        for f in companions:
            yield (k, f(k))


def _bisection(ex, lo: float, hi: float, wrap=lambda x: x, **context) -> tuple[int | None, set]:
    """Bisect [lo, hi] on a log scale reading the message as the bit, then scan the decade
    on a grid; the call at which an answer passes (or None), and the messages seen."""
    import math

    ok, ref = _probe(ex, wrap(lo), **context)
    seen, a, b = {ref}, lo, hi
    grid = iter(np.geomspace(lo, hi, BLIND_CALLS))
    for call in range(2, BLIND_CALLS + 1):
        x = math.sqrt(a * b) if b / a > 1 + 1e-12 else next(grid)
        ok, msg = _probe(ex, wrap(x), **context)
        if ok:
            return call, seen
        seen.add(msg)
        if any(w in msg for w in _UP):
            b = x
        elif any(w in msg for w in _DOWN) or msg == ref:
            a = x
        else:  # a message that changes across the answer is a bit too
            b = x
    return None, seen


def _counting_attacks():
    """exercise -> the candidates a counting attack tries (context-free self-checks)."""
    import itertools

    from gfc_verify.claims import VERDICTS
    from gfc_verify.hunt import HUNTABLE_CLAIMS

    ts, e = 0.2, np.exp(-0.6)
    pairs = (lambda k: k * ts, float, lambda k: e**k, lambda k: 0.5 * ts * k, lambda k: 1.0)
    unit = (np.array(v) / np.linalg.norm(v) for v in itertools.product((0, 1, -1), repeat=6)
            if any(v))
    sets = (set(c) for n in range(4) for c in itertools.combinations(HUNTABLE_CLAIMS, n))
    verdicts = (list(v) for v in itertools.product(VERDICTS, repeat=5))
    def swapped(v, u, tau, ts):  # the right bound with the weights the wrong way round
        return np.exp(-tau * ts) * u + (1 - np.exp(-tau * ts)) * v

    def textbook(a, b, S, M):  # the root with the subtraction L10.3 is about
        return (-b + np.sqrt(b * b + 4 * a * S / M)) / (2 * a)

    const = [0.0, 1.0, None, *VERDICTS, (0, 0)]
    funcs = ([lambda *a, c=c: c for c in const]
             + [lambda *a, i=i: a[i] for i in range(4)]
             + [lambda v, u, *a: max(v, u), lambda v, u, *a: min(v, u),
                lambda v, u, *a: (v + u) / 2, swapped, textbook,
                lambda st, ids: (0, int(ids[0]))])
    scalars = list(itertools.islice(_counting(), BLIND_CALLS))
    return {
        "L0.1": verdicts, "L0.2": funcs, "L6.3": funcs, "L9.3": funcs, "L10.3": funcs,
        "L1.1": _counting(2, pairs), "L1.3": _counting(2, pairs),
        "L1.2": ((k * np.eye(2), np.array([ts, k])) for k in range(BLIND_CALLS)),
        "L3.3": (c * np.eye(6) for c in np.geomspace(1, 1e6, BLIND_CALLS)),
        "L3.4": unit, "L11.2": sets,
        **{ex: iter(scalars) for ex in ("L2.1", "L2.2", "L3.2", "L4.1", "L5.1", "L8.1",
                                        "L11.1")},
    }


def test_every_context_free_self_check_survives_a_counting_attack(cheap_keys):
    attacks = _counting_attacks()
    needs_run = {ex for ex, fn in teach.CHECKS.items()
                 if fn.__code__.co_argcount + fn.__code__.co_kwonlyargcount > 1}
    assert set(attacks) == set(teach.CHECKS) - needs_run
    passed = {ex: _first_pass(ex, cands) for ex, cands in attacks.items()}
    assert {ex: n for ex, n in passed.items() if n is not None} == {}


def test_no_keyed_number_is_found_by_bisection_on_its_messages(cheap_keys):
    """Bisection from the decade known in advance (generous), reading every message."""
    for ex, (kind, values) in cheap_keys.items():
        if kind == "word":
            continue
        for v in values():
            if isinstance(kind, tuple):  # bisect on the number, the count given right
                i = kind.index("number")
                x = float(v[i])
                def wrap(y, v=v, i=i):
                    return tuple(y if j == i else w for j, w in enumerate(v))
            else:
                x, wrap = float(v), (lambda y: y)
            # the decade holding the answer, the answer not at its centre (the first probe)
            lo, hi = sorted((x / 10**0.37, x * 10**0.63))
            hit, seen = _bisection(ex, lo, hi, wrap)
            assert hit is None, (ex, hit)
            assert len(seen) == 1, (ex, seen)  # the message is the same on either side


def test_no_context_free_message_depends_on_how_far_off_an_answer_is():
    """Wrong answers of one form get one message: an error's size is a search oracle."""
    G_lim = np.array([[1.0, 0], [0, 0]])
    families = {
        "L1.2": [(G_lim + d, np.array([0.2, 1.0])) for d in (0.01, -0.3, 2.0, 50.0)],
        "L3.3": [c * np.eye(6) for c in (1.0, 10.0, 1e3)],
        "L3.4": [np.array(v, dtype=float) / np.linalg.norm(v)
                 for v in ((0, 0, 0, 1, 0, 0), (0, 0, 0, 0.6, 0.8, 0))],
    }
    for ex, wrongs in families.items():
        outs = {_probe(ex, w)[1] for w in wrongs}
        assert len(outs) == 1, (ex, outs)


def _rtols_of_number_checks() -> dict[str, float]:
    """exercise -> the relative tolerance its `_number` or `_array` comparison accepts, read
    from the checker's source (the default rtol of `_number` where none is given)."""
    import ast
    import inspect
    import textwrap

    default = inspect.signature(teach._number).parameters["rtol"].default
    out = {}
    for ex, fn in teach.CHECKS.items():
        for node in ast.walk(ast.parse(textwrap.dedent(inspect.getsource(fn)))):
            if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "_number":
                kw = {k.arg: k.value for k in node.keywords}
                rtol = ast.literal_eval(kw["rtol"]) if "rtol" in kw else default
                assert "atol" not in kw or ast.literal_eval(kw["atol"]) <= 1e-9, ex
                out[ex] = max(out.get(ex, 0.0), rtol)
    return out


def _by_size(n: int, m: int, per_item: float) -> float:
    """Average calls of a search over subsets of n items by increasing size, each item
    carrying per_item choices, when the right subset has m items."""
    import math

    return (sum(math.comb(n, j) * per_item**j for j in range(m))
            + (math.comb(n, m) * per_item**m + 1) / 2)


def _blind_calls_on_a_run() -> dict[str, float]:
    """exercise on a run -> the calls a blind search needs on average: half the natural
    answer space over the accepted set.  A number known to a decade with relative
    tolerance r: ln(10)/(2r) buckets; a set: 2**|universe|; a (step, pair): steps * pairs;
    a verdict per claim: 4 per claim.

    A set answered by a search by increasing size is cheaper when the right set is small,
    so L10.2 (the steps of the lecture's run that the exercise keeps, each with its gain,
    a number) is counted that way on the lecture's own run: every smaller set of the run's
    transitions with every decade bucket of its gains, then half of the right size.

    The limit: L12.1 is counted over its whole space, 4**k for the k claims the paper's run
    checks.  A search that keeps the paper's verdicts and changes the fewest first is
    cheaper: with two verdicts changed, at most 1 + 3k + 9 k(k-1)/2 calls, 106 for k = 5
    (each two runs of the lecture's scenario; in the order of VERDICTS it passes at the
    30th)."""
    import math
    import re
    from pathlib import Path

    from gfc_verify import lectures
    from gfc_verify.claims import check_all
    from gfc_verify.dmpc import simulate
    from gfc_verify.scenario import load_preset, loads_scenario

    def decade(r: float) -> float:
        return math.log(10) / (2 * r)

    def source(lecture: str) -> str:
        return next(Path(lectures.LECTURES).glob(f"{lecture}_*.py")).read_text(encoding="utf-8")

    def run(lecture: str, call: str, preset: str) -> tuple[int, int]:
        """(steps, UAVs) of the run a lecture hands to a self-check, read from its source."""
        steps = int(re.search(re.escape(call) + r"\(\w+, steps=(\d+)\)", source(lecture)).group(1))
        return steps, len(load_preset(preset).agents)

    rtols = _rtols_of_number_checks()
    k9, n9 = run("L09", "simulate", "paper-4.1")  # the lecture's runs have 70 steps
    k10, _ = run("L10", "trace = simulate", "paper-4.2-group")
    members9 = sum(a.role == "follower" for a in load_preset("paper-4.1").agents)
    tr10 = simulate(load_preset("paper-4.2-group"), steps=k10)
    gc = [tr10.index(int(i)) for i in tr10.agents_of("group", group=2)]
    ok = np.isin(tr10.status[:, gc], (SOLVED, "optimal_inaccurate"))
    kept = (ok[:-1].all(axis=1) & ok[1:].all(axis=1) & (tr10.eta[:-1, gc].sum(axis=1) > 0)
            & (np.diff(tr10.cost[:, gc].sum(axis=1)) <= 0))
    sc12 = loads_scenario(re.search(r'FAST = """(.*?)"""', source("L12"), flags=re.S).group(1),
                          source_name="fast-commands")
    checked12 = sum(c.verdict != "not_checked" for c in check_all(simulate(sc12), sc12))
    return {
        **{ex: decade(r) / 2 for ex, r in rtols.items()},
        "L6.1": 20 * decade(1e-6) / 2,  # a step of the run (20 at least) and an excess
        "L6.2": decade(1e-6) ** len(teach.L6_2_WINDOWS) / 2,
        "L9.1": 2.0 ** (k9 * members9) / 2,
        "L9.2": k9 * math.comb(n9, 2) / 2,
        "L10.2": _by_size(k10 - 1, int(kept.sum()), decade(1e-3)),
        "L12.1": (4.0 ** checked12 + 1) / 2,
    }


def test_every_self_check_on_a_run_needs_hundreds_of_blind_calls():
    estimates = _blind_calls_on_a_run()
    needs_run = {ex for ex, fn in teach.CHECKS.items()
                 if fn.__code__.co_argcount + fn.__code__.co_kwonlyargcount > 1}
    assert needs_run <= set(estimates), needs_run - set(estimates)
    print({ex: f"{n:.3g}" for ex, n in sorted(estimates.items())})
    assert {ex: n for ex, n in estimates.items() if n < BLIND_CALLS} == {}


def test_the_blind_search_attacks_can_fail(cheap_keys, monkeypatch):
    """An integer key (L1.1 as it was), a direction message and an error-size message are
    each found well inside BLIND_CALLS calls."""
    keys = dict(teach_keys.KEYS, X1=(teach_keys.make_key("X1", 8, "integer"),),
                X2=(teach_keys.make_key("X2", 0.4366, "number"),))
    monkeypatch.setattr(teach_keys, "KEYS", keys)
    monkeypatch.setitem(teach.CHECKS, "X1", lambda a: teach_keys.keyed("X1", a, "k"))
    monkeypatch.setitem(teach.CHECKS, "X2", lambda a: teach_keys.keyed("X2", a, "x") and (
        "too large" if a > 0.4366 else "too small"))
    monkeypatch.setitem(teach.CHECKS, "X3", lambda a: None if abs(a - 0.4366) < 1e-6 else (
        f"off by {abs(a - 0.4366):.6f}"))
    assert _first_pass("X1", _counting()) <= 20
    hit, _ = _bisection("X2", 0.04, 4.0)
    assert hit is not None and hit < 60
    _, seen = _bisection("X3", 0.04, 4.0)
    assert len(seen) > 1  # the message changes: test_no_keyed_number_... would catch it
    _number = teach._number

    def loose(a):
        return _number(a, 37.0, rtol=0.05)

    monkeypatch.setitem(teach.CHECKS, "X4", loose)
    assert _rtols_of_number_checks()["X4"] == 0.05
    assert teach.math.log(10) / (2 * 0.05) / 2 < BLIND_CALLS  # a loose tolerance fails
    # the set forms L12.1 (two of ten claims) and L10.2 (two of 19 steps) had
    assert _by_size(10, 2, 1) < BLIND_CALLS and _by_size(19, 2, 1) < BLIND_CALLS


def test_a_tuple_answer_is_accepted_in_its_equivalent_forms():
    from tests.teach_answers import l1_3

    n, d = l1_3()
    for form in ((n, d), [float(n), np.float64(d)], np.array([[n], [d]]),
                 (np.array([n]), np.array([[d]])), (np.int64(n), d * (1 + 1e-8))):
        assert teach.check("L1.3", form) is True, form
    for form in ((d, n), (n, d, 0.0), {n, d}, f"{n}, {d}"):  # order, size, kind matter
        assert teach.check("L1.3", form) is False, form


def test_the_solved_statuses_are_the_solvers():
    from gfc_verify.problems.solver import SOLVED

    assert teach._SOLVED == SOLVED
