"""An example third-party controller variant: the paper's scheme plus the claim ``speed_bound``.

It registers itself through the ``gfc_verify.variants`` entry point of its
``pyproject.toml``; a scenario selects it with
``--set controller.variant=example-speed``.  Its laws and candidate are the
paper's (inherited from :class:`gfc_verify.variants.base.Variant`); it
retires ``convergence`` and adds ``speed_bound``: the realised speed of every
UAV stays within the velocity box, ``|v_i(k)| <= v_max`` on each axis.
"""

from dataclasses import dataclass

import numpy as np

from gfc_verify.claims.verdict import summarise
from gfc_verify.tolerances import GEOMETRY_ATOL
from gfc_verify.variants.base import Variant

__all__ = ["EXAMPLE"]


@dataclass(frozen=True)
class SpeedBoundVariant(Variant):
    def check_extra(self, trace, scenario, *, laws=None, refiner=None):
        v_max = np.asarray(scenario.model.v_max, dtype=float)
        margin = (v_max - np.abs(trace.z[..., 3:6])).min(axis=-1)  # (K+1, n)
        n = margin.shape[1]
        return (summarise(
            "speed_bound", "all agents", margin, GEOMETRY_ATOL,
            lambda r: {"k": int(r) // n, "agent": int(trace.agent_ids[int(r) % n])},
            note="margin = v_max - |v_i(k)|, smallest axis", premise_text="none",
        ),)


EXAMPLE = SpeedBoundVariant(
    name="example-speed", summary="example plug-in: the paper's scheme plus speed_bound",
    proof="(none: an example)", retires=("convergence",), adds=("speed_bound",),
)
