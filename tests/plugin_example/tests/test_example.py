"""The example package's own test suite: what a variant's maintainer runs in their CI.

It uses gfc_verify's public testing API (``gfc_verify.testing``) and, through
``pyproject.toml``, its pytest plugin: the entries of
``tests/counterexamples/index.toml`` are collected as test items, and the
property tests run under the ``gfc-verify-ci`` Hypothesis profile.
"""

from pathlib import Path

import pytest

from gfc_verify.testing import (
    ClaimViolation,
    ScenarioSpace,
    assert_claims,
    check_variant,
    claim_property,
)

COUNTEREXAMPLES = Path(__file__).parent / "counterexamples"

# Two leaders, no obstacles, 10 steps, a fixed reference 20 m ahead, and a velocity box
# tighter than the input box: the smallest space where a missing velocity box can show.
SPACE = ScenarioSpace(
    agents=(2, 2), horizon=(3, 3), steps=(10, 10), obstacles=(0, 0), vo_steps=(0, 0),
    references=("fixed",), distance=(20.0, 20.0), v_max=(3.0, 6.0), u_max=(15.0, 15.0),
)


def test_example_speed_keeps_the_variant_contract():
    """scikit-learn-style battery: protocol, claims with units, a preset, certificates, pins."""
    checks = check_variant("example-speed", presets=("paper-4.1",), steps=3,
                           counterexamples=[COUNTEREXAMPLES])
    assert [c.name for c in checks] == ["protocol", "claims", "presets", "certificates",
                                        "pinned"]


def test_the_speed_bound_holds_on_the_papers_scenario():
    assert_claims("paper-4.1", variant="example-speed", steps=5,
                  holds=["speed_bound", "collision_safety", "obstacle_safety"])


@claim_property("speed_bound", SPACE, variant="example-speed", max_examples=4)
def test_speed_bound_holds_for_the_correct_variant(scenario):
    """The property the seeded bug breaks, on the variant without the bug."""


@pytest.mark.xfail(raises=ClaimViolation, strict=True,
                   reason="seeded bug: example-buggy leaves the velocity box (22.c) out")
@claim_property("speed_bound", SPACE, variant="example-buggy", out="found/speed_bound",
                shrink_seconds=120)
def test_speed_bound_finds_the_seeded_bug(scenario):
    """Fails (expectedly): shrunk to a minimal scenario, written to tests/found/speed_bound/."""
