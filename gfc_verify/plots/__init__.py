"""Figures 2-11 of the paper, drawn from recorded runs.

Figures 2-5 (Section 4.1) are drawn for every run; Figures 6-11 (Section
4.2, leaders and followers) additionally for a run with followers, and
their two-strategy overlays (Figs. 7-10 draw one strategy solid and the
other dashed) for a comparison of runs (:func:`save_compare_figures`).

Plotting never solves or simulates: every function takes a
:class:`~gfc_verify.trace.Trace` and the
:class:`~gfc_verify.scenario.schema.Scenario` it was run on (and optionally
the :class:`~gfc_verify.metrics.LeaderMetrics` already computed from them)
and returns a :class:`matplotlib.figure.Figure`.  Figures are built on
``Figure`` directly rather than through ``pyplot``: no global figure
manager, no GUI backend, and safe to call from worker threads or processes;
``savefig`` renders PNGs with Agg.

All figures are sized for print (7 x 5 in, 150 dpi, fonts >= 9 pt) and use
the tab10 palette together with line styles and markers, so that series
stay distinguishable without colour.  A run with ``--set`` overrides is
marked "MODIFIED SCENARIO" in every title.

The package: :mod:`~gfc_verify.plots.style` (print style and the pieces
every figure shares), :mod:`~gfc_verify.plots.run` (Figs. 2-5),
:mod:`~gfc_verify.plots.swarm` (Figs. 6-11), :mod:`~gfc_verify.plots.compare`
(the overlays) and :mod:`~gfc_verify.plots.save` (the PNG files).  Every
public name is importable from ``gfc_verify.plots``.
"""

from gfc_verify.plots import compare, run, save, style, swarm
from gfc_verify.plots.compare import *  # noqa: F403
from gfc_verify.plots.run import *  # noqa: F403
from gfc_verify.plots.save import *  # noqa: F403
from gfc_verify.plots.style import *  # noqa: F403
from gfc_verify.plots.swarm import *  # noqa: F403

# every public name of the submodules, as each one's __all__ lists it: a name is
# exported here by adding it there
__all__ = []
__all__ += style.__all__
__all__ += run.__all__
__all__ += swarm.__all__
__all__ += compare.__all__
__all__ += save.__all__
