"""Claim checkers: verdict types and one module per theorem."""

from gfc_verify.claims.theorem1 import CLAIMS, check_theorem1
from gfc_verify.claims.theorem2 import FOLLOWER_CLAIMS, check_followers
from gfc_verify.claims.theorem3 import check_theorem3
from gfc_verify.claims.verdict import (
    VERDICTS,
    ClaimResult,
    classify,
    summarise,
    summarise_identity,
)

__all__ = [
    "CLAIMS",
    "FOLLOWER_CLAIMS",
    "VERDICTS",
    "ClaimResult",
    "check_all",
    "check_followers",
    "check_theorem1",
    "check_theorem3",
    "classify",
    "summarise",
    "summarise_identity",
]


def check_all(trace, scenario=None) -> tuple[ClaimResult, ...]:
    """Theorem 1 for the leaders, then Theorem 2 or 3 for every follower group."""
    scenario = scenario or trace.scenario
    return check_theorem1(trace, scenario) + check_followers(trace, scenario)
