"""Variant ``follower-repair``: no shrinking envelope in (32), and the group leader as fixed data.

Two changes to the follower laws (Problems 4-5, Algorithms 2-3); the
leaders run the paper's Problem 2 unchanged:

1. **(32')** -- the radius of (32) along the velocity-hold extension is
   ``||M_t||_2 nu(k, N)``, the envelope (31) already implies, instead of the
   shrinking nu'(k, N, t) that drives the ratchet
   (:mod:`gfc_verify.problems.follower_repair`);
2. **the group leader as fixed data** -- where the group leader m is a
   formation neighbour of follower i (epsilon^4's rule), the follower's
   formation term and the phi of (30)-(31) use, instead of the leader's
   assumed plan hat z_m (which no constraint (30) bounds), the leader's
   trajectory the follower already tracks: its reference slot z_r + d_m
   under the member-level law, its realised record z_m(k+l-N_f) under the
   group-level law.  Both are exactly shifted from k to k+1, so the
   leader's term of (40) is zero.

Proof, the steps of Theorems 2-3 that now hold, and costs:
``proofs/variant-follower-repair.md``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gfc_verify.claims.follower_repair import SPECS as REPAIRED_CLAIMS
from gfc_verify.laws.paper import FollowerLaw, LeaderLaw
from gfc_verify.problems.follower_repair import (
    RepairedFollowerProblem,
    RepairedGroupFollowerProblem,
)
from gfc_verify.variants.base import Variant
from gfc_verify.variants.hypotheses import (
    ClearApproach,
    CollisionSetCoverage,
    GraphHypothesis,
    SynchronousExchange,
)

__all__ = [
    "leader_rows",
    "leader_as_data",
    "RepairedFollowerLaw",
    "FollowerRepairVariant",
    "FOLLOWER_REPAIR",
    "FOLLOWER_REPAIR_HYPOTHESES",
]


def leader_rows(z_ref: np.ndarray, d_im: np.ndarray) -> np.ndarray:
    """The leader's row of the formation data: ``z_ref_i(k+l) - d_im^z``, l = 0..N.

    ``z_ref_i`` is what follower i tracks (z_r + d_i, or z_m(k+l-N_f) + d_im),
    so ``||z_i - row - d_im|| = ||z_i - z_ref_i||``: the leader's formation
    term becomes a second tracking term, data that the shift to k+1
    reproduces exactly.
    """
    return z_ref - np.concatenate([d_im, np.zeros(3)])[None, :]


class RepairedFollowerLaw(FollowerLaw):
    """Algorithm 2 or 3 with (32') and the group leader as fixed data."""

    def build_problem(self, spec):
        cls = RepairedGroupFollowerProblem if self.kind == "group" else RepairedFollowerProblem
        return cls(**spec.kwargs())

    def data(self, z_k, ctx):
        return leader_as_data(self, super().data(z_k, ctx))


def leader_as_data(law, base):
    """``base`` with the group leader's formation row replaced by the trajectory tracked.

    The follower's reference less its offset to the leader (:func:`leader_rows`),
    instead of the leader's exchanged plan; shared with ``terminal-repair``.
    """
    if law.leader not in law.formation:
        return base
    q = law.formation.index(law.leader)
    z_hat_form = base.z_hat_form.copy()
    z_hat_form[q] = leader_rows(base.z_ref, base.d_form[q])
    return dataclasses.replace(base, z_hat_form=z_hat_form)


@dataclasses.dataclass(frozen=True)
class FollowerRepairVariant(Variant):
    """The ``follower-repair`` variant (see the module docstring)."""

    def make_law(self, scenario, model, agent_id):
        if scenario.agent(agent_id).role == "leader":
            return LeaderLaw(scenario, model, agent_id)
        return RepairedFollowerLaw(scenario, model, agent_id)



#: Theorem FR's hypotheses (proofs/variant-follower-repair.md): the swap of the
#: double sum in (40) stays inside the group (its own leader is data, its term
#: zero) and pairs each follower's term with its neighbour's budget.
FOLLOWER_REPAIR_HYPOTHESES = (
    GraphHypothesis(
        name="within_group", condition="within_group", own_leader_allowed=True,
        text="every formation neighbour of a follower of G_m is a follower of G_m or G_m's "
             "own leader (fixed data, its formation term zero)",
        needed_by=("formation_bound", "lyapunov_bound", "lyapunov_decrease")),
    GraphHypothesis(
        name="symmetric_followers", condition="symmetric",
        text="symmetric formation neighbour sets among a group's followers",
        needed_by=("formation_bound", "lyapunov_bound", "lyapunov_decrease")),
    # safety is no step of Theorem FR: its leaders run the paper's Problem 2 and its
    # followers keep the paper's rows, so collision_safety is measured only where the
    # pairs it checks are collision-set pairs that need not pass each other
    ClearApproach(
        name="clear_approach",
        text="no collision-set pair must pass the other: the straight segment from each pair's "
             "initial to its slot relative position keeps 2R (a head-on swap does not)",
        needed_by=("collision_safety",)),
    CollisionSetCoverage(
        name="collision_set_coverage",
        text="2R is kept only between collision-set pairs: every pair collision_safety checks "
             "(leaders with leaders, a group's followers with every agent) must be one (a "
             "follower and its group leader are not under collision_set = \"paper\", E14)",
        needed_by=("collision_safety",)),
    SynchronousExchange(
        name="synchronous_exchange",
        text="every agent receives its neighbours' step-k plans before solving at k+1, without "
             "loss or delay (the simulator's synchronous loop does so by construction)",
        needed_by=("formation_bound", "lyapunov_bound", "lyapunov_decrease")),
)

FOLLOWER_REPAIR = FollowerRepairVariant(
    name="follower-repair",
    summary="followers: (32) with the envelope (31) implies (no shrinking), group leader "
            "as fixed data in the formation term",
    proof="proofs/variant-follower-repair.md",
    # The group leader enters the formation term as data, not as an exchanged plan,
    # so the paper's chain links through the leader's plan ((38), (33), (39) and the
    # (40) leader term) are not this scheme's; its (40) and (41) are checked instead.
    retires=("formation_bound", "formation_bound_per_agent", "nu_root_identity",
             "exchange_identity", "terminal_formation", "terminal_formation_per_agent",
             "candidate_bound", "formation_term_leader"),
    adds=REPAIRED_CLAIMS,
    hypotheses=FOLLOWER_REPAIR_HYPOTHESES,
)
