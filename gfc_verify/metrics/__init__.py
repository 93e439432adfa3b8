"""Performance metrics of Section 4.1: distances, errors and settling times.

The paper judges a run by four quantities, eq. (45)-(48):

* d_ij_min, the smallest inter-UAV distance over the run, eq. (45), to be
  compared with 2R;
* d_obs_min, the smallest UAV-obstacle distance, eq. (46), to be compared
  with R + r_s;
* the formation error e_f(k), eq. (47), and the tracking error e_t(k),
  eq. (48), whose entry times into the bands of Table 2 (1 m per pair and
  1 m per UAV) are reported as t_f and t_t.

Section 4.2 splits the swarm into a leader layer and groups of followers
and judges it by the layered errors (51)-(57); :func:`swarm_metrics`
computes them, their settling times and convergence (see
:class:`Convergence`), the minimum distances per role pair and the cost
J* per layer and group (Figs. 6-11).  :func:`metrics_for` is the report's
``metrics`` entry for any scenario.

Everything here is pure numpy on arrays taken from a
:class:`~gfc_verify.trace.Trace`; nothing solves or simulates.  Positions
``p`` are the first three state components, ``p = z[..., 0:3]`` = (x, y, h).

The package: :mod:`~gfc_verify.metrics.run` (Section 4.1, every run) and
:mod:`~gfc_verify.metrics.swarm` (Section 4.2); the tail test of
:class:`Convergence` is :mod:`gfc_verify.convergence_evidence`, shared with
the convergence claim.  Every public name is importable from
``gfc_verify.metrics``.
"""

from gfc_verify.convergence_evidence import Convergence, convergence
from gfc_verify.metrics import run, swarm
from gfc_verify.metrics.run import *  # noqa: F403
from gfc_verify.metrics.swarm import *  # noqa: F403
from gfc_verify.tolerances import CONVERGENCE_TAIL, TREND_TOLERANCE

# every public name of the submodules, as each one's __all__ lists it: a name is
# exported here by adding it there
__all__ = ["CONVERGENCE_TAIL", "TREND_TOLERANCE", "Convergence", "convergence"]
__all__ += run.__all__
__all__ += swarm.__all__
