"""Hypothesis profiles for property tests of DMPC variants.

Each example of a property test is a closed-loop simulation (0.1-2 s), so
the profiles turn the deadline off and keep the budget small.  They are
registered when :mod:`gfc_verify.testing` is imported, and by the pytest
plugin when ``--hypothesis-profile`` (Hypothesis's own option) or the ini
option ``gfc_hypothesis_profile`` names one of them.
"""

from __future__ import annotations

from hypothesis import HealthCheck, settings

__all__ = ["CI_PROFILE", "THOROUGH_PROFILE", "PROFILES", "register_profiles"]

#: CI budgets: derandomised (the same examples every run, so CI is
#: reproducible), 15 examples, no deadline, no database (a CI machine keeps
#: none), the blob to reproduce a failure printed.
CI_PROFILE = "gfc-verify-ci"

#: Local bug hunting: 200 examples (a ``gfc-verify hunt``'s default budget),
#: random seeds, the example database on.
THOROUGH_PROFILE = "gfc-verify-thorough"

#: Profile name -> its settings (keyword arguments of ``hypothesis.settings``).
PROFILES: dict[str, dict] = {
    CI_PROFILE: {
        "derandomize": True, "deadline": None, "max_examples": 15, "database": None,
        "print_blob": True, "suppress_health_check": [HealthCheck.too_slow],
    },
    THOROUGH_PROFILE: {
        "deadline": None, "max_examples": 200,
        "suppress_health_check": [HealthCheck.too_slow],
    },
}


def register_profiles() -> None:
    """Register every profile of :data:`PROFILES` with Hypothesis (idempotent)."""
    for name, values in PROFILES.items():
        settings.register_profile(name, **values)


register_profiles()
