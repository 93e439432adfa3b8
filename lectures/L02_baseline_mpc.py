# %% [markdown]
# # L2 — Single-agent tracking MPC done right: the baseline the paper departs from
#
# **Learning goals.**  (1) Follow, cell by cell, the textbook stabilising MPC
# this notebook builds for one axis of
# the paper's UAV model: DARE terminal cost, LQR terminal law, an invariant
# ellipsoidal terminal set that respects the constraints; (2) check the three
# properties a stability proof needs with the toolkit's own verdict
# machinery: recursive feasibility, $\Lambda(P, K_{lqr}) = 0$, and the strict
# decrease $J^*(k+1) - J^*(k) \le -L(k)$; (3) name exactly where the paper's
# scheme departs from it (velocity hold instead of $K_{lqr}$, no terminal set),
# which L3 and L6 then audit (steps `T1.S4`, `T1.F2`).
#
# **Prerequisites.**  L1; LQR and the discrete algebraic Riccati equation;
# Rawlings-Mayne-Diehl ch. 2 (or any MPC text) on terminal ingredients.
#
# **Time budget.**  90 minutes.

# %%
import control
import cvxpy as cp
import matplotlib.pyplot as plt  # under a Jupyter kernel: the inline backend, figures render
import numpy as np

from gfc_verify import teach
from gfc_verify.claims import summarise
from gfc_verify.model import discretise
from gfc_verify.terminal import lambda_matrix, velocity_hold_gain
from gfc_verify.tolerances import COST_ATOL, COST_RTOL, GEOMETRY_ATOL

np.set_printoptions(precision=4, suppress=True, linewidth=100)

# %% [markdown]
# ## 1. Terminal ingredients from the DARE
#
# One axis of the model (L1): $x = (\Delta p, \Delta v)$ relative to a fixed
# reference, $x^+ = Gx + Hu$.  Stage cost $L = \alpha\|x\|^2 + \rho u^2$ (the
# paper's weights).  The DARE gives $P$ and $K_{lqr}$ with
# $\Lambda(P, K_{lqr}) = \alpha I + \rho K^\top K + (G+HK)^\top P (G+HK) - P = 0$:
# along the terminal law the terminal cost pays for exactly one stage.

# %%
tau_v, Ts, alpha, rho = 3.0, 0.2, 1.0, 0.1
v_max, u_max, N = 5.0, 5.0, 10
G6, H6 = discretise(tau_v, Ts)
axis = [0, 3]
G, H = G6[np.ix_(axis, axis)], H6[axis, :1]
P, _, _ = control.dare(G, H, alpha * np.eye(2), rho * np.eye(1))
K = -np.linalg.solve(rho * np.eye(1) + H.T @ P @ H, H.T @ P @ G)
lam = lambda_matrix(G, H, K, P, alpha, rho)
print("P =\n", P, "\nK_lqr =", K)
print("eigenvalues of Lambda(P, K_lqr):", np.linalg.eigvalsh(lam))
print("closed loop |eig(G + H K_lqr)|:", np.abs(np.linalg.eigvals(G + H @ K)))
assert np.abs(lam).max() < 1e-9 and np.abs(np.linalg.eigvals(G + H @ K)).max() < 1

# %% [markdown]
# ## 2. An invariant terminal set that respects the constraints
#
# $\mathcal{X}_f = \{x : x^\top P x \le c\}$ is invariant under $K_{lqr}$ (since
# $\Lambda = 0$ gives $V(x^+) = V(x) - L(x, Kx) \le V(x)$).  It must also satisfy
# the constraints under $K_{lqr}$: $|v| \le v_{max}$ and $|K x| \le u_{max}$.  For a
# row $|a^\top x| \le b$ the largest admissible $c$ is $b^2 / (a^\top P^{-1} a)$.

# %%
P_inv = np.linalg.inv(P)
rows = [(np.array([0.0, 1.0]), v_max), (K.ravel(), u_max)]
c_f = min(b * b / (a @ P_inv @ a) for a, b in rows)
print(f"terminal level c = {c_f:.4f}")
theta = np.linspace(0, 2 * np.pi, 400)
L_chol = np.linalg.cholesky(P_inv * c_f)
boundary = (L_chol @ np.vstack([np.cos(theta), np.sin(theta)])).T
for a, b in rows:
    assert np.abs(boundary @ a).max() <= b * (1 + 1e-9)  # constraints hold on X_f
nxt = boundary @ (G + H @ K).T
assert np.all(np.einsum("ij,jk,ik->i", nxt, P, nxt) <= c_f * (1 + 1e-12))  # invariant

# %% [markdown]
# **Exercise L2.1.**  Keep everything but set $u_{max} = 2$.  What is the
# terminal level $c$ then?  Set `answer` to it.

# %% tags=["solution"] exercise="L2.1"
answer = min(b * b / (a @ P_inv @ a) for a, b in [(np.array([0.0, 1.0]), v_max), (K.ravel(), 2.0)])
teach.check("L2.1", answer)

# %% [markdown]
# ## 3. The MPC and its closed loop
#
# Data, variables, objective, constraints, problem, as in `problems/p2_leader.py`;
# the initial state is the only Parameter (DPP: compiled once).

# %%
x0 = cp.Parameter(2, name="x0")
x = cp.Variable((N + 1, 2), name="x")
u = cp.Variable((N, 1), name="u")
objective = sum(alpha * cp.sum_squares(x[l]) + rho * cp.sum_squares(u[l]) for l in range(N))
objective += cp.quad_form(x[N], P)
constraints = [x[0] == x0]  # initial state
for l in range(N):
    constraints += [x[l + 1] == G @ x[l] + H @ u[l]]  # dynamics
    constraints += [cp.abs(x[l, 1]) <= v_max, cp.abs(u[l]) <= u_max]  # boxes
constraints += [cp.quad_form(x[N], P) <= c_f]  # terminal set
problem = cp.Problem(cp.Minimize(objective), constraints)
assert problem.is_dcp(dpp=True)

xk, J, stage, cand_margin = np.array([-8.0, 0.0]), [], [], []
for k in range(40):
    x0.value = xk
    problem.solve(solver="CLARABEL")
    assert problem.status == "optimal", (k, problem.status)
    J.append(problem.value)
    uk = u.value[0]
    stage.append(alpha * xk @ xk + rho * uk @ uk)
    # The candidate for k+1: shift, append u = K x_N.  Check all its rows now.
    xs, us = x.value[1:], u.value[1:]
    u_app = K @ xs[-1]
    x_app = G @ xs[-1] + H @ u_app
    margins = [v_max - np.abs(xs[:-1, 1]).max(), u_max - np.abs(np.vstack([us, u_app])).max(),
               c_f - x_app @ P @ x_app]
    cand_margin.append(min(margins))
    xk = G @ xk + H @ uk
J, stage = np.array(J), np.array(stage)
print(f"J*(k) from {J[0]:.4g} to {J[-1]:.3g} in 40 steps")

# %% [markdown]
# ## 4. The checks, with the toolkit's verdicts
#
# * recursive feasibility: the shifted candidate with $u = K_{lqr} x_N$ meets
#   every constraint at $k+1$ (and the terminal set, by invariance);
# * strict decrease: $J^*(k+1) - J^*(k) \le -L(k)$, the inequality the paper's
#   proof cannot obtain (L7, step `T1.S6`).  Margins use the toolkit's cost
#   tolerance.

# %%
feas = summarise("recursive_feasibility", "baseline", np.array(cand_margin), GEOMETRY_ATOL)
dec_margin = -(np.diff(J) + stage[:-1])  # >= 0 is the claim
dec = summarise("strict_decrease", "baseline", dec_margin,
                COST_ATOL + COST_RTOL * np.abs(J[:-1]))
for res in (feas, dec):
    print(f"{res.claim:22s} {res.verdict:17s} worst margin {res.worst_margin:+.3g}")
assert feas.verdict != "violated" and dec.verdict != "violated"

# %% tags=["figure"]
fig, ax = plt.subplots(1, 2, figsize=(10, 3.5), layout="constrained")
ax[0].semilogy(Ts * np.arange(len(J)), J, marker="o", ms=3, label=r"$J^*(k)$")
ax[0].semilogy(Ts * np.arange(len(J)), stage, ls="--", label=r"$L(k)$")
ax[0].set(xlabel="t (s)", title="strict decrease by at least the stage cost")
ax[0].legend()
ax[1].plot(*boundary.T, label=r"$\mathcal{X}_f$")
ax[1].set(xlabel=r"$\Delta p$ (m)", ylabel=r"$\Delta v$ (m/s)", title="terminal set")
ax[1].legend()
plt.show()

# %% [markdown]
# ## 5. Where the paper departs
#
# The paper keeps a quadratic terminal cost, but its $P$ is a heuristic (a
# diagonal weight chosen by hand, not the DARE solution used here nor a
# solution of any descent condition), replaces the terminal law by velocity
# hold $K_{hold} = [0, I]$ (forced by its VO rows (15)), and has no terminal
# set.  Even with this notebook's DARE $P$, under $K_{hold}$ $\Lambda$ is no
# longer 0:

# %%
K_hold_axis = velocity_hold_gain()[:1, [0, 3]]  # one axis of [0, I]
lam_hold = np.linalg.eigvalsh(lambda_matrix(G, H, K_hold_axis, P, alpha, rho))
print("eigenvalues of Lambda(P_dare, K_hold), one axis:", lam_hold)
assert lam_hold.max() >= alpha - 1e-9  # T1.S4: no P rescues velocity hold

# %% [markdown]
# **Exercise L2.2.**  What is the largest eigenvalue of $\Lambda(P_{dare},
# K_{hold})$ on one axis?  Set `answer`.

# %% tags=["solution"] exercise="L2.2"
answer = float(lam_hold.max())
teach.check("L2.2", answer)

# %% [markdown] tags=["instructor"]
# *Instructor.*  The baseline's proof uses three things the paper lacks: a
# terminal law that is stabilising ($K_{lqr}$), a terminal set invariant under it
# (which also closes step `T1.F2`: the appended state stays in the boxes), and
# $\Lambda \preceq 0$ for that law.  Ask which of the three the VO rows (15)
# make impossible, and whether a terminal set could replace them.

# %% [markdown]
# ## What the paper claims / what the numbers show
#
# * **Paper**: terminal ingredients (16)-(21) with velocity hold give
#   $\eta \le 0$ and hence decrease.
# * **Numbers** (printed above): the textbook baseline has $\Lambda(P, K_{lqr}) = 0$,
#   a recursively feasible candidate and strict decrease by $L(k)$; under
#   velocity hold the same $P$ gives $\lambda_{max}(\Lambda) \ge \alpha$ (`T1.S4`),
#   and without a terminal set the appended state is not boxed (`T1.F2`).
#
# [`proofs/theorem1.md`](../proofs/theorem1.md) (S4 quotes the same DARE
# numbers); E2-E4 of [`proofs/errata.md`](../proofs/errata.md).
