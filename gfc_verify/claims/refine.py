"""Refinement and certification of verdicts.

**Refinement** (:func:`refine_rows`, :class:`Refiner`).  A row whose margin
lies within its error bound (``within_precision``) and the row that decides
a claim's verdict are re-solved at
:data:`~gfc_verify.tolerances.TIGHT_SOLVER_SETTINGS`
(the settings of :func:`gfc_verify.certify.tight_resolve`, through the
compiled path, which reports the solve's s'z + |z'r| bound) where the quantity depends on a
solve (J*, eta, (26)/(41)), and re-classified with the tight solve's value
and bound.  At most :data:`~gfc_verify.tolerances.REFINE_MAX_ROWS` rows per
claim, the deciding row first.  Claims report ``extra["refined"]`` and
``extra["changed_class"]``.

**Certification** (each claim spec's certifier, :mod:`gfc_verify.claims.spec`).
When a claim is violated, its
deciding row is re-checked so that no rounding and no solver tolerance can
explain the violation: exactly in rational arithmetic where the quantity is
a polynomial (or square-root expression) in recorded data (constraint rows
of a candidate, (11)/(12) distances, realised distances, (30)-(32), (40)'s
two sides), and by the rigorous brackets of :mod:`gfc_verify.certify` for
eta and (26)/(41).  The result's ``certified`` is True/False (None where
no certificate applies) and ``certified_by`` says what certified it or why
it could not be.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

import gfc_verify.certify as certify
import gfc_verify.paper_rows as paper_rows
import gfc_verify.rational_checks as rational_checks
from gfc_verify.claims.accuracy import Laws, plan_residuals, rounding
from gfc_verify.claims.verdict import classify, deciding_bound, effective_bound
from gfc_verify.dmpc import step_candidate
from gfc_verify.intersample import certify_obstacle_violation, certify_pair_violation
from gfc_verify.problems.compile_cache import compiled
from gfc_verify.problems.solver import SOLVED
from gfc_verify.scenario.schema import Scenario
from gfc_verify.tolerances import (
    CANDIDATE_DATA_LIPSCHITZ,
    REFINE_MAX_ROWS,
    TIGHT_SOLVER_SETTINGS,
)
from gfc_verify.trace import Trace

__all__ = ["TightRow", "Refiner", "refine_rows", "refine_deciding", "scope_ids",
           "cert_eta", "cert_lyapunov", "cert_candidate", "cert_position", "cert_collision",
           "cert_obstacle", "cert_intersample_collision", "cert_intersample_obstacle",
           "cert_state", "cert_formation"]


@dataclass(frozen=True)
class TightRow:
    """One agent-step re-solved at tight tolerances: J*, eta at the tight plan, and their bounds.

    ``u``, ``z`` are the tight plan and ``residual`` its primal residual
    (for constraint rows re-evaluated on it).
    """

    cost: float
    cost_bound: float
    eta: float
    eta_bound: float
    u: np.ndarray = dataclasses.field(default=None, repr=False)
    z: np.ndarray = dataclasses.field(default=None, repr=False)
    residual: float = math.nan


class Refiner:
    """Tight re-solves and rigorous brackets of single agent-steps, cached, for one trace.

    Parameters
    ----------
    trace, scenario
    laws : Laws, optional
        Shared with :func:`gfc_verify.claims.accuracy.eta_bounds`.
    limit : int
        Rows refined per claim (:data:`~gfc_verify.tolerances.REFINE_MAX_ROWS`).
    """

    def __init__(self, trace: Trace, scenario: Scenario, laws: Laws | None = None,
                 limit: int = REFINE_MAX_ROWS) -> None:
        self.trace, self.scenario = trace, scenario
        self.laws = laws or Laws(trace, scenario)
        self.limit = int(limit)
        self._tight: dict[tuple[int, int], TightRow | None] = {}
        self._solves: dict[tuple[int, int], tuple] = {}
        self._brackets: dict[tuple[int, int], tuple] = {}
        self._eta_brackets: dict[tuple[int, int], tuple] = {}
        self._forms: dict[int, object] = {}

    def _problem(self, k: int, i: int):
        """Agent i's full problem at k as it was solved for the plan applied.

        A step the iterated convexification recovered was solved with its
        keep-out rows linearised at the recorded point
        (:meth:`~gfc_verify.trace.Trace.linearisation`): ``set_data`` alone
        would rebuild the problem whose solve failed.
        """
        problem = self.laws.law(i).problem
        data, z_lin = self.trace.problem_data(k, i), self.trace.linearisation(k, i)
        if z_lin is None:
            problem.set_data(data)
        else:
            problem.relinearise(data, z_lin)
        return problem

    def _tight_solve(self, k: int, i: int) -> tuple:
        """The one tight solve of (k, i), shared by :meth:`tight` and :meth:`bracket`.

        At :data:`~gfc_verify.tolerances.TIGHT_SOLVER_SETTINGS` on the
        structure's compiled conic data, with its duals
        (:func:`gfc_verify.certify.solve_with_duals`).  Returns the
        :class:`~gfc_verify.certify.DualSolve`, the solve's s'z + |z'r| bound,
        its primal residual and the cost J at its point.
        """
        key = (int(k), int(i))
        if key not in self._solves:
            problem = self._problem(k, i)
            s = certify.solve_with_duals(problem, TIGHT_SOLVER_SETTINGS)
            comp = compiled(problem.problem)
            cost = float(problem.cost.value) if s.u is not None else math.nan
            self._solves[key] = (s, comp.last_cost_error, comp.last_residual, cost)
        return self._solves[key]

    def tight(self, k: int, i: int) -> TightRow | None:
        """Agent i's problem at k re-solved tightly; None if that solve fails."""
        key = (int(k), int(i))
        if key not in self._tight:
            s, gap, residual, value = self._tight_solve(k, i)
            row = None
            if s.status in SOLVED and s.u is not None and math.isfinite(gap):
                # the tight solve's s'z + |z'r| (problems.kkt): its gap alone is no bound
                eta = float(self.laws.eta_of_u(k, i)(s.u))
                row = TightRow(value, gap + float(rounding(value)), eta,
                               self.laws.eta_error(k, i, s.u, gap), s.u, s.z, residual)
            self._tight[key] = row
        return self._tight[key]

    def tight_state(self, k: int, i: int, model, W: int):
        """(30)-(32) margins of the tight plan of (k, i) (each (1, rows)) and its residual."""
        from gfc_verify.problems.p4_follower_member import state_margins

        t = self.tight(k, i)
        if t is None or t.z is None:
            return None
        a = self.trace.index(int(i))
        N = int(self.trace.horizon[a])
        dev = (t.z[: N + 1] - self.trace.z_assumed[k, a, : N + 1])[None]
        m = state_margins(model.G, model.H, W, dev, self.trace.compat["nu"][k : k + 1, a],
                          self.trace.compat["nu_ray"][k : k + 1, a])
        return m, float(t.residual)

    def cost_bracket(self, k: int, i: int) -> certify.Interval:
        """A rigorous interval of J_i*(k), without the eta interval (:meth:`bracket`).

        The certificates of (26)/(41)'s decrease read J* alone: the ball
        arithmetic of eta's interval is spent only where a certificate reads it.
        """
        return self._cost_bracket(k, i)[0]

    def _cost_bracket(self, k: int, i: int) -> tuple:
        """(J interval, :class:`~gfc_verify.certify.Bracket`) of (k, i), bracketed once."""
        key = (int(k), int(i))
        if key not in self._brackets:
            # the bracket of the tight solve: rigorous whatever produced its point
            solve = self._tight_solve(k, i)[0]
            br = certify.bracket(self._problem(k, i), TIGHT_SOLVER_SETTINGS, solve=solve)
            self._brackets[key] = (br.interval, br)
        return self._brackets[key]

    def bracket(self, k: int, i: int) -> tuple[certify.Interval, certify.Interval]:
        """Rigorous intervals of J_i*(k) and of eta_i(k) at the exact optimum."""
        key = (int(k), int(i))
        if key not in self._eta_brackets:
            interval, br = self._cost_bracket(k, i)
            if br.u_upper is None or not math.isfinite(br.width):
                eta = certify.Interval(-math.inf, math.inf)
            else:
                # eta(u*) over the ellipsoid d'Md <= upper - lower around the certified
                # point, in ball arithmetic (certify.eta_interval)
                law = self.laws.law(i)
                f = certify.eta_function_arb(law, self.trace.problem_data(k, i),
                                             self.laws.u_r_N(k, i))
                eta = certify.eta_interval(f, self._form(int(i)), br)
            self._eta_brackets[key] = (interval, eta)
        return self._eta_brackets[key]

    def _form(self, i: int):
        """J's quadratic form in u of agent i's law, as arb balls (certify.input_form_arb)."""
        if i not in self._forms:
            law = self.laws.law(i)
            p = law.problem
            w_stage = p.alpha + getattr(p, "beta", 0.0) * getattr(p, "n_form", 0)
            self._forms[i] = certify.input_form_arb(law.model.G, law.model.H, p.N, w_stage,
                                                    p.P, p.rho)
        return self._forms[i]


def refine_rows(
    margins: np.ndarray, tol, bound, premise, resolve, limit: int = REFINE_MAX_ROWS,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Re-solve the deciding row and the within-precision rows, and re-classify them.

    Parameters
    ----------
    margins, tol, bound, premise : arrays broadcastable to ``margins``
        As passed to :func:`~gfc_verify.claims.verdict.summarise`.
    resolve : callable
        ``flat row -> (margin, bound)`` from tight re-solves, or None if a
        re-solve failed (the row keeps its default values).
    limit : int
        At most this many rows, the deciding one first, then the
        within-precision rows whose bound the solve sets (above the
        tolerance floor), largest |margin| / bound first, then the rest;
        a row with ``|margin| + 2 bound < tol`` cannot change class and is
        skipped.

    Returns
    -------
    margins, bound : ndarray
        Copies with the refined rows replaced.
    info : dict
        ``refined`` (rows re-solved), ``changed_class`` (rows whose class
        changed), ``refine_failed`` (re-solves that failed), ``rows`` (what changed).
    """
    m = np.array(margins, dtype=float)
    shape = m.shape
    flat = m.reshape(-1)
    b_in = np.array(np.broadcast_to(np.asarray(bound, dtype=float), shape), dtype=float)
    b_flat = b_in.reshape(-1)
    tol_flat = np.broadcast_to(np.asarray(tol, dtype=float), shape).reshape(-1)
    eff = effective_bound(tol, bound, shape)
    ok = (np.ones(flat.size, bool) if premise is None
          else np.broadcast_to(np.asarray(premise, bool), shape).reshape(-1))
    ok = ok & np.isfinite(tol_flat)
    info = {"refined": 0, "changed_class": 0, "refine_failed": 0, "rows": []}
    if not ok.any() or limit <= 0:
        return m, b_in, info
    m_eff = np.where(np.isnan(flat), -np.inf, flat)
    rows = np.flatnonzero(ok)
    deciding = int(rows[np.argmin(m_eff[rows])])
    within = rows[np.abs(m_eff[rows]) < eff[rows]]
    # A row whose margin plus twice its derived bound stays inside the tolerance
    # floor cannot leave within_precision (the exact value is within the bound of
    # both solves): not worth a re-solve.
    derived = np.nan_to_num(b_flat[within], nan=0.0)
    within = within[np.abs(m_eff[within]) + 2 * derived >= tol_flat[within]]
    # rows whose bound comes from the solve (above the floor) first, those a tight
    # solve can decide; among them the closest to being decided (largest |m| / bound)
    floor_only = eff[within] <= tol_flat[within]
    within = within[np.lexsort((-np.abs(m_eff[within]) / eff[within], floor_only))]
    order = [deciding] + [int(r) for r in within if int(r) != deciding]
    for r in order[:limit]:
        new = resolve(r)
        if new is None:
            info["refine_failed"] += 1
            continue
        m_new, e_new = new
        before = classify(m_eff[r], eff[r])
        e_eff = max(tol_flat[r], e_new) if math.isfinite(e_new) else tol_flat[r]
        after = classify(m_new, e_eff)
        info["refined"] += 1
        if before != after:
            info["changed_class"] += 1
        info["rows"].append({"row": r, "margin": float(flat[r]), "bound": float(eff[r]),
                             "tight_margin": float(m_new), "tight_bound": float(e_eff),
                             "before": before, "after": after})
        flat[r], b_flat[r] = m_new, e_new
    return m, b_in, info


def refine_deciding(
    margins: np.ndarray, tol, bound, premise, resolve, limit: int = REFINE_MAX_ROWS,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Re-solve the deciding row, and again while a violated deciding row is not yet re-solved.

    For constraint claims: a row's margin is a function of one plan, and a
    violation as large as a few residuals is the solver's, not the law's.
    The deciding (smallest-margin) row is re-evaluated on a tight re-solve
    (``resolve(row) -> (margin, bound)`` or None); if another row then
    decides and is violated at its bound, it is re-solved too, up to
    ``limit`` rows.  Arguments and
    results as :func:`refine_rows`; ``info["unrefined_deciding"]`` is True
    when the limit left the deciding row as solved by default.
    """
    m = np.array(margins, dtype=float).reshape(-1)
    b = np.array(np.broadcast_to(np.asarray(bound, dtype=float), m.shape), dtype=float)
    tol_flat = np.broadcast_to(np.asarray(tol, dtype=float), m.shape).reshape(-1)
    ok = (np.ones(m.size, bool) if premise is None
          else np.broadcast_to(np.asarray(premise, bool), m.shape).reshape(-1))
    ok = ok & np.isfinite(tol_flat)
    info = {"refined": 0, "changed_class": 0, "refine_failed": 0, "rows": [],
            "unrefined_deciding": False}
    done: set[int] = set()
    while ok.any():
        m_eff = np.where(np.isnan(m) | ~ok, np.inf, m)
        r = int(np.argmin(m_eff))
        eff = max(tol_flat[r], b[r]) if math.isfinite(b[r]) else tol_flat[r]
        if r in done or (done and classify(m[r], eff) != "violated"):
            break
        if len(done) >= limit:
            info["unrefined_deciding"] = True
            break
        done.add(r)
        new = resolve(r)
        if new is None:
            info["refine_failed"] += 1
            continue
        m_new, e_new = new
        e_eff = max(tol_flat[r], e_new) if math.isfinite(e_new) else tol_flat[r]
        before, after = classify(m[r], eff), classify(m_new, e_eff)
        info["refined"] += 1
        info["changed_class"] += int(before != after)
        info["rows"].append({"row": r, "margin": float(m[r]), "bound": float(eff),
                             "tight_margin": float(m_new), "tight_bound": float(e_eff),
                             "before": before, "after": after})
        m[r], b[r] = m_new, e_new
    shape = np.shape(margins)
    return m.reshape(shape), b.reshape(shape), info


def scope_ids(trace: Trace, scope: str) -> np.ndarray:
    """Agent ids a scope's cost claims sum over: the leaders, or group m's followers."""
    if scope == "leaders":
        return trace.agents_of("leader")
    g = int(scope.split()[-1])
    return np.array([i for i in trace.agents_of(group=g)
                     if trace.law[trace.index(int(i))] != "leader"], dtype=int)


# ------------------------------------------------------------ certification
def _sum(intervals) -> certify.Interval:
    total = certify.Interval(0.0, 0.0)
    for iv in intervals:
        total = total + iv
    return total


def _fmt(iv: certify.Interval) -> str:
    return f"[{iv.lo:.6g}, {iv.hi:.6g}]"


def _no_bracket(ref, steps) -> str:
    """Why no bracket: a zero-radius cone (e.g. (30) with nu = 0) or no exactly feasible point."""
    for k, i in steps:
        if ref.cost_bracket(k, i).hi < math.inf:
            continue
        cones = certify.row_model(ref._problem(k, i)).cones
        # below the smallest tightening bracket() tries (1e-7), a cone cannot be met
        # with room, and a rounded point rarely meets it exactly
        thin = {c.label: c.r for c in cones if c.r < 1e-7}
        if thin:
            r = min(thin.values())
            return (f"no bracket at k={k}, agent={i}: {', '.join(sorted(thin))} "
                    f"{'has' if len(thin) == 1 else 'have'} radius {r:.2g} (nu ~ 0: "
                    "dz(k|k) = 0 up to rounding), so no point is certified feasible")
        return f"no bracket at k={k}, agent={i}: no exactly feasible point found"
    return "no bracket: an eta interval is unbounded"


def cert_eta(res, ctx):
    ref = ctx.refiner
    k, i = res.where["k"], res.where["agent"]
    _, eta = ref.bracket(k, i)
    if not math.isfinite(eta.width):
        return False, _no_bracket(ref, [(k, i)])
    return eta.lo > 0, f"Jansson bracket on J* and the eta interval: eta in {_fmt(eta)}"


def cert_lyapunov(res, ctx):
    trace, ref = ctx.trace, ctx.refiner
    k = res.where["k"]
    ids = scope_ids(trace, res.scope).tolist()
    now = [ref.cost_bracket(k, i) for i in ids]
    nxt = [ref.cost_bracket(k + 1, i) for i in ids]
    if res.claim == "lyapunov_bound":
        margin = certify.lyapunov_interval(nxt, now, [ref.bracket(k, i)[1] for i in ids])
        what = "sum eta - (J(k+1) - J(k))"
    else:
        margin = _sum(now) - _sum(nxt)
        what = "J(k) - J(k+1)"
    if not math.isfinite(margin.width):
        return False, _no_bracket(ref, [(kk, i) for kk in (k, k + 1) for i in ids])
    return margin.hi < 0, f"Jansson brackets on every J* (and eta): {what} in {_fmt(margin)}"


def _at_floor(res) -> bool:
    """The deciding row was judged against the tolerance floor, not a bound the solve set."""
    return not (math.isfinite(res.error_bound) and res.error_bound > res.tolerance)


def _data_sources(law, i: int) -> list[int]:
    """The agents whose plans at k - 1 agent ``i``'s k-problem data is built from."""
    ids = [int(i), *(int(j) for j in getattr(law, "neighbours", ()) or ())]
    ids += [int(j) for j in getattr(law, "formation", ()) or ()]
    leader = getattr(law, "leader", None)
    if leader is not None:
        ids.append(int(leader))
    return list(dict.fromkeys(ids))


def _loose_source(res, ctx, k: int, i: int, b: float) -> str | None:
    """Why the k-data's loose plans could explain the violation, or None if they cannot.

    The k-problem data (own realised state and assumed plan, the neighbours'
    assumed plans) are built from the recorded plans at k - 1, each off its
    constraints by its recorded residual r_j: the row moves by at most
    :data:`~gfc_verify.tolerances.CANDIDATE_DATA_LIPSCHITZ` x r_j through them,
    so a violation beyond the bound by no more than that is not certified.
    """
    if k < 1:
        return None
    law = ctx.refiner.laws.law(i)
    trace = ctx.trace
    sources = [j for j in _data_sources(law, i) if j in trace.agent_ids]
    r = np.nan_to_num(plan_residuals(trace, sources)[k - 1], nan=0.0)
    excess = -float(res.worst_margin) - b
    j = int(np.argmax(r)) if r.size else None
    if j is None or CANDIDATE_DATA_LIPSCHITZ * r[j] < excess:
        return None
    who = "its own" if sources[j] == int(i) else f"agent {sources[j]}'s"
    return (f"not certified: the k = {k} data carry {who} plan at k = {k - 1} (recorded "
            f"residual {r[j]:.2g}, x {CANDIDATE_DATA_LIPSCHITZ:g} Lipschitz = "
            f"{CANDIDATE_DATA_LIPSCHITZ * r[j]:.2g}), which could explain the violation "
            f"beyond its bound ({excess:.2g})")


def cert_candidate(res, ctx):
    """The deciding candidate row's violation, exact, beyond its bound.

    A violation decided at the tolerance floor is refined first: the candidate
    is rebuilt from the tight re-solve of the plan at k - 1, so that a plan
    solved loosely (off its own constraints by less than the floor, as its
    recorded residual says, but its candidate by more) certifies nothing.

    The k-problem the candidate is checked in reads data built from loose
    plans too (own realised state and assumed plan, the neighbours' assumed
    plans, the leader's for a follower): the certificate is refused, naming
    the agent, when :data:`~gfc_verify.tolerances.CANDIDATE_DATA_LIPSCHITZ`
    times that agent's recorded residual at k - 1 reaches the violation
    beyond the bound (:func:`_loose_source`).  Refusing is the cheap sound
    choice: re-solving every neighbour tightly would also need the law's
    data rebuilt from the tight plans.
    """
    trace, ref = ctx.trace, ctx.refiner
    k, i, label = res.where["k"], res.where["agent"], res.where["label"]
    loose = _loose_source(res, ctx, int(k), int(i), deciding_bound(res))
    if loose is not None:
        return None, loose
    plan, source = trace.plan(k - 1, i), "shifted candidate"
    if _at_floor(res):
        tight = ref.tight(k - 1, i)
        if tight is None:
            return None, ("decided at the tolerance floor, and the tight re-solve of the plan "
                          f"at k = {k - 1} failed: nothing to refine the candidate on")
        plan, source = (tight.u, tight.z), "candidate of the tight re-solve at k - 1"
    u, z = step_candidate(ctx.variant, ref.laws.law(i), *plan,
                          trace.problem_data(k - 1, i), ref.laws.u_r_N(k - 1, i))
    problem, data = ref._problem(k, i), trace.problem_data(k, i)
    _, paper, _ = paper_rows.paper_margins(problem, data, u, z)
    if label not in paper:
        return None, f"no rows of {label} in the k+1 problem"
    r = int(np.argmin(paper[label]))  # the deciding row of the family
    b = deciding_bound(res)
    ok, how = paper_rows.exact_beyond(problem, data, u, z, label, r, b)
    if ok is None:
        return None, how
    return ok, (f"{how} (paper's row {r} of {label} on the {source}: margin "
                f"{paper[label][r]:.4g} {paper_rows.row_unit(label)}, bound {b:.2g})")


def cert_position(res, ctx):
    trace, scenario = ctx.trace, ctx.scenario
    w, R = res.where, scenario.controller.R
    k, l = w["k"], w["l"]
    b = deciding_bound(res)
    if w["label"] == "(12)":
        a, c = trace.index(w["agent"]), trace.index(w["other"])
        s = rational_checks.pair_distance_signs(trace.z_plan[k, a, l, 0:3],
                                                trace.z_plan[k, c, l, 0:3], R, b)
        return bool(s[0] < 0), f"exact: ||p*_i - p*_j|| < 2R - {b:.2g} (squares, rationals)"
    i = w["agent"]
    a = trace.index(i)
    data = trace.problem_data(k, i)
    s = rational_checks.compatibility_signs(trace.z_plan[k, a, l : l + 1, 0:3],
                                            data.z_hat[l : l + 1, 0:3],
                                            data.z_hat_nb[:, l : l + 1, 0:3], R, b)
    return bool(s[0] < 0), (f"exact sign of mu_i - ||p* - hat p|| + {b:.2g} (square roots "
                            "squared away, mu from the assumed positions)")


def cert_collision(res, ctx):
    trace, scenario = ctx.trace, ctx.scenario
    w = res.where
    a, c = trace.index(w["agent"]), trace.index(w["other"])
    b = deciding_bound(res)
    s = rational_checks.pair_distance_signs(trace.z[w["k"], a, 0:3], trace.z[w["k"], c, 0:3],
                                            scenario.controller.R, b)
    return bool(s[0] < 0), f"exact: realised ||p_i - p_j||^2 < (2R - {b:.2g})^2 in rationals"


def cert_obstacle(res, ctx):
    trace, scenario = ctx.trace, ctx.scenario
    w = res.where
    names = [o.name for o in scenario.obstacles]
    o = names.index(w["obstacle"])
    obs = scenario.obstacles[o]
    p = [Fraction(float(v)) for v in trace.z[w["k"], trace.index(w["agent"]), 0:3]]
    c = [Fraction(float(v)) for v in trace.obstacle_centres[w["k"], o]]
    lo, hi = Fraction(float(obs.h_min)), Fraction(float(obs.h_max))
    dz = max(lo - p[2], Fraction(0), p[2] - hi)
    d2 = (p[0] - c[0]) ** 2 + (p[1] - c[1]) ** 2 + dz**2
    b = deciding_bound(res)
    level = Fraction(float(scenario.controller.R)) + Fraction(float(obs.radius)) \
        - Fraction(b)
    return (level > 0 and d2 < level * level,
            f"exact: squared distance to the axis segment < (R + r_s - {b:.2g})^2")


def cert_intersample_collision(res, ctx):
    trace, scenario = ctx.trace, ctx.scenario
    w = res.where
    a, b, k = trace.index(w["agent"]), trace.index(w["other"]), w["k"]
    return certify_pair_violation(trace.z[k, a], trace.u[k, a], trace.z[k, b], trace.u[k, b],
                                  scenario.model.tau_v, w["s"], 2 * scenario.controller.R)


def cert_intersample_obstacle(res, ctx):
    trace, scenario = ctx.trace, ctx.scenario
    w = res.where
    obs = next(o for o in scenario.obstacles if o.name == w["obstacle"])
    a, k = trace.index(w["agent"]), w["k"]
    return certify_obstacle_violation(trace.z[k, a], trace.u[k, a], scenario.model.tau_v,
                                      float(trace.t[k]), w["s"], obs,
                                      scenario.controller.R + obs.radius)


def cert_state(res, ctx):
    """The deciding row's plan as re-solved tightly, checked exactly (never the default plan).

    state_compatibility re-solves its deciding row before it decides
    (:func:`refine_deciding`), so the violation to certify is the tight
    plan's; a deciding row the refinement limit left unrefined is not
    certified.
    """
    ref = ctx.refiner
    w = res.where
    k, i = w["k"], w["agent"]
    t = ref._tight.get((int(k), int(i)))
    if t is None or t.z is None:
        return False, (f"not certified: the deciding row (k={k}, agent={i}) was not re-solved "
                       "tightly, so its violation may be the default solve's residual")
    beyond = deciding_bound(res)
    if not res.worst_margin < -beyond:
        return False, (f"not certified: the tight margin {res.worst_margin:.3g} lies within the "
                       f"deciding row's bound {beyond:.3g}")
    rc = rational_checks.row_check(ref._problem(k, i), t.u, t.z)
    sign = rc.sign.get(w["label"])
    if sign is None or w["row"] >= sign.size:
        reason = paper_rows.REFUSED.get(w["label"], "")
        return None, f"no exact row model for {w['label']}: {reason}"
    # nu is the recorded float root (paper_rows.REFUSED says why no exact root is taken): the
    # margin beyond the bound, not the root's last bits, carries the certificate
    return bool(sign[w["row"]] < 0), (f"exact rational cone check of {w['label']} (squares) "
                                      "on the tight re-solve's plan, margin beyond its bound")


def _formation_sides(trace, scenario, k, i):
    a = trace.index(int(i))
    N = int(trace.horizon[a])
    form = scenario.topology.formation_neighbours(int(i))
    d = trace.data[f"d_form@{i}"][0]
    z_j = np.stack([trace.z_plan[k, trace.index(j), 1:N] for j in form])
    z_hat = trace.data[f"z_hat_form@{i}"][k, :, 1:N]
    d_z = np.concatenate([d, np.zeros((len(form), 3))], axis=1)
    return rational_checks.formation_sides(scenario.controller.beta, trace.z_plan[k, a, 1:N], z_j,
                                           z_hat, d_z, trace.compat["S"][k, a])


def cert_formation(res, ctx):
    trace, scenario = ctx.trace, ctx.scenario
    k = res.where["k"]
    # The recorded plans are the solver's, not the exact optimum's: beyond 0 only
    # is not enough, the exact margin must lie beyond the row's own bound.
    beyond = Fraction(deciding_bound(res))
    if res.claim == "formation_bound_per_agent":
        lhs, rhs, _ = _formation_sides(trace, scenario, k, res.where["agent"])
        return rhs - lhs < -beyond, ("exact rational evaluation of both sides of (40), "
                                     f"beyond its bound {float(beyond):.2g}")
    ids = [i for i in scope_ids(trace, res.scope).tolist()
           if scenario.topology.formation_neighbours(int(i))]
    sides = [_formation_sides(trace, scenario, k, i) for i in ids]
    diff = sum((r - lo for lo, r, _ in sides), Fraction(0))
    return diff < -beyond, ("exact rational evaluation of both sides of (40), summed, "
                            f"beyond its bound {float(beyond):.2g}")
