"""Every numerical tolerance of gfc_verify, named and set in one place.

Verdicts are three-level (see :mod:`gfc_verify.claims.verdict`): a margin
``m`` of a claim counts as

* ``"holds"`` when ``m >= tol``,
* ``"within_precision"`` when ``-tol <= m < tol`` (the solver cannot tell),
* ``"violated"`` when ``m < -tol``,

where ``tol = atol + rtol * scale`` and ``scale`` is the magnitude of the
quantities compared (e.g. ``|J*(k)|`` for cost claims), raised to each row's
error bound where the solves it depends on report less accuracy
(:mod:`gfc_verify.claims.accuracy`): ``tol`` reads ``max(tol, e)``, the
tolerance being the bound's floor.  The solver
tolerances below are what Clarabel is asked for; the verdict tolerances are
looser by a documented factor because CVXPY's reformulation and the
interior-point stopping rule leave residuals of that order.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

__all__ = [
    "SOLVER_SETTINGS",
    "TIGHT_SOLVER_SETTINGS",
    "EXACT_SEARCH_TARGET",
    "SCP_MAX_ITERATIONS",
    "SCP_COST_RTOL",
    "DIVERGENCE_RATIO",
    "DIVERGENCE_FLOOR",
    "GEOMETRY_ATOL",
    "TANGENT_SWITCH_TOL",
    "COST_ATOL",
    "COST_RTOL",
    "IDENTITY_RTOL",
    "STALL_DISTANCE",
    "STALL_STEPS",
    "CONVERGENCE_TAIL",
    "CYCLE_RETURNS",
    "TREND_TOLERANCE",
    "PROGRESS_TOLERANCE",
    "REPLAY_MARGIN_RTOL",
    "REFERENCE_BOX_MARGIN",
    "UNIFORM_MOTION_RTOL",
    "BAND_PER_PAIR",
    "BAND_PER_UAV",
    "INTERSAMPLE_GAP",
    "TERMINAL_TAIL_STEPS",
    "TOLERANCES",
    "FLOAT_ROUNDING",
    "REFINE_MAX_ROWS",
    "CANDIDATE_DATA_LIPSCHITZ",
    "active_settings",
    "tight_solves",
]

#: Clarabel settings used for every solve (feasibility and gap tolerances).
SOLVER_SETTINGS: dict[str, float | int] = {
    "tol_gap_abs": 1e-8,
    "tol_gap_rel": 1e-8,
    "tol_feas": 1e-8,
    "max_iter": 200,
}

#: Clarabel settings of the refinement re-solve (``gfc_verify.certify.tight_resolve``):
#: gap and feasibility 1e-10, more iterations, and Clarabel's own accuracy
#: checks on the "reduced" fallback tightened the same way.
TIGHT_SOLVER_SETTINGS: dict[str, float | int] = {
    "tol_gap_abs": 1e-10,
    "tol_gap_rel": 1e-10,
    "tol_feas": 1e-10,
    "tol_ktratio": 1e-8,
    "max_iter": 1000,
}

#: Margin the exact-problem search (``gfc_verify.nonconvex_search``) asks of every row
#: (m or m/s), so that a point it returns is feasible with room rather than
#: up to SLSQP's own tolerance; acceptance then requires every margin >= 0.
EXACT_SEARCH_TARGET = 1e-7

#: Iterated convexification (``gfc_verify.scp``, ``controller.convexification =
#: "iterated"``): at most this many convex re-solves per agent-step, each with
#: the keep-out rows re-linearised at the previous plan (the first at the exact
#: search's point).  Every iterate is feasible for the paper's problem and the
#: costs do not increase (proofs/convexification.md), so the loop only improves
#: the plan; a few iterations take most of the decrease on the presets.
SCP_MAX_ITERATIONS = 5

#: ... and it stops earlier when an iteration lowers the cost by less than this
#: share of it (plus COST_ATOL): no decrease worth another solve.
SCP_COST_RTOL = 1e-6

#: "Diverged after a fallback" (``gfc_verify.report.fallback_outcomes``): the
#: tracking error rose above this multiple of its value at the first fallback
#: (floored at DIVERGENCE_FLOOR metres) and was still rising at the last step.
DIVERGENCE_RATIO = 10.0
DIVERGENCE_FLOOR = 1.0

#: Distances and constraint rows (metres, m/s): about 1e3 x solver feasibility.
GEOMETRY_ATOL = 1e-5

#: The tangent rule's inside/outside switch (``gfc_verify.problems.convexify``): an
#: assumed point inside a keep-out region by at most this much (m) counts as on its
#: boundary and keeps the normal through its nearest boundary point.  The assumed
#: point is a solved plan's, feasible only up to the solve's residual (Clarabel's
#: tol_feas 1e-8, scaled by the data); this floor is at least that residual, so a
#: plan sitting on an active row is never cut off by the tangent seen from z(k).
TANGENT_SWITCH_TOL = GEOMETRY_ATOL

#: Cost claims (J*, eta): absolute floor and relative part of the scale.
COST_ATOL = 1e-6
COST_RTOL = 1e-6

#: Algebraic identities that hold exactly in floating point up to rounding.
IDENTITY_RTOL = 1e-9

#: Error bounds (``ClaimResult.error_bound``, :mod:`gfc_verify.claims.accuracy`)
#: are derived per row from the solves a margin depends on; the tolerances
#: above are their floors.  Under them, as a floor of the floor, the float
#: rounding of the data: this multiple of machine epsilon times the
#: magnitude of the quantities compared (a margin computed in floating point
#: from O(100) terms).
FLOAT_ROUNDING = 1e3 * 2.220446049250313e-16

#: Refinement (:mod:`gfc_verify.claims.refine`): at most this many rows per
#: claim are re-solved at TIGHT_SOLVER_SETTINGS, the deciding row first, then
#: the within-precision rows closest to zero.  Each refined row costs one
#: tight solve per problem it depends on (eta: one; (26)/(41): 2 per agent).
REFINE_MAX_ROWS = 8

#: Certificate of a candidate row (:func:`gfc_verify.claims.refine.cert_candidate`):
#: the row's assumed Lipschitz constant (row units per unit of inf-norm) in the
#: plans of the agents its k-problem data is built from (its own assumed plan and
#: realised state, its neighbours' assumed plans).  A position row reads them
#: through unit normals (sqrt 3 in the inf-norm) and the normals' own rotation
#: (about 1 near contact): 10 is that with room, declared, not derived per row.
CANDIDATE_DATA_LIPSCHITZ = 10.0

#: Convergence claim (:mod:`gfc_verify.claims.convergence`): a UAV within this
#: distance of its slot (metres) is at its slot; a deadlock needs some UAV
#: further off than this.
STALL_DISTANCE = 1e-2

#: ... and no outcome is decided on fewer than this many sampling periods
#: (a shorter window after the last fallback is not checked); every window
#: the claim examines (settling, stillness, growth) has at least this many.
STALL_STEPS = 10

#: A persistent cycle (:mod:`gfc_verify.claims.convergence`, outcome ``cycling``):
#: over the window's second half, at least two slowest time constants long, the
#: tracking error climbs back from the lowest quarter of its range to the highest
#: this many times (with J_Sigma* not falling).  One return can be the overshoot
#: of a transient; two, each ending where the last began, are a cycle.
CYCLE_RETURNS = 2

#: Share of a window's samples, at its end, that the convergence tests examine
#: at least (:func:`gfc_verify.metrics.convergence`); the claim lengthens it
#: to the closed loop's slowest time constant when that is longer.
CONVERGENCE_TAIL = 0.1

#: Largest rise of the tail's least-squares line, as a share of the band,
#: that still counts as "non-increasing on average" (an error sitting at
#: round-off level, or weaving inside its band, has a slope of either sign).
TREND_TOLERANCE = 0.01

#: "No progress" for a deadlock: over a window longer than the slowest time
#: constant, the error vector of a stuck UAV moves less than this share of
#: its remaining distance (and J_Sigma* does not fall by more than the cost
#: tolerance).  A loop that works makes 1 - 1/e (63 %) of relative progress
#: per time constant, so 1 % leaves a factor of 60 between the two.
PROGRESS_TOLERANCE = 0.01

#: Replaying a pinned counterexample (:mod:`gfc_verify.testing.pinned`): its worst
#: margin must equal the recorded one to this relative tolerance (or within the
#: claim's own tolerance).  The same machine gives the same bits; other BLAS and
#: solver builds differ in the last digits, which the closed loop can amplify.
REPLAY_MARGIN_RTOL = 1e-3

#: A reference is admissible for a variant with terminal ingredients
#: (:mod:`gfc_verify.variants.hypotheses`) when its velocity and input stay
#: inside the boxes (22.c)-(22.d) by at least this share of each bound: the
#: terminal set is built in the slack ``v_max - max |v_r|``, which must be
#: positive, and a slack at rounding level gives a set of that size.
REFERENCE_BOX_MARGIN = 1e-3

#: An obstacle moves uniformly (:mod:`gfc_verify.variants.hypotheses`) when its
#: axis velocity on the run's time grid varies by at most this share of its
#: largest speed (or of 1 m/s, for a slow one): rounding in the expression's
#: exact derivative, not motion.
UNIFORM_MOTION_RTOL = 1e-9

#: Convergence bands (:mod:`gfc_verify.metrics`, :mod:`gfc_verify.claims.convergence`):
#: the formation error e_f (47) has settled within 1 m per UAV pair, the
#: tracking error e_t (48) within 1 m per UAV (Table 2: 1 m x 21 pairs = 21 m,
#: 1 m x 7 UAVs = 7 m).
BAND_PER_PAIR = 1.0
BAND_PER_UAV = 1.0

#: Inter-sample refinement target (m, :mod:`gfc_verify.intersample`): stop
#: bisecting an interval once its evaluated minimum is within this of the
#: certified lower bound.  A tenth of ``GEOMETRY_ATOL``, so a refined row is
#: judged by the tolerance, not the gap.
INTERSAMPLE_GAP = 1e-6

#: Steps of a terminal law's tail checked against X_f and the tightened boxes
#: (:mod:`gfc_verify.claims.terminal_invariance`).
TERMINAL_TAIL_STEPS = 20

#: The table reported in every JSON report: every constant above that decides
#: a verdict, a margin's tolerance or a certificate (``tests/test_tolerances.py``
#: checks that none is left out).
TOLERANCES: dict[str, float] = {
    "geometry_atol": GEOMETRY_ATOL,
    "tangent_switch_tol": TANGENT_SWITCH_TOL,
    "cost_atol": COST_ATOL,
    "cost_rtol": COST_RTOL,
    "identity_rtol": IDENTITY_RTOL,
    "solver_tol_feas": float(SOLVER_SETTINGS["tol_feas"]),
    "solver_tol_gap_rel": float(SOLVER_SETTINGS["tol_gap_rel"]),
    "tight_solver_tol_feas": float(TIGHT_SOLVER_SETTINGS["tol_feas"]),
    "tight_solver_tol_gap_rel": float(TIGHT_SOLVER_SETTINGS["tol_gap_rel"]),
    "exact_search_target": EXACT_SEARCH_TARGET,
    "scp_max_iterations": SCP_MAX_ITERATIONS,
    "scp_cost_rtol": SCP_COST_RTOL,
    "divergence_ratio": DIVERGENCE_RATIO,
    "divergence_floor": DIVERGENCE_FLOOR,
    "float_rounding": FLOAT_ROUNDING,
    "refine_max_rows": REFINE_MAX_ROWS,
    "candidate_data_lipschitz": CANDIDATE_DATA_LIPSCHITZ,
    "stall_distance": STALL_DISTANCE,
    "stall_steps": STALL_STEPS,
    "convergence_tail": CONVERGENCE_TAIL,
    "cycle_returns": CYCLE_RETURNS,
    "trend_tolerance": TREND_TOLERANCE,
    "progress_tolerance": PROGRESS_TOLERANCE,
    "replay_margin_rtol": REPLAY_MARGIN_RTOL,
    "reference_box_margin": REFERENCE_BOX_MARGIN,
    "uniform_motion_rtol": UNIFORM_MOTION_RTOL,
    "band_per_pair": BAND_PER_PAIR,
    "band_per_uav": BAND_PER_UAV,
    "intersample_gap": INTERSAMPLE_GAP,
    "terminal_tail_steps": TERMINAL_TAIL_STEPS,
}


_ACTIVE: list[dict[str, float | int]] = [SOLVER_SETTINGS]


def active_settings() -> dict[str, float | int]:
    """The Clarabel settings in force: SOLVER_SETTINGS, or the tight ones (:func:`tight_solves`)."""
    return _ACTIVE[-1]


@contextmanager
def tight_solves(on: bool = True) -> Iterator[None]:
    """Run every solve built inside this block at TIGHT_SOLVER_SETTINGS (a "fully tight" run).

    Problems compiled inside the block keep the tight settings (the
    compiled path parses them once, at compilation); ``gfc-verify run
    --tight`` simulates inside it.
    """
    _ACTIVE.append(TIGHT_SOLVER_SETTINGS if on else SOLVER_SETTINGS)
    try:
        yield
    finally:
        _ACTIVE.pop()
