"""The instructor's side of the self-checks: every keyed exercise's expected value, recomputed.

The student package (``gfc_verify/teach_keys.py``) stores, for the exercises whose
answer is one fixed number or word, only a salted, slow digest of the
rounded answer (:data:`gfc_verify.teach_keys.KEYS`); the methods that compute
those answers live here, in the test tree, which the wheel does not ship.
``tests/test_teach.py`` checks that every stored key matches this
recomputation.  After changing an exercise, regenerate the keys with::

    python -m tests.teach_answers      # prints the KEYS literal for teach_keys.py
"""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np

TAU_V, TS = 3.0, 0.2  # the paper's Section 4.1 values, as in lecture L1


def _dare_axis(alpha: float = 1.0, rho: float = 0.1):
    import control

    from gfc_verify.model import discretise

    G6, H6 = discretise(TAU_V, TS)
    G, H = G6[np.ix_([0, 3], [0, 3])], H6[[0, 3], :1]
    P, _, _ = control.dare(G, H, alpha * np.eye(2), rho * np.eye(1))
    K = -np.linalg.solve(rho * np.eye(1) + H.T @ P @ H, H.T @ P @ G)
    return G, H, P, K


#: the row sets of exercise L0.1, folded with tolerance 1e-6
L0_1_ROWS = ([0.5, -3e-6, 1e-7, 2.0], [0.3, 2e-7, 0.1], [2e-6, 0.1], [], [-5e-7, 4e-7])


def l0_1() -> list[str]:
    from gfc_verify.claims import summarise

    return [summarise("ex", "demo", np.array(m, dtype=float), 1e-6).verdict for m in L0_1_ROWS]


def l1_1() -> tuple[int, float]:
    """The first step with the error below 1 %, and the time it is exactly 1 % in (1)-(2)."""
    e, k = np.exp(-TAU_V * TS), 0
    while e**k >= 0.01:
        k += 1
    return k, math.log(100.0) / TAU_V


#: the initial error of exercise L1.3: 1 m off in x, 0.5 and -0.3 m/s off in x and y
L1_3_DZ0 = np.array([1.0, 0, 0, 0.5, -0.3, 0])


def l1_3() -> tuple[int, float]:
    """Stepping the closed loop (not the Jordan block's formula) until 10 m away."""
    from gfc_verify.model import discretise
    from gfc_verify.terminal import velocity_hold_gain

    G, H = discretise(TAU_V, TS)
    A = G + H @ velocity_hold_gain()
    z, n = L1_3_DZ0.copy(), 0
    while np.linalg.norm(z[:3]) < 10.0:
        z, n = A @ z, n + 1
    return n, float(np.linalg.norm(z[:3]))


def l2_1() -> float:
    _, _, P, K = _dare_axis()
    P_inv = np.linalg.inv(P)
    rows = [(np.array([0.0, 1.0]), 5.0), (K.ravel(), 2.0)]
    return float(min(b * b / (a @ P_inv @ a) for a, b in rows))


def l2_2() -> float:
    from gfc_verify.terminal import lambda_matrix

    G, H, P, _ = _dare_axis()
    lam = lambda_matrix(G, H, np.array([[0.0, 1.0]]), P, 1.0, 0.1)
    return float(np.linalg.eigvalsh(lam).max())


def l3_2() -> float:
    from gfc_verify.model import discretise
    from gfc_verify.terminal import lambda_matrix, velocity_hold_gain

    G, H = discretise(TAU_V, TS)
    P = np.diag([120.0, 120, 120, 20, 20, 20])
    return float(np.linalg.eigvalsh(lambda_matrix(G, H, velocity_hold_gain(), P, 1.0, 0.1))[-1])


def l4_1() -> float:
    from gfc_verify.laws.common import hold_plan
    from gfc_verify.model import LinearModel

    model = LinearModel.from_parameters(TAU_V, TS, v_max=(15.0,) * 3, u_max=(15.0,) * 3)
    z0 = np.array([0.0, 0, 0, 2, -1.5, 0.5])
    _, z = hold_plan(model, z0, 5)
    return float(np.linalg.norm(z[-1, :3] - z0[:3]))


def l5_1() -> float:
    p_i, p_j, R = np.zeros(3), np.array([2.0, -3.0, 1.5]), 0.5
    return float((np.linalg.norm(p_i - p_j) - 2 * R) / 2)


def l8_1() -> float:
    from gfc_verify.problems.p4_follower_member import nu_root

    return float(nu_root(4.0, np.array([3.0]), 0.02, np.array([5 - 1]))[0])


def _wilson_upper(z: float, n: int = 50) -> float:  # 0 failures in n: p_hat = 0
    return (z * z / (2 * n) + z * math.sqrt(z * z / (4 * n * n))) / (1 + z * z / n)


def l11_1() -> tuple[float, float]:
    """z = 1.96 (the rounded quantile) and the exact 97.5 % quantile: both right."""
    return _wilson_upper(1.96), _wilson_upper(NormalDist().inv_cdf(0.975))


#: exercise -> (kind, the expected values); a tuple of kinds for a ``"tuple"`` key
ANSWERS = {
    "L0.1": ("word", lambda: (l0_1(),)),
    "L1.1": (("integer", "number"), lambda: (l1_1(),)),
    "L1.3": (("integer", "number"), lambda: (l1_3(),)),
    "L2.1": ("number", lambda: (l2_1(),)),
    "L2.2": ("number", lambda: (l2_2(),)),
    "L3.2": ("number", lambda: (l3_2(),)),
    "L4.1": ("number", lambda: (l4_1(),)),
    "L5.1": ("number", lambda: (l5_1(),)),
    "L8.1": ("number", lambda: (l8_1(),)),
    "L11.1": ("number", l11_1),
}


def make_keys() -> str:
    """The ``KEYS`` literal of ``gfc_verify/teach_keys.py``, with fresh salts."""
    from gfc_verify.teach_keys import make_key

    lines = ["#: exercise -> its keys (any one matches a right answer); made by",
             "#: ``python -m tests.teach_answers``, checked by tests/test_teach.py",
             "KEYS: dict[str, tuple[Key, ...]] = {"]
    for ex, (kind, values) in ANSWERS.items():
        lines.append(f'    "{ex}": (')
        for v in values():
            k = (make_key(ex, v, "tuple", parts=kind) if isinstance(kind, tuple)
                 else make_key(ex, v, kind))
            lines += [f'        Key(kind="{k.kind}", exponent={k.exponent}, salt="{k.salt}",']
            if k.parts:
                spec = ", ".join(f'("{kind}", {e})' for kind, e in k.parts)
                lines += [f'            digest="{k.digest}",', f"            parts=({spec})),"]
            else:
                lines += [f'            digest="{k.digest}"),']
        lines.append("    ),")
    lines.append("}")
    return "\n".join(lines)


if __name__ == "__main__":
    print(make_keys())
