"""Shared test configuration: Hypothesis profiles.

``ci``: derandomised, no deadline (solver-backed examples vary in time), few
examples; loaded automatically when the ``CI`` environment variable is set.
``dev``: the default locally, a little more search, still no deadline.
``hunt``: thorough, with the example database on, for counterexample
hunting (``HYPOTHESIS_PROFILE=hunt pytest -m slow``).
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    max_examples=15,
    database=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("dev", deadline=None, max_examples=30)
settings.register_profile(
    "hunt", deadline=None, max_examples=500, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(
    os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev")
)
