"""Adversarial review: inputs the hardening did not anticipate.

Each test states the documented behaviour and is marked ``xfail(strict=True)``
where the code does not yet meet it, so the suite stays green while the gap
is visible; when the gap is closed the test XPASSes and fails, and its marker
should go.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from gfc_verify.scenario.expr import Expr, ExprError
from gfc_verify.testing.pinned import PinnedError, load_pinned

REPO = Path(__file__).resolve().parents[2]
LYAP = REPO / "tests" / "counterexamples" / "lyapunov_decrease.toml"


# --- expressions: SCHEMA.md says "Nothing else ... is accepted" ---------------------


def test_expression_comment_is_rejected():
    with pytest.raises(ExprError):
        Expr.parse("30 # + t")


@pytest.mark.parametrize("text", ["30 + \U0001d42d", "30 + \uff53in(t)"])
def test_expression_lookalike_identifiers_are_rejected(text):
    with pytest.raises(ExprError):
        Expr.parse(text)


def test_expression_error_quotes_a_long_constant_briefly():
    with pytest.raises(ExprError) as err:
        Expr.parse("9" * 400)
    assert "9" * 120 not in str(err.value)


# --- pinned counterexamples: "a malformed index.toml is a collection error naming the
# file, the entry and the field" (docs/testing.md) -------------------------------------


def _index(tmp_path: Path, body: str) -> Path:
    (tmp_path / "lyapunov_decrease.toml").write_text(LYAP.read_text())
    index = tmp_path / "index.toml"
    index.write_text(body)
    return index


def test_index_misspelled_field_is_an_error(tmp_path):
    index = _index(tmp_path, '[[counterexample]]\nfile = "lyapunov_decrease.toml"\n'
                   'claim = "lyapunov_decrease"\nverdict = "violated"\nworst_margn = -1.27\n')
    with pytest.raises(PinnedError, match=r"#1: unknown field 'worst_margn'; did you mean "
                       r"'worst_margin'\?") as err:
        load_pinned(index)
    assert str(index) in str(err.value)


def test_index_unknown_claim_is_an_error(tmp_path):
    index = _index(tmp_path, '[[counterexample]]\nfile = "lyapunov_decrease.toml"\n'
                   'claim = "no_such_claim"\nverdict = "violated"\n')
    with pytest.raises(PinnedError, match="field 'claim': unknown claim 'no_such_claim'"):
        load_pinned(index)


def test_index_unknown_variant_is_an_error(tmp_path):
    index = _index(tmp_path, '[[counterexample]]\nfile = "lyapunov_decrease.toml"\n'
                   'claim = "lyapunov_decrease"\nverdict = "violated"\nvariant = "nope"\n')
    with pytest.raises(PinnedError, match="field 'variant': unknown controller variant 'nope'"):
        load_pinned(index)


def test_index_claim_a_variant_adds_is_known_under_it(tmp_path):
    body = ('[[fixed]]\nfile = "lyapunov_decrease.toml"\nclaim = "ray_clearance"\n'
            'reason = "r"\n')
    with pytest.raises(PinnedError, match="unknown claim 'ray_clearance' for variant 'paper'"):
        load_pinned(_index(tmp_path, body))
    (pinned,) = load_pinned(_index(tmp_path, body + 'variant = "exact-vo"\n'))
    assert pinned.claim == "ray_clearance"


@pytest.mark.parametrize("file", ["../../etc/hostname", "/etc/hostname"])
def test_index_file_outside_its_directory_is_refused(tmp_path, file):
    inner = tmp_path / "a" / "b"
    inner.mkdir(parents=True)
    (tmp_path / "lyapunov_decrease.toml").write_text(LYAP.read_text())
    index = inner / "index.toml"
    index.write_text(f'[[counterexample]]\nfile = "{file}"\nclaim = "lyapunov_decrease"\n'
                     'verdict = "violated"\n')
    with pytest.raises(PinnedError, match="field 'file': .* is outside the directory"):
        load_pinned(index)
    index.write_text('[[counterexample]]\nfile = "../../lyapunov_decrease.toml"\n'
                     'claim = "lyapunov_decrease"\nverdict = "violated"\n')
    with pytest.raises(PinnedError, match="outside the directory"):
        load_pinned(index)


def test_index_deep_nesting_is_a_pinned_error(tmp_path):
    index = _index(tmp_path, "x = " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(PinnedError, match="nested 5000 levels deep"):
        load_pinned(index)


# --- the testing API and the ensemble layer -----------------------------------------


def test_verify_runs_an_ensemble():
    from gfc_verify.testing import verify

    verdicts = verify("paper-4.1", steps=1, refine=False, replicas=2)
    assert verdicts.results and verdicts.ensemble.n == 2
    assert verdicts.robustness("collision_safety") in ("robust", "fragile")


# --- error messages: control characters of a path ---------------------------------


def test_missing_scenario_path_with_newline_is_escaped(tmp_path):
    bad = str(tmp_path / "s\ngfc-verify: all claims hold.toml")
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-m", "gfc_verify.cli", "run", bad],
                          capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 2
    assert "\ngfc-verify: all claims hold" not in proc.stderr
