# ruff: noqa  (a reviewer's probe script, run by hand; not part of the suite)
"""Dense re-evaluation of pair distances between samples vs pair_clearance's certified lower bound,
plus an independent RK4 integration of eq. (2) for the worst interval."""
import sys
import numpy as np
from gfc_verify.trace import Trace
from gfc_verify.scenario.load import load_scenario
from gfc_verify.intersample import intersample_state, pair_clearance
sc = load_scenario(sys.argv[1], sys.argv[3:]); tr = Trace.load(sys.argv[2])
Ts, tau = sc.model.Ts, sc.model.tau_v
n = tr.z.shape[1]; ia, ib = np.triu_indices(n, 1)
b = pair_clearance(tr.z, tr.u, tau, Ts, ia, ib, 2 * sc.controller.R)
M = 4001; s = np.linspace(0, Ts, M); K = tr.u.shape[0]
d = np.empty((K, len(ia)))
for k in range(K):
    P = [intersample_state(np.broadcast_to(tr.z[k, a], (M, 6)), np.broadcast_to(tr.u[k, a], (M, 3)), tau, s)[:, :3] for a in range(n)]
    for c, (i, j) in enumerate(zip(ia, ib)):
        d[k, c] = np.linalg.norm(P[i] - P[j], axis=1).min()
bad = b.lower > d + 1e-12
print(f"{sys.argv[1]}: {d.size} interval-pairs, unsound lower bounds {int(bad.sum())}, min dense {d.min():.6g}, min lower {np.nanmin(b.lower):.6g}, nan lower {int(np.isnan(b.lower).sum())}")
# RK4 of p' = v, v' = -tau (v - u) on the worst interval (independent of the closed form)
k, c = np.unravel_index(np.argmin(d), d.shape)
def rk4(z, u, h, steps):
    out = [z[:3].copy()]
    f = lambda x: np.concatenate([x[3:], -tau * (x[3:] - u)])
    for _ in range(steps):
        k1 = f(z); k2 = f(z + h/2*k1); k3 = f(z + h/2*k2); k4 = f(z + h*k3)
        z = z + h/6*(k1 + 2*k2 + 2*k3 + k4); out.append(z[:3].copy())
    return np.array(out)
pa = rk4(tr.z[k, ia[c]].copy(), tr.u[k, ia[c]], Ts/4000, 4000); pb = rk4(tr.z[k, ib[c]].copy(), tr.u[k, ib[c]], Ts/4000, 4000)
print(f"worst interval k={k} pair={ia[c]},{ib[c]}: RK4 min {np.linalg.norm(pa-pb,axis=1).min():.9g}, closed-form dense {d[k,c]:.9g}, certified lower {b.lower[k,c]:.9g}")
