"""A third-party variant installed from tests/plugin_example, run by `gfc-verify run` and `hunt`.

The package is installed into a temporary directory (never into the venv)
and put on ``PYTHONPATH`` of a subprocess: exactly how an installed plug-in
is found, through its ``gfc_verify.variants`` entry point.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from gfc_verify.strategies import space_toml
from tests.helpers import DATA, TINY

ROOT = Path(__file__).resolve().parent.parent
PLUGIN = ROOT / "tests" / "plugin_example"


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The example plug-in, pip-installed into a temporary target directory."""
    root = tmp_path_factory.mktemp("plugin")
    src = root / "src"
    shutil.copytree(PLUGIN, src)  # building in a copy keeps tests/ free of build files
    target = root / "site"
    # build isolation: pip fetches setuptools and wheel for the build from the
    # configured index, as for any sdist; --no-deps: gfc_verify is the venv's own
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--target", str(target), str(src)],
                   check=True, capture_output=True, text=True, timeout=300)
    return target


def _gfc(args, site: Path | None, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    # this checkout's gfc_verify (whatever version the venv has installed), and the plug-in
    env["PYTHONPATH"] = os.pathsep.join([*([str(site)] if site is not None else []),
                                         str(ROOT)])
    return subprocess.run([sys.executable, "-m", "gfc_verify.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def test_the_plugin_runs_through_gfc_verify_run(site, tmp_path):
    report = tmp_path / "r.json"
    done = _gfc(["run", str(DATA / "two_leaders.toml"), "--set",
                 "controller.variant=example-speed", "--steps", "4", "--no-plots", "--quiet",
                 "--no-refine", "--out", str(tmp_path / "out"), "--json", str(report)],
                site, tmp_path)
    assert done.returncode == 0, done.stderr
    r = json.loads(report.read_text())
    assert r["scenario"]["variant"] == "example-speed"
    claims = [c["claim"] for c in r["claims"]]
    assert "speed_bound" in claims and "convergence" not in claims
    assert {c["verdict"] for c in r["claims"] if c["claim"] == "speed_bound"} <= {
        "holds", "within_precision"}


def test_the_plugin_is_listed(site, tmp_path):
    done = _gfc(["scenarios", "list"], site, tmp_path)
    assert done.returncode == 0, done.stderr
    assert "example-speed" in done.stdout and "gfc-variant-example" in done.stdout
    assert "example-speed" in _gfc(["--help"], site, tmp_path).stdout


def test_the_plugin_is_hunted(site, tmp_path):
    space = tmp_path / "tiny.toml"
    space.write_text(space_toml(TINY))
    out = tmp_path / "hunt"
    done = _gfc(["hunt", "--claim", "speed_bound", "--variant", "example-speed",
                 "--space", str(space), "--max-examples", "2", "--no-plots", "--quiet",
                 "--out", str(out)], site, tmp_path)
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "hunt.json").read_text())
    assert summary["variant"] == "example-speed" and summary["claim"] == "speed_bound"
    assert summary["examples"] >= 2 and not summary["found"]
    assert 'variant = "example-speed"' in (out / "closest.toml").read_text()


def test_without_the_plugin_on_the_path_the_name_is_unknown(tmp_path):
    done = _gfc(["run", str(DATA / "two_leaders.toml"), "--set",
                 "controller.variant=example-speed", "--quiet", "--no-plots"], None, tmp_path)
    assert done.returncode == 2
    assert "unknown controller variant 'example-speed'" in done.stderr
    assert "Traceback" not in done.stderr
