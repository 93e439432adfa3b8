# %% [markdown]
# # L12 — Capstone: repair the scheme and re-verify it
#
# **Learning goals.**  (1) Choose a flaw found in L3-L11, propose a repair of
# the scheme, and predict which proof steps it closes (by id); (2) re-run the
# same claims on the repaired scheme and on the scenarios that broke the
# original; (3) write it up as the toolkit does: verdict, margin, where,
# tolerance, and what was *not* shown.
#
# **Prerequisites.**  L0-L11.
#
# **Time budget.**  Several weeks (a project).  This notebook runs in seconds:
# it sets the project up and shows the audit loop on one repair.
#
# **Plainly: the variant plug-in API is not there yet.**  The issue asks for
# repairs to be controller variants that plug in through a protocol (one new
# module, no edits across the simulator).  That API does not exist in
# `gfc_verify` today.  Until it lands, a repair can only be expressed through
# what exists: scenario fields (`--set`), the diagnosis switch `--drop`, and
# the controller options (`vo_steps`, `initial_plan`, `collision_set`).  A
# repair that needs a new constraint or a new terminal law means editing
# `gfc_verify/problems/` on a branch; this notebook will be rewritten around
# the plug-in API when it lands.

# %%
import matplotlib.pyplot as plt  # under a Jupyter kernel: the inline backend, figures render
import numpy as np

from gfc_verify import teach
from gfc_verify.claims import check_all
from gfc_verify.dmpc import simulate
from gfc_verify.scenario import loads_scenario
from gfc_verify.steps import STEPS

np.set_printoptions(precision=4, suppress=True, linewidth=100)


def audit(scenario, steps=None):
    """Every claim's verdict, with the proof steps it checks (the L0 table, by step id)."""
    trace = simulate(scenario, steps=steps)
    rows = []
    for c in check_all(trace, scenario):
        follower_theorem = "T2." if scenario.controller.strategy == "member" else "T3."
        prefix = "T1." if c.scope == "leaders" else follower_theorem
        ids = [i for i, s in STEPS.items() if i.startswith(prefix) and c.claim in s.claims]
        rows.append((c.scope, c.claim, c.verdict, c.worst_margin, ", ".join(ids)))
    return trace, rows


def show(rows):
    for scope, claim, verdict, margin, ids in rows:
        print(f"{scope:8s} {claim:24s} {verdict:17s} {margin:+10.3g}  {ids}")


# %% [markdown]
# ## 1. The audit loop on one repair: step `T1.F2`
#
# L6 showed the candidate's last state is not boxed when $u_{max} > v_{max}$.
# Two repairs: impose (22.c) at $l = N$ (needs a code change: not expressible
# without the plug-in API), or restrict the scenario class to
# $u_{max} \le v_{max}$ (expressible now, and what the paper's own numbers do).
# Prediction: the second closes `T1.F2` on the failing scenario.

# %%
FAST = """
version = 1
name = "fast-commands"
description = "u_max > v_max on a long leg"
[model]
tau_v = 3.0
Ts = 0.2
v_max = [5.0, 5.0, 5.0]
u_max = [15.0, 15.0, 15.0]
[controller]
N = 5
alpha = 1.0
rho = 0.1
P = [100, 100, 100, 20, 20, 20]
R = 0.5
vo_steps = 5
[simulation]
steps = 30
[topology]
communication = "complete"
[reference]
kind = "fixed"
z = [100, 0, 0, 0, 0, 0]
[[agents]]
id = 1
role = "leader"
z0 = [8, 0, 0, 0, 0, 0]
offset = [0, 0, 0]
"""
before = loads_scenario(FAST, source_name="fast-commands")
after = loads_scenario(FAST, source_name="fast-commands",
                       overrides=["model.u_max=[5.0, 5.0, 5.0]"])
tr_before, rows_before = audit(before)
tr_after, rows_after = audit(after)
print("before the repair:")
show(rows_before)
print("\nafter (u_max = v_max):")
show(rows_after)
rf = {label: {r[1]: r[2] for r in rows}["recursive_feasibility"]
      for label, rows in (("before", rows_before), ("after", rows_after))}
assert rf["before"] == "violated" and rf["after"] != "violated"

# %% tags=["figure"]
fig, ax = plt.subplots(figsize=(6.5, 3.2), layout="constrained")
ax.plot(tr_before.t[:-1], tr_before.z_plan[:, 0, -1, 3], label=r"$u_{max} = 15$")
ax.plot(tr_after.t[:-1], tr_after.z_plan[:, 0, -1, 3], label=r"$u_{max} = v_{max} = 5$")
ax.axhline(5.0, color="r", ls="--", label=r"$v_{max}$")
ax.set(xlabel="t (s)", ylabel="m/s", title=r"terminal velocity $v_x(k+N|k)$ before and after")
ax.legend()
plt.show()

# %% [markdown]
# The repair closes `T1.F2` **on this scenario**; it does not prove the step.
# The proof of the repaired step is the convex-combination argument of
# `proofs/theorem1.md` (F2), and the evidence that it holds more widely is a
# hunt over a space with $u_{max} \le v_{max}$ (L11).
#
# **Exercise L12.1.**  Which proof step ids does the `recursive_feasibility`
# claim check for the leaders?  Set `answer` to the set of ids.

# %% tags=["solution"] exercise="L12.1"
answer = {i for i, s in STEPS.items()
          if i.startswith("T1.") and "recursive_feasibility" in s.claims}
teach.check("L12.1", answer)

# %% [markdown]
# ## 2. The project
#
# Pick one flaw, and for it deliver:
#
# 1. the step ids it breaks (from `gfc_verify.steps`) and the minimal
#    counterexample (a lecture's scenario, or a shrunk hunt from L11);
# 2. a repair, stated mathematically, with the proof of the repaired step;
# 3. an implementation: a scenario restriction or controller option now; a
#    controller variant once the plug-in API exists;
# 4. the re-verification: the same claims on the counterexample, on the
#    paper's presets, and a hunt over the repaired space, each verdict with
#    margin, where and tolerance; and what the numbers do *not* show.
#
# Suggested flaws, by id: `T1.F2` (unboxed terminal state: box it at
# $l = N$), `T1.F4` (finite VO window: a terminal set instead of (15)), `T1.S4`
# (velocity hold: an LQR terminal law with a terminal set, as in L2),
# `T2.S2`/`T3.S2` ((40) at the start: a right-hand side that does not vanish),
# `T1.C1` (the head-on deadlock of L5: a priority rule).

# %% [markdown] tags=["instructor"]
# *Instructor.*  Grade the prediction (which ids close) before the numbers:
# a repair that "works" on the paper's scenario but was predicted for the
# wrong reason is a finding, not a success.  Expect `T1.S4` projects to
# rediscover L2's baseline and collide with the VO rows (15).

# %% [markdown]
# ## What the paper claims / what the numbers show
#
# * **Paper**: the scheme as printed is recursively feasible and stable.
# * **Numbers**: the lectures list, by step id, where it is not (L3-L11);
#   the repair shown here closes `T1.F2` on its counterexample and nothing
#   more.  The variant plug-in API that would let a repair be one module is
#   not there yet.
#
# [`proofs/theorem1.md`](../proofs/theorem1.md),
# [`proofs/theorem2.md`](../proofs/theorem2.md),
# [`proofs/theorem3.md`](../proofs/theorem3.md);
# [`proofs/errata.md`](../proofs/errata.md).
