"""Shared test configuration: Hypothesis profiles, and what pytest must not collect.

``ci``: gfc_verify's public CI profile (``gfc_verify.testing.profiles.CI_PROFILE``:
derandomised, no deadline, 15 examples, no database); loaded automatically when
the ``CI`` environment variable is set.
``dev``: the default locally, a little more search, still no deadline.
``hunt``: thorough, with the example database on, for counterexample
hunting (``HYPOTHESIS_PROFILE=hunt pytest -m slow``).

The store of compiled conic maps (:mod:`gfc_verify.problems.map_store`) is
put in a temporary directory for the session (``GFC_VERIFY_CACHE_DIR``,
inherited by the commands tests run in subprocesses), never the user's cache.

``tests/plugin_example/`` is a downstream project with its own test suite, run
in its own venv by ``tests/test_downstream_example.py``, never collected here.

Work that several test modules read is done once per session here: the wheel
of this checkout (:func:`gfc_wheel`).  The long subprocess builds that tests
only read (the lectures, the documentation site, the wheel and the downstream
venv) start as soon as collection shows that a selected test needs them, and
run beside the other tests (``tests/background.py``).
"""

from __future__ import annotations

import atexit
import contextlib
import io
import os
import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from gfc_verify.testing.profiles import CI_PROFILE
from tests import background

collect_ignore = ["plugin_example"]

_MAP_CACHE = tempfile.mkdtemp(prefix="gfc-verify-test-maps-")
os.environ["GFC_VERIFY_CACHE_DIR"] = _MAP_CACHE
atexit.register(shutil.rmtree, _MAP_CACHE, ignore_errors=True)

settings.register_profile("ci", parent=settings.get_profile(CI_PROFILE))
settings.register_profile("dev", deadline=None, max_examples=30)
settings.register_profile(
    "hunt", deadline=None, max_examples=500, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(
    os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev")
)


def pytest_collection_finish(session):
    """Start the background builds that a selected test needs (none for --collect-only)."""
    if not session.config.option.collectonly:
        background.start_needed({name for item in session.items
                                 for name in getattr(item, "fixturenames", ())})


def pytest_sessionfinish(session):
    background.stop_all()


@pytest.fixture(autouse=True)
def _single_run_default(request, monkeypatch):
    """Commands default to one run here, not the ensemble's five.

    Ensembles are tested where they are the subject (``tests/test_ensemble.py``
    passes its replica counts); every other test checks one closed-loop run, and
    paying the default's five runs in each would multiply the suite's cost.  A
    test of the default itself is marked ``ensemble_default``.
    """
    if request.node.get_closest_marker("ensemble_default") is None:
        import gfc_verify.ensemble

        monkeypatch.setattr(gfc_verify.ensemble, "DEFAULT_REPLICAS", 1)


def run_cli(*argv: str) -> tuple[int, str, str]:
    """``gfc-verify ARGV`` in-process: its exit status, stdout and stderr.

    argparse's own exits (``--help``, ``--version``, a usage error) are
    returned as their status like :func:`gfc_verify.cli.main`'s.
    """
    from gfc_verify.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(argv))
        except SystemExit as exc:
            code = exc.code
    return code, out.getvalue(), err.getvalue()


@pytest.fixture
def store(tmp_path, monkeypatch):
    """An empty store of conic maps in ``tmp_path``, nothing of it loaded in this process."""
    from gfc_verify.problems import compile_cache, map_store

    monkeypatch.setenv(map_store.ENV_DIR, str(tmp_path))
    map_store.reset()
    compile_cache.clear()
    yield tmp_path / "maps"
    map_store.reset()
    compile_cache.clear()


@pytest.fixture(scope="session")
def cli():
    """:func:`run_cli` for tests and fixtures of any scope: ``code, out, err = cli("run", ...)``."""
    return run_cli


@pytest.fixture(scope="session")
def gfc_wheel() -> Path:
    """A wheel of this checkout, built once per session (``tests.background.wheel_build``).

    Read by the course's install tests (tests/test_lectures.py) and the downstream
    project's venv (tests/test_downstream_example.py); each installs or unpacks it in
    a directory of its own, so the file itself is never changed.
    """
    pytest.importorskip("setuptools")
    pytest.importorskip("wheel")
    done, dist = background.result(background.wheel_build)
    assert done.returncode == 0, f"{done.args}\n{done.stdout}\n{done.stderr}"
    (whl,) = dist.glob("gfc_verify-*.whl")
    return whl
