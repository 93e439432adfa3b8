"""Variant ``terminal-repair``: ``terminal-lqr`` and ``follower-repair`` together.

Leaders run ``terminal-lqr``'s Problem 2 (LQR terminal law, its cost-to-go,
X_f, (14.c+), no VO rows).  Followers run Problems 4-5 with the same
terminal ingredients *and* ``follower-repair``'s two changes: (32') with the
envelope (31) implies, and the group leader entering the formation term as
the trajectory the follower tracks.  The first repairs eta <= 0 (S1), the
second the chain (40) (S3), which together are what Theorems 2-3's
conclusion needs.  Proof and costs: ``proofs/variant-terminal-repair.md``.
"""

from __future__ import annotations

import dataclasses

from gfc_verify.claims.follower_repair import SPECS as FIXED_LEADER
from gfc_verify.claims.terminal_invariance import SPEC as TERMINAL_INVARIANCE
from gfc_verify.problems.terminal_repair import (
    TerminalRepairedFollowerProblem,
    TerminalRepairedGroupFollowerProblem,
)
from gfc_verify.variants.follower_repair import FOLLOWER_REPAIR_HYPOTHESES, leader_as_data
from gfc_verify.variants.terminal_lqr import (
    TERMINAL_LQR_HYPOTHESES,
    TerminalFollowerLaw,
    TerminalLeaderLaw,
    TerminalLqrVariant,
)

__all__ = ["TerminalRepairedFollowerLaw", "TerminalRepairVariant", "TERMINAL_REPAIR"]


class TerminalRepairedFollowerLaw(TerminalFollowerLaw):
    """Algorithms 2-3 with the LQR terminal ingredients, (32') and the leader as data."""

    def build_problem(self, spec):
        cls = (TerminalRepairedGroupFollowerProblem if self.kind == "group"
               else TerminalRepairedFollowerProblem)
        return cls(**spec.kwargs(), design=self.design, **self._tail_kwargs())

    def data(self, z_k, ctx):
        return leader_as_data(self, super().data(z_k, ctx))  # u_ref with u_r(k+N) appended


@dataclasses.dataclass(frozen=True)
class TerminalRepairVariant(TerminalLqrVariant):
    """The ``terminal-repair`` variant (see the module docstring)."""

    def make_law(self, scenario, model, agent_id):
        if scenario.agent(agent_id).role == "leader":
            return TerminalLeaderLaw(scenario, model, agent_id)
        return TerminalRepairedFollowerLaw(scenario, model, agent_id)



_PROOF = "proofs/variant-terminal-repair.md"

TERMINAL_REPAIR = TerminalRepairVariant(
    name="terminal-repair",
    summary="terminal-lqr and follower-repair together: LQR terminal ingredients, (32') "
            "and the group leader as data",
    proof=_PROOF,
    # The paper's chain links that neither terminal-lqr nor follower-repair keeps.
    retires=("nu_root_identity", "formation_bound", "formation_bound_per_agent",
             "exchange_identity", "terminal_formation", "terminal_formation_per_agent",
             "candidate_bound", "formation_term_leader"),
    adds=(
        dataclasses.replace(TERMINAL_INVARIANCE, proof=(f"{_PROOF}#TR.T1",)),
        dataclasses.replace(FIXED_LEADER[0], proof=(f"{_PROOF}#TR.S3",)),
        dataclasses.replace(FIXED_LEADER[1], proof=(f"{_PROOF}#TR.S2",)),
    ),
    # Theorem TR: Theorem TL's hypotheses and Theorem FR's graph conditions.
    # (FR's clear_approach, coverage and exchange are TL's, with fewer claims marked)
    hypotheses=TERMINAL_LQR_HYPOTHESES + tuple(
        h for h in FOLLOWER_REPAIR_HYPOTHESES
        if h.name not in {t.name for t in TERMINAL_LQR_HYPOTHESES}),
)
