"""Shared test fixtures: small scenario files under tests/data and cached runs."""

from __future__ import annotations

import functools
import warnings
from pathlib import Path

from gfc_verify.dmpc import simulate
from gfc_verify.scenario import load_scenario
from gfc_verify.trace import Trace

DATA = Path(__file__).parent / "data"


def scenario(name: str, *overrides: str):
    return load_scenario(DATA / f"{name}.toml", overrides=overrides)


@functools.cache
def run(name: str, *overrides: str) -> Trace:
    """Simulate a fixture scenario once per test session."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate(scenario(name, *overrides))
