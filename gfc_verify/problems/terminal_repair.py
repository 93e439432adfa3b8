"""Problems 4 and 5 with both repairs: the LQR terminal ingredients and the envelope (32').

The follower problems of variant ``terminal-repair``
(``proofs/variant-terminal-repair.md``): (Xf) and (14.c+) with the LQR
terminal weight, no VO rows (15)
(:class:`~gfc_verify.problems.terminal_lqr.TerminalSetMixin`), and (32) with
the envelope (31) implies
(:class:`~gfc_verify.problems.follower_repair.NonShrinkingEnvelopeMixin`).
The group leader's formation row is set by the law, not here.
"""

from __future__ import annotations

from gfc_verify.problems.follower_repair import NonShrinkingEnvelopeMixin
from gfc_verify.problems.p4_follower_member import FollowerProblem
from gfc_verify.problems.p5_follower_group import GroupFollowerProblem
from gfc_verify.problems.terminal_lqr import TerminalSetMixin

__all__ = ["TerminalRepairedFollowerProblem", "TerminalRepairedGroupFollowerProblem"]


class TerminalRepairedFollowerProblem(TerminalSetMixin, NonShrinkingEnvelopeMixin,
                                      FollowerProblem):
    """Problem 4 with (Xf), (14.c+), (32') and the LQR terminal weight, without (15)."""


class TerminalRepairedGroupFollowerProblem(TerminalSetMixin, NonShrinkingEnvelopeMixin,
                                           GroupFollowerProblem):
    """Problem 5 with (Xf), (32') and the LQR terminal weight, without (15)."""
