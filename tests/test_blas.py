"""BLAS runs on one thread in hunts and sweeps (gfc_verify/blas.py)."""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

import pytest

from gfc_verify import cli
from gfc_verify.blas import BLAS_THREAD_VARIABLES, single_threaded_blas


def _env() -> dict[str, str | None]:
    return {name: os.environ.get(name) for name in BLAS_THREAD_VARIABLES}


def test_pins_unset_variables_and_restores_them(monkeypatch):
    for name in BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    with single_threaded_blas() as pinned:
        assert pinned == dict.fromkeys(BLAS_THREAD_VARIABLES, "1") == _env()
    assert _env() == dict.fromkeys(BLAS_THREAD_VARIABLES)


def test_a_users_setting_wins(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    with single_threaded_blas():
        assert os.environ["OPENBLAS_NUM_THREADS"] == "2"
        assert os.environ["OMP_NUM_THREADS"] == "1"
    assert os.environ["OPENBLAS_NUM_THREADS"] == "2" and "OMP_NUM_THREADS" not in os.environ


def test_spawned_workers_inherit_the_pinned_environment(monkeypatch):
    for name in BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    with single_threaded_blas(), ProcessPoolExecutor(1, mp_context=get_context("spawn")) as pool:
        assert pool.submit(os.getenv, "OPENBLAS_NUM_THREADS").result() == "1"


@pytest.mark.parametrize("command", ["hunt", "sweep"])
def test_hunt_and_sweep_commands_run_pinned(monkeypatch, command):
    import importlib

    for name in BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    module, _, runner, _ = cli.LAZY_COMMANDS[command]
    seen = {}

    def fake(args):
        seen.update(_env())
        return 0

    monkeypatch.setattr(importlib.import_module(module), runner, fake)
    argv = [command, "--n", "1"] if command == "sweep" else [command, "--claim",
                                                              "eta_nonpositive"]
    assert cli.main(argv) == 0
    assert seen == dict.fromkeys(BLAS_THREAD_VARIABLES, "1")
    assert _env() == dict.fromkeys(BLAS_THREAD_VARIABLES)  # restored after the command
