"""Speed box: every UAV's sampled velocity within the box (a newcomer's claim, scratch)."""

from __future__ import annotations

import dataclasses

import numpy as np

from gfc_verify.claims.cases import small_group
from gfc_verify.claims.spec import CheckContext, ClaimSpec
from gfc_verify.claims.verdict import ClaimResult, summarise

__all__ = ["PAPER_SPECS"]


def _speed_box(ctx: CheckContext, scope: str) -> ClaimResult:
    idx = [ctx.trace.index(int(i)) for i in ctx.ids(scope)]
    v = np.abs(ctx.trace.z[:, idx, 3:6]).max(axis=-1)
    return summarise("speed_box", scope, 15.0 - v, 1e-9, premise_text="none: every sample")


def _too_fast(trace, scenario):
    z = trace.z.copy()
    z[2, :, 3] = 100.0
    return dataclasses.replace(trace, z=z)


PAPER_SPECS = (ClaimSpec(
    name="speed_box", scopes=("leaders", "group"), unit="m/s", premise="none: every sample",
    check=_speed_box, uncertifiable="not certifiable: a scratch claim",
    holds=small_group(scope="leaders"), violated=small_group(_too_fast, "leaders")),)
