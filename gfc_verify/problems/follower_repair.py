"""Problems 4 and 5 with a non-shrinking compatibility envelope along the extension, eq. (32').

The paper's (32) bounds the velocity-hold extension of the terminal state,
``||M_t (z(N) - hat z(N))|| <= nu'_i(k, N, t)`` with ``M_t = G^t + p(t, G) H
[0 I]``, by a radius that *shrinks* with t (the root of (N + t/Ts)(a nu^2 +
b' nu) = gamma alpha ||dz(k|k)||^2).  Its far end pins the terminal velocity
to within about nu'(W)/(W Ts) of the assumed one, and the plans ratchet away
from the reference (``proofs/theorem3.md``, "The ratchet").  No step of the
proofs of Theorems 2-3 uses (32).

Here (32) keeps its form and its label, with the radius

    nu'_i(k, N, t) = ||M_t||_2 nu_i(k, N)                                   (32')

the image of the ball (31) under M_t: the envelope along the extension is
the one (31) already implies, not a smaller one.  (32') therefore never
binds a plan that meets (31); it is kept, rather than dropped, so that the
trace records the radius and ``state_compatibility`` checks it like the
paper's.  (30) and (31) and their roots are unchanged.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gfc_verify.problems.p4_follower_member import CompatibilityBounds, FollowerProblem
from gfc_verify.problems.p5_follower_group import GroupFollowerProblem

__all__ = [
    "extension_gains",
    "NonShrinkingEnvelopeMixin",
    "RepairedFollowerProblem",
    "RepairedGroupFollowerProblem",
]


def extension_gains(hold_maps: np.ndarray) -> np.ndarray:
    """``||M_t||_2`` for the stacked velocity-hold maps (6W, 6) of (32): shape (W,)."""
    W = hold_maps.shape[0] // 6
    return np.linalg.norm(hold_maps.reshape(W, 6, 6), ord=2, axis=(1, 2))


class NonShrinkingEnvelopeMixin:
    """Replaces nu' of (32) by ``||M_t||_2 nu(k, N)`` (eq. (32')) in a Problem 4/5 class."""

    def bounds(self, data) -> CompatibilityBounds:
        bnd = super().bounds(data)
        if not self.vo_steps:
            return bnd
        nu_ray = extension_gains(self._hold_maps()) * bnd.nu[1]
        return dataclasses.replace(bnd, nu_ray=nu_ray)


class RepairedFollowerProblem(NonShrinkingEnvelopeMixin, FollowerProblem):
    """Problem 4 with (32') (``proofs/variant-follower-repair.md``)."""


class RepairedGroupFollowerProblem(NonShrinkingEnvelopeMixin, GroupFollowerProblem):
    """Problem 5 with (32') (``proofs/variant-follower-repair.md``)."""
