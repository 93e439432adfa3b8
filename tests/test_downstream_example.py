"""A downstream project tests its own variant: gfc_verify's wheel and the example, in a fresh venv.

``tests/plugin_example/`` is a package of two controller variants (one with a
seeded bug) and its own test suite, written against ``gfc_verify.testing``
and the pytest plugin.  Here gfc_verify's wheel is built from this checkout
(the session's ``gfc_wheel``), a fresh venv is created from the running
interpreter, the wheel and the example are ``pip install --no-deps
--no-index``-ed into it (nothing is downloaded: the venv sees this
environment's dependencies through a ``.pth`` line, and the wheel, in the
venv's own site-packages, comes first), and the example's pytest runs there.
``--runxfail`` makes the property test that finds the seeded bug report as a
failure, so its report can be read here.
"""

from __future__ import annotations

import json
import shutil
import sys
import sysconfig
import tomllib
from pathlib import Path

import pytest

from tests import background

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "tests" / "plugin_example"


def _run(argv: list[str], cwd: Path) -> background.Child:
    env = {k: v for k, v in background.environment().items()
           if k not in ("PYTHONPATH", "HYPOTHESIS_PROFILE", "VIRTUAL_ENV")}
    env["PIP_NO_INDEX"] = "1"  # nothing may be downloaded
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    return background.run_child(argv, cwd=cwd, env=env)


def _check(done: background.Child) -> background.Child:
    assert done.returncode == 0, f"{done.args}\n{done.stdout}\n{done.stderr}"
    return done


@background.job("downstream")
def _downstream_run(tmp: Path) -> dict:
    """The venv, the installs and the example's pytest, after the session's wheel; started
    when collection ends, beside the other tests (tests/background.py)."""
    built, dist = background.result(background.wheel_build)
    _check(built)
    (wheel,) = dist.glob("gfc_verify-*.whl")

    venv = tmp / "venv"
    _check(_run([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip",
                 str(venv)], tmp))
    python = venv / "bin" / "python"
    site = Path(_check(_run([str(python), "-c", "import sysconfig; "
                                                "print(sysconfig.get_paths()['purelib'])"],
                            tmp)).stdout.strip())
    # this environment's packages (the dependencies, pip, setuptools), after the venv's own
    outer = dict.fromkeys(sysconfig.get_paths()[k] for k in ("purelib", "platlib"))
    (site / "_outer_environment.pth").write_text("\n".join(outer) + "\n")

    example = tmp / "example"
    shutil.copytree(EXAMPLE, example, ignore=shutil.ignore_patterns("__pycache__", "found"))
    _check(_run([str(python), "-m", "pip", "install", "--quiet", "--no-deps",
                 "--no-build-isolation", str(wheel), str(example)], tmp))
    where = _check(_run([str(python), "-c", "import gfc_verify, gfc_variant_example; "
                                            "print(gfc_verify.__file__)"], example))
    done = _run([str(python), "-m", "pytest", "--runxfail", "-p", "no:cacheprovider", "-rA",
                 "-v"], example)
    return {"done": done, "dir": example, "gfc_verify": Path(where.stdout.strip()),
            "venv": venv}


@pytest.fixture(scope="module")
def downstream(gfc_wheel) -> dict:
    """The example's pytest run in a fresh venv: its output, exit code and directory.

    The wheel is the session's (tests/background.py), built once for this and the
    course's install tests."""
    return background.result(_downstream_run)


def test_the_example_runs_against_the_wheel_in_its_own_venv(downstream):
    assert downstream["gfc_verify"].is_relative_to(downstream["venv"])
    assert not downstream["gfc_verify"].is_relative_to(ROOT)


def test_the_property_test_finds_shrinks_and_reports_the_seeded_bug(downstream):
    done, out = downstream["done"], downstream["done"].stdout
    assert done.returncode == 1, out + done.stderr  # exactly the seeded bug fails
    assert "FAILED tests/test_example.py::test_speed_bound_finds_the_seeded_bug" in out
    assert " 1 failed" in out
    # the report: the verdict table of the shrunk scenario, then where it was written
    assert "speed_bound is violated under variant example-buggy" in out
    assert "scope       claim        verdict" in out and "worst margin" in out
    assert "counterexample written to" in out and "replay: gfc-verify run" in out
    found = downstream["dir"] / "tests" / "found" / "speed_bound"
    summary = json.loads((found / "hunt.json").read_text())
    assert summary["found"] and summary["variant"] == "example-buggy"
    assert summary["counterexample"]["replay"]["verdict"] == "violated"
    # shrunk towards the paper: every parameter the violation does not need at Section
    # 4.1's value, the UAVs at rest, and v_max inside the space (3-6 m/s)
    assert summary["shrink_examples"] >= 1 and summary["shrink_complete"]
    scenario = tomllib.loads((found / "counterexample.toml").read_text())
    model, controller = scenario["model"], scenario["controller"]
    assert (model["tau_v"], model["Ts"], model["u_max"]) == (3.0, 0.2, [15.0] * 3)
    assert (controller["alpha"], controller["rho"], controller["R"]) == (1.0, 0.1, 0.5)
    assert controller["P"] == [100.0] * 3 + [20.0] * 3
    assert all(a["z0"][3:] == [0.0] * 3 for a in scenario["agents"])
    assert 3.0 <= model["v_max"][0] <= 6.0


def test_the_correct_variant_passes_its_suite(downstream):
    out = downstream["done"].stdout
    for test in ("test_example_speed_keeps_the_variant_contract",
                 "test_the_speed_bound_holds_on_the_papers_scenario",
                 "test_speed_bound_holds_for_the_correct_variant"):
        assert f"PASSED tests/test_example.py::{test}" in out, out


def test_the_pinned_counterexamples_are_collected_and_pass(downstream):
    out = downstream["done"].stdout
    index = tomllib.loads((EXAMPLE / "tests" / "counterexamples" / "index.toml").read_text())
    n = sum(len(index.get(kind, ())) for kind in ("counterexample", "closest", "fixed"))
    passed = [line for line in out.splitlines()
              if line.startswith("PASSED tests/counterexamples/index.toml::")]
    assert len(passed) == n >= 2, out
