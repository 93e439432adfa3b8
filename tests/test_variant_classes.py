"""The adversary's counterexample classes of the repaired variants: each excluded by a
load-checked hypothesis that a run reports unmet, or closed, and each checker able to fail."""

from __future__ import annotations

import dataclasses
import functools
import json
import warnings
from pathlib import Path

import pytest

from gfc_verify.claims import check_all
from gfc_verify.dmpc import simulate
from gfc_verify.scenario import load_scenario, loads_scenario, resolve_scenario
from gfc_verify.variants.hypotheses import ClearApproach, ClearSlots, check_hypotheses

ROOT = Path(__file__).resolve().parents[1]
PINS = ROOT / "tests" / "counterexamples" / "hunts"


@functools.cache
def _run(path: str, steps: int, *overrides: str):
    sc = (load_scenario(ROOT / path, overrides=overrides) if path.endswith(".toml")
          else resolve_scenario(path, overrides))
    sc = dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, steps=steps))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trace = simulate(sc)
    return sc, {(r.scope, r.claim): r for r in check_all(trace, sc)}


def _unmet(sc) -> dict[str, tuple[str, ...]]:
    return {h.name: h.offending for h in check_hypotheses(sc) if not h.met}


#: (pinned file, steps, scope, claim the hunt found violated, the hypothesis it breaks,
#:  an offending item) -- every pinned counterexample of the classes with "every
#:  hypothesis met" before these hypotheses existed.
PINNED = [
    ("terminal-lqr/recursive_feasibility-swap.toml", 3, "leaders", "recursive_feasibility",
     "clear_approach", "1<->2"),
    ("terminal-lqr/recursive_feasibility-corridor.toml", 7, "leaders", "recursive_feasibility",
     "clear_slots", "agent 1: its slot"),
    ("terminal-lqr/recursive_feasibility-cross.toml", 3, "group 2", "recursive_feasibility",
     "clear_slots", "agent 4:"),
    ("terminal-repair/collision_safety-swap.toml", 8, "leaders", "collision_safety",
     "clear_approach", "1<->2"),
    ("terminal-repair/collision_safety-rest.toml", 11, "leaders", "collision_safety",
     "clear_approach", "1<->2"),
    ("follower-repair/collision_safety-swap.toml", 11, "leaders", "collision_safety",
     "clear_approach", "1<->2"),
    # a group-level follower meeting its own leader (E14): no collision set holds the pair
    ("../follower-repair-group.toml", 9, "group 1", "collision_safety",
     "collision_set_coverage", "3<->1"),
]


@pytest.mark.parametrize("pin, steps, scope, claim, hypothesis, item", PINNED,
                         ids=[p[0] for p in PINNED])
def test_each_pinned_class_counterexample_is_reported_outside_its_theorem(
        pin, steps, scope, claim, hypothesis, item):
    """The run reports the hypothesis NOT met, and the violated claim says so (it keeps
    its measured verdict)."""
    sc, res = _run(f"tests/counterexamples/hunts/{pin}", steps)
    unmet = _unmet(sc)
    assert hypothesis in unmet and any(o.startswith(item) for o in unmet[hypothesis]), unmet
    r = res[(scope, claim)]
    assert r.verdict == "violated", (r.verdict, r.worst_margin)
    assert hypothesis in r.extra["unmet_hypotheses"]
    assert f"HYPOTHESIS UNMET: {hypothesis}" in r.note


def test_the_follower_leader_pass_of_terminal_repair_is_reported_uncovered():
    """On paper-4.2-member leader 1 and its own follower 5 come within 2R (no collision
    set holds the pair, E14): collision_set_coverage NOT met names the pair and marks the
    group's collision_safety; the leaders' scope, where every pair is covered, is not."""
    sc, res = _run("paper-4.2-member", 4, "controller.variant=terminal-repair")
    assert "5<->1" in _unmet(sc)["collision_set_coverage"]
    r = res[("group 1", "collision_safety")]
    assert r.verdict == "violated" and r.where.get("other") == 5 and r.where.get("agent") == 1
    assert "collision_set_coverage" in r.extra["unmet_hypotheses"]
    assert "collision_set_coverage" not in res[("leaders", "collision_safety")].extra[
        "unmet_hypotheses"]


SWAP = "tests/counterexamples/hunts/terminal-lqr/recursive_feasibility-swap.toml"


def _agents(sc, z0s, offsets=None):
    agents = tuple(dataclasses.replace(a, z0=tuple(z), **(
        {} if offsets is None else {"offset": tuple(offsets[n])}))
        for n, (a, z) in enumerate(zip(sc.agents, z0s, strict=True)))
    return dataclasses.replace(sc, agents=agents)


def test_clear_approach_is_met_when_the_pair_need_not_pass_and_fails_on_close_slots():
    """The checker can fail both ways: the swap's agents started on their own side
    (each slot ahead in x, none beyond the other) meet it; slots 0.8 m apart (< 2R = 1 m)
    break it at the slots, even with both agents starting there."""
    sc = load_scenario(ROOT / SWAP)
    h = ClearApproach(name="h", text="", needed_by=())
    assert not h.check(sc).met
    parallel = _agents(sc, [(-5, 1.6, 0, 0, 0, 0), (-5, -1.6, 0, 0, 0, 0)])
    assert h.check(parallel).met
    slots = [(-10.0, 0.4, -3.0), (-10.0, -0.4, -3.0)]
    close = _agents(sc, [(0, 0.4, 0, 0, 0, 0), (0, -0.4, 0, 0, 0, 0)], offsets=slots)
    check = h.check(close)
    assert not check.met and "at the slots" in check.offending[0]


CORRIDOR = "tests/counterexamples/hunts/terminal-lqr/recursive_feasibility-corridor.toml"


LONE = """version = 1
name = "lone"
description = "an agent 20 m behind its slot"
[model]
tau_v = 3.0
Ts = 0.2
v_max = [5, 5, 5]
u_max = [5, 5, 5]
[controller]
N = 3
alpha = 1.0
rho = 0.1
P = [100, 100, 100, 20, 20, 20]
R = 0.5
vo_steps = 0
variant = "terminal-lqr"
[simulation]
steps = 10
[topology]
communication = "complete"
[reference]
kind = "fixed"
z = [10, 0, 3, 0, 0, 0]
[[agents]]
id = 1
role = "leader"
z0 = [-10, 0, 3, 0, 0, 0]
offset = [0, 0, 0]
{obstacle}"""

MIDDLE = """[[obstacles]]
name = "mid"
x = 0.0
y = 0.5
radius = 1.0
h_min = 0.0
h_max = 8.0
"""


def test_clear_slots_is_met_once_the_obstacle_leaves_the_way_and_sees_a_way_through():
    """Without the obstacle on the slots' path the corridor meets it; an obstacle on the
    straight way between start and slot (slot and start clear) breaks it."""
    sc = load_scenario(ROOT / CORRIDOR)
    h = ClearSlots(name="h", text="", needed_by=())
    assert not h.check(sc).met
    walls = dataclasses.replace(sc, obstacles=tuple(o for o in sc.obstacles if o.name != "o1"))
    assert h.check(walls).met
    # a fixed reference, the agent 20 m behind its slot, an obstacle half-way
    lone = LONE.format(obstacle="")
    assert h.check(loads_scenario(lone, source_name="<test>")).met  # no obstacle at all
    blocked = loads_scenario(LONE.format(obstacle=MIDDLE), source_name="<test>")
    check = h.check(blocked)
    assert not check.met and "of the way back to z0" in check.offending[0]


def test_the_within_hypotheses_records_state_what_they_skipped():
    """Every within-hypotheses hunt record says how many drawn scenarios it skipped."""
    data = json.loads((ROOT / "proofs" / "hunts.json").read_text(encoding="utf-8"))
    within = [r for r in data["records"] if r.get("within_hypotheses")]
    for r in within:
        assert "outside" in r or "exit" in r, r


def test_the_single_agent_sample_refuses_a_spike_the_first_solve_cannot_absorb():
    """Sample scenario 21 (a reference input spike above u_max, initial_plan = hold): the
    first problem is solved at k = 1, whose X_f is {0} on x out of reach, so terminal-lqr
    refuses it at load naming the reference (before, it ran infeasible at all 23 steps);
    the paper's law runs it, and the committed record is this run's."""
    from gfc_verify.variants import single_agent_sample as sample

    r = sample.run_one(21)
    assert r["terminal-lqr"]["refused"] and r["terminal-lqr"]["field"] == "reference"
    assert not r["paper"]["refused"] and r["paper"]["failed"] == 0
    committed = sample.load()["records"][21]
    assert committed["terminal-lqr"] == r["terminal-lqr"]
    assert committed["paper"]["failed"] == r["paper"]["failed"]
    counts = sample.summarise(sample.load()["records"])
    assert counts["terminal-lqr"]["scenarios"] == sample.SIZE
