"""Stored conic maps: CVXPY's compilation stays the truth, and no stale or broken entry is used."""

from __future__ import annotations

import os
import subprocess
import sys
import types
import warnings

import numpy as np
import pytest

from gfc_verify.bench import FIRST_STEP_CHILD
from gfc_verify.dmpc import make_law, simulate
from gfc_verify.laws.common import build_model
from gfc_verify.problems import compile_cache, map_store, reuse
from gfc_verify.problems.compile_cache import STORE_ATTR, StoredProblem, compiled
from gfc_verify.problems.compiled import ConicMap
from gfc_verify.problems.p2_leader import LeaderProblem
from gfc_verify.scenario.presets import list_presets, load_preset
from gfc_verify.variants.registry import variant_names
from tests.helpers import DATA, assert_traces_identical, run, scenario


def _leader(**changes) -> LeaderProblem:
    """A small Problem 2 with neighbours, obstacles and the ray rows."""
    return LeaderProblem(**_leader_kwargs(**changes))


def _leader_kwargs(**changes) -> dict:
    eye = np.eye(6)
    H = np.vstack([0.02 * np.eye(3), 0.2 * np.eye(3)])
    kwargs = dict(G=eye + np.diag(np.full(3, 0.2), 3)[:6, :6], H=H, N=3, alpha=1.0, rho=0.1,
                  P=10.0 * eye, R=0.5, v_max=[5.0] * 3, u_max=[3.0] * 3, vo_steps=2, Ts=0.2,
                  n_neighbours=1, obstacle_radii=[1.0])
    kwargs.update(changes)
    return kwargs


def _arrays_equal(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for name in a:
        assert a[name].dtype == b[name].dtype and a[name].shape == b[name].shape, name
        assert np.array_equal(a[name], b[name]), name


def _stored_class(cls) -> bool:
    """Whether problems of ``cls`` are stored: its formulation is the one the numpy mirrors."""
    return cls._objective is cls._numpy_objective_of and \
        cls._constraints is cls._numpy_constraints_of


def _unique_problems(preset: str, variant: str) -> list:
    """Every distinct problem of a stored class a preset's laws build under ``variant``.

    One per construction; a class that is never stored is not built (a stand-in object
    takes its place in the law).
    """
    built: dict = {}
    original = reuse.build

    def build(cls, *args, **kwargs):
        if not _stored_class(cls):
            return types.SimpleNamespace()
        key = reuse.construction_key(cls, args, kwargs)
        if key not in built:
            built[key] = original(cls, *args, **kwargs)
        return built[key]

    overrides = [f'controller.variant="{variant}"']
    if variant != "paper":  # pruning is proved for the paper's problems only
        overrides.append('controller.prune="off"')
    sc = load_preset(preset, overrides)
    model = build_model(sc)
    reuse.build = build
    try:
        for agent in sc.agents:
            law = make_law(sc, model, agent.id)
            for name in ("problem", "step_problem"):
                getattr(law, name, None)
    finally:
        reuse.build = original
    return list(built.values())


#: The presets of the default selection; the swarms' many agents are the slow test's.
QUICK_PRESETS = tuple(p for p in list_presets() if not p.startswith("swarm"))


@pytest.mark.parametrize("presets", [
    pytest.param(QUICK_PRESETS, id="paper-presets"),
    pytest.param(tuple(p for p in list_presets() if p not in QUICK_PRESETS), id="swarms",
                 marks=pytest.mark.slow),
])
@pytest.mark.parametrize("variant", variant_names())
def test_every_stored_map_is_cvxpys_compilation(store, variant, presets):
    """Each preset's problems under ``variant``: the stored map equals a fresh CVXPY compile."""
    stored = 0
    for preset in presets:
        for prob in _unique_problems(preset, variant):
            built = prob.__dict__["problem"]
            if isinstance(built, StoredProblem):  # an equal structure was stored before
                key, model = built._entry.key, built.model()
            else:
                request = getattr(built, STORE_ATTR, None)
                assert request is not None
                compiled(built)
                key, model = request[0], built
            map_store.reset()  # read it back from the disk, not this process's memory
            entry = map_store.load(key)
            assert entry is not None
            _arrays_equal(entry.conic_map.to_arrays(), ConicMap(model).to_arrays())
            assert entry.param_names == tuple(p.name() for p in model.parameters())
            assert entry.variable_names == tuple(v.name() for v in model.variables())
            assert entry.labels == tuple(prob.constraints)
            assert entry.structure_key == compile_cache.structure_key(model)
            stored += 1
    if variant == "paper":
        assert stored > 0


CASES = [("two_leaders", ()), ("small_group", ()),
         ("small_group", ('controller.strategy="group"',))]


@pytest.mark.parametrize(("name", "overrides"), CASES)
def test_a_run_from_stored_maps_is_the_run_from_cvxpy(store, name, overrides):
    """Bitwise the same trace, solved from the stored maps with no model built."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        first = simulate(scenario(name, *overrides))
        writes = map_store.stats()["writes"]
        map_store.reset()
        compile_cache.clear()
        second = simulate(scenario(name, *overrides))
    assert writes > 0 and map_store.stats()["hits"] > 0 and map_store.stats()["writes"] == 0
    assert_traces_identical(first, second)


def test_objective_value_is_cvxpys_bit_for_bit(store):
    """The numpy objective of a stored problem is CVXPY's evaluation, on solved and random plans."""
    rng = np.random.default_rng(1)
    for name, overrides in CASES:
        sc, trace = scenario(name, *overrides), run(name, *overrides)
        model = build_model(sc)
        for agent in sc.agents:
            prob = make_law(sc, model, agent.id).problem
            prob.ensure_model()
            for k in range(1, trace.n_steps, 4):
                prob.set_data(trace.problem_data(k, agent.id))
                prob.solve()
                random = (rng.standard_normal(prob.u.shape), rng.standard_normal(prob.z.shape))
                for u, z in ((prob.u.value, prob.z.value), random):
                    if u is None:
                        continue
                    prob.u.value, prob.z.value = u, z
                    assert prob.objective_value() == prob.problem.objective.value


def test_a_changed_method_or_construction_is_another_key(store, monkeypatch):
    """The key sees the construction and the class's code; the changed problem is compiled anew."""
    base = _leader()
    compiled(base.problem)
    key = getattr(base.problem, STORE_ATTR)[0]
    assert isinstance(_leader().problem, StoredProblem)
    assert not isinstance(_leader(v_max=[4.0] * 3).problem, StoredProblem)

    original = LeaderProblem._ray_map

    def wider_ray(self):  # the (15.a) map of a changed formulation: another constant
        return 2.0 * original(self)

    monkeypatch.setattr(LeaderProblem, "_ray_map", wider_ray)
    changed = _leader()
    assert not isinstance(changed.problem, StoredProblem)
    new_key = getattr(changed.problem, STORE_ATTR)[0]
    assert new_key != key
    fresh = ConicMap(changed.problem).to_arrays()
    old = map_store.load(key).conic_map.to_arrays()
    assert any(not np.array_equal(fresh[k], old[k]) for k in fresh if k in old)


def test_a_monkeypatched_constraint_is_another_key(store, monkeypatch):
    """A formulation changed together with its numpy mirror is still never the stored one."""
    import cvxpy as cp

    compiled(_leader().problem)
    original = LeaderProblem._constraints

    def tighter(self, slack):
        cons = original(self, slack)
        cons["(22.d)"] = [cp.abs(self.u) <= 0.5 * np.tile(self.u_max, (self.N, 1))]
        return cons

    monkeypatch.setattr(LeaderProblem, "_constraints", tighter)
    monkeypatch.setattr(LeaderProblem, "_numpy_constraints_of", tighter)
    changed = _leader()
    assert not isinstance(changed.problem, StoredProblem)
    assert map_store.stats()["hits"] == 0


@pytest.mark.parametrize("damage", ["garbage", "truncated", "flipped", "foreign"])
def test_a_damaged_entry_is_discarded_and_rebuilt(store, damage):
    prob = _leader()
    compiled(prob.problem)
    key = getattr(prob.problem, STORE_ATTR)[0]
    path = store / f"{key}.npz"
    data = path.read_bytes()
    if damage == "garbage":
        path.write_bytes(b"not an npz file")
    elif damage == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "flipped":  # inside a member: its CRC no longer matches
        middle = len(data) // 2
        path.write_bytes(data[:middle] + bytes([data[middle] ^ 0xFF]) + data[middle + 1:])
    else:  # another structure's entry under this key's name
        other = _leader(u_max=[2.0] * 3)
        compiled(other.problem)
        path.write_bytes((store / f"{getattr(other.problem, STORE_ATTR)[0]}.npz").read_bytes())
    map_store.reset()
    rebuilt = _leader()
    assert not isinstance(rebuilt.problem, StoredProblem)
    assert map_store.stats()["rejected"] == 1 and not path.exists()
    compiled(rebuilt.problem)
    assert path.exists()
    map_store.reset()
    assert isinstance(_leader().problem, StoredProblem)


def test_a_stale_entry_stops_the_run_when_the_model_shows_it(store):
    """An entry the key did not tell apart (same shapes, other constants) is caught and deleted."""
    prob, other = _leader(), _leader(v_max=[4.0] * 3)
    compiled(prob.problem)
    compiled(other.problem)
    key = getattr(prob.problem, STORE_ATTR)[0]
    other_key = getattr(other.problem, STORE_ATTR)[0]
    with np.load(store / f"{other_key}.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["key"] = np.array(key)
    with open(store / f"{key}.npz", "wb") as f:
        np.savez(f, **arrays)
    map_store.reset()
    stale = _leader()
    assert isinstance(stale.problem, StoredProblem)
    with pytest.raises(map_store.StaleMapError, match="deleted"):
        stale.ensure_model()
    assert not (store / f"{key}.npz").exists()


_ORIGINAL_RAY_MAP = LeaderProblem._ray_map


def _factory_ray(value):
    """A method made by a factory: ``value`` lives in its closure cell, not in its bytecode."""
    original = _ORIGINAL_RAY_MAP

    def _ray_map(self):
        return value * original(self) if isinstance(value, float) else original(self)

    return _ray_map


def _key_of(prob) -> str | None:
    """The store key ``prob`` was built under (None: not storable)."""
    if isinstance(prob.problem, StoredProblem):
        return prob.problem._entry.key
    request = getattr(prob.problem, STORE_ATTR, None)
    return None if request is None else request[0]


def test_a_closure_value_enters_the_key_and_an_unhashable_one_refuses_the_store(
        store, monkeypatch):
    """Factory-made methods with other constants are other keys; a closure over a value
    with no stable digest (a dict) is never stored; ``super()``'s cell keeps a class stored."""
    keys = []
    for value in (2.0, 3.0, 2.0):
        monkeypatch.setattr(LeaderProblem, "_ray_map", _factory_ray(value))
        keys.append(_key_of(_leader()))
    assert None not in keys and keys[0] != keys[1] and keys[0] == keys[2]
    monkeypatch.setattr(LeaderProblem, "_ray_map", _factory_ray({"a": 1.0}))
    assert _key_of(_leader()) is None

    class Sub(LeaderProblem):
        def _ray_map(self):  # a __class__ cell (super): a class, keyed by its name
            return super()._ray_map()

    monkeypatch.setattr(LeaderProblem, "_ray_map", _factory_ray(2.0))
    assert _key_of(Sub(**_leader_kwargs())) not in (None, keys[0])


def test_the_builders_code_enters_the_key(store, monkeypatch):
    """A patched method of the map's builder (ConicMap) or its stand-ins is another key."""
    from gfc_verify.problems.leaves import LightLeaf

    key = _key_of(_leader())
    original = ConicMap.to_arrays
    monkeypatch.setattr(ConicMap, "to_arrays", lambda self: original(self))
    assert _key_of(_leader()) not in (None, key)
    monkeypatch.setattr(ConicMap, "to_arrays", original)
    assert _key_of(_leader()) == key
    original_name = LightLeaf.name
    monkeypatch.setattr(LightLeaf, "name", lambda self: original_name(self))
    assert _key_of(_leader()) not in (None, key)


def test_discard_loaded_deletes_every_entry_this_process_read(store):
    for u in (3.0, 2.0):
        compiled(_leader(u_max=[u] * 3).problem)
    assert len(list(store.glob("*.npz"))) == 2
    assert len(map_store.discard_loaded()) == 2
    assert not list(store.glob("*.npz")) and map_store.discard_loaded() == ()


def test_a_stale_entry_outside_a_run_is_a_message_not_a_traceback(monkeypatch, capsys):
    from gfc_verify import cli

    def stale(*args, **kwargs):
        raise map_store.StaleMapError("the stored conic map k is not the structure (deleted)")

    monkeypatch.setattr(cli, "_run", stale)
    assert cli.main(["run", "paper-4.1-leader", "--steps", "2"]) == 1
    assert "run the command again" in capsys.readouterr().err


def test_the_store_follows_its_environment(monkeypatch, tmp_path):
    monkeypatch.setenv(map_store.ENV_DIR, "")
    assert map_store.cache_dir() is None and map_store.problem_key(_leader()) is None
    monkeypatch.delenv(map_store.ENV_DIR)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    if sys.platform.startswith("linux"):
        assert map_store.cache_dir() == tmp_path / "gfc-verify" / "maps"


@pytest.mark.parametrize("nonneg", [False, True])
@pytest.mark.parametrize("value", [
    [1.0, 2.0], [0.0, -1e-12], [0.0, -1e-3], [np.nan, 1.0], [np.inf, 1.0], [-np.inf, 0.0],
    [1.0, 2.0, 3.0], [[1.0, 2.0]], 3.0,
])
def test_a_stand_in_takes_exactly_the_values_cvxpy_takes(value, nonneg):
    import cvxpy as cp

    from gfc_verify.problems.leaves import LightLeaf

    attrs = {"nonneg": True} if nonneg else {}
    real, light = cp.Parameter(2, **attrs), LightLeaf(2, name="p", kind="parameter", **attrs)
    try:
        real.value = value
    except ValueError:
        with pytest.raises(ValueError):
            light.value = value
    else:
        light.value = value
        assert np.array_equal(light.value, real.value)


def test_the_restated_cvxpy_names_are_cvxpys():
    import clarabel
    from cvxpy import settings as s
    from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import (
        CLARABEL,
        dims_to_solver_cones,
    )

    from gfc_verify.problems import cvxpy_names as names
    from gfc_verify.tolerances import SOLVER_SETTINGS, TIGHT_SOLVER_SETTINGS

    assert names.CLARABEL_STATUS_MAP == CLARABEL.STATUS_MAP
    assert set(names.SOLUTION_PRESENT) == set(s.SOLUTION_PRESENT)
    assert set(names.ERROR) == set(s.ERROR)
    for const in ("OPTIMAL", "OPTIMAL_INACCURATE", "INFEASIBLE", "INFEASIBLE_INACCURATE",
                  "SOLVER_ERROR"):
        assert getattr(names, const) == getattr(s, const)
    for opts in (SOLVER_SETTINGS, TIGHT_SOLVER_SETTINGS, {}):
        ours, theirs = names.parse_clarabel_settings(dict(opts)), CLARABEL.parse_solver_opts(
            False, dict(opts))
        assert repr(ours) == repr(theirs)
    with pytest.raises(TypeError, match="unrecognized"):
        names.parse_clarabel_settings({"no_such_option": 1})
    prob = _leader()
    prob.ensure_model()
    data, _, _ = prob.problem.get_problem_data("CLARABEL")
    dims = data[CLARABEL.DIMS]
    assert repr(names.solver_cones(names.ConeDims.of(dims))) == repr(dims_to_solver_cones(dims))
    assert isinstance(names.solver_cones(names.ConeDims.of(dims))[0], clarabel.ZeroConeT)


def test_a_run_whose_structures_are_stored_imports_no_cvxpy_before_its_first_step(tmp_path):
    env = {**os.environ, map_store.ENV_DIR: str(tmp_path)}
    cmd = [sys.executable, "-c", FIRST_STEP_CHILD, "run", str(DATA / "small_group.toml"),
           "--steps", "3", "--no-plots", "--quiet", "--replicas", "1", "--out",
           str(tmp_path / "out")]
    seen = []
    for _ in range(2):
        out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout
        seen.append(next(line.split()[2] for line in out.splitlines()
                         if line.startswith("FIRST_STEP")))
    assert seen == ["True", "False"]
