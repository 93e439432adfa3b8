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
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib import colormaps, rc_context
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch
from matplotlib.ticker import FixedLocator, Formatter, LogFormatter, NullLocator

from gfc_verify.metrics import (
    LeaderMetrics,
    MinDistance,
    SwarmMetrics,
    leader_metrics,
    obstacle_distances,
    pairwise_distances,
    swarm_metrics,
)

if TYPE_CHECKING:
    from gfc_verify.scenario.schema import Scenario
    from gfc_verify.trace import Trace

__all__ = [
    "FIGSIZE",
    "DPI",
    "FIGURE_FILES",
    "SWARM_FIGURE_FILES",
    "COMPARE_FIGURE_FILES",
    "RUN_LINESTYLES",
    "OverlayRun",
    "plot_trajectories_top",
    "plot_trajectories_3d",
    "plot_distances",
    "plot_errors",
    "plot_eta_cost",
    "plot_groups_top",
    "plot_swarm_distances",
    "plot_swarm_errors",
    "plot_cost_groups",
    "plot_compare_errors",
    "plot_compare_distances",
    "save_figures",
    "figure_names",
    "save_compare_figures",
]

#: Figure size in inches and resolution of the saved PNGs.
FIGSIZE = (7.0, 5.0)
# The 3-D box projects wider than tall: a lower figure (and a zoom) leave no
# empty band above and below it.
_FIGSIZE_3D = (7.0, 4.4)
DPI = 150

#: The files :func:`save_figures` writes, in order.
FIGURE_FILES = (
    "trajectories_top.png",
    "trajectories_3d.png",
    "distances.png",
    "errors.png",
    "eta_cost.png",
)

#: The files :func:`save_figures` adds, in order, when the scenario has followers.
SWARM_FIGURE_FILES = (
    "groups_top.png",
    "distances_swarm.png",
    "errors_swarm.png",
    "cost_groups.png",
)

#: The files :func:`save_compare_figures` writes, in order.
COMPARE_FIGURE_FILES = ("compare_errors.png", "compare_distances.png")

#: Line style of each run in a comparison, in order: the paper's Figs. 7-10
#: draw the member-level run solid and the group-level run dashed.
RUN_LINESTYLES = ("-", "--", ":", "-.")

# Print-legible text: nothing below 9 pt.
_RC = {
    "font.size": 10,
    "axes.titlesize": 10,
    "axes.labelsize": 10,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
    "legend.fontsize": 9,
    "figure.titlesize": 11,
    "axes.grid": True,
    "grid.alpha": 0.4,
}

# tab10 without its grey, which is reserved for obstacles and "all pairs", and
# without its red, which is reserved for limits (_LIMIT_COLOUR): no UAV's or
# obstacle's curve can be read as a threshold or the zero line.
_COLOURS = tuple(c for idx, c in enumerate(colormaps["tab10"].colors) if idx not in (3, 7))
_LINESTYLES = ("-", "--", "-.", ":")
# End markers, one per UAV.  None looks like a cross: crosses mark targets.
_MARKERS = ("o", "s", "^", "D", "v", "p", "h", "*", "<", ">")
#: Markers reserved for targets and final slots.
TARGET_MARKERS = ("x", "X", "+", "P")
# Fallback segments (the agent applied its assumed input after a failed solve):
# dotted, over a translucent band of the same colour, so they read at a glance.
_FALLBACK_STYLE = {"ls": (0, (1.0, 1.2)), "lw": 2.0}
_FALLBACK_BAND = {"lw": 6.0, "alpha": 0.25, "solid_capstyle": "round"}
FALLBACK_LABEL = "fallback (assumed input)"
#: ``gid`` of every drawn fallback piece (for tests and SVG readers).
FALLBACK_GID = "fallback"
_OBSTACLE_FILL = "0.45"
_OBSTACLE_RING = "0.8"
_LIMIT_COLOUR = "#d62728"  # constraint lines (2R, R + r_s, bands)
_MODIFIED_COLOUR = "#d62728"


def _colour(a: int) -> tuple[float, float, float]:
    return _COLOURS[a % len(_COLOURS)]


def _linestyle(a: int) -> str:
    return _LINESTYLES[a % len(_LINESTYLES)]


def _marker(a: int) -> str:
    return _MARKERS[a % len(_MARKERS)]


def _runs(flags: np.ndarray) -> list[tuple[int, int, bool]]:
    """Maximal runs ``(k0, k1, flag)`` of equal ``flags[k0:k1]``."""
    out: list[tuple[int, int, bool]] = []
    k0 = 0
    for k in range(1, len(flags) + 1):
        if k == len(flags) or flags[k] != flags[k0]:
            out.append((k0, k, bool(flags[k0])))
            k0 = k
    return out


def _fallback_flags(trace: Trace, a: int) -> np.ndarray:
    """Per step k (segment k -> k+1 of agent column ``a``): was the fallback applied?"""
    fb = getattr(trace, "fallback", None)
    if fb is None:
        return np.zeros(len(trace.t) - 1, dtype=bool)
    return np.asarray(fb, dtype=bool)[:, a]


def _plot_path(ax: Axes, coords: Sequence[np.ndarray], flags: np.ndarray, colour, lw: float,
               zorder: float = 2.0, label: str | None = None) -> Line2D:
    """A path drawn solid, with its fallback segments in :data:`_FALLBACK_STYLE`.

    ``coords`` are the K+1 samples per axis (2 or 3 arrays); segment k joins
    samples k and k+1 and is a fallback segment when ``flags[k]``.  Returns the
    first solid line (the legend's handle; a path entirely under fallback
    returns its first dotted piece).
    """
    first: Line2D | None = None
    runs = _runs(flags) if len(flags) else [(0, 0, False)]
    for k0, k1, fallback in runs:
        seg = [c[k0:k1 + 1] for c in coords]
        if fallback:
            ax.plot(*seg, color=colour, zorder=zorder - 0.1, **_FALLBACK_BAND)
            (line,) = ax.plot(*seg, color=colour, zorder=zorder, gid=FALLBACK_GID,
                              **_FALLBACK_STYLE)
        else:
            (line,) = ax.plot(*seg, color=colour, lw=lw, zorder=zorder)
        if first is None or (not fallback and first.get_linestyle() != "-"):
            first = line
    assert first is not None
    if label is not None:
        first.set_label(label)
    return first


def _fallback_handle(trace: Trace) -> list[Line2D]:
    """The legend entry for fallback segments, if the run has any."""
    fb = getattr(trace, "fallback", None)
    if fb is None or not np.asarray(fb, dtype=bool).any():
        return []
    return [Line2D([], [], color="0.3", label=FALLBACK_LABEL, **_FALLBACK_STYLE)]


def _end_handle(a: int, colour, lw: float, label: str) -> Line2D:
    """A UAV's legend entry: its line with its own end marker, as drawn."""
    return Line2D([], [], color=colour, lw=lw, marker=_marker(a), ms=6, label=label)


@contextmanager
def _figure(nrows: int = 1, *, projection: str | None = None,
            figsize: tuple[float, float] = FIGSIZE) -> Iterator[tuple[Figure, list[Axes]]]:
    # Fonts and grid are read when artists are created, so the whole drawing
    # happens inside the rc context; the global rcParams are left untouched.
    with rc_context(_RC):
        fig = Figure(figsize=figsize, dpi=DPI, layout="constrained")
        if projection is None:
            axes = list(np.atleast_1d(fig.subplots(nrows, 1, sharex=True)))
        else:
            axes = [fig.add_subplot(projection=projection)]
        yield fig, axes


def _plain(text: object) -> str:
    """User text (an obstacle name, an override, a run label) drawn as itself: every ``$``
    escaped, so that matplotlib never parses it as mathtext (a malformed formula would
    raise and abort the figures, a well-formed one would render as math)."""
    return str(text).replace("$", r"\$")


def _clip(text: str, width: int) -> str:
    # Keep the title on the page.
    return text if len(text) <= width else text[:width - 3] + "..."


#: Characters of an obstacle's name shown in a figure (labels and legends): a
#: longer name would push the legend off the page.  The report has the full name.
_NAME_WIDTH = 16
#: ``gid`` of the obstacle name and time labels of the top views.
_NAME_GID, _TIME_GID = "obstacle-name", "obstacle-time"


def _short_name(name: str) -> str:
    # clipped to the legend's width, then escaped like all user text
    return _plain(_clip(str(name), _NAME_WIDTH))


def _declutter_times(fig: Figure, ax: Axes) -> None:
    """Hide each moving obstacle's time label that would overprint a label already shown.

    In a short run the start, middle and end discs nearly coincide and so
    would their labels; the names are always shown, then the time labels
    in drawing order while they fit.
    """
    texts = [t for t in ax.texts if t.get_gid() in (_NAME_GID, _TIME_GID)]
    if not any(t.get_gid() == _TIME_GID for t in texts):
        return
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = fig.canvas if hasattr(fig.canvas, "get_renderer") else FigureCanvasAgg(fig)
    canvas.draw()  # fixes the layout and the data limits (aspect, datalim)
    renderer = canvas.get_renderer()
    shown = [t.get_window_extent(renderer) for t in texts if t.get_gid() == _NAME_GID]
    for text in texts:
        if text.get_gid() != _TIME_GID:
            continue
        box = text.get_window_extent(renderer)
        if any(box.overlaps(other) for other in shown):
            text.set_visible(False)
        else:
            shown.append(box)


def _suptitle(fig: Figure, line: str, mark: str | None) -> None:
    """``line`` as the figure title, with ``mark`` (a modified run) below it in red bold."""
    if mark is None:
        fig.suptitle(line)
    else:
        fig.suptitle(f"{line}\n{mark}", color=_MODIFIED_COLOUR, fontweight="bold")


def _title(fig: Figure, text: str, scenario: Scenario, modified: bool, title_suffix: str,
           overrides: Sequence[str]) -> None:
    detail = _plain(_clip(", ".join(overrides), 70))
    mark = "MODIFIED SCENARIO" + (f" (--set {detail})" if detail else "")
    _suptitle(fig, f"{text}: {_plain(scenario.name)}{title_suffix}",
              mark if modified else None)


def _positions(trace: Trace) -> np.ndarray:
    return np.asarray(trace.z, dtype=float)[..., 0:3]


def _targets(trace: Trace, scenario: Scenario) -> np.ndarray:
    """p_r(k) + d_ir, shape (K+1, n, 3): where each UAV should be."""
    offsets = np.array([scenario.absolute_offset(int(i)) for i in trace.agent_ids], dtype=float)
    return np.asarray(trace.z_r, dtype=float)[:, None, 0:3] + offsets[None]


def _is_moving(centres: np.ndarray) -> bool:
    return bool(np.ptp(centres, axis=0).max() > 0.0)


def _snapshots(n_samples: int) -> list[int]:
    """Start, middle and end sample indices, without duplicates."""
    return sorted({0, (n_samples - 1) // 2, n_samples - 1})


def _obstacle_track(trace: Trace, s: int) -> tuple[np.ndarray, bool, list[int]]:
    """Obstacle s's axis (x, y) per sample, whether it moves, and the samples to draw it at.

    A moving obstacle is drawn at the start, middle and end of the run, a
    static one once.
    """
    centres = np.asarray(trace.obstacle_centres, dtype=float)[:, s]
    moving = _is_moving(centres)
    return centres, moving, _snapshots(len(centres)) if moving else [0]


def _limits_legend(R: float, radii: np.ndarray) -> list[Patch]:
    r = ", ".join(f"{v:g}" for v in np.unique(radii))
    return [
        Patch(facecolor=_OBSTACLE_FILL, edgecolor="k", label=f"obstacle, $r_s$ = {r} m"),
        Patch(facecolor=_OBSTACLE_RING, edgecolor="0.5", linestyle="--",
              label=f"$r_s + R$ (R = {R:g} m)"),
    ]


def _draw_obstacles_top(ax: Axes, trace: Trace, scenario: Scenario) -> None:
    """Obstacle discs r_s, rings r_s + R, moving axes and names, in the (x, y) plane."""
    R = scenario.controller.R
    for s, o in enumerate(scenario.obstacles):
        centres, moving, shots = _obstacle_track(trace, s)
        for rank, k in enumerate(shots):
            # Later snapshots fade so the direction of motion reads at a glance.
            alpha = 0.85 - 0.5 * rank / max(len(shots) - 1, 1)
            ax.add_patch(Circle(centres[k], o.radius + R, fc=_OBSTACLE_RING, ec="0.5",
                                ls="--", lw=0.8, alpha=alpha, zorder=1))
            ax.add_patch(Circle(centres[k], o.radius, fc=_OBSTACLE_FILL, ec="k", lw=0.8,
                                alpha=alpha, zorder=1.5))
        # time labels: start and end first, so those are the ones kept when the
        # labels crowd (_declutter_times)
        for k in (shots[0], shots[-1], *shots[1:-1]) if moving else ():
            ax.text(centres[k, 0] + o.radius + R, centres[k, 1], f" t = {trace.t[k]:.1f} s",
                    ha="left", va="center", fontsize=9, gid=_TIME_GID)
        if moving:
            ax.plot(centres[:, 0], centres[:, 1], color="k", ls=":", lw=1.2)
        # Names go above the disc: at print scale they are wider than it.
        ax.text(centres[0, 0], centres[0, 1] + o.radius + R, _short_name(o.name), ha="center",
                va="bottom", fontsize=9, fontweight="bold", gid=_NAME_GID)


def _obstacle_handles(trace: Trace, scenario: Scenario) -> list[Line2D | Patch]:
    """Legend entries for what :func:`_draw_obstacles_top` drew."""
    handles: list[Line2D | Patch] = []
    if scenario.obstacles:
        handles += _limits_legend(scenario.controller.R,
                                  np.array([o.radius for o in scenario.obstacles]))
    if any(_obstacle_track(trace, s)[1] for s in range(len(scenario.obstacles))):
        handles.append(Line2D([], [], color="k", ls=":", label="moving obstacle axis"))
    return handles


def plot_trajectories_top(trace: Trace, scenario: Scenario, *, modified: bool = False,
                          title_suffix: str = "") -> Figure:
    """Top view (x, y) of the realised paths, as Fig. 2(b).

    Each UAV's path runs from an open circle (start) to its own filled
    marker (end, shown with the UAV in the legend; never a cross); its target
    p_r(k) + d_ir is dashed, ending in a cross.  Steps where the agent applied
    its fallback (``trace.fallback``: the solve failed and it flew its assumed
    input) are dotted over a translucent band, with a legend entry.  Obstacles
    are filled discs of radius r_s with a lighter ring out to r_s + R (the
    UAV centre must stay outside the ring); a moving obstacle's axis path
    is dotted, with its disc drawn at the start, middle and end of the run.

    Parameters
    ----------
    trace : Trace
        The run; uses ``t``, ``z``, ``z_r``, ``agent_ids``, ``obstacle_centres``.
    scenario : Scenario
        Supplies the offsets d_ir, R and the obstacles.
    modified : bool
        Mark the title "MODIFIED SCENARIO".
    title_suffix : str
        Appended to the scenario name in the title.

    Returns
    -------
    Figure
    """
    p, target = _positions(trace), _targets(trace, scenario)
    with _figure() as (fig, (ax,)):
        handles: list[Line2D | Patch] = []
        for a, i in enumerate(trace.agent_ids):
            c = _colour(a)
            _plot_path(ax, (p[:, a, 0], p[:, a, 1]), _fallback_flags(trace, a), c, 1.6)
            ax.plot(p[0, a, 0], p[0, a, 1], marker="o", mfc="white", mec=c, ms=6, ls="none")
            ax.plot(p[-1, a, 0], p[-1, a, 1], marker=_marker(a), color=c, ms=7, ls="none")
            ax.plot(target[:, a, 0], target[:, a, 1], color=c, lw=1.0, ls="--")
            ax.plot(target[-1, a, 0], target[-1, a, 1], marker="x", color=c, ms=8, mew=2,
                    ls="none")
            handles.append(_end_handle(a, c, 1.6, f"UAV {int(i)}"))
        _draw_obstacles_top(ax, trace, scenario)
        handles += [
            Line2D([], [], color="k", marker="o", mfc="white", ls="none", label="start (open)"),
            Line2D([], [], color="none", label="end (filled, as above)"),
            Line2D([], [], color="k", ls="--", marker="x", label=r"target $p_r + d_{ir}$"),
        ]
        handles += _fallback_handle(trace)
        handles += _obstacle_handles(trace, scenario)
        ax.legend(handles=_capped(handles, len(handles) - len(trace.agent_ids)),
                  loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal", adjustable="datalim")
        _title(fig, "Top view of trajectories (Fig. 2b)", scenario, modified, title_suffix,
               trace.overrides)
        _declutter_times(fig, ax)
    return fig


def _cylinder(ax: Axes, centre: np.ndarray, radius: float, h_min: float, h_max: float,
              alpha: float) -> None:
    theta = np.linspace(0.0, 2.0 * np.pi, 41)
    x = centre[0] + radius * np.cos(theta)
    y = centre[1] + radius * np.sin(theta)
    h = np.array([h_min, h_max])
    ax.plot_surface(np.tile(x, (2, 1)), np.tile(y, (2, 1)), np.repeat(h[:, None], theta.size, 1),
                    color=_OBSTACLE_FILL, alpha=alpha, linewidth=0, shade=False)
    for level in h:  # rims keep the cylinder readable where the surface is faint
        ax.plot(x, y, np.full_like(x, level), color="k", lw=0.6, alpha=min(1.0, 2 * alpha))


def plot_trajectories_3d(trace: Trace, scenario: Scenario, *, modified: bool = False,
                         title_suffix: str = "") -> Figure:
    """Three-dimensional paths with the obstacles as cylinders, as Fig. 2(a).

    Static obstacles are drawn as vertical cylinders of radius r_s over
    [h_min, h_max]; a moving one at the start, middle and end of the run,
    fainter with time.  The height axis is stretched (the box is not to
    scale) because the swarm's height range is small beside its x-y range.

    Parameters
    ----------
    trace, scenario, modified, title_suffix
        As for :func:`plot_trajectories_top`.

    Returns
    -------
    Figure
    """
    p, target = _positions(trace), _targets(trace, scenario)
    with _figure(projection="3d", figsize=_FIGSIZE_3D) as (fig, (ax,)):
        for a, _i in enumerate(trace.agent_ids):
            c = _colour(a)
            _plot_path(ax, (p[:, a, 0], p[:, a, 1], p[:, a, 2]), _fallback_flags(trace, a), c,
                       1.6)
            ax.plot([p[0, a, 0]], [p[0, a, 1]], [p[0, a, 2]], marker="o", mfc="white", mec=c,
                    ls="none")
            ax.plot([p[-1, a, 0]], [p[-1, a, 1]], [p[-1, a, 2]], marker=_marker(a), color=c,
                    ls="none")
            ax.plot(target[:, a, 0], target[:, a, 1], target[:, a, 2], color=c, lw=1.0,
                    ls="--")
            ax.plot([target[-1, a, 0]], [target[-1, a, 1]], [target[-1, a, 2]], marker="x",
                    color=c, mew=2, ls="none")
        for s, o in enumerate(scenario.obstacles):
            centres, _, shots = _obstacle_track(trace, s)
            for rank, k in enumerate(shots):
                _cylinder(ax, centres[k], o.radius, o.h_min, o.h_max,
                          alpha=0.35 if rank == 0 else 0.12)
            ax.text(centres[0, 0], centres[0, 1], o.h_max, f" {_short_name(o.name)}", fontsize=9)
        # Scale x and y equally (over the limits autoscaling chose, obstacles
        # included); give height a visible share of the box.
        span_x, span_y = np.ptp(ax.get_xlim3d()), np.ptp(ax.get_ylim3d())
        span_xy = max(span_x, span_y)
        ax.set_box_aspect((max(span_x, 0.05 * span_xy), max(span_y, 0.05 * span_xy),
                           0.35 * span_xy), zoom=1.2)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("h (m)")
        handles: list[Line2D | Patch] = [_end_handle(a, _colour(a), 1.6, f"UAV {int(i)}")
                                         for a, i in enumerate(trace.agent_ids)]
        handles.append(Line2D([], [], color="k", ls="--", marker="x", label="target"))
        handles += _fallback_handle(trace)
        if scenario.obstacles:
            handles.append(Patch(facecolor=_OBSTACLE_FILL, alpha=0.5, label="obstacle $r_s$"))
        fig.legend(handles=_capped(handles, len(handles) - len(trace.agent_ids)),
                   loc="outside lower center", ncols=5)
        _title(fig, "Three-dimensional trajectories (Fig. 2a)", scenario, modified,
               title_suffix, trace.overrides)
        _fill_3d(fig, ax)
    return fig


def _fill_3d(fig: Figure, ax: Axes) -> None:
    """Grow the 3-D axes over the empty band the layout leaves around its projected box.

    The constrained layout reserves the axes' whole square; the box, its
    ticks and labels fill less of it.  After one layout pass the layout is
    frozen and the axes scaled and moved so that what it draws spans the
    height between the title and the legend (and never the width beyond
    the figure).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = fig.canvas if hasattr(fig.canvas, "get_renderer") else FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    to_fig = fig.transFigure.inverted()
    top = min((t.get_window_extent(renderer).transformed(to_fig).y0
               for t in [fig._suptitle] if t is not None), default=1.0) - 0.01
    bottom = max((lg.get_window_extent(renderer).transformed(to_fig).y1
                  for lg in fig.legends), default=0.0) + 0.01
    # What the box, its ticks and labels draw: the non-white pixels between the
    # title and the legend, across the whole width (labels may reach beyond
    # the axes' square; the square itself is drawn or not).
    from matplotlib.transforms import Bbox

    rgba = np.asarray(canvas.buffer_rgba())
    h_px, w_px = rgba.shape[:2]
    r0, r1 = int(h_px * (1.0 - top)), int(h_px * (1.0 - bottom))
    inked = np.nonzero((rgba[r0:r1, :, :3] < 250).any(axis=2))
    if not inked[0].size:
        return
    rows, cols = inked
    content = Bbox.from_extents(cols.min() / w_px, 1.0 - (r0 + rows.max() + 1) / h_px,
                                (cols.max() + 1) / w_px, 1.0 - (r0 + rows.min()) / h_px)
    pos = ax.get_position()
    scale = min((top - bottom) / content.height, 0.98 / content.width)
    if scale <= 1.0:
        return
    fig.set_layout_engine("none")
    # scale about the content's centre, then centre it in the free height
    cx, cy = (content.x0 + content.x1) / 2, (content.y0 + content.y1) / 2
    width, height = pos.width * scale, pos.height * scale
    x0 = 0.5 - (cx - pos.x0) * scale
    y0 = (top + bottom) / 2 - (cy - pos.y0) * scale
    ax.set_position((x0, y0, width, height))


def _log_if_positive(ax: Axes, *values: np.ndarray | float) -> None:
    # Distances and errors span decades (a few metres near a limit, tens or
    # hundreds far from it); a log axis keeps the margin to the limit
    # readable.  Zero or NaN values (a collision, an exact formation, a gap
    # in the data) keep the axis linear.
    flat = np.concatenate([np.ravel(v) for v in values])
    if flat.size and np.all(np.isfinite(flat)) and flat.min() > 0:
        _plain_log_axis(ax)
    else:
        ax.set_ylim(bottom=0.0)


def _tick_text(v: float, powers: bool) -> str:
    """A tick label: 0, a plain number, or (``powers``) m x 10^e in mathtext."""
    if v == 0:
        return "0"
    if not powers:
        return f"{v:g}"
    e = int(np.floor(np.log10(abs(v)) + 1e-9))
    m = float(f"{abs(v) / 10.0 ** e:.3g}")
    body = f"10^{{{e}}}" if m == 1 else f"{m:g}\\times10^{{{e}}}"
    return f"${'-' if v < 0 else ''}{body}$"


class _UniformTicks(Formatter):
    """Every tick label of one axis in one format.

    Plain numbers (2, 5, 20 m read faster than 2 x 10^0 in print) unless a
    visible tick, major or minor, would need an exponent (``:g`` writes
    100000 but 1e+06, beside a 0): then all of them as powers of ten.
    ``inner`` (a LogFormatter for minor ticks) decides which ticks are
    labelled at all.
    """

    def __init__(self, inner: Formatter | None = None) -> None:
        self.inner = inner

    def set_axis(self, axis) -> None:
        super().set_axis(axis)
        if self.inner is not None:
            self.inner.set_axis(axis)

    def set_locs(self, locs) -> None:
        super().set_locs(locs)
        if self.inner is not None:
            self.inner.set_locs(locs)

    def _powers(self) -> bool:
        lo, hi = sorted(self.axis.get_view_interval())
        locs = np.concatenate([self.axis.get_majorticklocs(), self.axis.get_minorticklocs()])
        mag = np.abs(locs[(locs >= lo) & (locs <= hi) & (locs != 0)])
        return bool(mag.size) and bool(((mag >= 1e5) | (mag < 1e-3)).any())

    def __call__(self, x, pos=None) -> str:
        if self.inner is not None and not self.inner(x, pos):
            return ""
        return _tick_text(x, self._powers())


def _plain_log_axis(ax: Axes) -> None:
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(_UniformTicks())
    ax.yaxis.set_minor_formatter(_UniformTicks(
        LogFormatter(labelOnlyBase=False, minor_thresholds=(2, 0.5))))


#: Legend entries drawn at most; a swarm's per-UAV entries beyond it become one
#: "... and n more" line, so the legend stays on the page (swarm-100).
_MAX_LEGEND_ENTRIES = 24


def _capped(handles: list, tail: int = 0) -> list:
    """At most :data:`_MAX_LEGEND_ENTRIES` entries: the first ones, a count of those left
    out, and the last ``tail`` (the entries that explain the symbols)."""
    if len(handles) <= _MAX_LEGEND_ENTRIES:
        return handles
    keep = max(_MAX_LEGEND_ENTRIES - 1 - tail, 1)
    left_out = len(handles) - tail - keep
    return [*handles[:keep], Line2D([], [], color="none", label=f"... and {left_out} more"),
            *handles[len(handles) - tail:]]


def _side_legend(ax: Axes, handles=None, tail: int = 0, **kwargs) -> None:
    opts = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0}
    opts.update(kwargs)
    if handles is None:
        handles = ax.get_legend_handles_labels()[0]
    ax.legend(handles=_capped(list(handles), tail), **opts)


def _no_obstacles(ax: Axes) -> None:
    ax.text(0.5, 0.5, "no obstacles", transform=ax.transAxes, ha="center")


def _mark_d_ij_min(ax: Axes, t: np.ndarray, R: float, m: MinDistance | None) -> None:
    """The requirement 2R and, when known, where eq. (45) is attained."""
    ax.axhline(2 * R, color=_LIMIT_COLOUR, ls="--", lw=1.2, label=f"2R = {2 * R:g} m")
    if m is not None:
        ax.plot(t[m.k], m.value, marker="o", color="k", ls="none",
                label=f"$d_{{ij,min}}$ = {m.value:.3g} m\n(UAV {m.i}-{m.j}, "
                      f"t = {t[m.k]:.1f} s)")


def plot_distances(trace: Trace, scenario: Scenario, metrics: LeaderMetrics | None = None, *,
                   modified: bool = False, title_suffix: str = "") -> Figure:
    """Inter-UAV and UAV-obstacle distances over time, as Fig. 3.

    (a) every pair's distance (thin grey), the minimum over pairs, and the
    requirement 2R, with eq. (45) marked; (b) per obstacle, the minimum over
    UAVs of the distance to the obstacle's axis segment, against its
    requirement R + r_s, with eq. (46) marked.

    Parameters
    ----------
    trace, scenario, modified, title_suffix
        As for :func:`plot_trajectories_top`.
    metrics : LeaderMetrics, optional
        Computed by :func:`~gfc_verify.metrics.leader_metrics` if omitted.

    Returns
    -------
    Figure
    """
    metrics = leader_metrics(trace, scenario) if metrics is None else metrics
    p, t, R = _positions(trace), np.asarray(trace.t, dtype=float), scenario.controller.R
    n = p.shape[1]
    with _figure(2) as (fig, (ax_u, ax_o)):
        if n >= 2:
            iu, ju = np.triu_indices(n, k=1)
            pairs = pairwise_distances(p)[:, iu, ju]
            ax_u.plot(t, pairs, color="0.7", lw=0.6)
            ax_u.plot([], [], color="0.7", lw=0.6, label=r"$d_{ij}(k)$, all pairs")
            ax_u.plot(t, pairs.min(axis=1), color=_colour(0), lw=2.0,
                      label=r"$\min_{i<j}\ d_{ij}(k)$")
            _log_if_positive(ax_u, pairs, 2 * R)
        _mark_d_ij_min(ax_u, t, R, metrics.d_ij_min)
        ax_u.set_ylabel("distance (m)")
        ax_u.set_title("(a) between UAVs, eq. (45)", loc="left")
        _side_legend(ax_u)

        obstacles = scenario.obstacles
        if obstacles:
            d = obstacle_distances(p, trace.obstacle_centres, [o.h_min for o in obstacles],
                                   [o.h_max for o in obstacles]).min(axis=1)
            radii = np.array([o.radius for o in obstacles])
            shared = np.unique(radii).size == 1
            for s, o in enumerate(obstacles):
                c = _colour(s)
                ax_o.plot(t, d[:, s], color=c, ls=_linestyle(s), lw=1.5,
                          label=_short_name(o.name))
                if not shared:
                    ax_o.axhline(R + o.radius, color=c, ls="--", lw=0.9)
            if shared:
                ax_o.axhline(R + radii[0], color=_LIMIT_COLOUR, ls="--", lw=1.2,
                             label=f"$R + r_s$ = {R + radii[0]:g} m")
            else:
                ax_o.plot([], [], color="k", ls="--", lw=0.9, label="$R + r_s$ (own colour)")
            mo = metrics.d_obs_min
            if mo is not None:
                ax_o.plot(t[mo.k], mo.value, marker="o", color="k", ls="none",
                          label=f"$d_{{obs,min}}$ = {mo.value:.3g} m\n(UAV {mo.agent}, "
                                f"{_short_name(mo.name)}, t = {t[mo.k]:.1f} s)")
            _log_if_positive(ax_o, d, R + radii)
            _side_legend(ax_o)
        else:
            _no_obstacles(ax_o)
        ax_o.set_xlabel("t (s)")
        ax_o.set_ylabel("distance (m)")
        ax_o.set_title("(b) UAVs to obstacle axis segments (min over UAVs), eq. (46)",
                       loc="left")
        _title(fig, "Distances (Fig. 3)", scenario, modified, title_suffix, trace.overrides)
    return fig


def _band_and_settling(ax: Axes, band: float, band_label: str, settle: float | None,
                       name: str) -> None:
    """The error band and the settling time ``name`` into it (or that it never settled)."""
    ax.axhline(band, color=_LIMIT_COLOUR, ls="--", lw=1.2, label=band_label)
    if settle is None:
        ax.plot([], [], ls="none", label=f"${name}$: not settled")
    else:
        ax.axvline(settle, color="k", ls=":", lw=1.2, label=f"${name}$ = {settle:.2f} s")


def plot_errors(trace: Trace, scenario: Scenario, metrics: LeaderMetrics | None = None, *,
                modified: bool = False, title_suffix: str = "") -> Figure:
    """Formation and tracking errors with the Table 2 bands, as Fig. 4.

    Parameters
    ----------
    trace, scenario, modified, title_suffix
        As for :func:`plot_trajectories_top`.
    metrics : LeaderMetrics, optional
        Computed by :func:`~gfc_verify.metrics.leader_metrics` if omitted.

    Returns
    -------
    Figure
    """
    metrics = leader_metrics(trace, scenario) if metrics is None else metrics
    t = np.asarray(trace.t, dtype=float)
    n = len(trace.agent_ids)
    panels = (
        ("(a) formation error, eq. (47)", "e_f", metrics.e_f, metrics.band_f,
         metrics.t_formation, "t_f", n * (n - 1) // 2, "pairs"),
        ("(b) tracking error, eq. (48)", "e_t", metrics.e_t, metrics.band_t,
         metrics.t_tracking, "t_t", n, "UAVs"),
    )
    with _figure(2) as (fig, axes):
        for a, (ax, panel) in enumerate(zip(axes, panels, strict=True)):
            title, sym, e, band, settle, name, count, unit = panel
            ax.plot(t, e, color=_colour(a), lw=1.8, label=f"${sym}(k)$")
            per = f"{band / count:g} m \u00d7 {count} {unit}" if count else unit
            _band_and_settling(ax, band, f"band {band:g} m ({per})", settle, name)
            _log_if_positive(ax, e, band)
            if ax.get_yscale() == "log":
                # Three decades below the band are enough to see the approach;
                # a run that converges to round-off would otherwise squash
                # the band crossing into the top of the panel.
                ax.set_ylim(bottom=max(ax.get_ylim()[0], band * 1e-3))
            ax.set_ylabel(f"${sym}$ (m)")
            ax.set_title(title, loc="left")
            _side_legend(ax)
        axes[-1].set_xlabel("t (s)")
        _title(fig, "Formation and tracking errors (Fig. 4)", scenario, modified, title_suffix,
               trace.overrides)
    return fig


def _symlog_if_spread(ax: Axes, values: np.ndarray) -> None:
    # eta runs from thousands to round-off as the swarm converges: a linear
    # axis would hide every sign change late in the run, a log axis cannot
    # show the sign at all.  Symlog with a linear zone four decades below
    # the peak shows both, but only when the values span > 2 decades.
    finite = values[np.isfinite(values)]
    mag = np.abs(finite[finite != 0])
    if mag.size == 0 or mag.max() / mag.min() <= 100.0:
        return
    # A power of ten, so the ticks at +-linthresh sit a full decade from 0.
    linthresh = 10.0 ** np.ceil(np.log10(max(mag.min(), mag.max() * 1e-4)))
    ax.set_yscale("symlog", linthresh=linthresh)
    # Half a decade of headroom at the ends, and at least the linear zone
    # on either side of zero so the zero line never sits on the frame.
    ax.set_ylim(min(2.0 * finite.min(), -linthresh), max(2.0 * finite.max(), linthresh))
    ax.yaxis.set_major_locator(FixedLocator(_symlog_ticks(linthresh, *ax.get_ylim())))
    ax.yaxis.set_minor_locator(NullLocator())
    ax.yaxis.set_major_formatter(_UniformTicks())


def _symlog_ticks(linthresh: float, lo: float, hi: float, max_per_side: int = 4) -> list[float]:
    """Decade ticks of a symlog axis without +-linthresh, whose labels would crowd 0.

    The linear zone around 0 is one decade tall on screen: the labels of 0,
    +linthresh and -linthresh would overlap there, so only 0 is labelled
    inside it; outside, every decade (or every other one, at most
    ``max_per_side`` per sign).
    """
    e0 = int(round(np.log10(linthresh)))
    ticks = [0.0]
    for sign, end in ((1.0, hi), (-1.0, lo)):
        if abs(end) <= linthresh:
            continue
        decades = list(range(e0 + 1, int(np.floor(np.log10(abs(end)))) + 1))
        step = max(1, -(-len(decades) // max_per_side))
        ticks += [sign * 10.0 ** e for e in decades[::-1][::step]]
    return sorted(ticks)


def plot_eta_cost(trace: Trace, scenario: Scenario, *, modified: bool = False,
                  title_suffix: str = "") -> Figure:
    """eta_i*(k), eta_Sigma*(k) and J_Sigma*(k) over the steps, as Fig. 5.

    (a) eta_i(k) of eq. (21) per agent and their sum, with the zero line
    (Theorem 1 needs eta < 0); symmetric-log scale when the values span
    more than two decades.  (b) J_Sigma(k) = sum_i J_i(k), log scale when
    positive (it should decrease monotonically towards 0).

    Parameters
    ----------
    trace, scenario, modified, title_suffix
        As for :func:`plot_trajectories_top`.

    Returns
    -------
    Figure
    """
    eta, cost = np.asarray(trace.eta, dtype=float), np.asarray(trace.cost, dtype=float)
    t = np.asarray(trace.t, dtype=float)[: eta.shape[0]]  # eta(k), J(k): k = 0..K-1
    eta_sum, cost_sum = eta.sum(axis=1), cost.sum(axis=1)
    with _figure(2) as (fig, (ax_e, ax_j)):
        for a, i in enumerate(trace.agent_ids):
            ax_e.plot(t, eta[:, a], color=_colour(a), ls=_linestyle(a), lw=1.2,
                      label=rf"$\eta_{{{int(i)}}}^*$")
        ax_e.plot(t, eta_sum, color="k", lw=2.0, label=r"$\eta_\Sigma^*$")
        ax_e.axhline(0.0, color=_LIMIT_COLOUR, ls="--", lw=1.2, zorder=1.5,
                     label=r"0 ($\eta^* \leq 0$ needed)")
        _symlog_if_spread(ax_e, np.concatenate([eta.ravel(), eta_sum]))
        ax_e.set_ylabel(r"$\eta^*(k)$")
        ax_e.set_title(r"(a) $\eta_i^*(k)$, eq. (21), and $\eta_\Sigma^*(k)$", loc="left")
        # At most six rows, so the legend stays beside its own panel.
        _side_legend(ax_e, tail=2, ncols=-(-min(eta.shape[1] + 2, _MAX_LEGEND_ENTRIES) // 6))

        ax_j.plot(t, cost_sum, color=_colour(0), lw=1.8, label=r"$J_\Sigma^*(k)$")
        finite = cost_sum[np.isfinite(cost_sum)]
        if finite.size and finite.min() > 0:  # NaN steps (no cost known) are gaps
            _plain_log_axis(ax_j)
        ax_j.set_xlabel("t (s)")
        ax_j.set_ylabel(r"$J_\Sigma^*(k)$")
        ax_j.set_title(r"(b) $J_\Sigma^*(k)$, the sum of $J_i^*(k)$ over the agents", loc="left")
        _side_legend(ax_j)
        _title(fig, r"$\eta^*$ and cost function (Fig. 5)", scenario, modified, title_suffix,
               trace.overrides)
    return fig


# =================================================================== Section 4.2

_LEADER_LW = 2.6
_FOLLOWER_LW = 1.0
_ROLE_PAIR_LABELS = {
    "leader-leader": "leader-leader",
    "leader-follower": "leader-follower",
    "follower-follower": "follower-follower",
}
# Role series avoid "--", which marks limits (2R, R + r_s, bands) in every figure.
_ROLE_STYLES = ("-", "-.", ":")
# The minimum over all pairs always coincides with one role's curve, so it is
# drawn as a wide light band underneath rather than a line that hides it.
_ALL_PAIRS_STYLE = {"color": "0.72", "lw": 5.0, "solid_capstyle": "butt", "zorder": 1.5}


def _groups(scenario: Scenario, ids: np.ndarray) -> list[int]:
    return sorted({scenario.agent(int(i)).group for i in ids})


def _strategy_text(scenario: Scenario) -> str:
    return f"{scenario.controller.strategy}-level strategy"


def _positive_axis(ax: Axes, values: Sequence[np.ndarray], floor: float | None = None) -> None:
    # The layered errors span decades (hundreds of metres during the approach,
    # centimetres once in formation) and some are exactly zero (a group that
    # starts in its slots has e_f^follower(0) = 0): log when every value is
    # positive, symlog (linear below a small threshold, so zeros stay on the
    # axis) when some are zero, linear otherwise.
    flat = np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in values])
    flat = flat[np.isfinite(flat)]
    pos = flat[flat > 0]
    if flat.size == 0 or pos.size == 0 or flat.min() < 0:
        return
    if flat.min() > 0:
        _plain_log_axis(ax)
        if floor is not None:
            ax.set_ylim(bottom=max(ax.get_ylim()[0], floor))
        return
    low = max(pos.min(), floor if floor is not None else 0.0, pos.max() * 1e-6)
    linthresh = 10.0 ** np.floor(np.log10(low))
    ax.set_yscale("symlog", linthresh=linthresh, linscale=0.3)
    ax.set_ylim(bottom=0.0, top=2.0 * pos.max())
    ax.yaxis.set_major_formatter(_UniformTicks())


def plot_groups_top(trace: Trace, scenario: Scenario, *, modified: bool = False,
                    title_suffix: str = "") -> Figure:
    """Top view (x, y) of the swarm coloured by group, as Fig. 6.

    Each group has one colour; its leader's path is bold, its followers'
    thin.  Paths run from an open circle (start) to a filled marker labelled
    with the UAV id (end); a cross marks the final slot p_r + d_ir (leaders)
    or p_r + d_mr + d_irm (followers).  The common reference p_r (the
    escorted UAV of eq. (59)) is dash-dotted.  Obstacles are drawn as in
    :func:`plot_trajectories_top`.

    Parameters
    ----------
    trace, scenario, modified, title_suffix
        As for :func:`plot_trajectories_top`.

    Returns
    -------
    Figure
    """
    p, target = _positions(trace), _targets(trace, scenario)
    ids = np.asarray(trace.agent_ids)
    groups = _groups(scenario, ids)
    p_r = np.asarray(trace.z_r, dtype=float)[:, 0:3]
    with _figure() as (fig, (ax,)):
        fixed_reference = not _is_moving(p_r[:, 0:2])
        if fixed_reference:  # a line of length zero would draw nothing
            ax.plot(p_r[0, 0], p_r[0, 1], marker="*", color="k", ms=11, ls="none", zorder=2.5)
        else:
            ax.plot(p_r[:, 0], p_r[:, 1], color="k", ls="-.", lw=1.2, zorder=2.5)
        labels = []
        for a, i in enumerate(ids):
            spec = scenario.agent(int(i))
            leader = spec.role == "leader"
            c = _colour(groups.index(spec.group))
            # Leaders on top: their bold line must not hide under the followers'.
            z = 4 if leader else 3
            _plot_path(ax, (p[:, a, 0], p[:, a, 1]), _fallback_flags(trace, a), c,
                       _LEADER_LW if leader else _FOLLOWER_LW, zorder=z)
            ax.plot(p[0, a, 0], p[0, a, 1], marker="o", mfc="white", mec=c,
                    ms=6 if leader else 4, ls="none", zorder=z)
            ax.plot(p[-1, a, 0], p[-1, a, 1], marker="s" if leader else "o", color=c,
                    ms=7 if leader else 5, ls="none", zorder=z)
            ax.plot(target[-1, a, 0], target[-1, a, 1], marker="x", color=c, ms=6, mew=1.5,
                    ls="none", zorder=z)
            labels.append(ax.annotate(
                str(int(i)), (p[-1, a, 0], p[-1, a, 1]), xytext=(3, 3),
                textcoords="offset points", fontsize=9, color=c,
                fontweight="bold" if leader else "normal", zorder=5))
        _draw_obstacles_top(ax, trace, scenario)
        handles: list[Line2D | Patch] = []
        for rank, m in enumerate(groups):
            c = _colour(rank)
            lead = [int(i) for i in ids if scenario.agent(int(i)).group == m
                    and scenario.agent(int(i)).role == "leader"]
            foll = [int(i) for i in ids if scenario.agent(int(i)).group == m
                    and scenario.agent(int(i)).role == "follower"]
            if lead:
                handles.append(Line2D([], [], color=c, lw=_LEADER_LW,
                                      label=f"G{m}: leader {', '.join(map(str, lead))}"))
            if foll:
                handles.append(Line2D([], [], color=c, lw=_FOLLOWER_LW,
                                      label=f"G{m}: followers {', '.join(map(str, foll))}"))
        handles += [
            (Line2D([], [], color="k", marker="*", ms=9, ls="none",
                    label="reference $p_r$ (fixed point)") if fixed_reference else
             Line2D([], [], color="k", ls="-.", lw=1.2, label="reference $p_r$")),
            Line2D([], [], color="k", marker="o", mfc="white", ls="none", label="start (open)"),
            Line2D([], [], color="k", marker="o", ls="none",
                   label="end (filled, id)"),
            Line2D([], [], color="k", marker="x", ls="none", label="final slot"),
        ]
        handles += _fallback_handle(trace)
        handles += _obstacle_handles(trace, scenario)
        # Below the axes: the swarm's paths are wide and flat, so the full
        # figure width goes to the map.
        fig.legend(handles=handles, loc="outside lower center", ncols=3)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal", adjustable="datalim")
        _title(fig, f"Top view by group, {_strategy_text(scenario)} (Fig. 6)", scenario,
               modified, title_suffix, trace.overrides)
        _spread_labels(fig, labels)
        _declutter_times(fig, ax)
    return fig


# Offsets (points) tried in turn for an end label, nearest first.
_LABEL_OFFSETS = tuple((dx, dy) for r in (3, 9, 15, 21)
                       for dx, dy in ((r, r), (r, -r - 6), (-r - 6, r), (-r - 6, -r - 6),
                                      (r + 3, -3), (-r - 9, -3)))


def _spread_labels(fig: Figure, labels: Sequence) -> None:
    """Move end labels apart until no two overlap (greedy, nearest free offset)."""
    if len(labels) < 2:
        return
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = fig.canvas if hasattr(fig.canvas, "get_renderer") else FigureCanvasAgg(fig)
    canvas.draw()  # fixes the layout and the data limits (aspect, datalim)
    renderer = canvas.get_renderer()
    placed = []
    for text in labels:
        for off in _LABEL_OFFSETS:
            text.xyann = off
            box = text.get_window_extent(renderer).expanded(1.05, 1.1)
            if not any(box.overlaps(other) for other in placed):
                break
        placed.append(text.get_window_extent(renderer))


def _obstacle_panel_mode(scenarios: Sequence[Scenario]) -> float | None:
    """R + r_s when every scenario shares one (R, r_s), else None (plot clearances)."""
    limits = {s.controller.R + o.radius for s in scenarios for o in s.obstacles}
    return limits.pop() if len(limits) == 1 else None


def _obstacle_limit(ax: Axes, limit: float | None, values: Iterable[np.ndarray], lw: float
                    ) -> tuple[Line2D, str]:
    """Requirement line of an obstacle panel; scales and labels its y axis.

    ``limit`` is the shared R + r_s, or None when the panel shows
    clearances, whose requirement is 0.

    Returns
    -------
    Line2D
        The requirement line, labelled for a legend.
    str
        What the panel shows, for its title.
    """
    if limit is None:
        line = ax.axhline(0.0, color=_LIMIT_COLOUR, ls="--", lw=lw, label="0")
        ax.set_ylabel("clearance (m)")
        return line, "clearance $d - (R + r_s)$"
    line = ax.axhline(limit, color=_LIMIT_COLOUR, ls="--", lw=lw,
                      label=f"$R + r_s$ = {limit:g} m")
    _positive_axis(ax, [*values, np.array([limit])])
    ax.set_ylabel("distance (m)")
    return line, "distance"


def plot_swarm_distances(trace: Trace, scenario: Scenario, swarm: SwarmMetrics | None = None,
                         *, modified: bool = False, title_suffix: str = "") -> Figure:
    """Minimum distances by role over time, as Figs. 7-8.

    (a) min over pairs of d_ij(k) for the whole swarm and for each role pair
    (leader-leader, leader-follower, follower-follower) against 2R, with eq.
    (45) marked; (b) min over UAVs and obstacles of the UAV-obstacle
    distance, separately for leaders and followers, against R + r_s, with
    eq. (46) marked.  Under the group-level strategy the followers carry no
    obstacle constraint (Section 3.4), which the legend says.  With unequal
    threat radii panel (b) shows the clearance distance - (R + r_s) against
    0 instead.

    Parameters
    ----------
    trace, scenario, modified, title_suffix
        As for :func:`plot_trajectories_top`.
    swarm : SwarmMetrics, optional
        Computed by :func:`~gfc_verify.metrics.swarm_metrics` if omitted.

    Returns
    -------
    Figure
    """
    swarm = swarm_metrics(trace, scenario) if swarm is None else swarm
    t, R = np.asarray(trace.t, dtype=float), scenario.controller.R
    with _figure(2) as (fig, (ax_u, ax_o)):
        drawn = []
        if "all" in swarm.d_min_series:
            ax_u.plot(t, swarm.d_min_series["all"], label="all pairs", **_ALL_PAIRS_STYLE)
            drawn.append(swarm.d_min_series["all"])
        for name in swarm.d_min_series:
            if name == "all":
                continue
            q = list(_ROLE_PAIR_LABELS).index(name)
            ax_u.plot(t, swarm.d_min_series[name], color=_colour(q), ls=_ROLE_STYLES[q],
                      lw=1.6, label=_ROLE_PAIR_LABELS[name])
            drawn.append(swarm.d_min_series[name])
        _mark_d_ij_min(ax_u, t, R, swarm.d_ij_min)
        _positive_axis(ax_u, [*drawn, np.array([2 * R])])
        ax_u.set_ylabel("distance (m)")
        ax_u.set_title("(a) minimum inter-UAV distance by role pair, eq. (45) (Fig. 7)",
                       loc="left")
        _side_legend(ax_u)

        if scenario.obstacles:
            limit = _obstacle_panel_mode([scenario])
            series = swarm.d_obs_series if limit is not None else swarm.clearance_series
            where = {"leaders": swarm.d_obs_min_leaders, "followers": swarm.d_obs_min_followers}
            for q, key in enumerate(("leaders", "followers")):
                if key not in series:
                    continue
                label = key
                if key == "followers" and not swarm.followers_avoid_obstacles:
                    label += "\n(no obstacle constraint,\ngroup-level)"
                ax_o.plot(t, series[key], color=_colour(q), ls=_ROLE_STYLES[q], lw=1.6,
                          label=label)
                mo = where[key]
                if limit is not None and mo is not None:
                    ax_o.plot(t[mo.k], mo.value, marker="o", color=_colour(q), mec="k",
                              ls="none", label=f"min {mo.value:.3g} m (UAV {mo.agent}, "
                                               f"{_short_name(mo.name)})")
            _, what = _obstacle_limit(ax_o, limit, series.values(), lw=1.2)
            _side_legend(ax_o)
        else:
            _no_obstacles(ax_o)
            # Unlike plot_compare_distances, which says "distance" here.
            what = "clearance $d - (R + r_s)$"
        ax_o.set_title(f"(b) UAVs to obstacles, min {what}, eq. (46) (Fig. 8)", loc="left")
        ax_o.set_xlabel("t (s)")
        _title(fig, f"Distances by role, {_strategy_text(scenario)} (Figs. 7-8)", scenario,
               modified, title_suffix, trace.overrides)
    return fig


#: (attribute, mathtext label, colour rank or None for the black total) per panel.
_FORMATION_SERIES = (
    ("e_f_leader", r"$e_f^{leader}$ (52)", 0),
    ("e_f_follower", r"$e_f^{follower}$ (55)", 1),
    ("e_f_swarm", r"$e_f'$ (57)", None),
)
_TRACKING_SERIES = (
    ("e_t_leader", r"$e_t^{leader}$ (51)", 0),
    ("e_t1_follower", r"$e_{t-1}^{follower}$ (53)", 1),
    ("e_t2_follower", r"$e_{t-2}^{follower}$ (54)", 2),
    ("e_t_swarm", r"$e_t'$ (56)", None),
)


def _series_style(rank: int | None) -> dict:
    if rank is None:  # the whole-swarm total, the curve the verdict is about
        return {"color": "k", "lw": 2.2}
    return {"color": _colour(rank), "lw": 1.4}


def _tail_start(t: np.ndarray, mask: np.ndarray) -> float | None:
    """First time from which ``mask`` holds to the end (None if it fails at the end)."""
    if not mask.size or not mask[-1]:
        return None
    bad = np.flatnonzero(~mask)
    return float(t[bad[-1] + 1] if bad.size else t[0])


def _hidden_note(t: np.ndarray, e: np.ndarray, total: np.ndarray | None, total_label: str,
                 bottom: float | None = None) -> str:
    """Legend note for a curve the reader cannot (fully) see.

    Zero throughout (a log axis cannot show it, a linear one hides it on
    the frame); equal to the swarm total throughout, or within 0.5 % of it
    from some time on (drawn under the bold total); below the axis from some
    time on (``bottom``, a log axis's floor).
    """
    finite = e[np.isfinite(e)]
    if finite.size and np.all(finite == 0.0):
        return "\n= 0 throughout (not visible)"
    if total is not None and e.shape == total.shape:
        scale = max(float(np.nanmax(np.abs(total))), 1e-12)
        if np.nanmax(np.abs(e - total)) <= 1e-9 * scale:
            return f"\n= {total_label} throughout (under it)"
        near = np.abs(e - total) <= 5e-3 * np.maximum(np.abs(total), 1e-12)
        t0 = _tail_start(t[: e.size], near)
        if t0 is not None and t0 > t[0]:
            return f"\n\u2248 {total_label} from t = {t0:.3g} s (under it)"
    if bottom is not None:
        t0 = _tail_start(t[: e.size], np.nan_to_num(e, nan=np.inf) < bottom)
        if t0 is not None:
            return f"\nbelow the axis from t = {t0:.3g} s"
    return ""


def plot_swarm_errors(trace: Trace, scenario: Scenario, swarm: SwarmMetrics | None = None,
                      *, modified: bool = False, title_suffix: str = "") -> Figure:
    """Layered formation and tracking errors, as Figs. 9-10.

    (a) e_f^leader (52), e_f^follower (55) and e_f' (57); (b) e_t^leader
    (51), e_{t-1}^follower (53), e_{t-2}^follower (54) and e_t' (56); each
    with the band of the swarm total (1 m per term) and its settling time.

    Parameters
    ----------
    trace, scenario, modified, title_suffix
        As for :func:`plot_trajectories_top`.
    swarm : SwarmMetrics, optional
        Computed by :func:`~gfc_verify.metrics.swarm_metrics` if omitted.

    Returns
    -------
    Figure
    """
    swarm = swarm_metrics(trace, scenario) if swarm is None else swarm
    t = np.asarray(trace.t, dtype=float)
    panels = (
        ("(a) formation errors (Fig. 9)", _FORMATION_SERIES, swarm.band_f, swarm.t_formation,
         "t_f'", swarm.n_formation_terms, "pairs", "$e_f$ (m)"),
        ("(b) tracking errors (Fig. 10)", _TRACKING_SERIES, swarm.band_t, swarm.t_tracking,
         "t_t'", swarm.n_tracking_terms, "UAVs", "$e_t$ (m)"),
    )
    with _figure(2) as (fig, axes):
        for ax, (title, series, band, settle, name, count, unit, ylabel) in zip(
                axes, panels, strict=True):
            values, lines = [], []
            total = np.asarray(getattr(swarm, series[-1][0]), dtype=float)
            total_label = series[-1][1].split(" (")[0]
            for attr, label, rank in series:
                e = np.asarray(getattr(swarm, attr), dtype=float)
                (line,) = ax.plot(t, e, label=label, **_series_style(rank))
                values.append(e)
                lines.append((line, e, rank))
            _band_and_settling(ax, band, f"band {band:g} m\n(1 m \u00d7 {count} {unit})",
                               settle, name)
            _positive_axis(ax, [*values, np.array([band])], floor=max(band, 1.0) * 1e-3)
            bottom = ax.get_ylim()[0] if ax.get_yscale() == "log" else None
            for line, e, rank in lines:
                line.set_label(line.get_label() + _hidden_note(
                    t, e, total if rank is not None else None, total_label, bottom))
            ax.set_ylabel(ylabel)
            ax.set_title(title, loc="left")
            _side_legend(ax)
        axes[-1].set_xlabel("t (s)")
        _title(fig, f"Layered errors, {_strategy_text(scenario)} (Figs. 9-10)", scenario,
               modified, title_suffix, trace.overrides)
    return fig


# Lowest value drawn in Fig. 11, relative to the peak: fifteen decades show a
# leader layer converging to round-off, while a group-level follower's first
# costs (1e-23 against 1e6 later) would otherwise squash every other curve.
_COST_DECADES = 1e-15


def plot_cost_groups(trace: Trace, scenario: Scenario, swarm: SwarmMetrics | None = None,
                     *, modified: bool = False, title_suffix: str = "") -> Figure:
    """J_Sigma*(k) of the leaders and J_Sigma-f*(k) of each group, as Fig. 11.

    Log y.  Non-positive values (a group-level follower's cost is exactly 0
    while it holds its slot on a leader at rest) cannot be drawn on a log
    axis; they are left as gaps and the legend says how many.

    Parameters
    ----------
    trace, scenario, modified, title_suffix
        As for :func:`plot_trajectories_top`.
    swarm : SwarmMetrics, optional
        Computed by :func:`~gfc_verify.metrics.swarm_metrics` if omitted.

    Returns
    -------
    Figure
    """
    swarm = swarm_metrics(trace, scenario) if swarm is None else swarm
    t = np.asarray(trace.t, dtype=float)[: swarm.J_leaders.shape[0]]
    groups = _groups(scenario, np.asarray(trace.agent_ids))
    curves = [(r"$J_\Sigma^*$ (leaders)", swarm.J_leaders, {"color": "k", "lw": 2.2})]
    for m, J in swarm.J_followers.items():
        q = groups.index(m)
        curves.append((rf"$J_{{\Sigma-f{m}}}^*$ (G{m})", J,
                       {"color": _colour(q), "ls": _LINESTYLES[(q + 1) % len(_LINESTYLES)],
                        "lw": 1.5}))
    with _figure() as (fig, (ax,)):
        hidden = 0
        top = 0.0
        for label, J, style in curves:
            J = np.asarray(J, dtype=float)
            bad = np.isfinite(J) & (J <= 0)
            hidden += int(bad.sum())
            top = max(top, float(np.nanmax(J, initial=0.0)))
            ax.plot(t, np.where(bad, np.nan, J), label=label, **style)
        if top > 0:
            _plain_log_axis(ax)
            floor = top * _COST_DECADES
            clipped = sum(int(np.sum((np.asarray(J) > 0) & (np.asarray(J) < floor)))
                          for _, J, _ in curves)
            if ax.get_ylim()[0] < floor:
                ax.set_ylim(bottom=floor)
            if clipped:
                ax.plot([], [], ls="none",
                        label=f"{clipped} samples < {floor:.0e}\nbelow the axis")
        if hidden:
            ax.plot([], [], ls="none", label=f"{hidden} samples $\\leq$ 0\nnot drawn")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(r"$J^*(k)$")
        ax.set_title(r"sums of $J_i^*(k)$ over the leaders and over each group's followers",
                     loc="left")
        _side_legend(ax)
        _title(fig, f"Cost functions, {_strategy_text(scenario)} (Fig. 11)", scenario,
               modified, title_suffix, trace.overrides)
    return fig


# ==================================================================== comparisons


@dataclass(frozen=True, eq=False)
class OverlayRun:
    """One run drawn in a comparison figure.

    Attributes
    ----------
    label : str
        Legend text (the scenario name, disambiguated).
    trace : Trace
    scenario : Scenario
    swarm : SwarmMetrics
        :func:`~gfc_verify.metrics.swarm_metrics` of the run.
    """

    label: str
    trace: Trace
    scenario: Scenario
    swarm: SwarmMetrics


def _run_style(r: int) -> str:
    return RUN_LINESTYLES[r % len(RUN_LINESTYLES)]


def _compare_title(fig: Figure, text: str, runs: Sequence[OverlayRun], title_suffix: str
                   ) -> None:
    styles = {"-": "solid", "--": "dashed", ":": "dotted", "-.": "dash-dot"}
    key = ", ".join(f"{_plain(r.label)} {styles[_run_style(q)]}" for q, r in enumerate(runs))
    marks = [f"{_plain(r.label)} (--set {_plain(', '.join(r.trace.overrides))})"
             for r in runs if r.trace.overrides]
    _suptitle(fig, f"{text}{title_suffix}\n{key}",
              f"MODIFIED SCENARIO: {_clip('; '.join(marks), 90)}" if marks else None)


def _runs_legend(fig: Figure, runs: Sequence[OverlayRun]) -> None:
    # One legend for the line styles, for the whole figure: the per-panel
    # legends then say only what the colours mean.
    handles = [Line2D([], [], color="k", ls=_run_style(q), lw=1.6, label=_plain(r.label))
               for q, r in enumerate(runs)]
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(runs), 4),
               title="line style = run")


def _run_limits(ax: Axes, per_run: Sequence[float]) -> list[float]:
    """Draw each run's limit (a band, 2R) in its line style, or one dashed line if all agree.

    Returns the distinct limits, ascending.
    """
    limits = sorted(set(per_run))
    for q, value in enumerate(per_run):
        if len(limits) > 1 or q == 0:
            ax.axhline(value, color=_LIMIT_COLOUR, lw=1.0,
                       ls="--" if len(limits) == 1 else _run_style(q))
    return limits


def _has_followers(run: OverlayRun) -> bool:
    return bool(run.scenario.follower_ids)


def plot_compare_errors(runs: Sequence[OverlayRun], *, title_suffix: str = "") -> Figure:
    """Layered errors of several runs overlaid, as Figs. 9-10.

    Colour says which error (as in :func:`plot_swarm_errors`), line style
    which run: solid for the first, dashed for the second, then dotted and
    dash-dotted (:data:`RUN_LINESTYLES`).  Follower errors are omitted for
    runs without followers, where they are identically zero.

    Parameters
    ----------
    runs : sequence of OverlayRun
        At least one.
    title_suffix : str
        Appended to the title.

    Returns
    -------
    Figure
    """
    panels = (
        ("(a) formation errors (Fig. 9)", _FORMATION_SERIES, "band_f", "$e_f$ (m)"),
        ("(b) tracking errors (Fig. 10)", _TRACKING_SERIES, "band_t", "$e_t$ (m)"),
    )
    with _figure(2, figsize=(FIGSIZE[0], 6.0)) as (fig, axes):
        for ax, (title, series, band_attr, ylabel) in zip(axes, panels, strict=True):
            values = []
            drawn: set[str] = set()
            for q, run in enumerate(runs):
                t = np.asarray(run.trace.t, dtype=float)
                for attr, _, rank in series:
                    if "follower" in attr and not _has_followers(run):
                        continue
                    e = getattr(run.swarm, attr)
                    ax.plot(t, e, ls=_run_style(q), **_series_style(rank))
                    values.append(e)
                    drawn.add(attr)
            bands = _run_limits(ax, [getattr(r.swarm, band_attr) for r in runs])
            values.append(np.array(bands))
            handles = [Line2D([], [], label=label, **_series_style(rank))
                       for attr, label, rank in series if attr in drawn]
            handles.append(Line2D([], [], color=_LIMIT_COLOUR, ls="--", lw=1.0,
                                  label="band of the total\n(1 m per term)"))
            _positive_axis(ax, values, floor=max(min(bands), 1.0) * 1e-3)
            ax.set_ylabel(ylabel)
            ax.set_title(title, loc="left")
            _side_legend(ax, handles)
        axes[-1].set_xlabel("t (s)")
        _runs_legend(fig, runs)
        _compare_title(fig, "Layered errors compared (Figs. 9-10)", runs, title_suffix)
    return fig


def plot_compare_distances(runs: Sequence[OverlayRun], *, title_suffix: str = "") -> Figure:
    """Minimum distances of several runs overlaid, as Figs. 7-8.

    (a) min over all pairs of d_ij(k), and per role pair when the run has
    followers, against 2R; (b) min UAV-obstacle distance of the leaders and
    of the followers against R + r_s (or the clearance against 0 when the
    runs' R + r_s differ).  Colour says which series, line style which run.

    Parameters
    ----------
    runs : sequence of OverlayRun
        At least one.
    title_suffix : str
        Appended to the title.

    Returns
    -------
    Figure
    """
    pair_colour = {"all": "k", **{n: _colour(q) for q, n in enumerate(_ROLE_PAIR_LABELS)}}
    # Without followers "all pairs" is the only curve: a plain line then, not a band.
    all_style = _ALL_PAIRS_STYLE if any(_has_followers(r) for r in runs) else \
        {"color": "k", "lw": 1.8}
    with _figure(2, figsize=(FIGSIZE[0], 6.0)) as (fig, (ax_u, ax_o)):
        values = []
        shown: dict[str, None] = {}
        for q, run in enumerate(runs):
            t = np.asarray(run.trace.t, dtype=float)
            for name, d in run.swarm.d_min_series.items():
                if name != "all" and not _has_followers(run):
                    continue  # leader-leader is then the same curve as "all"
                style = dict(all_style) if name == "all" else \
                    {"color": pair_colour[name], "lw": 1.4}
                ax_u.plot(t, d, ls=_run_style(q), **style)
                values.append(d)
                shown[name] = None
        limits = _run_limits(ax_u, [2 * r.scenario.controller.R for r in runs])
        handles = [Line2D([], [], label="all pairs", **all_style) if n == "all" else
                   Line2D([], [], color=pair_colour[n], lw=1.4, label=_ROLE_PAIR_LABELS[n])
                   for n in shown]
        handles.append(Line2D([], [], color=_LIMIT_COLOUR, ls="--", lw=1.0,
                              label=f"2R = {limits[0]:g} m" if len(limits) == 1
                              else "2R (style = run)"))
        _positive_axis(ax_u, [*values, np.array(limits)])
        ax_u.set_ylabel("distance (m)")
        ax_u.set_title("(a) minimum inter-UAV distance, eq. (45) (Fig. 7)", loc="left")
        _side_legend(ax_u, handles)

        with_obstacles = [r for r in runs if r.scenario.obstacles]
        if with_obstacles:
            limit = _obstacle_panel_mode([r.scenario for r in with_obstacles])
            values = []
            roles: dict[str, None] = {}
            for q, run in enumerate(runs):
                if not run.scenario.obstacles:
                    continue
                t = np.asarray(run.trace.t, dtype=float)
                series = run.swarm.d_obs_series if limit is not None \
                    else run.swarm.clearance_series
                for rank, key in enumerate(("leaders", "followers")):
                    if key in series:
                        ax_o.plot(t, series[key], color=_colour(rank), ls=_run_style(q), lw=1.5)
                        values.append(series[key])
                        roles[key] = None
            handles = [Line2D([], [], color=_colour(("leaders", "followers").index(k)), lw=1.5,
                              label=k) for k in roles]
            line, what = _obstacle_limit(ax_o, limit, values, lw=1.0)
            handles.append(line)
            if any(_has_followers(r) and not r.swarm.followers_avoid_obstacles for r in runs):
                handles.append(Line2D([], [], ls="none",
                                      label="group-level followers:\nno obstacle constraint"))
            _side_legend(ax_o, handles)
        else:
            _no_obstacles(ax_o)
            what = "distance"
        ax_o.set_title(f"(b) UAVs to obstacles, min {what}, eq. (46) (Fig. 8)", loc="left")
        ax_o.set_xlabel("t (s)")
        _runs_legend(fig, runs)
        _compare_title(fig, "Distances compared (Figs. 7-8)", runs, title_suffix)
    return fig


def _save_pngs(out: Path, names: Sequence[str], makers: Sequence[Callable[[], Figure]],
               progress: Callable[[int], None] | None = None) -> list[Path]:
    """Render ``makers`` into ``out / names``, pairwise; returns the paths written.

    ``progress`` is called with the number of figures written after each.
    """
    written = []
    for name, make in zip(names, makers, strict=True):
        path = out / name
        make().savefig(path, dpi=DPI)
        written.append(path)
        if progress is not None:
            progress(len(written))
    return written


def figure_names(scenario: Scenario) -> tuple[str, ...]:
    """The files :func:`save_figures` writes for ``scenario``, in order."""
    return FIGURE_FILES + (SWARM_FIGURE_FILES if scenario.follower_ids else ())


def save_compare_figures(runs: Sequence[OverlayRun], out_dir: str | Path,
                         title_suffix: str = "") -> list[Path]:
    """Write :func:`plot_compare_errors` and :func:`plot_compare_distances` as PNGs.

    Parameters
    ----------
    runs : sequence of OverlayRun
    out_dir : str or Path
        Created if missing.
    title_suffix : str
        Appended to both titles.

    Returns
    -------
    list of Path
        The files written, named as in :data:`COMPARE_FIGURE_FILES`.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return _save_pngs(out, COMPARE_FIGURE_FILES, [
        lambda: plot_compare_errors(runs, title_suffix=title_suffix),
        lambda: plot_compare_distances(runs, title_suffix=title_suffix),
    ])


def save_figures(trace: Trace, scenario: Scenario, out_dir: str | Path, modified: bool = False,
                 title_suffix: str = "", metrics: LeaderMetrics | None = None,
                 swarm: SwarmMetrics | None = None,
                 progress: Callable[[int], None] | None = None) -> list[Path]:
    """Write the figures of a run as PNGs.

    Always the five of :data:`FIGURE_FILES` (Figs. 2-5); when the scenario
    has followers, also the four of :data:`SWARM_FIGURE_FILES` (Figs. 6-11).

    Parameters
    ----------
    trace, scenario, modified, title_suffix
        As for :func:`plot_trajectories_top`.
    out_dir : str or Path
        Created if missing.
    metrics : LeaderMetrics, optional
        Computed once here if omitted and shared by the figures that use it.
    swarm : SwarmMetrics, optional
        Likewise, for the follower figures.
    progress : callable, optional
        Called with the number of figures written after each (of
        :func:`figure_names`).

    Returns
    -------
    list of Path
        The files written, in the order of :data:`FIGURE_FILES` then
        :data:`SWARM_FIGURE_FILES`.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    metrics = leader_metrics(trace, scenario) if metrics is None else metrics
    m, suffix = modified, title_suffix
    makers: tuple[Callable[[], Figure], ...] = (
        lambda: plot_trajectories_top(trace, scenario, modified=m, title_suffix=suffix),
        lambda: plot_trajectories_3d(trace, scenario, modified=m, title_suffix=suffix),
        lambda: plot_distances(trace, scenario, metrics, modified=m, title_suffix=suffix),
        lambda: plot_errors(trace, scenario, metrics, modified=m, title_suffix=suffix),
        lambda: plot_eta_cost(trace, scenario, modified=m, title_suffix=suffix),
    )
    if scenario.follower_ids:
        sw = swarm_metrics(trace, scenario) if swarm is None else swarm
        makers += (
            lambda: plot_groups_top(trace, scenario, modified=m, title_suffix=suffix),
            lambda: plot_swarm_distances(trace, scenario, sw, modified=m, title_suffix=suffix),
            lambda: plot_swarm_errors(trace, scenario, sw, modified=m, title_suffix=suffix),
            lambda: plot_cost_groups(trace, scenario, sw, modified=m, title_suffix=suffix),
        )
    return _save_pngs(out, figure_names(scenario), makers, progress)
