"""Hypothesis strategies (and a seeded sampler) that build valid scenarios by construction.

A :class:`ScenarioSpace` is a frozen table of documented ranges: how many
agents, obstacles and steps, the horizon N, the model and controller
parameters of eq. (1)-(3) and (7)-(8), the safety radius R, and which
obstacle motions, topologies, references and control laws may occur.
:func:`scenarios` turns it into a Hypothesis strategy of
:class:`~gfc_verify.scenario.Scenario` objects; :func:`sample_scenario`
draws the same kind of scenario from a seed, for sweeps.

Validity by construction
------------------------
Nothing is filtered.  Every drawn scenario satisfies the loader's rules
(``gfc_verify/scenario/SCHEMA.md``) because of how it is built:

* agents start on a grid in the y-z plane whose cells are
  ``2R + spacing + 4*jitter`` apart, and each coordinate is jittered by at
  most ``jitter``; two jitters differ by at most ``2*sqrt(3)*jitter < 4*jitter``
  in norm, so initial positions are at least ``2R + spacing`` apart, which
  is eq. (9) with room;
* the formation offsets d_ir of eq. (8) form a grid in the x-y plane with
  cells ``2R + spacing`` apart, assigned to the agents by a permutation;
* initial velocities are within ``min(v_max, u_max)`` componentwise, so
  z_i(0) is in Z_i and the k = 0 hold plan is in U_i;
* obstacle axes start at least ``R + r_s + 0.5`` m ahead (in x) of every
  agent, so no UAV starts inside a threat zone; moving obstacles follow
  ``x0 + v*t`` or ``y0 + A*sin(w*t)``, written in the whitelist grammar of
  :mod:`gfc_verify.scenario.expr`, finite with finite derivative everywhere.

Each drawn scenario is still exported and re-read through
:func:`~gfc_verify.scenario.loads_scenario`, so a construction bug would
surface as a :class:`~gfc_verify.scenario.ScenarioError`, never as an
invalid scenario reaching the simulator.

Shrinking
---------
Every number is an integer multiple of a round quantum (0.1 m for R, 0.05 s
for Ts, ...), drawn as an integer offset from a shrink target: counts shrink
to the lower end of their range (fewer agents, obstacles, steps, a shorter
horizon), parameters to the paper's Section 4.1 value (``NOMINAL``) clipped
into the range, jitters and velocities to 0, and each choice to the first
option listed in the space.  A shrunk counterexample therefore differs from
the paper's setting only where it has to.

The law dimension
-----------------
Each scenario's law is drawn from ``space.laws`` (first entry = shrink
target).  ``"leader"``: every UAV runs Algorithm 1 (Problem 2) and the
``agents`` range applies.  ``"member"`` or ``"group"``: follower groups run
Algorithm 2 (Problems 3-4) or 3 (Problems 3 and 5), i.e.
``controller.strategy``; ``groups`` groups, each of one leader and
``followers`` followers, at most :data:`MAX_FOLLOWER_AGENTS` UAVs in all.
Follower scenarios are valid by construction too:

* group m is led by UAV m; the leaders' offsets d_mr lie on a line across
  the flight direction ``5*(2R + spacing)`` apart, and the followers'
  offsets d_irm are the first slots of a pattern of :data:`SLOT_PATTERNS`,
  in multiples of ``2R + spacing``, all behind or abreast of the leader
  (x <= 0, so the obstacle clearance above still holds) and within
  ``2*(2R + spacing)`` of it laterally: every two desired positions are at
  least ``2R + spacing`` apart;
* each UAV starts on its desired position (relative to the origin), each
  coordinate jittered by at most ``min(jitter, spacing/4)``; two jitters
  differ by at most ``2*sqrt(3)*spacing/4 < spacing`` in norm, so the start
  positions keep more than 2R apart, eq. (9);
* ``topology.neighbours`` is ``"groups"`` (epsilon^4 of eq. (50)), and
  beta, gamma and N_f are drawn in their ranges: gamma within [0.05, 0.95],
  strictly inside (0, 1) as (30) needs, and N_f >= 2.

The adversary's features
------------------------
Four options, off in the default space, build scenarios of the regimes an
adversary attacks; each is drawn after everything else, and only when its
range is not ``(0, 0)``, so a space without them draws exactly what it drew
before they existed.  Each keeps validity by construction:

* ``swaps`` (leader law): agents 2p and 2p+1 take each other's start
  position as formation target at t = 0 (head-on pairs), every other agent
  its own start; the targets are a permutation of the starts, which keep
  ``2R + spacing`` apart;
* ``corridor``: two static walls of touching cylinders along x, their axes
  ``R + r_s + 0.5`` m beyond the outermost start or desired lateral position,
  so no UAV starts in a threat zone;
* ``references = ["spike"]``: a straight reference whose input is
  ``u_max + spike`` for one sample k >= 1 (outside U_i: the loader accepts
  any reference, the variants' hypotheses judge it); ``["cruise"]``: a
  straight reference at exactly ``min(v_max, u_max)``;
* ``cross_edges`` (follower laws, two groups or more): symmetric formation
  edges between followers of different groups, added to the communication
  graph too, so that only the ``within_group`` graph condition is broken.

Shrinking goes to the leader law, one group, the fewest followers, the first
slot pattern and the paper's beta = 1, gamma = 0.9 (Section 4.1) and
N_f = 3 (Section 4.2).

The package: :mod:`~gfc_verify.strategies.space` (the space and its file)
and :mod:`~gfc_verify.strategies.draw` (the construction and its two sources
of randomness).  Every public name is importable from
``gfc_verify.strategies``.
"""

from gfc_verify.strategies import draw, space
from gfc_verify.strategies.draw import *  # noqa: F403
from gfc_verify.strategies.space import *  # noqa: F403

# every public name of the submodules, as each one's __all__ lists it: a name is
# exported here by adding it there
__all__ = []
__all__ += space.__all__
__all__ += draw.__all__
