# ruff: noqa  (a reviewer's probe script, run by hand; not part of the suite)
"""Recorded eta (the law's own formula) vs certify's eta formula and eta interval, per solved step."""
import sys, warnings
import numpy as np
from gfc_verify.trace import Trace
from gfc_verify.scenario.load import load_scenario
from gfc_verify.claims.refine import Refiner
from gfc_verify.claims.premises import solved
warnings.simplefilter("ignore")
sc = load_scenario(sys.argv[1], sys.argv[3:])
tr = Trace.load(sys.argv[2])
ok = solved(tr)
ref = Refiner(tr, sc)
rows = []
for k in range(tr.u.shape[0]):
    for a, i in enumerate(tr.agent_ids):
        if not ok[k, a]:
            continue
        i = int(i); N = int(tr.horizon[a])
        u = tr.u_plan[k, a, :N]
        rec = float(tr.eta[k, a])
        form = float(ref.laws.eta_of_u(k, i)(u))
        _, iv = ref.bracket(k, i)
        rows.append((k, i, rec, form, iv.lo, iv.hi))
print(f"{len(rows)} solved agent-steps")
for r in rows[:8]:
    print("k=%d i=%d recorded eta=%.6g certify-formula eta=%.6g  eta interval=[%.6g, %.6g]" % r)
diff = [abs(r[2] - r[3]) for r in rows]
print("max |recorded - certify formula| =", max(diff) if diff else None)
print("recorded eta outside eta interval:", sum(not (r[4] <= r[2] <= r[5]) for r in rows))
