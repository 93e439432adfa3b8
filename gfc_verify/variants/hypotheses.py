"""The hypotheses of a variant's theorem, as data checked on the scenario before any number.

A variant's proof (``proofs/variant-*.md``) proves its claims under
hypotheses on the scenario: which agents avoid which (the collision sets),
their horizons, the reference, the neighbour graph, the obstacles' motion,
the exchange of plans.  Each is a frozen dataclass here, in the manner of
:mod:`gfc_verify.claims.graph`: a name, the claims whose proof needs it, and
``check(scenario)`` returning a :class:`HypothesisCheck` (met or not, with
the offending items and the claim scopes they affect).  A variant lists its
own in :attr:`gfc_verify.variants.base.Variant.hypotheses`;
:func:`check_hypotheses` evaluates them, the report prints them before the
verdict table (text, JSON ``"hypotheses"``, HTML), and
:func:`annotate_claims` marks every claim result that needs an unmet one
(``extra["unmet_hypotheses"]`` and its note): its verdict is then measured
outside the theorem's statement, neither a counterexample to the theorem
nor a confirmation of it.

One hypothesis is not checkable on a scenario, and is stated rather than
checked: synchronous, lossless, zero-delay exchange of plans
(:class:`SynchronousExchange`), which :func:`gfc_verify.dmpc.simulate` meets
by construction (``kind = "by_construction"``); a deployment must provide it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from gfc_verify.tolerances import REFERENCE_BOX_MARGIN, UNIFORM_MOTION_RTOL

if TYPE_CHECKING:
    from gfc_verify.scenario.schema import Scenario

__all__ = [
    "APPROACH_SAMPLES",
    "HypothesisKind",
    "HypothesisCheck",
    "Hypothesis",
    "CommonReference",
    "CollisionSetCoverage",
    "ClearApproach",
    "ClearSlots",
    "CollisionSetsSymmetric",
    "MatchingHorizons",
    "GraphHypothesis",
    "UniformObstacleMotion",
    "ReferenceAdmissible",
    "SynchronousExchange",
    "check_hypotheses",
    "annotate_claims",
]

#: Points per agent and sample on the straight way from its slot back to its start
#: (:class:`ClearSlots`): spacing |e_0| / 50.
APPROACH_SAMPLES = 51

#: ``"checked"``: evaluated on the scenario; ``"by_construction"``: an assumption
#: the simulator meets by construction (stated, always met in a run).
HypothesisKind = Literal["checked", "by_construction"]


@dataclass(frozen=True, kw_only=True)
class HypothesisCheck:
    """One hypothesis evaluated on one scenario.

    Attributes
    ----------
    name : str            the hypothesis' name
    text : str            what it asserts
    kind : HypothesisKind checked on the scenario, or met by construction
    met : bool            whether the scenario meets it
    offending : tuple     what breaks it, one short string each (empty when met)
    needed_by : tuple     the claims whose proof step needs it
    scopes : tuple        the claim scopes (``"leaders"``, ``"group m"``) the
                          offending items affect (every scope when met)
    """

    name: str
    text: str
    kind: HypothesisKind
    met: bool
    offending: tuple[str, ...]
    needed_by: tuple[str, ...]
    scopes: tuple[str, ...]

    def to_dict(self) -> dict:
        return {"name": self.name, "text": self.text, "kind": self.kind, "met": self.met,
                "offending": list(self.offending), "needed_by": list(self.needed_by),
                "scopes": list(self.scopes)}


@dataclass(frozen=True, kw_only=True)
class Hypothesis:
    """A hypothesis of a theorem: a name, what it asserts, the claims that need it.

    Subclasses implement :meth:`_offending`; the default one is met everywhere.
    """

    name: str
    text: str
    needed_by: tuple[str, ...]

    kind: HypothesisKind = "checked"

    def check(self, scenario: Scenario) -> HypothesisCheck:
        """Evaluate on ``scenario``: met iff nothing offends."""
        bad = list(self._offending(scenario))
        return HypothesisCheck(
            name=self.name, text=self.text, kind=self.kind, met=not bad,
            offending=tuple(item for item, _ in bad), needed_by=self.needed_by,
            scopes=tuple(sorted({scope for _, scope in bad})))

    def _offending(self, scenario: Scenario) -> Iterable[tuple[str, str]]:
        """(item, scope) pairs that break the hypothesis."""
        return ()


def _scope(scenario: Scenario, agent_id: int) -> str:
    """The claim scope an agent's rows belong to (:func:`gfc_verify.claims.check_all`)."""
    a = scenario.agent(agent_id)
    return "leaders" if a.role == "leader" else f"group {a.group}"


def _horizon(scenario: Scenario, agent_id: int) -> int:
    c = scenario.controller
    return c.N if scenario.agent(agent_id).role == "leader" else c.follower_horizon


@dataclass(frozen=True, kw_only=True)
class CollisionSetsSymmetric(Hypothesis):
    """j in the collision set of i implies i in the collision set of j (both rows exist)."""

    def _offending(self, scenario):
        from gfc_verify.laws.common import collision_set

        sets = {a.id: set(collision_set(scenario, a.id)) for a in scenario.agents}
        for i, js in sets.items():
            for j in sorted(js):
                if i not in sets[j]:
                    yield f"{i}->{j} (not {j}->{i})", _scope(scenario, i)


@dataclass(frozen=True, kw_only=True)
class CollisionSetCoverage(Hypothesis):
    """Every pair whose realised separation ``collision_safety`` checks is in a collision set.

    ``collision_safety`` checks leaders against leaders and the followers of
    group m against every agent (:mod:`gfc_verify.claims.theorem2`); a pair
    in neither agent's collision set (e.g. a follower and its own leader
    under ``collision_set = "paper"``, errata E14) has no row keeping 2R.
    """

    def _offending(self, scenario):
        from gfc_verify.laws.common import collision_set

        sets = {a.id: set(collision_set(scenario, a.id)) for a in scenario.agents}
        ids = [a.id for a in scenario.agents]
        for i in ids:
            leader_i = scenario.agent(i).role == "leader"
            for j in ids:
                if j == i or (leader_i and (scenario.agent(j).role != "leader" or j < i)):
                    continue  # leaders' scope: leader pairs once; followers' scope: every j
                if j not in sets[i] and i not in sets[j]:
                    yield f"{i}<->{j}", _scope(scenario, i)


@dataclass(frozen=True, kw_only=True)
class ClearApproach(Hypothesis):
    """No collision-set pair must pass through each other on the straight way to its slots.

    For every pair (i, j), j in the collision set of i, both on the common
    reference (leaders and member-level followers: their relative slot is
    ``d_ij = d_i - d_j``, constant), the segment from the initial relative
    position ``r_0 = p_i(0) - p_j(0)`` to ``d_ij`` keeps ``2R`` from the
    origin.  From rest and with the same scalar dynamics on every axis, the
    terminal law's own relative motion is ``d_ij + phi(t) (r_0 - d_ij)``
    (phi from 1 to 0): this segment.  A head-on swap (each agent's slot beyond
    the other) breaks it; so do slots closer than 2R (the segment's end).
    It restricts the scope of claims whose proof step is unsupported for a
    pair that must pass (``terminal-lqr``'s TL.F7): a scope restriction
    checked at load, not a step that makes those claims hold.
    """

    def _offending(self, scenario):
        from gfc_verify.laws.common import collision_set

        group_level = scenario.controller.strategy == "group"

        def common(agent_id: int) -> bool:
            return not (group_level and scenario.agent(agent_id).role == "follower")

        two_R = 2.0 * float(scenario.controller.R)
        for a in scenario.agents:
            if not common(a.id):
                continue
            for j in collision_set(scenario, a.id):
                if j < a.id and a.id in collision_set(scenario, j) or not common(j):
                    continue  # a symmetric pair once; a group-level follower has no fixed slot
                d = (np.asarray(scenario.absolute_offset(a.id), dtype=float)
                     - np.asarray(scenario.absolute_offset(j), dtype=float))
                r0 = (np.asarray(a.z0[0:3], dtype=float)
                      - np.asarray(scenario.agent(j).z0[0:3], dtype=float))
                step = r0 - d
                # closest point to the origin of d + s (r0 - d), s in [0, 1]
                s = 0.0 if not step.any() else float(np.clip(-(d @ step) / (step @ step), 0, 1))
                gap = float(np.linalg.norm(d + s * step))
                if gap < two_R:
                    where = "at the slots" if s == 0.0 else f"at {1 - s:.2f} of the way"
                    yield (f"{a.id}<->{j}: straight approach {gap:.3g} m apart {where} "
                           f"(< 2R = {two_R:g} m)", _scope(scenario, a.id))


@dataclass(frozen=True, kw_only=True)
class ClearSlots(Hypothesis):
    """Every agent's way onto its slot keeps ``R + r_s`` from every obstacle.

    The slot of an agent on the common reference is ``p_r(t) + d_i``; the
    terminal law drives the agent onto it, from rest along ``slot(t) + phi(t)
    e_0`` (``e_0 = p_i(0) - slot(0)``, phi from 1 to 0, the same scalar
    dynamics on every axis).  The check covers that whole tube: at every
    sampling instant k = 0 .. K + N + 1, the points ``slot(k) + s e_0`` for
    :data:`APPROACH_SAMPLES` values of s in [0, 1] against the obstacles at k,
    distances as ``obstacle_safety`` measures them
    (:func:`gfc_verify.metrics.run.obstacle_distances`).  A way through an
    obstacle's exclusion zone makes the terminal tail meet it, the regress of
    ``terminal-lqr``'s (14.c+) (TL.F5).  A group-level follower's slot follows
    its leader's realised motion, not known at load: not checked
    (``common_reference`` reports it).  A scope restriction checked at load,
    not a step that makes the claims it marks hold.
    """

    def _offending(self, scenario):
        from gfc_verify.laws.common import build_model
        from gfc_verify.metrics.run import obstacle_distances
        from gfc_verify.reference import reference_trajectory

        obs = scenario.obstacles
        c = scenario.controller
        agents = [a for a in scenario.agents
                  if not (c.strategy == "group" and a.role == "follower")]
        if not obs or not agents:
            return
        steps = scenario.simulation.steps + max(c.N, c.follower_horizon) + 2
        z_r, _ = reference_trajectory(scenario.reference, build_model(scenario), steps)
        t = scenario.model.Ts * np.arange(len(z_r))
        s = np.linspace(0.0, 1.0, APPROACH_SAMPLES)
        centres = np.stack([o.centre(t) for o in obs], axis=1)  # (T, n_obs, 2)
        h_min, h_max = np.array([o.h_min for o in obs]), np.array([o.h_max for o in obs])
        need = c.R + np.array([o.radius for o in obs])
        for a in agents:
            slot = z_r[:, 0:3] + np.asarray(scenario.absolute_offset(a.id), dtype=float)
            e0 = np.asarray(a.z0[0:3], dtype=float) - slot[0]
            way = slot[:, None, :] + s[None, :, None] * e0  # (T, S, 3)
            gap = obstacle_distances(way, centres, h_min, h_max) - need  # (T, S, n_obs)
            for m, o in enumerate(obs):
                k, i = np.unravel_index(int(np.argmin(gap[:, :, m])), gap.shape[:2])
                if gap[k, i, m] < 0:
                    where = "its slot" if s[i] == 0 else f"{s[i]:.2f} of the way back to z0"
                    yield (f"agent {a.id}: {where} {gap[k, i, m] + need[m]:.3g} m from "
                           f"obstacle {o.name} at k = {k} (< R + r_s = {need[m]:g} m)",
                           _scope(scenario, a.id))


@dataclass(frozen=True, kw_only=True)
class MatchingHorizons(Hypothesis):
    """The agents of a collision set share one horizon (their plans cover the same steps)."""

    def _offending(self, scenario):
        from gfc_verify.laws.common import collision_set

        for a in scenario.agents:
            for j in collision_set(scenario, a.id):
                if j > a.id or a.id not in collision_set(scenario, j):
                    hi, hj = _horizon(scenario, a.id), _horizon(scenario, j)
                    if hi != hj:
                        yield f"{a.id}<->{j} (horizons {hi}, {hj})", _scope(scenario, a.id)


@dataclass(frozen=True, kw_only=True)
class GraphHypothesis(Hypothesis):
    """One condition of :data:`gfc_verify.claims.graph.CONDITIONS`, group by group."""

    condition: str = "within_group"
    #: Whether the group's own leader counts as inside the group (a variant
    #: that treats it as fixed data, its formation term zero, allows it).
    own_leader_allowed: bool = False

    def _offending(self, scenario):
        from gfc_verify.claims.graph import graph_conditions

        for g in graph_conditions(scenario):
            if g.name != self.condition:
                continue
            leader = scenario.leader_of(g.group)
            for i, j in g.offending:
                if not (self.own_leader_allowed and j == leader):
                    yield f"group {g.group}: {i}->{j}", f"group {g.group}"


@dataclass(frozen=True, kw_only=True)
class UniformObstacleMotion(Hypothesis):
    """Every obstacle static or at constant velocity over the run and one horizon beyond."""

    def _offending(self, scenario):
        from gfc_verify.scenario.load import time_grid

        t = time_grid(scenario.model, scenario.controller, scenario.simulation.steps)
        for o in scenario.obstacles:
            v = o.velocity(t)
            spread = float(np.abs(v - v[0]).max()) if len(t) else 0.0
            if spread > UNIFORM_MOTION_RTOL * max(1.0, float(np.abs(v).max())):
                yield (f"obstacle {o.name}: velocity varies by {spread:.3g} m/s",
                       "every scope")


@dataclass(frozen=True, kw_only=True)
class ReferenceAdmissible(Hypothesis):
    """The reference's velocity and input strictly inside the boxes (22.c)-(22.d).

    Over the run and one horizon beyond, ``max_t |v_r,a(t)| <= (1 - m) v_max,a``
    and ``max_t |u_r,a(t)| <= (1 - m) u_max,a`` per axis a, ``m`` =
    :data:`~gfc_verify.tolerances.REFERENCE_BOX_MARGIN`: the terminal set lives
    in the slack the reference leaves, and the reference is the terminal law's
    operating point, so a reference outside the boxes is not trackable inside them.
    """

    def _offending(self, scenario):
        from gfc_verify.laws.common import build_model
        from gfc_verify.reference import reference_trajectory

        c = scenario.controller
        N = max(c.N, c.follower_horizon)
        model = build_model(scenario)
        z_r, u_r = reference_trajectory(scenario.reference, model,
                                        scenario.simulation.steps + N + 2)
        limit = 1.0 - REFERENCE_BOX_MARGIN
        for what, values, bound in (("v_r", z_r[:, 3:6], scenario.model.v_max),
                                    ("u_r", u_r, scenario.model.u_max)):
            for a, axis in enumerate("xyz"):
                k = int(np.argmax(np.abs(values[:, a])))
                peak = float(abs(values[k, a]))
                if not peak <= limit * float(bound[a]):
                    yield (f"|{what},{axis}| = {peak:.6g} at k = {k} > "
                           f"(1 - {REFERENCE_BOX_MARGIN:g}) x {float(bound[a]):g}", "every scope")


@dataclass(frozen=True, kw_only=True)
class CommonReference(Hypothesis):
    """Every agent tracks the common reference plus its offset (no group-level follower).

    A group-level follower (``strategy = "group"``) tracks its leader's
    realised motion, known only one step at a time, so rows that extrapolate
    a tail beyond k+N (``terminal-lqr``'s (14.a+)) are not built for it.
    """

    def _offending(self, scenario):
        if scenario.controller.strategy != "group":
            return
        for a in scenario.agents:
            if a.role == "follower":
                yield f"agent {a.id} (group-level follower)", f"group {a.group}"


@dataclass(frozen=True, kw_only=True)
class SynchronousExchange(Hypothesis):
    """Synchronous, lossless, zero-delay exchange of plans: stated, met by construction."""

    kind: HypothesisKind = "by_construction"


def check_hypotheses(scenario: Scenario) -> tuple[HypothesisCheck, ...]:
    """Every hypothesis of the scenario's controller variant, evaluated, in declaration order."""
    from gfc_verify.variants import get_variant

    return tuple(h.check(scenario) for h in get_variant(scenario.controller.variant).hypotheses)


def _affects(check: HypothesisCheck, claim: str, scope: str) -> bool:
    if check.met or claim not in check.needed_by:
        return False
    return "every scope" in check.scopes or scope in check.scopes


def annotate_claims(results: Sequence, checks: Sequence[HypothesisCheck]) -> tuple:
    """The claim results, each one whose proof needs an unmet hypothesis marked so.

    A marked result keeps its verdict and margins (what was measured) and
    gains ``extra["unmet_hypotheses"]`` (the names) and a note saying the
    verdict is measured outside the theorem's statement; a result whose
    hypotheses are all met gains ``extra["unmet_hypotheses"] = []``; one
    that needs none is returned as it is.
    """
    out = []
    for r in results:
        needed = [c for c in checks if r.claim in c.needed_by]
        if not needed:
            out.append(r)
            continue
        unmet = [c for c in needed if _affects(c, r.claim, r.scope)]
        extra = {**r.extra, "unmet_hypotheses": [c.name for c in unmet]}
        note = r.note
        if unmet:
            items = "; ".join(f"{c.name} ({', '.join(c.offending[:3])}"
                              + (f", +{len(c.offending) - 3}" if len(c.offending) > 3 else "")
                              + ")" for c in unmet)
            note = (note + " " if note else "") + (
                f"HYPOTHESIS UNMET: {items}; the verdict is measured outside the "
                "theorem's statement, not a test of it.")
        out.append(dataclasses.replace(r, extra=extra, note=note))
    return tuple(out)
