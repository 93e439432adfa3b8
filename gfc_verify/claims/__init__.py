"""Claim checkers: verdict types and one module per theorem."""

from collections.abc import Callable

from gfc_verify.claims.accuracy import Laws
from gfc_verify.claims.chain import SWARM_CLAIMS, check_swarm
from gfc_verify.claims.refine import Refiner
from gfc_verify.claims.theorem1 import CLAIMS, check_theorem1
from gfc_verify.claims.theorem2 import FOLLOWER_CLAIMS, check_followers, check_group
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
    "SWARM_CLAIMS",
    "VERDICTS",
    "ClaimResult",
    "check_all",
    "check_followers",
    "check_scopes",
    "check_swarm",
    "check_theorem1",
    "check_theorem3",
    "classify",
    "summarise",
    "summarise_identity",
]


def _variant_claims(results, trace, scenario, laws, refiner) -> tuple[ClaimResult, ...]:
    """The claims the scenario's controller variant makes (:mod:`gfc_verify.variants`).

    The paper's results less the variant's ``retires``, then its own
    (``check_extra``); the paper's variant keeps every result as it is.
    """
    from gfc_verify.variants import get_variant

    variant = get_variant(scenario.controller.variant)
    kept = tuple(r for r in results if r.claim not in variant.retires)
    return kept + tuple(variant.check_extra(trace, scenario, laws=laws, refiner=refiner))


def check_scopes(trace) -> tuple[str, ...]:
    """The parts :func:`check_all` checks in turn, in order (one progress tick each)."""
    return ("leaders", *(f"group {g}" for g, _ in trace.follower_groups()), "swarm", "variant")


def check_all(trace, scenario=None, *, refine: bool = False,
              progress: Callable[[int], None] | None = None) -> tuple[ClaimResult, ...]:
    """Theorem 1 for the leaders, Theorem 2 or 3 for every follower group, then the swarm.

    The claim set is the scenario's controller variant's
    (``controller.variant``): the paper's claims less those it retires,
    plus those it adds (:class:`gfc_verify.variants.base.Variant`).

    Every margin carries an error bound (:mod:`gfc_verify.claims.accuracy`).
    With ``refine`` (``gfc-verify run``'s default), the deciding and
    within-precision rows of the cost claims are re-solved at tight
    tolerances and every violated claim's deciding row is certified
    (:mod:`gfc_verify.claims.refine`); every result then has
    ``extra["refined"]`` and ``extra["changed_class"]``.

    ``progress`` is called with the number of parts done after each part of
    :func:`check_scopes` (a progress bar's tick).
    """
    scenario = scenario or trace.scenario
    laws = Laws(trace, scenario)
    refiner = Refiner(trace, scenario, laws) if refine else None
    done = 0

    def tick() -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done)

    results = check_theorem1(trace, scenario, laws=laws, refiner=refiner)
    tick()
    for g, _ in trace.follower_groups():  # check_followers, a tick per group
        results += check_group(trace, scenario, g, laws=laws, refiner=refiner)
        tick()
    results += check_swarm(trace, scenario, laws=laws, refiner=refiner)
    tick()
    results = _variant_claims(results, trace, scenario, laws, refiner)
    tick()
    if refine:
        for r in results:  # claims without a solve quantity refine nothing
            r.extra.setdefault("refined", 0)
            r.extra.setdefault("changed_class", 0)
    return results
