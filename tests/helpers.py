"""Shared test fixtures: small scenario files under tests/data and cached runs."""

from __future__ import annotations

import dataclasses
import functools
import warnings
from pathlib import Path

import numpy as np

from gfc_verify.dmpc import simulate
from gfc_verify.scenario import load_scenario
from gfc_verify.strategies import ScenarioSpace
from gfc_verify.trace import Trace

DATA = Path(__file__).parent / "data"

# The hunts' smallest space: two agents, ten steps, no obstacles, paper parameters,
# a fixed reference 20 m ahead, so that eta* > 0 on solved rows (not only on the
# unsolved k = 0 hold plan) within the first three scenarios of seed 0.
TINY = ScenarioSpace(
    agents=(2, 2), horizon=(3, 3), steps=(10, 10), obstacles=(0, 0), vo_steps=(0, 0),
    references=("fixed",), distance=(20.0, 20.0), tau_v=(3.0, 3.0), Ts=(0.2, 0.2),
    v_max=(15.0, 15.0), u_max=(15.0, 15.0), alpha=(1.0, 1.0), rho=(0.1, 0.1),
    p_position=(100.0, 100.0), p_velocity=(20.0, 20.0),
)


def scenario(name: str, *overrides: str):
    return load_scenario(DATA / f"{name}.toml", overrides=overrides)


@functools.cache
def run(name: str, *overrides: str) -> Trace:
    """Simulate a fixture scenario once per test session."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate(scenario(name, *overrides))


def assert_traces_identical(a, b) -> None:
    """Every field of two traces bitwise equal (NaN where NaN), solve times aside."""
    def same(x, y, where):
        if isinstance(x, dict):
            assert x.keys() == y.keys(), where
            for k in x:
                same(x[k], y[k], f"{where}[{k}]")
        elif isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape, where
            assert np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"), where
        else:
            assert x == y, where

    for f in dataclasses.fields(a):
        if f.name != "solve_time":
            same(getattr(a, f.name), getattr(b, f.name), f.name)
