"""The common reference z_r(k), u_r(k) of eq. (8), and eq. (59).

A fixed point is held for all k.  An input schedule is driven through the
model (3) from z_r(0), as Section 4.2 does with eq. (59); this makes the
reference satisfy the dynamics, which the error model (19) assumes.
"""

from __future__ import annotations

import numpy as np

from gfc_verify.model import LinearModel
from gfc_verify.scenario.schema import ReferenceSpec

__all__ = ["reference_trajectory"]


def reference_trajectory(
    spec: ReferenceSpec, model: LinearModel, n_steps: int
) -> tuple[np.ndarray, np.ndarray]:
    """Return ``z_r`` of shape ``(n_steps + 1, 6)`` and ``u_r`` of shape ``(n_steps + 1, 3)``.

    ``u_r[k]`` is the input applied from ``k Ts`` to ``(k+1) Ts``; the last row
    is given so that ``u_r(k+N)`` exists for the terminal law (17) at every k.
    """
    t = model.Ts * np.arange(n_steps + 1)
    u_r = np.array([spec.input_at(tk) for tk in t])
    z_r = np.empty((n_steps + 1, 6))
    z_r[0] = spec.z
    if spec.kind == "fixed":
        z_r[:] = spec.z
    else:
        for k in range(n_steps):
            z_r[k + 1] = model.step(z_r[k], u_r[k])
    return z_r, u_r
