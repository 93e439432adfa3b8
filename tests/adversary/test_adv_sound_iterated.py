"""Adversary reproducers against the iterated convexification, the compiled certification and
the claim registry.

Every check here uses its own truth: the paper's inequalities (10), (11), (13), (14), (15) and the
boxes written out below from the paper's equations (not :mod:`gfc_verify.paper_rows`), a tight
CVXPY re-solve of the same problem (not the compiled map), and the proof files on disk.  A strict
xfail is a finding (the measured numbers are in its docstring); a passing test is an attack that
found nothing.
"""

from __future__ import annotations

import dataclasses
import itertools
import re
import warnings
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest

from gfc_verify.claims import registry
from gfc_verify.claims.refine import Refiner
from gfc_verify.claims.spec import scope_kind
from gfc_verify.dmpc import build_model, make_law, simulate
from gfc_verify.pipeline import run_scenario
from gfc_verify.problems.solver import SOLVED
from gfc_verify.scenario import loads_scenario
from gfc_verify.tolerances import GEOMETRY_ATOL
from gfc_verify.variants import get_variant, variant_names
from tests.helpers import scenario

ROOT = Path(__file__).resolve().parents[2]


# ----------------------------------------------------------------- independent truth
def own_paper_margins(sc, data, u, z) -> dict[str, float]:
    """Smallest margin of each of the paper's row families for the plan (u, z), written out here.

    (22.c)-(22.d) boxes; (11)/(22.e)/(14.a) ||p - hat p_i|| <= mu_i with
    mu_ij = (||hat p_i - hat p_j|| - 2R)/2; (10)/(22.f)/(14.b) ||p - hat p_j|| >= 2R + mu_ij;
    (13)/(14.c) horizontal distance to the obstacle's axis >= R + r_s (the infinite cylinder,
    stricter than the paper's segment); (15.a)-(15.c) the same along p(N) + t v(N),
    t = Ts..vo_steps Ts, the obstacle moving on with v_s(k+N); and the dynamics (3).
    """
    c, m = sc.controller, sc.model
    R, N, W, Ts = c.R, u.shape[0], c.vo_steps, m.Ts
    out = {"(22.c)": float((np.asarray(m.v_max) - np.abs(z[:N, 3:6])).min()),
           "(22.d)": float((np.asarray(m.u_max) - np.abs(u)).min())}
    model = build_model(sc)
    roll = z[0].copy()
    dyn = 0.0
    for l in range(N):  # noqa: E741  (the paper's step index)
        roll = model.G @ roll + model.H @ u[l]
        dyn = max(dyn, float(np.abs(roll - z[l + 1]).max()))
    out["(3)"] = -dyn
    out["(22.a)"] = -float(np.abs(z[0] - data.z0).max())
    p, ph, t = z[:, 0:3], data.z_hat[:, 0:3], Ts * np.arange(1, W + 1)
    n_nb = data.z_hat_nb.shape[0]
    if n_nb:
        pj = data.z_hat_nb[:, :, 0:3]
        mu_ij = (np.linalg.norm(ph[None] - pj, axis=-1) - 2 * R) / 2
        out["(11)"] = float((mu_ij.min(axis=0) - np.linalg.norm(p - ph, axis=1)).min())
        out["(10)"] = float((np.linalg.norm(p[None] - pj, axis=-1) - 2 * R - mu_ij).min())
        if W:
            ray = p[N] + t[:, None] * z[N, 3:6]
            rh = ph[N] + t[:, None] * data.z_hat[N, 3:6]
            rj = pj[:, N, None, :] + t[None, :, None] * data.z_hat_nb[:, N, None, 3:6]
            mu_r = (np.linalg.norm(rh[None] - rj, axis=-1) - 2 * R) / 2
            out["(15.a)"] = float((mu_r.min(axis=0) - np.linalg.norm(ray - rh, axis=1)).min())
            out["(15.b)"] = float((np.linalg.norm(ray[None] - rj, axis=-1) - 2 * R - mu_r).min())
    for s, ob in enumerate(sc.obstacles):
        r, cen = R + ob.radius, data.obs_centre[s]
        out[f"(13) {s}"] = float((np.linalg.norm(p[:, 0:2] - cen, axis=1) - r).min())
        if W:
            ray = p[N, 0:2] + t[:, None] * z[N, 3:5]
            ro = cen[N] + t[:, None] * data.obs_velocity[s]
            out[f"(15.c) {s}"] = float((np.linalg.norm(ray - ro, axis=1) - r).min())
    return out


def crafted(n_leaders=1, obstacles=(("30 - 10*t", "0", 4.0),), vo=1, steps=20, followers=0,
            strategy="member") -> str:
    """A scenario TOML: leaders flying +x at top speed into fast obstacles (fast_large_obstacle's
    geometry, with more obstacles, neighbours, VO windows and followers)."""
    s = f"""version = 1
name = "adv-crafted"
description = "adversary crafted"
[model]
tau_v = 3.0
Ts = 0.2
v_max = [5.0, 5.0, 5.0]
u_max = [5.0, 5.0, 5.0]
[controller]
N = 5
alpha = 1.0
rho = 0.1
P = [100, 100, 100, 20, 20, 20]
R = 0.5
vo_steps = {vo}
{f'strategy = "{strategy}"' if followers else ''}
[simulation]
steps = {steps}
[topology]
communication = "complete"
[reference]
kind = "fixed"
z = [40, 0, 3, 0, 0, 0]
"""
    aid = 1
    for g in range(n_leaders):
        y = 2.0 * g - (n_leaders - 1)
        s += (f'[[agents]]\nid = {aid}\nrole = "leader"\nz0 = [0, {y}, 3, 5, 0, 0]\n'
              f"offset = [0, {y}, 0]\n" + (f"group = {g + 1}\n" if followers else ""))
        aid += 1
        for f in range(followers):
            s += (f'[[agents]]\nid = {aid}\nrole = "follower"\ngroup = {g + 1}\n'
                  f"z0 = [-1.5, {y + 1.5 * (f + 1)}, 3, 5, 0, 0]\n"
                  f"offset = [-1.5, {1.5 * (f + 1)}, 0]\n")
            aid += 1
    for j, (x, y, r) in enumerate(obstacles):
        s += (f'[[obstacles]]\nname = "o{j}"\nx = "{x}"\ny = "{y}"\nradius = {r}\n'
              "h_min = 0.0\nh_max = 10.0\n")
    return s


def _quiet(f, *a, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return f(*a, **kw)


# ------------------------------------------------- 1. iterated convexification
CASES = [dict(vo=vo, obstacles=obs) for vo, obs in itertools.product([1, 3], [
    (("30 - 10*t", "0", 4.0),),
    (("30 - 10*t", "0", 4.0), ("20", "3 - 2*t", 1.5)),
    (("30 - 10*t", "0", 4.0), ("35 - 12*t", "-4", 2.0)),
    (("25 - 15*t", "0.5", 3.0),)])]
CASES += [dict(followers=2, strategy=s, vo=vo) for s in ("member", "group") for vo in (1, 3)]


def test_every_recovered_step_applies_a_plan_of_the_papers_problem():
    """Attack that found nothing: 8 crafted fast-obstacle cases (1-2 obstacles, VO windows 1 and
    3, member/group followers) and the presets fast_large_obstacle and rammed_leader (iterated):
    11 recovered agent-steps (all leaders' steps: no follower step was recovered, every follower
    failure is exact_not_found); on each, every paper row family of the applied plan, computed
    here, is >= -GEOMETRY_ATOL (worst measured -9.5e-8, the input box at its bound)."""
    traces = [(s, _quiet(simulate, s)) for s in
              [loads_scenario(crafted(**c)) for c in CASES]
              + [scenario("fast_large_obstacle"),
                 scenario("rammed_leader", 'controller.convexification="iterated"')]]
    recovered, worst = 0, np.inf
    for sc, tr in traces:
        for k, a in np.argwhere(tr.scp_solves > 0):
            if tr.fallback[k, a]:
                continue
            i = int(tr.agent_ids[a])
            m = own_paper_margins(sc, tr.problem_data(k, i), *tr.plan(k, i))
            worst = min(worst, min(m.values()))
            recovered += 1
    assert recovered >= 9
    assert worst >= -GEOMETRY_ATOL


def test_the_recovered_plan_is_no_dearer_than_a_feasible_candidate():
    """Attack that found nothing: at a recovered step the iteration starts from the exact search's
    point, not from the shifted candidate, so J_scp <= J(candidate) is not guaranteed by
    construction.  Measured: the candidate is itself infeasible for the paper's rows at both
    presets' recovered steps ((15.c) -1.15 m at fast_large_obstacle k=6, -1.5 m at
    rammed_leader k=5), so the Lyapunov step J*(k) <= J(candidate) is not in question there."""
    from gfc_verify.claims.accuracy import Laws
    from gfc_verify.dmpc import step_candidate

    for sc in (scenario("fast_large_obstacle"),
               scenario("rammed_leader", 'controller.convexification="iterated"')):
        tr = _quiet(simulate, sc)
        laws = Laws(tr, sc)
        for k, a in np.argwhere(tr.scp_solves > 0):
            i = int(tr.agent_ids[a])
            law = laws.law(i)
            u, z = step_candidate(get_variant(sc.controller.variant), law, *tr.plan(k - 1, i),
                                  tr.problem_data(k - 1, i), laws.u_r_N(k - 1, i))
            data = tr.problem_data(k, i)
            law.problem.set_data(data)
            j_cand, _ = law.problem.evaluate(u, z)
            feasible = min(own_paper_margins(sc, data, u, z).values()) >= -GEOMETRY_ATOL
            assert not feasible or tr.cost[k, a] <= j_cand * (1 + 1e-9)


def test_relinearise_leaves_a_followers_formation_parameters_as_set_data_sets_them():
    """Attack that found nothing: the hook runs for followers too (FollowerLaw inherits
    LeaderLaw.step).  relinearise = set_data + keep-out rows; the formation Parameters of Problem 4
    (form_target, z_hat, nu, nu_ray, ray_state_hat) and every non-keep-out Parameter are the
    same as after set_data, and at the linearisation point every keep-out row of the
    re-linearised problem has the paper's margin (own formula) up to rounding."""
    sc = loads_scenario(crafted(followers=2, vo=3, steps=6))
    R = sc.controller.R
    rng = np.random.default_rng(7)
    tr = _quiet(simulate, sc)
    keep_out = {"A_22f", "b_22f", "A_14b", "b_14b", "A_15b", "b_15b",
                "A_22g", "b_22g", "A_14c", "b_14c", "A_15c", "b_15c"}
    checked = compared = 0
    followers = [int(i) for a, i in enumerate(tr.agent_ids) if tr.law[a] != "leader"]
    assert len(followers) == 2
    for i in followers:
        law = make_law(sc, build_model(sc), int(i))
        prob = law.problem
        for k in range(1, tr.n_steps):
            data = tr.problem_data(k, int(i))
            prob.set_data(data)
            before = {p.name(): np.array(p.value, copy=True) for p in prob.problem.parameters()}
            # a point off the solved plan (the plan's own deviation from the assumed one is
            # too small to tell a half-plane from the distance), rolled out from z(k)
            u = tr.plan(k, int(i))[0] + rng.uniform(-2.0, 2.0, (prob.N, 3))
            z = build_model(sc).rollout(data.z0, u)
            prob.relinearise(data, z)
            for p in prob.problem.parameters():
                if p.name() not in keep_out:
                    np.testing.assert_array_equal(p.value, before[p.name()], err_msg=p.name())
            _, rows = prob.evaluate(u, z)
            # row by row: (22.f) row (j, l) is ||p(l) - hat p_j(l)|| - 2R - mu_ij(l) at z
            pj = data.z_hat_nb[:, :, 0:3]
            mu_ij = (np.linalg.norm(data.z_hat[None, :, 0:3] - pj, axis=-1) - 2 * R) / 2
            own = np.linalg.norm(z[None, :, 0:3] - pj, axis=-1) - 2 * R - mu_ij
            N = u.shape[0]
            if "(22.f)" in rows:
                np.testing.assert_allclose(rows["(22.f)"], own[:, :N].reshape(-1), atol=1e-9)
                np.testing.assert_allclose(rows["(14.b)"], own[:, N], atol=1e-9)
                compared += 1
            checked += 1
    assert checked >= 8 and compared >= 8


def test_the_refiner_re_solves_the_problem_a_recovered_step_solved():
    """Finding, fixed (the trace records the point; the refiner re-linearises there).
    fast_large_obstacle (iterated, the default): agent 1 at k=6 is recovered
    (scp_solves 5, status 'optimal', J = 129513.7537868786, eta = 1927.06 > 0).  Refiner
    rebuilds (k, i) with set_data, i.e. the half-planes at the assumed plan, the problem whose
    solve failed: its tight re-solve is 'infeasible', tight() is None and bracket() is
    (-inf, inf) for J and eta.  So any cost claim whose deciding or within-precision row is a
    recovered step is refine_failed there and cannot be certified (see the next test).  The
    same on every recovered step found: 13 of 13 (11 on the crafted cases of this module, 2 on
    the presets) re-solve 'infeasible' under the refiner; none re-solves feasible, so no refined
    margin comes from a plan of another problem on these cases."""
    sc = scenario("fast_large_obstacle")
    tr = _quiet(simulate, sc)
    assert tr.scp_solves[6, 0] > 0 and not tr.fallback[6, 0] and tr.status[6, 0] == "optimal"
    ref = Refiner(tr, sc)
    solve = ref._tight_solve(6, 1)[0]
    assert solve.status in SOLVED, f"tight re-solve at the recovered step: {solve.status}"
    assert ref.tight(6, 1) is not None
    assert np.isfinite(ref.bracket(6, 1)[0].hi)


def test_a_violation_at_a_recovered_step_is_not_blamed_on_a_missing_feasible_point():
    """Finding, fixed: both rows now certify (eta in [1914.4, 1939.73]; J(6) - J(7) in
    [-1589.58, -1589.57]).  fast_large_obstacle: eta_nonpositive is violated at k=6 too
    (eta = 1927.06, the recovered step; the claim decides at k=5, 6162.99) and
    lyapunov_decrease at k=6 (J(6) - J(7) = 129513.75 - 131103.33 = -1589.57).  Certifying
    either row there gave certified=False, 'no bracket at k=6, agent=1: no exactly feasible
    point found', yet the applied plan at k=6 meets every paper row (own margins >= -1e-7):
    the bracket was looked for on the default-linearised problem, which is infeasible.  No
    verdict changes (the flag is False, not True), but the reason is wrong and the certificate
    is lost."""
    sc = scenario("fast_large_obstacle")
    out = _quiet(run_scenario, sc, plots=False)
    tr = out.trace
    assert min(own_paper_margins(sc, tr.problem_data(6, 1), *tr.plan(6, 1)).values()) > -1e-6
    ref = Refiner(tr, sc)
    eta = next(c for c in out.claims if c.claim == "eta_nonpositive")
    moved = dataclasses.replace(eta, where={"k": 6, "agent": 1})
    r = registry.certify_result(moved, tr, sc, ref)
    assert "no exactly feasible point" not in r.certified_by, r.certified_by


# ------------------------------------------------- 2. certification on the compiled data
def _independent_value(problem) -> float | None:
    """The same CVXPY problem solved through CVXPY's own Clarabel path, tightly (not the map)."""
    try:
        problem.problem.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-13,
                              tol_feas=1e-12, max_iter=500)
    except cp.error.SolverError:
        return None
    return float(problem.problem.value) if problem.problem.status == "optimal" else None


def test_compiled_brackets_contain_an_independent_tight_optimum_in_every_variant():
    """Attack that found nothing: small_group and two_leaders (6 steps) under all 5 variants,
    leaders and followers, identical agents sharing one compiled map: 56 agent-steps, each
    bracket [lo, hi] of J* contains CVXPY's own tight Clarabel optimum (to 1e-9 relative); none
    unbounded above.  fast_large_obstacle (29 steps): 28 contain it, the 29th is the recovered
    step (infeasible at the default linearisation, bracket (-inf, inf))."""
    checked = 0
    for base, v in itertools.product(("small_group", "two_leaders"), variant_names()):
        sc = scenario(base, f'controller.variant="{v}"', "simulation.steps=6")
        tr = _quiet(simulate, sc)
        ref = Refiner(tr, sc)
        for k, i in itertools.product(range(1, tr.n_steps), tr.agent_ids.tolist()):
            if tr.status[k, tr.index(int(i))] != "optimal":
                continue
            iv, _ = ref.bracket(k, int(i))
            val = _quiet(_independent_value, ref._problem(k, int(i)))
            if val is None:
                continue
            slack = 1e-9 * abs(val)
            assert iv.lo - slack <= val <= iv.hi + slack, (base, v, k, i, val, iv)
            checked += 1
    assert checked >= 50


def test_a_structure_compiled_once_brackets_each_agents_own_data():
    """Attack that found nothing: the two leaders of two_leaders share one conic map; the
    bracket of each (read through the map's dual selection, with the other agent's data last
    written into the shared map) contains its own independent optimum, and the two differ."""
    sc = scenario("two_leaders", "simulation.steps=4")
    tr = _quiet(simulate, sc)
    ref = Refiner(tr, sc)
    vals = []
    for i in (2, 1, 2, 1):  # alternate agents on the shared structure
        ref._brackets.clear()
        ref._eta_brackets.clear()
        ref._solves.clear()
        iv, _ = ref.bracket(3, i)
        val = _quiet(_independent_value, ref._problem(3, i))
        assert iv.lo - 1e-9 * abs(val) <= val <= iv.hi + 1e-9 * abs(val)
        vals.append(val)
    assert abs(vals[0] - vals[1]) > 1e-6 * abs(vals[0])


# ------------------------------------------------- 3. the claim registry on real runs
_HEADING = re.compile(r"^#+\s+(.*)$", re.M)


def _anchors(path: Path) -> set[str]:
    text = path.read_text()
    slugs = {re.sub(r"[^a-z0-9 _-]", "", h.strip().lower()).replace(" ", "-")
             for h in _HEADING.findall(text)}
    return slugs | set(re.findall(r'id="([^"]+)"', text))


#: Finding, fixed (proofs/theorem3.md steps F2, F3 and C1 name them, as Theorem 2's do).
#: small_group with controller.strategy = "group" (Theorem 3), 8 steps, under each of the 5
#: variants: state_compatibility (verdict within_precision) and position_compatibility (holds)
#: of "group 1" had proof_links() == () -- 10 results with no proof link -- although Problem 5
#: keeps (11) and (30)-(32) and both claims are checked and reported in that scope.


@pytest.mark.parametrize("base,more", [("small_group", ()), ("two_leaders", ()),
                                       ("fast_large_obstacle", ()),
                                       ("small_group", ('controller.strategy="group"',))])
def test_every_claim_of_every_variant_has_a_unit_a_resolving_proof_link_and_a_certifier(
        base, more):
    """Attack that found nothing: 5 variants x 4 runs (8 steps, refined; small_group also
    group-level, Theorem 3's links): every result is of
    the variant's claim set and scope (the paper's ORDER less retires, plus adds, per scope:
    none missing, none extra, none on a scope its spec lacks), has a unit, at least one proof
    link whose file and anchor exist on disk, and every violated one a certified_by (the spec's
    uncertifiable text verbatim when it has no certifier)."""
    for v in variant_names():
        sc = scenario(base, f'controller.variant="{v}"', "simulation.steps=8", *more)
        out = _quiet(run_scenario, sc, plots=False)
        V = get_variant(v)
        got: dict[str, list[str]] = {}
        for c in out.claims:
            got.setdefault(c.scope, []).append(c.claim)
            s = registry.spec(c.claim, v)
            assert scope_kind(c.scope) in s.scopes, (v, c.claim, c.scope)
            assert registry.unit(c.claim, v), (v, c.claim)
            links = registry.proof_links(c.claim, c.scope, sc)
            assert links, (v, c.claim, c.scope)
            for link in links:
                file, _, anchor = link.partition("#")
                assert anchor in _anchors(ROOT / file), (v, c.claim, link)
            if c.verdict == "violated":
                assert c.certified_by, (v, c.claim)
                if s.certifier is None:
                    assert c.certified_by == s.uncertifiable
        for scope in (*registry.scopes_of(out.trace, sc), "all agents"):
            kind = scope_kind(scope)
            want = [n for n in registry.ORDER.get(kind, ()) if n not in V.retires]
            want += [s.name for s in V.adds if kind in s.scopes]
            assert sorted(got.get(scope, [])) == sorted(want), (v, scope)


def test_each_iterate_is_a_plan_of_the_papers_problem_and_costs_do_not_rise_on_crafted_cases():
    """Attack that found nothing: at every recovered step of the 8 crafted cases (7 steps),
    re-run the step's iteration with 1..5 solves (set_data, the failed solve, the elastic
    re-solve, the exact search, as the law does): every iterate's plan meets the paper's rows
    (own margins >= -GEOMETRY_ATOL) and the iterates' costs are non-increasing (to 1e-6
    relative), the cost sequence of the longest run too."""
    from gfc_verify import scp
    from gfc_verify.nonconvex_search import search_exact

    steps = 0
    for c in CASES[:8]:
        sc = loads_scenario(crafted(**c))
        tr = _quiet(simulate, sc)
        for k, a in np.argwhere(tr.scp_solves > 0):
            i = int(tr.agent_ids[a])
            law = make_law(sc, build_model(sc), i)
            data = tr.problem_data(k, i)
            law.problem.set_data(data)
            assert law.problem.solve().status.startswith("infeasible")
            law.problem.diagnose()
            found = _quiet(search_exact, law.problem, data, tr.u_assumed[k, a],
                           (("elastic", law.problem.elastic_plan()[0]),))
            assert found.found
            costs = []
            for m in range(1, 6):
                it = scp.iterate(law.problem, data, found.u, max_iterations=m)
                assert it.usable
                margins = own_paper_margins(sc, data, it.solution.u, it.solution.z)
                assert min(margins.values()) >= -GEOMETRY_ATOL, (c, k, m, margins)
                costs.append(it.solution.cost)
            for seq in (costs, list(it.costs)):
                assert all(b <= a_ + 1e-6 * abs(a_) for a_, b in zip(seq, seq[1:], strict=False))
            steps += 1
    assert steps >= 7


@pytest.mark.parametrize("prune", ["off", "implied"])
def test_recorded_costs_lie_in_the_rigorous_bracket_within_their_error_bound(prune):
    """Attack that found nothing: the recorded J_i*(k) +- its solve's cost-error bound (what
    the verdicts classify with) meets the Jansson bracket of the full problem at every optimal,
    non-recovered agent-step.  Measured over all 21 fixtures at 25 steps: 756 of 756 with
    prune "off" and 756 of 756 with "implied" (pruned solves against the full problem's
    bracket, 240-528 rows left out per multi-agent fixture); 130 brackets unbounded above.
    Here two fixtures."""
    n = 0
    for name in ("two_leaders", "small_group"):
        sc = scenario(name, "simulation.steps=12", f'controller.prune="{prune}"')
        tr = _quiet(simulate, sc)
        ref = Refiner(tr, sc)
        for k, (a, i) in itertools.product(range(1, tr.n_steps), enumerate(tr.agent_ids.tolist())):
            if tr.status[k, a] != "optimal" or tr.scp_solves[k, a] > 0:
                continue
            iv, _ = ref.bracket(k, int(i))
            J, e = tr.cost[k, a], tr.solve_cost_error[k, a]
            assert iv.lo - e <= J <= iv.hi + e, (name, k, i, J, e, iv)
            n += 1
    assert n >= 40


def _own_row(sc, data, u, z, label) -> float:
    """The smallest own margin of the family ``label`` names (X15.c: the ray for all t >= 0)."""
    if label == "(X15.c)":
        N, r = u.shape[0], sc.controller.R + np.array([o.radius for o in sc.obstacles])
        dq = z[N, :2] - data.obs_centre[:, N]
        dw = z[N, 3:5] - data.obs_velocity
        t = np.maximum(0.0, -np.einsum("si,si->s", dq, dw) / np.einsum("si,si->s", dw, dw))
        return float((np.linalg.norm(dq + t[:, None] * dw, axis=1) - r).min())
    key = {"(22.e)": "(11)", "(14.a)": "(11)", "(22.f)": "(10)", "(14.b)": "(10)",
           "(22.g)": "(13)", "(14.c)": "(13)"}.get(label, label)
    return min(v for k, v in own_paper_margins(sc, data, u, z).items() if k.startswith(key))


def test_certified_candidate_violations_agree_with_an_own_evaluation():
    """Attack that found nothing: every recursive_feasibility violation of the leaders on the
    21 fixtures x {paper, exact-vo} at 25 steps is certified True, and its deciding row,
    recomputed here, is negative: 6 of 6 (fast_commands (22.c) -4.5119 m/s, fast_large_obstacle
    (15.c) -2.0675 m, fast_past_obstacle -0.7226, orbiting_obstacle -0.2567 and, exact-vo,
    (X15.c) -0.2494 by the closed-form min over t >= 0, rammed_leader -1.5).  Four here."""
    from gfc_verify.claims.accuracy import Laws
    from gfc_verify.dmpc import step_candidate

    seen = 0
    for name, v in (("fast_large_obstacle", "paper"), ("fast_past_obstacle", "paper"),
                    ("orbiting_obstacle", "paper"), ("orbiting_obstacle", "exact-vo")):
        sc = scenario(name, "simulation.steps=25", f'controller.variant="{v}"')
        out = _quiet(run_scenario, sc, plots=False)
        tr = out.trace
        c = next(c for c in out.claims if c.claim == "recursive_feasibility")
        assert c.verdict == "violated" and c.certified is True
        k, i, label = c.where["k"], c.where["agent"], c.where["label"]
        laws = Laws(tr, sc)
        u, z = step_candidate(get_variant(v), laws.law(i), *tr.plan(k - 1, i),
                              tr.problem_data(k - 1, i), laws.u_r_N(k - 1, i))
        own = _own_row(sc, tr.problem_data(k, i), u, z, label)
        assert own == pytest.approx(c.worst_margin, abs=1e-9) and own < -c.error_bound
        seen += 1
    assert seen == 4


def test_certified_cost_violations_agree_with_independent_tight_solves():
    """Attack that found nothing: every certified-True violation of eta_nonpositive,
    lyapunov_bound or lyapunov_decrease on the 21 fixtures at 25 steps (11: fast_large_obstacle,
    orbiting_obstacle x3, outrun_reference x2, slow_follower_transient x2, small_group x2,
    two_leaders) has the sign its certificate claims when recomputed from CVXPY's own tight
    solves (J* and eta at the independent optimum), and the independent eta lies in the
    certificate's interval (e.g. two_leaders eta = 2.908 in [0.8816, 4.9352]).  Three here."""
    from gfc_verify.claims.accuracy import Laws
    from gfc_verify.claims.refine import scope_ids

    def independent(ref, laws, k, i):
        p = ref._problem(k, i)
        _quiet(p.problem.solve, solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-13,
               tol_feas=1e-12, max_iter=500)
        assert p.problem.status in SOLVED  # Clarabel's own tight solve; inaccurate at 1e-12
        return float(p.problem.value), float(laws.eta_of_u(k, i)(p.u.value.copy()))

    seen = 0
    for name in ("fast_large_obstacle", "orbiting_obstacle", "slow_follower_transient"):
        sc = scenario(name, "simulation.steps=25")
        out = _quiet(run_scenario, sc, plots=False)
        tr = out.trace
        laws = Laws(tr, sc)
        ref = Refiner(tr, sc, laws)
        for c in out.claims:
            if c.verdict != "violated" or c.certified is not True:
                continue
            if c.claim == "eta_nonpositive":
                k, i = c.where["k"], c.where["agent"]
                _, eta = independent(ref, laws, k, i)
                lo, hi = map(float, re.findall(r"[-\d.e+]+", c.certified_by.split("in [")[1])[:2])
                assert eta > 0 and lo - 1e-6 * abs(lo) <= eta <= hi + 1e-6 * abs(hi)
            elif c.claim in ("lyapunov_bound", "lyapunov_decrease"):
                k, ids = c.where["k"], scope_ids(tr, c.scope).tolist()
                now = [independent(ref, laws, k, i) for i in ids]
                nxt = [independent(ref, laws, k + 1, i)[0] for i in ids]
                dJ = sum(nxt) - sum(j for j, _ in now)
                margin = -dJ if c.claim == "lyapunov_decrease" else sum(e for _, e in now) - dJ
                assert margin < 0, (name, c.claim, k, margin)
            else:
                continue
            seen += 1
    assert seen >= 5


def test_the_compiled_dual_selection_reads_each_familys_own_multipliers():
    """Attack that found nothing: on 53 agent-steps (small_group, two_leaders, fast_large_obstacle
    at 10 steps; at the recovered step k=6 after relinearise at its own plan) the multipliers
    solve_with_duals reads through the map's probed selection agree with CVXPY's own
    dual_value after the same tight Clarabel solve, family by family, cones included:
    worst |difference| / (1 + max|dual|) 6.1e-5 ((22.g)) except (15.a), 2.2e-2, where the W
    nearly collinear ray cones make the multipliers non-unique (same order, same signs, sums
    within 2%: e.g. [0.999 0.390 0.236 0.148 0.095] against [1.020 0.389 0.234 0.146 0.094]).
    A swapped order or sign would show as O(1)."""
    import gfc_verify.certify as certify
    from gfc_verify.tolerances import TIGHT_SOLVER_SETTINGS

    n = 0
    for name in ("small_group", "two_leaders", "fast_large_obstacle"):
        sc = scenario(name, "simulation.steps=10")
        tr = _quiet(simulate, sc)
        ref = Refiner(tr, sc)
        for k, (a, i) in itertools.product(range(1, tr.n_steps), enumerate(tr.agent_ids.tolist())):
            p = ref._problem(k, i)
            if tr.scp_solves[k, a] > 0:
                p.relinearise(tr.problem_data(k, i), tr.plan(k, i)[1])
            s = _quiet(certify.solve_with_duals, p, TIGHT_SOLVER_SETTINGS)
            if s.duals is None:
                continue
            _quiet(p.problem.solve, solver=cp.CLARABEL, **TIGHT_SOLVER_SETTINGS)
            if p.problem.status != "optimal":
                continue
            for lbl, cs in p.constraints.items():
                if lbl in ("(22.a)", "(22.b)"):
                    continue
                want = np.concatenate([np.ravel(c.dual_value) for c in cs])
                err = np.abs(s.duals[lbl] - want).max() / (1 + np.abs(want).max())
                assert err < (5e-2 if lbl == "(15.a)" else 1e-3), (name, k, i, lbl, err)
            n += 1
    assert n >= 50
