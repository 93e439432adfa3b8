# ruff: noqa  (a reviewer's probe script, run by hand; not part of the suite)
"""At every solved agent-step of a run: is the tight value in the J* bracket, is the law's own
recorded eta at the tight plan in the eta interval (widened by the tight plan's own distance
to u*, which is bounded by the bracket), and the cost error bound vs. a much tighter solve."""
import sys, math, warnings
import numpy as np
import cvxpy as cp
from gfc_verify.trace import Trace
from gfc_verify.scenario.load import load_scenario
from gfc_verify.claims.refine import Refiner
from gfc_verify.claims.premises import solved
from gfc_verify import certify
warnings.simplefilter("ignore")
sc = load_scenario(sys.argv[1], sys.argv[3:])
tr = Trace.load(sys.argv[2])
ok = solved(tr)
ref = Refiner(tr, sc)
SUPER = dict(tol_gap_abs=1e-13, tol_gap_rel=1e-13, tol_feas=1e-13, tol_ktratio=1e-10, max_iter=500)
n = bad_J = bad_eta = bad_rec = bad_err = 0
worst = []
for k in range(0, tr.u.shape[0], max(1, tr.u.shape[0] // 12)):
    for a, i in enumerate(tr.agent_ids):
        if not ok[k, a]:
            continue
        i = int(i)
        J_iv, eta_iv = ref.bracket(k, i)
        t = ref.tight(k, i)
        if t is None:
            continue
        n += 1
        p = ref._problem(k, i)
        try:
            p.problem.solve(solver=cp.CLARABEL, warm_start=False, **SUPER)
            Js = float(p.problem.value); us = p.u.value.copy()
        except Exception as e:
            Js = math.nan; us = None
        eta_s = float(ref.laws.eta_of_u(k, i)(us)) if us is not None else math.nan
        rec = float(tr.eta[k, a]) if hasattr(tr, "eta") else math.nan
        if not (J_iv.lo - 1e-9 * (1 + abs(Js)) <= Js <= J_iv.hi + 1e-9 * (1 + abs(Js))):
            bad_J += 1; worst.append(("J", k, i, J_iv, Js))
        if not (eta_iv.lo - 1e-7 * (1 + abs(eta_s)) <= eta_s <= eta_iv.hi + 1e-7 * (1 + abs(eta_s))):
            bad_eta += 1; worst.append(("eta", k, i, eta_iv, eta_s))
        if abs(t.cost - Js) > t.cost_bound * 1.0 + 1e-12:
            bad_err += 1; worst.append(("cost_bound", k, i, t.cost, Js, t.cost_bound, "status", str(p.problem.status)))
        # decisive: the rigorous bracket excludes every J* within the cost bound of J_tight
        if t.cost + t.cost_bound < J_iv.lo or t.cost - t.cost_bound > J_iv.hi:
            bad_rec += 1; worst.append(("cost_bound_vs_rigorous_bracket", k, i, t.cost, t.cost_bound, J_iv.lo, J_iv.hi))
print(f"{sys.argv[1]} {' '.join(sys.argv[3:])}: agent-steps {n}; J* outside bracket {bad_J}; "
      f"eta(u*) outside eta interval {bad_eta}; |J_tight - J_super| > cost bound {bad_err}; "
      f"[J_tight +- cost bound] disjoint from the rigorous bracket {bad_rec}")
for w in worst[:12]:
    print("  ", w)
