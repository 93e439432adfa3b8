# ruff: noqa  (a reviewer's probe script, run by hand; not part of the suite)
"""Dense re-evaluation of the intersample obstacle distance (independent of the bound)."""
import sys
import numpy as np
from gfc_verify.trace import Trace
from gfc_verify.scenario.load import load_scenario
from gfc_verify.intersample import intersample_state, obstacle_clearance

def dense(tr, sc, M=20001):
    Ts, tau = sc.model.Ts, sc.model.tau_v
    obs = sc.obstacles
    cols = np.arange(tr.z.shape[1])
    K = tr.u.shape[0]
    s = np.linspace(0, Ts, M)
    out = np.full((K, len(cols) * len(obs)), np.inf)
    for k in range(K):
        for a in cols:
            p = intersample_state(np.broadcast_to(tr.z[k, a], (M, 6)), np.broadcast_to(tr.u[k, a], (M, 3)), tau, s)[:, :3]
            for j, o in enumerate(obs):
                c = o.centre(k * Ts + s)
                dxy = np.linalg.norm(p[:, :2] - c, axis=-1)
                dh = np.maximum(np.maximum(o.h_min - p[:, 2], p[:, 2] - o.h_max), 0)
                out[k, a * len(obs) + j] = np.nanmin(np.hypot(dxy, dh))
    return out

sc = load_scenario(sys.argv[1])
tr = Trace.load(sys.argv[2])
K = tr.u.shape[0]
need = np.array([sc.controller.R + o.radius for o in sc.obstacles])
b = obstacle_clearance(tr.z, tr.u, sc.model.tau_v, sc.model.Ts, sc.obstacles, np.arange(tr.z.shape[1]), need)
d = dense(tr, sc)
bad = ~(b.lower <= d + 1e-12)  # a nan bound is no bound
print("intervals x items", d.shape, "unsound lower bounds:", int(bad.sum()))
for k, c in np.argwhere(bad)[:10]:
    print(f"k={k} item={c} certified_lower={b.lower[k,c]:.6g} dense_min={d[k,c]:.6g} need={need[c % len(need)]}")
print("min dense", np.nanmin(d), "min lower", np.min(b.lower))
