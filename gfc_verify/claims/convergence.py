"""The conclusion of Theorems 1-3, "asymptotically stable", as far as a finite run can show it.

The other claims check the steps of the proofs; none checks the conclusion.
Two leaders placed exactly 2R apart with swapped slots never move: every
constraint holds and J* stays constant, so every step-wise claim passes,
yet the swarm never reaches its formation.  ``convergence`` catches that.

Per scope (the leaders, or the followers of group m) it examines

* the tracking error: (51) for the leaders; for followers, each follower's
  distance to the reference its law tracks: p_r + d_irm (member-level,
  (53)) or the leader's record p_m(k - N_f) + d_im (group-level, (42));
* the formation error: (52) over leader pairs, (55) over the group's
  follower pairs;
* J_Sigma*, the scope's summed optimal cost, on steps where every agent of
  the scope solved.

Bands are those of Table 2, 1 m per UAV (tracking) and 1 m per pair
(formation); J's band is the cost of holding every UAV 1 m off its slot at
rest over the horizon, ``alpha N + lambda_max(P)`` per UAV, plus ``4 beta
N |N_i|`` per follower (two UAVs 1 m off in opposite directions).

**The window.**  The proof uses nothing of k = 0 but that every problem
was solved there (the loop is not time-invariant: moving obstacles and a
moving reference make the problems depend on k), so after a fallback the
theorem applies afresh from the first step k0 at which every agent of
the scope, and every agent whose plan enters its problems, solves again
(the state and the exchanged plans at k0 play the role of k = 0).  For
group-level followers k0 is at least N_f: before it the toolkit supplies
their reference (the leader's initial state; erratum E15), not the paper's
law.  The test runs on [k0, K] (``extra["evaluated_from_k"]``); a window
shorter than ``STALL_STEPS`` periods is ``not_checked``.

**Admissible targets.**  "Asymptotically stable" is about the target (the
slot): while a target lies inside an obstacle's keep-out region (13), of the
radius the agent's own law applies (R + r_s; a group-level leader keeps its
group clear, R + max ||d_im|| + r_s: :func:`keep_out_radii`), no admissible
state has zero tracking error, and no law converges.  That is
outside the theorem, whatever it shows (the paper's premise, feasibility at
k = 0, does not exclude it; its objective (4) presumes the two aims
compatible), so k0 is also after the last sample with a covered target
(:func:`covered_samples`, on the recorded obstacle centres).  An obstacle
that covers a slot again and again (one orbiting through it) leaves only the
stretch since its last pass: the run shows the targets admissible from some
step on only when that stretch is longer than every clear stretch it saw end
in a new covering; otherwise ``not_checked``, with the reason
(``extra["target_covered"]``).  A uniformly moving obstacle that passes a
slot once (inside Note 2's premise) is judged from the sample after it has
passed.

**The time scale.**  A finite run is evidence only over a window longer
than the closed loop's slowest time constant (``extra["time_constant"]``):

* ``law_s``: the slowest mode of the scope's law without its inequality
  constraints, an exact linear loop: the first input of the unconstrained
  minimiser of (7)-(8) (or (28) with the formation term at rest: the common
  mode of a group, in which it vanishes) with the run's G, H, alpha, rho, P
  and horizon (:func:`law_time_constant`);
* ``travel_s``: the speed limit's time scale, the largest remaining
  distance to a slot over the fastest speed a UAV can hold towards it (a
  saturated loop makes progress at that speed, not per time constant): the
  extent along the direction of the box min(v_max, u_max) per axis
  (:func:`speed_box`: the velocity tracks the command, so (22.c) and (22.d)
  both bound a held speed; :func:`_speed_towards`);
* ``slowest_s`` = the larger of the two; ``observed_s``: the e-folding time
  of the tracking error over the window (reported, never a decider: a
  deadlock has none).

**The outcomes** (``extra["outcome"]``), decided in this order:

``deadlock``         over the last ``slowest_s`` of the window (and at least
                     ``STALL_STEPS`` periods) some UAV more than
                     ``STALL_DISTANCE`` from its slot whose error vector
                     (position minus target, so a deadlock flying along with
                     a moving reference is one too) moves less than
                     ``PROGRESS_TOLERANCE`` of its remaining distance, and
                     J_Sigma* does not fall (by more than the cost claims'
                     tolerance ``COST_ATOL + COST_RTOL |J|``; a J still
                     falling, however slowly, is evidence of progress):
                     **violated**, inside the band or not; the margin is
                     minus the stuck UAV's distance from its slot;
``settled``          the window spans ``slowest_s``, and over the tail every
                     error and J are in their bands, not rising: **holds**;
``forced``           the conditions of ``diverging`` or ``cycling`` below met
                     but for the obstacles' push: the growth (or the cycle's
                     range) is no more than moving obstacles in reach and
                     approaching can explain (:func:`_obstacle_push`: the
                     distance they close in on a UAV, plus the keep-out
                     diameter aside), an excursion the obstacles force, not
                     evidence against the loop: **within_precision**.  A
                     static obstacle pushes nothing;
``diverging``        the tracking error above its band, rising over the tail
                     (at least ``law_s`` long: persistent, not one sample),
                     J_Sigma* still rising at the end of the window (its last
                     value the tail's largest: a J that has turned down is a
                     loop recovering, as a constrained follower slower than
                     ``law_s`` does), and the error larger than at k0 by more
                     than the transient can explain:
                     its band, the distance the initial relative velocities
                     carry the UAVs before the velocity loop brakes them (sum
                     |v_rel| / tau_v), the distance a target moving faster
                     than a UAV can hold along its path gains (the reference
                     outruns the UAV; the speed of :func:`speed_box` along
                     the target's step), and the moving obstacles' push (``forced``):
                     **violated** (an obstacle over a slot is outside the
                     window, "Admissible targets").  The formation error alone never
                     decides divergence: it rises in transit whenever the UAVs
                     close in at different speeds, and it is at most (n - 1)
                     times the tracking error;
``cycling``          over the window's second half, at least two slowest time
                     constants long, the tracking error climbs back from the
                     lowest quarter of its range to the highest at least
                     ``CYCLE_RETURNS`` times, its high above ``STALL_DISTANCE``
                     per UAV, and J_Sigma*'s largest value over the half's
                     second part is not below its first part's (by more than
                     the cost tolerance plus what sampling a peak off its
                     phase can miss, measured on the data: :func:`_peak_fall`;
                     a period of no whole number of steps puts every period's
                     largest sample elsewhere), its range more than the moving
                     obstacles' push over the half: **violated**, the evidence a
                     deadlock gives (a deadlock is a cycle of period one): a
                     loop at work shrinks its error by a factor e per time
                     constant and its Lyapunov function with it, and this one
                     keeps returning to where it was.  Inside the band a cycle
                     is ``settled`` (decided first): Table 2's band is the
                     paper's own measure, and a weaving reference leaves
                     residual motion in it.  The margin is minus the cycle's
                     high;
``still_converging`` the tracking error not rising but above its band, or the
                     window shorter than ``slowest_s``: **within_precision**,
                     since only a longer run can tell;
``not_settled``      anything else (an error rising inside its band, short of
                     the transient's allowance or with J falling, J above its
                     band):
                     **within_precision**.

**Run length.**  The same test is run on the first K/2 and 3K/4 steps
(``extra["checkpoints"]``; the text report prints them).  When the verdicts
of the checkpoints long enough to test differ, ``extra["verdict_changes"]``
is true and the note says so; a
``holds`` at K after a ``violated`` checkpoint is reported as
``within_precision``: the run itself contradicts one of them.

What a finite run cannot show: that the errors stay in band after the run,
or converge to zero rather than to a small band.  ``holds`` means "settled
within the run", no more.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from gfc_verify.claims.accuracy import Laws
from gfc_verify.claims.cases import Case, small_group
from gfc_verify.claims.convergence_geometry import (
    clear_stretches,
    covered_samples,
    keep_out_radii,
    obstacle_push,
    target_states,
)
from gfc_verify.claims.premises import plan_sources, solved
from gfc_verify.claims.spec import CheckContext, ClaimSpec
from gfc_verify.claims.verdict import ClaimResult
from gfc_verify.convergence_evidence import convergence as tail_test
from gfc_verify.metrics.run import BAND_PER_PAIR, BAND_PER_UAV, formation_error
from gfc_verify.model import discretise
from gfc_verify.scenario.schema import Scenario
from gfc_verify.tolerances import (
    CONVERGENCE_TAIL,
    COST_ATOL,
    COST_RTOL,
    CYCLE_RETURNS,
    GEOMETRY_ATOL,
    PROGRESS_TOLERANCE,
    STALL_DISTANCE,
    STALL_STEPS,
)
from gfc_verify.trace import Trace

__all__ = [
    "PREMISE",
    "PAPER_SPECS",
    "Outcome",
    "OUTCOMES",
    "CHECKPOINTS",
    "Decision",
    "target_states",
    "error_vectors",
    "scope_errors",
    "cost_band",
    "unconstrained_gain",
    "law_time_constant",
    "speed_box",
    "keep_out_radii",
    "covered_samples",
    "still_from",
    "decide",
    "convergence",
]

Outcome = Literal["settled", "deadlock", "diverging", "cycling", "forced", "still_converging",
                  "not_settled"]

#: Outcome -> verdict.
OUTCOMES: dict[str, str] = {
    "settled": "holds",
    "deadlock": "violated",
    "diverging": "violated",
    "cycling": "violated",
    "forced": "within_precision",
    "still_converging": "within_precision",
    "not_settled": "within_precision",
}

#: The run lengths, as shares of K, at which the verdict is also reported.
CHECKPOINTS = (("K/2", 0.5), ("3K/4", 0.75), ("K", 1.0))


def error_vectors(trace: Trace, scenario: Scenario, ids) -> np.ndarray:
    """(K+1, n, 3): each UAV's position minus the target its law tracks (see module doc)."""
    ids = [int(i) for i in np.asarray(ids).tolist()]
    p = np.asarray(trace.z, dtype=float)[:, [trace.index(i) for i in ids], 0:3]
    targets = np.stack([target_states(trace, scenario, i)[:, 0:3] for i in ids], axis=1)
    return p - targets


def scope_errors(trace: Trace, scenario: Scenario, ids) -> dict[str, np.ndarray]:
    """Tracking and formation error series (K+1,) of the agents ``ids`` (see module doc)."""
    ids = [int(i) for i in np.asarray(ids).tolist()]
    ev = error_vectors(trace, scenario, ids)
    out = {"tracking": np.linalg.norm(ev, axis=-1).sum(axis=1)}
    if len(ids) > 1:
        cols = [trace.index(i) for i in ids]
        p = np.asarray(trace.z, dtype=float)[:, cols, 0:3]
        absolute = np.array([scenario.absolute_offset(i) for i in ids],
                            dtype=float).reshape(-1, 3)
        out["formation"] = formation_error(p, absolute)
    return out


def cost_band(scenario: Scenario, ids) -> float:
    """J_Sigma*'s band: the cost of every UAV 1 m off its slot, at rest (module doc)."""
    c = scenario.controller
    lam = float(np.linalg.eigvalsh(c.P_matrix).max())
    total = 0.0
    for i in np.asarray(ids).tolist():
        spec = scenario.agent(int(i))
        N = c.N if spec.role == "leader" else c.follower_horizon
        total += c.alpha * N * BAND_PER_UAV**2 + lam * BAND_PER_UAV**2
        if spec.role == "follower":
            n_form = len(scenario.topology.formation_neighbours(int(i)))
            total += c.beta * N * n_form * (2 * BAND_PER_UAV) ** 2
    return total


def unconstrained_gain(G: np.ndarray, H: np.ndarray, alpha: float, rho: float,
                       P: np.ndarray, N: int) -> np.ndarray:
    """(3, 6) gain K: the first input of the unconstrained minimiser of (7)-(8) is -K dz(k).

    With dz(l+1) = G dz(l) + H du(l) (the reference obeys (3) too), the cost
    sum_{l<N} alpha ||dz(l)||^2 + rho ||du(l)||^2 + ||dz(N)||_P^2 is the
    quadratic ||Phi dz0 + Gamma w||_Q^2 + rho ||w||^2 in the stacked inputs w;
    its minimiser is w = -(Gamma' Q Gamma + rho I)^-1 Gamma' Q Phi dz0.
    """
    n, m = H.shape
    powers = [np.linalg.matrix_power(G, l) for l in range(N + 1)]
    Gamma = np.zeros(((N + 1) * n, N * m))
    for l in range(1, N + 1):
        for j in range(l):
            Gamma[l * n:(l + 1) * n, j * m:(j + 1) * m] = powers[l - 1 - j] @ H
    Q = np.kron(np.eye(N + 1), alpha * np.eye(n))
    Q[N * n:, N * n:] = P
    Phi = np.vstack(powers)
    M = Gamma.T @ Q @ Gamma + rho * np.eye(N * m)
    return np.linalg.solve(M, Gamma.T @ Q @ Phi)[:m]


@functools.lru_cache(maxsize=64)
def _time_constant(tau_v: float, Ts: float, alpha: float, rho: float,
                   P: tuple[float, ...], N: int) -> float:
    G, H = discretise(tau_v, Ts)
    K = unconstrained_gain(G, H, alpha, rho, np.array(P).reshape(6, 6), N)
    radius = float(np.abs(np.linalg.eigvals(G - H @ K)).max())
    # a mode on or outside the unit circle never decays: no finite time constant
    return float(-Ts / np.log(radius)) if radius < 1.0 else float("inf")


def law_time_constant(scenario: Scenario, agent_id: int) -> float:
    """Seconds: the slowest time constant of ``agent_id``'s law without inequality constraints.

    The closed loop dz(k+1) = (G - H K) dz(k) of :func:`unconstrained_gain`
    with the agent's horizon (N, or N_f for a follower); ``-Ts / ln rho`` for
    the spectral radius rho of G - H K.  For a follower this is the common
    mode of its group, every neighbour displaced alike, in which the
    formation term of (28) vanishes.
    """
    c, m = scenario.controller, scenario.model
    N = c.N if scenario.agent(agent_id).role == "leader" else c.follower_horizon
    P = tuple(float(x) for x in np.asarray(c.P_matrix, dtype=float).ravel())
    return _time_constant(float(m.tau_v), float(m.Ts), float(c.alpha), float(c.rho), P, int(N))


def still_from(ev: np.ndarray, share: float = PROGRESS_TOLERANCE) -> np.ndarray:
    """(n,) for each UAV the first sample from which its error vector stays near its last value.

    "Near": within ``share`` of the UAV's remaining distance ||ev[-1]||.
    ``ev`` has shape (S, n, 3); a UAV that moves up to the end gets S - 1,
    one that never moves 0.
    """
    moved = np.linalg.norm(ev - ev[-1][None], axis=-1)  # (S, n)
    limit = share * np.linalg.norm(ev[-1], axis=-1)  # (n,)
    out = np.zeros(ev.shape[1], dtype=int)
    for a in range(ev.shape[1]):
        moving = np.flatnonzero(moved[:, a] > limit[a])
        out[a] = int(moving[-1] + 1) if moving.size else 0
    return np.minimum(out, ev.shape[0] - 1)


def _speed_towards(direction: np.ndarray, v_max: np.ndarray) -> np.ndarray:
    """Fastest speed the box |v_a| <= v_max_a allows along each ``direction`` (..., 3).

    The box's support along d: the largest s with s d / ||d|| in the box, i.e.
    s = ||d|| min over the axes with d_a != 0 of v_max_a / |d_a| (the first
    face the ray meets binds); 0 for d = 0.  Not the box's support function
    sum |d_a| v_max_a, the largest projection of a corner on d: a corner's
    velocity is not along d.
    """
    d = np.abs(np.asarray(direction, dtype=float))
    norm = np.linalg.norm(d, axis=-1)
    ratio = np.divide(np.asarray(v_max, dtype=float), d, out=np.full_like(d, np.inf),
                      where=d > 0)
    nearest = ratio.min(axis=-1)
    return norm * np.where(np.isfinite(nearest), nearest, 0.0)


def speed_box(scenario: Scenario) -> np.ndarray:
    """(3,) per axis the speed a UAV can sustain: min(v_max, u_max), (22.c)-(22.d).

    In (1)-(2) the velocity is a first-order lag of the command, dv/dt =
    tau_v (u - v), so a held speed equals the held command: |v_a| <= v_max_a
    by (22.c) and |v_a| = |u_a| <= u_max_a by (22.d).
    """
    m = scenario.model
    return np.minimum(np.asarray(m.v_max, dtype=float), np.asarray(m.u_max, dtype=float))


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, norm, out=np.zeros_like(v), where=norm > 0)


def _returns(e: np.ndarray) -> int:
    """How often ``e`` climbs from its lowest quarter of range to its highest after falling.

    Counted with hysteresis on the range [lo, hi] of ``e``: a return is a passage
    from below ``lo + (hi - lo)/4`` to above ``hi - (hi - lo)/4``.
    """
    lo, hi = float(np.min(e)), float(np.max(e))
    if not hi > lo:
        return 0
    low, high = lo + (hi - lo) / 4, hi - (hi - lo) / 4
    count, was_low = 0, False
    for x in np.asarray(e, dtype=float).tolist():
        if x < low:
            was_low = True
        elif x > high and was_low:
            count, was_low = count + 1, False
    return count


def _peak_fall(J: np.ndarray) -> tuple[float, float]:
    """How far J's largest sample over its second half lies below its first half's, and
    how far below the second half's peak sampling alone can put it (the jitter).

    A cycle whose period is no whole number of steps is sampled at a different
    phase in every period, so the largest sample of a half misses the cycle's
    peak J* by a different amount in each: an undamped cycle's two maxima
    differ though its peak does not.  Let J fall away from a peak as J* - g(|s|)
    (s in steps) with g convex, g(0) = 0 (a parabola, a corner |s|, or
    anything flatter than a corner).  The second half's largest sample is at
    least its sample nearest the peak, so it lies |s| <= 1/2 from it and at
    most g(1/2) <= g(1) / 2 below J*; its farther neighbour, 1 + |s| from the
    peak, lies g(1 + |s|) - g(|s|) >= g(1) below it.  So the first half's
    maximum (at most J*) exceeds the second's by no more than half the
    larger fall from the second half's largest local maximum (a sample not
    below either neighbour, neither end of ``J``) to its neighbours: the
    jitter, taken from the data however the cycle is sampled; 0 when the half
    has no peak.  A decaying cycle's peaks fall by more between the halves (J
    by e^2 per time constant of the error, at least).  Returns (nan, nan)
    when a half is empty; a fall < 0 is a rise.
    """
    J = np.asarray(J, dtype=float)
    half = J.size // 2
    if half < 1:
        return float("nan"), float("nan")
    inner = np.zeros(J.size, dtype=bool)
    inner[1:-1] = (J[1:-1] >= J[:-2]) & (J[1:-1] >= J[2:])
    peaks = half + np.flatnonzero(inner[half:])
    jitter = 0.0
    if peaks.size:
        m = int(peaks[np.argmax(J[peaks])])
        jitter = float(J[m] - min(J[m - 1], J[m + 1])) / 2
    return float(J[:half].max() - J[half:].max()), jitter


@dataclass(frozen=True, kw_only=True)
class Decision:
    """The convergence test on the run's first ``K`` steps (:func:`decide`).

    Attributes
    ----------
    K : int                 run length tested
    verdict : str           ``OUTCOMES[outcome]``, or ``"not_checked"``
    outcome : str or None   an :data:`Outcome`; None when not checked
    margin : float          band - tail maximum of the worst series; for a
                            deadlock minus the stuck UAV's distance from its slot
    where : dict            k, agent, series, outcome
    reason : str            why (one sentence)
    extra : dict            the series tests, time constants and allowances
    """

    K: int
    verdict: str
    outcome: str | None
    margin: float
    where: dict = field(default_factory=dict)
    reason: str = ""
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The checkpoint entry of ``extra["checkpoints"]``."""
        return {"K": self.K, "verdict": self.verdict, "outcome": self.outcome,
                "margin": self.margin if np.isfinite(self.margin) else None,
                "reason": self.reason}


def _window_start(trace: Trace, scenario: Scenario, ids, K: int,
                  laws: Laws) -> tuple[int, dict]:
    """k0 for the first K steps: after the last fallback and the last covered target,
    from N_f for group-level followers (module doc, "The window")."""
    involved = sorted({trace.index(j) for i in ids
                       for j in (int(i), *plan_sources(trace, scenario, int(i)))})
    fb = np.asarray(trace.fallback)[:K, involved]
    k0 = int(np.flatnonzero(fb.any(axis=1))[-1]) + 1 if fb.any() else 0
    info: dict = {}
    if fb.any():
        k_first, a_first = np.argwhere(fb)[0]
        info["first_fallback"] = {"k": int(k_first),
                                  "agent": int(trace.agent_ids[involved[a_first]])}
        info["last_fallback_k"] = k0 - 1
    covered = covered_samples(trace, scenario, ids, K, laws)
    if covered.any():
        last = int(np.flatnonzero(covered)[-1])
        stretches = clear_stretches(covered)
        info["target_covered"] = {"samples": int(covered.sum()), "first_k": int(
            np.flatnonzero(covered)[0]), "last_k": last,
            "longest_clear_between_coverings": max(stretches, default=0)}
        k0 = max(k0, last + 1)
    group_level = scenario.controller.strategy == "group" and any(
        scenario.agent(int(i)).role == "follower" for i in ids)
    if group_level:
        info["startup"] = int(scenario.controller.follower_horizon)
        k0 = max(k0, info["startup"])
    return k0, info


def decide(trace: Trace, scenario: Scenario, ids, K: int,
           tail: float = CONVERGENCE_TAIL, laws: Laws | None = None) -> Decision:
    """The convergence test of the module docstring on the first ``K`` steps of the run.

    Parameters
    ----------
    trace, scenario
        The run and the scenario it ran.
    ids : array_like of int
        The scope's agents (leaders, or one group's followers).
    K : int
        Run length tested: samples 0..K of the states, steps 0..K-1 of J*.
    tail : float
        Least share of the window the band and trend tests examine.
    laws : Laws, optional
        The trace's laws, for the keep-out radii they apply (built when not given).

    Returns
    -------
    Decision
        ``not_checked`` when fewer than ``STALL_STEPS`` steps remain after the
        last fallback (or the start-up window); the outcome otherwise.
    """
    ids = [int(i) for i in np.asarray(ids).tolist()]
    cols = [trace.index(i) for i in ids]
    n = len(ids)
    Ts = float(scenario.model.Ts)
    laws = Laws(trace, scenario) if laws is None else laws
    k0, info = _window_start(trace, scenario, ids, K, laws)
    cover = info.get("target_covered")
    by_cover = cover is not None and k0 == cover["last_k"] + 1
    if by_cover and K - k0 < STALL_STEPS:
        again = (f", covered again after up to {cover['longest_clear_between_coverings']} "
                 "clear samples" if cover["longest_clear_between_coverings"] else "")
        why = (f"a target is inside an obstacle's keep-out region (13) up to k = "
               f"{cover['last_k']} ({cover['samples']} samples from k = {cover['first_k']}"
               f"{again}), {max(K - k0, 0)} steps before the end")
        return Decision(K=K, verdict="not_checked", outcome=None, margin=float("nan"),
                        reason=f"{why}: the test needs {STALL_STEPS} steps with every target "
                        "admissible", extra={"evaluated_from_k": k0, **info})
    if by_cover and K - k0 + 1 <= cover["longest_clear_between_coverings"]:
        why = (f"a target was covered again after {cover['longest_clear_between_coverings']} "
               f"clear samples (last covered at k = {cover['last_k']}), and has been clear "
               f"for only {K - k0 + 1}")
        return Decision(K=K, verdict="not_checked", outcome=None, margin=float("nan"),
                        reason=f"{why}: the run does not show the targets admissible from "
                        "some step on", extra={"evaluated_from_k": k0, **info})
    if K - k0 < STALL_STEPS:
        if "first_fallback" in info:
            why = f"only {K - k0} steps after the last fallback (k = {k0 - 1})"
        elif "startup" in info:
            why = (f"only {max(K - k0, 0)} steps after the start-up window k < N_f = "
                   f"{info['startup']}")
        else:
            why = f"a run of {K} step{'s' if K != 1 else ''}"
        return Decision(K=K, verdict="not_checked", outcome=None, margin=float("nan"),
                        reason=f"{why}: the test needs {STALL_STEPS} fallback-free steps",
                        extra={"evaluated_from_k": k0, **info})

    t = np.asarray(trace.t, dtype=float)[k0:K + 1]
    S = t.size
    bands = {"tracking": BAND_PER_UAV * n, "formation": BAND_PER_PAIR * n * (n - 1) / 2}
    errors = {name: e[k0:K + 1] for name, e in scope_errors(trace, scenario, ids).items()}
    ev_all = error_vectors(trace, scenario, ids)
    ev = ev_all[k0:K + 1]
    v_max = speed_box(scenario)  # the sustainable speeds: both boxes bind

    # The time scale the window must exceed (module doc, "The time scale").
    tau_law = float(max(law_time_constant(scenario, i) for i in ids))
    remaining = np.linalg.norm(ev[-1], axis=-1)  # (n,)
    towards = _speed_towards(_unit(-ev[-1]), v_max)
    towards = np.where(towards > 0, towards, float(v_max.min()))
    tau_travel = float(np.max(remaining / towards))
    tau_slow = max(tau_law, tau_travel)
    e_t = errors["tracking"]
    live = e_t > STALL_DISTANCE * n  # above the floor where a log-fit means something
    tau_obs = float("inf")
    if live.sum() >= 2 and np.ptp(t[live]) > 0:
        slope = float(np.polyfit(t[live], np.log(e_t[live]), 1)[0])
        tau_obs = -1.0 / slope if slope < 0 else float("inf")
    n_law = int(np.ceil(tau_law / Ts)) if np.isfinite(tau_law) else S
    span_slow = (S - 1) * Ts >= tau_slow and S - 1 >= STALL_STEPS  # the window spans tau_slow
    m_slow = (max(STALL_STEPS, int(np.ceil(tau_slow / Ts))) + 1) if span_slow else S

    # Trend and band tests over a tail at least tau_law long.
    m_tail = min(S, max(int(np.ceil(tail * S)), STALL_STEPS, n_law + 1))
    tests = {name: tail_test(t, e, bands[name], tail=m_tail / S) for name, e in errors.items()}

    # J_Sigma* on the window's steps where the whole scope solved (J* defined).
    ok = solved(trace)[k0:K, cols].all(axis=1)
    J = np.asarray(trace.cost, dtype=float)[k0:K, cols].sum(axis=1)
    J_band = cost_band(scenario, ids)
    tail_J = J[-min(m_tail, J.size):][ok[-min(m_tail, J.size):]]
    J_in_band = bool(tail_J.size) and bool(np.all(tail_J <= J_band))
    # J still rising: its last value is the tail's largest (up to the cost tolerance).
    # A J that has turned down is a Lyapunov function at work again, whatever the error.
    J_rising = bool(tail_J.size) and bool(
        tail_J[-1] >= tail_J.max() - (COST_ATOL + COST_RTOL * abs(tail_J.max())))

    # Deadlock: a stuck UAV and no decrease of J over the last m_slow samples.
    still = still_from(ev[-m_slow:])
    stuck = (remaining > STALL_DISTANCE) & (still == 0)
    J_slow = J[-(m_slow - 1):][ok[-(m_slow - 1):]] if m_slow > 1 else J[:0]
    # "No decrease": J falls by no more than the cost claims' tolerance (a J still
    # falling, however slowly, is a Lyapunov function still at work).
    J_flat = J_slow.size >= 2 and bool(J_slow[0] - J_slow[-1] <= COST_ATOL
                                       + COST_RTOL * abs(J_slow[0]))
    stalled_from = (k0 + int(still_from(ev)[stuck].min())) if stuck.any() else None

    # Growth the transient explains (module doc, "diverging").
    v_rel = np.linalg.norm(ev[1] - ev[0], axis=-1) / Ts
    momentum = float(v_rel.sum() / scenario.model.tau_v)
    targets = np.stack([target_states(trace, scenario, i)[k0:K + 1, 0:3] for i in ids], axis=1)
    step = np.diff(targets, axis=0)  # (S-1, n, 3)
    gained = np.linalg.norm(step, axis=-1) - Ts * _speed_towards(_unit(step), v_max)
    outrun = float(np.maximum(gained, 0.0).sum())
    allowance = bands["tracking"] + momentum + outrun
    grown = bool(e_t[-1] > e_t[0] + allowance)
    # What moving obstacles can explain (the docstring, "forced"), over the window
    horizon = max(int(scenario.controller.N), int(scenario.controller.follower_horizon))
    look = (horizon + int(scenario.controller.vo_steps)) * Ts
    push, forcing = obstacle_push(trace, scenario, ids, np.arange(k0, K + 1), look, laws)
    grown_unforced = bool(e_t[-1] > e_t[0] + allowance + push)

    # A persistent cycle: over the window's second half (at least two slowest time
    # constants), the error falls to near its low and climbs back to near its high at
    # least twice, and J_Sigma* does not fall between the half's halves.
    m_cyc = S // 2 + 1
    e_c = e_t[-m_cyc:]
    lo, hi = float(e_c.min()), float(e_c.max())
    returns = _returns(e_c)
    J_c = J[-(m_cyc - 1):][ok[-(m_cyc - 1):]]
    J_fall, J_jitter = _peak_fall(J_c)
    J_no_decrease = bool(np.isfinite(J_fall)) and bool(
        J_fall <= J_jitter + COST_ATOL + COST_RTOL * abs(J_c.max(initial=0.0)))
    cycling = bool((m_cyc - 1) * Ts >= 2 * tau_slow and m_cyc - 1 >= 2 * STALL_STEPS
                   and hi > STALL_DISTANCE * n and returns >= CYCLE_RETURNS
                   and J_no_decrease)
    push_cycle, forcing_cycle = obstacle_push(trace, scenario, ids,
                                               np.arange(K + 1 - m_cyc, K + 1), look, laws)
    cycle_unforced = hi - lo > push_cycle

    above = [name for name, r in tests.items() if not r.in_band]
    rising = [name for name, r in tests.items() if not r.non_increasing]
    if span_slow and stuck.any() and J_flat:
        outcome: Outcome = "deadlock"
        reason = (f"{int(stuck.sum())} UAV(s) up to {remaining[stuck].max():.3g} m from the slot "
                  f"moved less than {PROGRESS_TOLERANCE:.0%} of that over the last "
                  f"{(m_slow - 1) * Ts:.3g} s (slowest time constant {tau_slow:.3g} s), "
                  "and J_Sigma* did not fall")
    elif span_slow and not above and not rising and J_in_band:
        outcome, reason = "settled", "every error and J in its band and not rising"
    elif "tracking" in above and "tracking" in rising and grown and J_rising \
            and grown_unforced:
        outcome = "diverging"
        reason = (f"the tracking error rose from {e_t[0]:.4g} m to {e_t[-1]:.4g} m, more than "
                  f"the {allowance + push:.4g} m the transient and the obstacles explain, "
                  "and is still rising, as is J_Sigma*")
    elif cycling and cycle_unforced:
        outcome = "cycling"
        reason = (f"over the last {(m_cyc - 1) * Ts:.3g} s (slowest time constant "
                  f"{tau_slow:.3g} s) the tracking error returned {returns} times from near "
                  f"{lo:.3g} m to near {hi:.3g} m, and J_Sigma* did not fall")
    elif "tracking" in above and "tracking" in rising and grown and J_rising or cycling:
        outcome = "forced"
        f, what, amount, explained = (
            (forcing, "grew", e_t[-1] - e_t[0], allowance + push) if not cycling else
            (forcing_cycle, "cycles", hi - lo, push_cycle))
        reason = (f"the tracking error {what} by {amount:.3g} m, no more than the "
                  f"{explained:.3g} m the transient and moving obstacles explain "
                  f"(obstacle {f['obstacle']} approached UAV {f['agent']} within "
                  f"{f['distance']:.3g} m at k = {f['k']}): an excursion the obstacles "
                  "force, not evidence against the loop")
    elif not span_slow and "tracking" not in rising:
        outcome = "still_converging"
        reason = (f"the window ({(S - 1) * Ts:.3g} s) is shorter than the slowest time "
                  f"constant ({tau_slow:.3g} s)")
    elif above and "tracking" not in rising:
        outcome, reason = "still_converging", "above its band, the tracking error not rising"
    else:
        outcome = "not_settled"
        reason = ("rising: " + ", ".join(rising) if rising else
                  "J above its band" if not J_in_band else
                  f"the window ({(S - 1) * Ts:.3g} s) is shorter than the slowest time "
                  f"constant ({tau_slow:.3g} s)")
    margins = {name: r.band - r.tail_max for name, r in tests.items()}
    worst = min(margins, key=lambda k: margins[k] if np.isfinite(margins[k]) else -np.inf)
    margin = -float(remaining[stuck].max()) if outcome == "deadlock" else float(margins[worst])
    if outcome == "cycling":
        margin = -hi
    verdict = OUTCOMES[outcome]
    if verdict == "holds" and margin < GEOMETRY_ATOL:
        verdict = "within_precision"
    k_where = stalled_from if outcome == "deadlock" else k0 + S - m_tail
    where = {"k": int(k_where), "agent": "all",
             "series": "tracking" if outcome == "deadlock" else worst, "outcome": outcome}
    extra = {
        "evaluated_from_k": k0, **info,
        "outcome": outcome,
        "series": {name: r.to_dict() for name, r in tests.items()},
        "J_band": J_band,
        "J_tail_max": float(tail_J.max()) if tail_J.size else None,
        "J_in_band": J_in_band,
        "J_rising": J_rising,
        "time_constant": {"law_s": tau_law, "travel_s": tau_travel, "slowest_s": tau_slow,
                          "observed_s": tau_obs, "window_s": (S - 1) * Ts},
        "stalled_from_k": stalled_from if outcome == "deadlock" else None,
        "largest_distance_from_slot": float(remaining.max()),
        "growth_allowance": allowance,
        "allowances": {"band": bands["tracking"], "momentum": momentum,
                       "reference_outruns": outrun, "obstacles_push": push},
        "cycle": {"returns": returns, "low": lo, "high": hi, "J_no_decrease": J_no_decrease,
                  "J_peak_fall": J_fall, "J_sampling_jitter": J_jitter,
                  "window_s": (m_cyc - 1) * Ts, "obstacles_push": push_cycle},
        "forcing": forcing,
    }
    return Decision(K=K, verdict=verdict, outcome=outcome, margin=margin, where=where,
                    reason=reason, extra=extra)


#: The premise of ``convergence``, in words.
PREMISE = (
    "evaluated from the first step after the last fallback of the scope or of an agent "
    "whose plan enters its problems (the proof needs only solved problems at its first "
    "step, not time invariance; before that the loop follows "
    "the toolkit's fallback rule, not the paper's law) and after the last sample at which "
    "a target lies inside the keep-out region its law applies to an obstacle (R + r_s; "
    "R + max ||d_im|| + r_s for a group-level leader) (then no admissible state "
    "tracks it: the objectives of (4) contradict each other), once the targets have stayed "
    "clear longer than any clear stretch the run saw end; a finite run shows settling, a "
    "deadlock, a cycle or growth, not the limit"
)


def _not_checked(scope: str, reason: str, extra: dict | None = None,
                 unmet: int = 0, note: str = "") -> ClaimResult:
    return ClaimResult(claim="convergence", scope=scope, holds=True, verdict="not_checked",
                       worst_margin=float("nan"), where={}, violations=0,
                       tolerance=GEOMETRY_ATOL, n_checked=0, extra=extra or {},
                       premise=PREMISE, n_premise_unmet=unmet, reason=reason, note=note)


def convergence(
    trace: Trace, scenario: Scenario, agent_ids=None, scope: str = "leaders",
    tail: float = CONVERGENCE_TAIL, laws: Laws | None = None,
) -> ClaimResult:
    """Did the scope settle within the run, deadlock, or diverge?  See the module docstring.

    ``laws``: the trace's laws (:class:`~gfc_verify.claims.accuracy.Laws`), for the
    keep-out radii they apply; built here when not given.
    """
    ids = trace.agents_of("leader") if agent_ids is None else np.asarray(agent_ids)
    if not len(ids):
        return _not_checked(scope, "no agents")
    K = trace.n_steps
    laws = Laws(trace, scenario) if laws is None else laws
    checks = [(label, decide(trace, scenario, ids, max(1, int(np.ceil(share * K))), tail, laws))
              for label, share in CHECKPOINTS]
    final = checks[-1][1]
    fell_back = "first_fallback" in final.extra
    covered = "target_covered" in final.extra
    points = {label: d.to_dict() for label, d in checks}
    # a checkpoint too short to test is no verdict: only decided ones can disagree
    changes = len({d.verdict for _, d in checks if d.verdict != "not_checked"}) > 1
    history = ("; the verdict changes with the run length ("
               + ", ".join(f"{label} = {d.K}: {d.verdict}"
                           + (f" ({d.outcome})" if d.outcome else "") for label, d in checks)
               + ")" if changes else "")
    if final.verdict == "not_checked":
        return _not_checked(scope, final.reason, {**final.extra, "checkpoints": points,
                                                  "verdict_changes": changes},
                            unmet=int(fell_back or covered), note=history.lstrip("; "))
    verdict = final.verdict
    if verdict == "holds" and any(d.verdict == "violated" for _, d in checks):
        verdict = "within_precision"  # the run contradicts one of its own checkpoints
    extra = {**final.extra, "checkpoints": points, "verdict_changes": changes}
    k0 = final.extra["evaluated_from_k"]
    after = ([f"the last fallback (k = {final.extra['last_fallback_k']})"] if fell_back else [])
    if covered:
        after.append(f"the last sample with a target inside an obstacle's keep-out region "
                     f"(k = {final.extra['target_covered']['last_k']})")
    if "startup" in final.extra:
        after.append("the start-up window k < N_f")
    window = f" from k = {k0} (after {' and '.join(after)})" if k0 else ""
    return ClaimResult(
        claim="convergence", scope=scope, holds=verdict != "violated", verdict=verdict,
        worst_margin=final.margin, where=final.where, violations=int(verdict == "violated"),
        tolerance=GEOMETRY_ATOL, n_checked=1, within_precision=int(verdict == "within_precision"),
        note=f"outcome {final.outcome}{window}: {final.reason}{history}; errors against 1 m "
        "per UAV / per pair; a finite run shows settling within the run, not the limit",
        extra=extra, premise=PREMISE, n_premise_unmet=int(fell_back or covered),
        error_bound=GEOMETRY_ATOL,  # errors of realised states: rounding only, the floor
    )


def _convergence(ctx: CheckContext, scope: str) -> ClaimResult:
    return convergence(ctx.trace, ctx.scenario, agent_ids=ctx.ids(scope), scope=scope,
                       laws=ctx.laws)


def _on_target(trace: Trace, scenario: Scenario) -> Trace:
    """The followers (agents 2 and 3) on their targets from the start, at zero cost."""
    z = trace.z.copy()
    for i in (2, 3):
        z[:, trace.index(i)] = target_states(trace, scenario, i)[: z.shape[0]]
    return dataclasses.replace(trace, z=z, cost=np.zeros_like(trace.cost))


#: ``convergence``, in the leaders' scope and every follower group's; violated by two
#: leaders 2R apart with swapped slots, where every step-wise claim holds and nobody moves.
PAPER_SPECS = (ClaimSpec(
    name="convergence", scopes=("leaders", "group"), unit="m", premise=PREMISE,
    check=_convergence, importance=4, order=200,
    uncertifiable="not certifiable: a finite-run outcome (errors against bands), not an "
                  "inequality to re-check",
    holds=small_group(_on_target), violated=Case(fixture="deadlock_leaders", scope="leaders")),)
