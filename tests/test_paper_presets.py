"""The paper's scenarios end to end: the findings the proofs/ walkthroughs cite.

Slow (a minute or more): deselected by default, run with ``pytest -m slow``.
They pin verdicts and the paper-comparable metrics, not exact counts, which
may move with the BLAS build.
"""

from __future__ import annotations

import functools
import warnings

import pytest

from gfc_verify import check_all, load_preset, simulate
from gfc_verify.metrics import metrics_for

pytestmark = pytest.mark.slow


@functools.cache
def _run(name: str):
    scenario = load_preset(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trace = simulate(scenario)
    verdicts = {(c.scope, c.claim): c for c in check_all(trace, scenario)}
    return verdicts, metrics_for(trace, scenario)


def test_leader_law_on_section_41_keeps_the_papers_distances_but_not_eta():
    verdicts, metrics = _run("paper-4.1-leader")
    assert verdicts["leaders", "eta_nonpositive"].verdict == "violated"
    assert verdicts["leaders", "lyapunov_decrease"].holds
    assert verdicts["leaders", "collision_safety"].verdict == "holds"
    assert metrics["d_ij_min"]["value"] == pytest.approx(2 * 2**0.5, rel=1e-6)
    assert metrics["d_obs_min"]["value"] == pytest.approx(3.5, abs=1e-4)


def test_member_level_law_on_section_41_fails_feasibility_and_safety():
    verdicts, metrics = _run("paper-4.1")
    assert verdicts["group 4", "recursive_feasibility"].verdict == "violated"
    assert verdicts["group 4", "eta_nonpositive"].verdict == "violated"
    assert verdicts["group 4", "nu_root_identity"].verdict == "holds"
    assert verdicts["group 4", "collision_safety"].verdict == "violated"
    assert metrics["t_formation"] is None and metrics["t_tracking"] is None


def test_group_level_law_on_section_42_is_decided_after_the_start_up_window():
    """(41) failed only at k = 1, inside the start-up window k < N_f (E15): outside the premise."""
    verdicts, metrics = _run("paper-4.2-group")
    N_f = load_preset("paper-4.2-group").controller.follower_horizon
    for group in (1, 2, 3):
        bound = verdicts[f"group {group}", "lyapunov_bound"]
        assert bound.verdict == "holds" and bound.where["k"] >= N_f
        assert bound.extra["startup"] == N_f - 1  # transitions k = 1, 2 (k = 0: the hold plan)
        for claim in ("terminal_formation", "candidate_bound"):
            assert verdicts[f"group {group}", claim].verdict == "holds", claim
        # (40) still fails just after the window, at k = N_f
        for claim in ("formation_bound", "formation_term_leader"):
            r = verdicts[f"group {group}", claim]
            assert r.verdict == "violated" and r.where["k"] >= N_f, claim
        conv = verdicts[f"group {group}", "convergence"]
        assert conv.verdict == "violated" and conv.extra["evaluated_from_k"] >= N_f
        assert not conv.extra["verdict_changes"]
    assert metrics["d_obs_min"]["value"] >= 2.5 - 1e-4
