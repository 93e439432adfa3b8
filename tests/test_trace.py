"""Trace save/load round trip (npz, no pickles)."""

from __future__ import annotations

import numpy as np
import pytest

from gfc_verify.trace import Trace
from tests.helpers import run


@pytest.mark.parametrize("name", ["two_leaders", "rammed_leader"])
def test_save_load_round_trip(tmp_path, name):
    trace = run(name)
    loaded = Trace.load(trace.save(tmp_path / "t.npz"))
    for field in ("t", "z", "u", "u_plan", "z_plan", "u_assumed", "z_assumed", "cost", "eta",
                  "mu", "status", "p1_status", "fallback", "solve_time", "z_r",
                  "obstacle_centres", "agent_ids"):
        np.testing.assert_array_equal(getattr(loaded, field), getattr(trace, field))
    assert loaded.data.keys() == trace.data.keys()
    for key, value in trace.data.items():
        np.testing.assert_array_equal(loaded.data[key], value)
    assert loaded.neighbours == trace.neighbours
    assert loaded.diagnoses == trace.diagnoses
    assert loaded.scenario == trace.scenario
    assert loaded.scenario_toml == trace.scenario_toml


def test_load_refuses_pickled_objects(tmp_path):
    path = tmp_path / "evil.npz"
    np.savez(path, meta=np.array([{"format": 1}], dtype=object))
    with pytest.raises(ValueError):
        Trace.load(path)


def test_follower_groups_partition_the_followers():
    trace = run("small_group")
    groups = trace.follower_groups()
    ids = [i for _, members in groups for i in members]
    assert sorted(ids) == sorted(int(i) for i in trace.agent_ids[trace.law != "leader"])
    assert [g for g, _ in groups] == sorted({g for g, _ in groups})
    for g, members in groups:
        assert all(int(trace.group[trace.index(i)]) == g for i in members)
