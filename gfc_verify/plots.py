"""Figures 2-5 of the paper, drawn from a recorded run.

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

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib import colormaps, rc_context
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch
from matplotlib.ticker import FuncFormatter, LogFormatter

from gfc_verify.metrics import (
    LeaderMetrics,
    leader_metrics,
    obstacle_distances,
    pairwise_distances,
)

if TYPE_CHECKING:
    from gfc_verify.scenario.schema import Scenario
    from gfc_verify.trace import Trace

__all__ = [
    "FIGSIZE",
    "DPI",
    "FIGURE_FILES",
    "plot_trajectories_top",
    "plot_trajectories_3d",
    "plot_distances",
    "plot_errors",
    "plot_eta_cost",
    "save_figures",
]

#: Figure size in inches and resolution of the saved PNGs.
FIGSIZE = (7.0, 5.0)
DPI = 150

#: The files :func:`save_figures` writes, in order.
FIGURE_FILES = (
    "trajectories_top.png",
    "trajectories_3d.png",
    "distances.png",
    "errors.png",
    "eta_cost.png",
)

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

# tab10 without its grey, which is reserved for obstacles and "all pairs".
_COLOURS = tuple(c for idx, c in enumerate(colormaps["tab10"].colors) if idx != 7)
_LINESTYLES = ("-", "--", "-.", ":")
_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*", "h")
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


@contextmanager
def _figure(nrows: int = 1, *, projection: str | None = None
            ) -> Iterator[tuple[Figure, list[Axes]]]:
    # Fonts and grid are read when artists are created, so the whole drawing
    # happens inside the rc context; the global rcParams are left untouched.
    with rc_context(_RC):
        fig = Figure(figsize=FIGSIZE, dpi=DPI, layout="constrained")
        if projection is None:
            axes = list(np.atleast_1d(fig.subplots(nrows, 1, sharex=True)))
        else:
            axes = [fig.add_subplot(projection=projection)]
        yield fig, axes


def _title(fig: Figure, text: str, scenario: Scenario, modified: bool, title_suffix: str,
           overrides: Sequence[str]) -> None:
    line = f"{text}: {scenario.name}{title_suffix}"
    if not modified:
        fig.suptitle(line)
        return
    detail = ", ".join(overrides)
    if len(detail) > 70:  # keep the title on the page
        detail = detail[:67] + "..."
    mark = "MODIFIED SCENARIO" + (f" (--set {detail})" if detail else "")
    fig.suptitle(f"{line}\n{mark}", color=_MODIFIED_COLOUR, fontweight="bold")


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


def _limits_legend(R: float, radii: np.ndarray) -> list[Patch]:
    r = ", ".join(f"{v:g}" for v in np.unique(radii))
    return [
        Patch(facecolor=_OBSTACLE_FILL, edgecolor="k", label=f"obstacle, $r_s$ = {r} m"),
        Patch(facecolor=_OBSTACLE_RING, edgecolor="0.5", linestyle="--",
              label=f"$r_s + R$ (R = {R:g} m)"),
    ]


def plot_trajectories_top(trace: Trace, scenario: Scenario, *, modified: bool = False,
                          title_suffix: str = "") -> Figure:
    """Top view (x, y) of the realised paths, as Fig. 2(b).

    Each UAV's path runs from an open circle (start) to a filled marker
    (end); its target p_r(k) + d_ir is dashed, ending in a cross.  Obstacles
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
    R = scenario.controller.R
    with _figure() as (fig, (ax,)):
        handles: list[Line2D | Patch] = []
        for a, i in enumerate(trace.agent_ids):
            c = _colour(a)
            (line,) = ax.plot(p[:, a, 0], p[:, a, 1], color=c, lw=1.6, label=f"UAV {int(i)}")
            ax.plot(p[0, a, 0], p[0, a, 1], marker="o", mfc="white", mec=c, ms=6, ls="none")
            ax.plot(p[-1, a, 0], p[-1, a, 1], marker=_marker(a), color=c, ms=7, ls="none")
            ax.plot(target[:, a, 0], target[:, a, 1], color=c, lw=1.0, ls="--")
            ax.plot(target[-1, a, 0], target[-1, a, 1], marker="x", color=c, ms=8, mew=2,
                    ls="none")
            handles.append(line)
        for s, o in enumerate(scenario.obstacles):
            centres = np.asarray(trace.obstacle_centres, dtype=float)[:, s]
            moving = _is_moving(centres)
            shots = _snapshots(len(centres)) if moving else [0]
            for rank, k in enumerate(shots):
                # Later snapshots fade so the direction of motion reads at a glance.
                alpha = 0.85 - 0.5 * rank / max(len(shots) - 1, 1)
                ax.add_patch(Circle(centres[k], o.radius + R, fc=_OBSTACLE_RING, ec="0.5",
                                    ls="--", lw=0.8, alpha=alpha, zorder=1))
                ax.add_patch(Circle(centres[k], o.radius, fc=_OBSTACLE_FILL, ec="k", lw=0.8,
                                    alpha=alpha, zorder=1.5))
                if moving:
                    ax.text(centres[k, 0] + o.radius + R, centres[k, 1],
                            f" t = {trace.t[k]:.1f} s", ha="left", va="center", fontsize=9)
            if moving:
                ax.plot(centres[:, 0], centres[:, 1], color="k", ls=":", lw=1.2)
            # Names go above the disc: at print scale they are wider than it.
            ax.text(centres[0, 0], centres[0, 1] + o.radius + R, o.name, ha="center",
                    va="bottom", fontsize=9, fontweight="bold")
        handles += [
            Line2D([], [], color="k", marker="o", mfc="white", ls="none", label="start (open)"),
            Line2D([], [], color="k", marker="s", ls="none", label="end (filled)"),
            Line2D([], [], color="k", ls="--", marker="x", label=r"target $p_r + d_{ir}$"),
        ]
        if scenario.obstacles:
            handles += _limits_legend(R, np.array([o.radius for o in scenario.obstacles]))
        if any(_is_moving(np.asarray(trace.obstacle_centres)[:, s])
               for s in range(len(scenario.obstacles))):
            handles.append(Line2D([], [], color="k", ls=":", label="moving obstacle axis"))
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                  borderaxespad=0.0)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal", adjustable="datalim")
        _title(fig, "Top view of trajectories (Fig. 2b)", scenario, modified, title_suffix,
               trace.overrides)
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
    with _figure(projection="3d") as (fig, (ax,)):
        for a, i in enumerate(trace.agent_ids):
            c = _colour(a)
            ax.plot(p[:, a, 0], p[:, a, 1], p[:, a, 2], color=c, lw=1.6, label=f"UAV {int(i)}")
            ax.plot([p[0, a, 0]], [p[0, a, 1]], [p[0, a, 2]], marker="o", mfc="white", mec=c,
                    ls="none")
            ax.plot([p[-1, a, 0]], [p[-1, a, 1]], [p[-1, a, 2]], marker=_marker(a), color=c,
                    ls="none")
            ax.plot(target[:, a, 0], target[:, a, 1], target[:, a, 2], color=c, lw=1.0,
                    ls="--")
            ax.plot([target[-1, a, 0]], [target[-1, a, 1]], [target[-1, a, 2]], marker="x",
                    color=c, mew=2, ls="none")
        for s, o in enumerate(scenario.obstacles):
            centres = np.asarray(trace.obstacle_centres, dtype=float)[:, s]
            shots = _snapshots(len(centres)) if _is_moving(centres) else [0]
            for rank, k in enumerate(shots):
                _cylinder(ax, centres[k], o.radius, o.h_min, o.h_max,
                          alpha=0.35 if rank == 0 else 0.12)
            ax.text(centres[0, 0], centres[0, 1], o.h_max, f" {o.name}", fontsize=9)
        # Scale x and y equally (over the limits autoscaling chose, obstacles
        # included); give height a visible share of the box.
        span_x, span_y = np.ptp(ax.get_xlim3d()), np.ptp(ax.get_ylim3d())
        span_xy = max(span_x, span_y)
        ax.set_box_aspect((max(span_x, 0.05 * span_xy), max(span_y, 0.05 * span_xy),
                           0.35 * span_xy), zoom=1.1)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("h (m)")
        handles, _ = ax.get_legend_handles_labels()
        handles.append(Line2D([], [], color="k", ls="--", marker="x", label="target"))
        if scenario.obstacles:
            handles.append(Patch(facecolor=_OBSTACLE_FILL, alpha=0.5, label="obstacle $r_s$"))
        fig.legend(handles=handles, loc="outside lower center", ncols=5)
        _title(fig, "Three-dimensional trajectories (Fig. 2a)", scenario, modified,
               title_suffix, trace.overrides)
    return fig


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


def _plain_log_axis(ax: Axes) -> None:
    ax.set_yscale("log")
    # Plain numbers (2, 5, 20 m) read faster than 2 x 10^0 in print.
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(LogFormatter(labelOnlyBase=False, minor_thresholds=(2, 0.5)))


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
    legend = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0}
    with _figure(2) as (fig, (ax_u, ax_o)):
        if n >= 2:
            iu, ju = np.triu_indices(n, k=1)
            pairs = pairwise_distances(p)[:, iu, ju]
            ax_u.plot(t, pairs, color="0.7", lw=0.6)
            ax_u.plot([], [], color="0.7", lw=0.6, label=r"$d_{ij}(k)$, all pairs")
            ax_u.plot(t, pairs.min(axis=1), color=_colour(0), lw=2.0,
                      label=r"$\min_{i<j}\ d_{ij}(k)$")
            _log_if_positive(ax_u, pairs, 2 * R)
        ax_u.axhline(2 * R, color=_LIMIT_COLOUR, ls="--", lw=1.2, label=f"2R = {2 * R:g} m")
        m = metrics.d_ij_min
        if m is not None:
            ax_u.plot(t[m.k], m.value, marker="o", color="k", ls="none",
                      label=f"$d_{{ij,min}}$ = {m.value:.3g} m\n(UAV {m.i}-{m.j}, "
                            f"t = {t[m.k]:.1f} s)")
        ax_u.set_ylabel("distance (m)")
        ax_u.set_title("(a) between UAVs, eq. (45)", loc="left")
        ax_u.legend(**legend)

        obstacles = scenario.obstacles
        if obstacles:
            d = obstacle_distances(p, trace.obstacle_centres, [o.h_min for o in obstacles],
                                   [o.h_max for o in obstacles]).min(axis=1)
            radii = np.array([o.radius for o in obstacles])
            shared = np.unique(radii).size == 1
            for s, o in enumerate(obstacles):
                c = _colour(s)
                ax_o.plot(t, d[:, s], color=c, ls=_linestyle(s), lw=1.5, label=o.name)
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
                                f"{mo.name}, t = {t[mo.k]:.1f} s)")
            _log_if_positive(ax_o, d, R + radii)
            ax_o.legend(**legend)
        else:
            ax_o.text(0.5, 0.5, "no obstacles", transform=ax_o.transAxes, ha="center")
        ax_o.set_xlabel("t (s)")
        ax_o.set_ylabel("distance (m)")
        ax_o.set_title("(b) UAVs to obstacle axis segments (min over UAVs), eq. (46)",
                       loc="left")
        _title(fig, "Distances (Fig. 3)", scenario, modified, title_suffix, trace.overrides)
    return fig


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
            ax.axhline(band, color=_LIMIT_COLOUR, ls="--", lw=1.2,
                       label=f"band {band:g} m ({per})")
            if settle is None:
                ax.plot([], [], ls="none", label=f"${name}$: not settled")
            else:
                ax.axvline(settle, color="k", ls=":", lw=1.2,
                           label=f"${name}$ = {settle:.2f} s")
            _log_if_positive(ax, e, band)
            if ax.get_yscale() == "log":
                # Three decades below the band are enough to see the approach;
                # a run that converges to round-off would otherwise squash
                # the band crossing into the top of the panel.
                ax.set_ylim(bottom=max(ax.get_ylim()[0], band * 1e-3))
            ax.set_ylabel(f"${sym}$ (m)")
            ax.set_title(title, loc="left")
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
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
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))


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
        ax_e.axhline(0.0, color=_LIMIT_COLOUR, ls="--", lw=1.0, label="0")
        _symlog_if_spread(ax_e, np.concatenate([eta.ravel(), eta_sum]))
        ax_e.set_ylabel(r"$\eta^*(k)$")
        ax_e.set_title(r"(a) $\eta_i^*(k)$, eq. (21), and $\eta_\Sigma^*(k)$", loc="left")
        # At most six rows, so the legend stays beside its own panel.
        ax_e.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                    ncols=-(-(eta.shape[1] + 2) // 6))

        ax_j.plot(t, cost_sum, color=_colour(0), lw=1.8, label=r"$J_\Sigma^*(k)$")
        finite = cost_sum[np.isfinite(cost_sum)]
        if finite.size and finite.min() > 0:  # NaN steps (no cost known) are gaps
            _plain_log_axis(ax_j)
        ax_j.set_xlabel("t (s)")
        ax_j.set_ylabel(r"$J_\Sigma^*(k)$")
        ax_j.set_title(r"(b) $J_\Sigma^*(k)$, the sum of $J_i^*(k)$ over the agents", loc="left")
        ax_j.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
        _title(fig, r"$\eta^*$ and cost function (Fig. 5)", scenario, modified, title_suffix,
               trace.overrides)
    return fig


def save_figures(trace: Trace, scenario: Scenario, out_dir: str | Path, modified: bool = False,
                 title_suffix: str = "", metrics: LeaderMetrics | None = None) -> list[Path]:
    """Write the five figures as PNGs named as in :data:`FIGURE_FILES`.

    Parameters
    ----------
    trace, scenario, modified, title_suffix
        As for :func:`plot_trajectories_top`.
    out_dir : str or Path
        Created if missing.
    metrics : LeaderMetrics, optional
        Computed once here if omitted and shared by the figures that use it.

    Returns
    -------
    list of Path
        The files written, in the order of :data:`FIGURE_FILES`.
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
    written = []
    for name, make in zip(FIGURE_FILES, makers, strict=True):
        path = out / name
        make().savefig(path, dpi=DPI)
        written.append(path)
    return written
