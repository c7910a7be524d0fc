"""Figures of homing runs (thesis Figs. 18–20) and of the open-loop route analysis (matplotlib).

As :mod:`famcli.report.figures`: each function draws into ``ax`` (or a new figure) and returns the
figure; with ``path`` it also writes it (PNG, SVG or PDF by the suffix) and closes it.
"""

from __future__ import annotations

import os
from typing import Sequence

import numpy as np
import pandas as pd

__all__ = ["plot_homing_paths", "plot_open_loop_errors", "REPRESENTATION_COLOURS"]

# One colour per representation, kept across figures (thesis: raw, textons, HSV).
REPRESENTATION_COLOURS = {"raw": "tab:red", "textons": "tab:green", "hsv": "tab:purple", "edges": "tab:orange"}


def _colour(name: str, i: int) -> str:
    import matplotlib

    return REPRESENTATION_COLOURS.get(name, matplotlib.colormaps["tab10"](i % 10))


def plot_homing_paths(
    route_x_m: Sequence[float],
    route_y_m: Sequence[float],
    trajectories: pd.DataFrame,
    path: os.PathLike | str | None = None,
    stop_radius_m: float | None = None,
    bounds: tuple[float, float, float, float] | None = None,
    title: str = "",
    dpi: float = 110,
    ax=None,
):
    """Top view: trained route (blue), homing paths per representation, start and home marked.

    One panel per memory present in ``trajectories`` (perfect left, Infomax
    right, as in the thesis's Figs. 18–20). Every trial is drawn (thin lines).
    ``ax``: one Axes per memory (default a new figure); ``path``: also write the
    figure there at ``dpi`` and close it. Returns the figure.
    """
    import matplotlib.patches as mpatches

    from famcli.report.figures import _panels, save_figure

    flown = set(trajectories["memory"])  # one panel each: the thesis's two memories first, then mb and plugins'
    memories = [m for m in ("perfect", "infomax", "mb") if m in flown] + sorted(flown - {"perfect", "infomax", "mb"})
    reps = list(dict.fromkeys(trajectories["representation"]))
    fig, axes = _panels(ax, 1, len(memories), (4.6 * len(memories), 4.4), sharex=True, sharey=True)
    rx, ry = np.asarray(route_x_m, float), np.asarray(route_y_m, float)
    for ax, mem in zip(axes[0], memories):
        ax.plot(rx, ry, "-", color="tab:blue", lw=2.2, label="trained route", zorder=1)
        sub = trajectories[trajectories["memory"] == mem]
        for i, rep in enumerate(reps):
            first = True
            for (_, _), tr in sub[sub["representation"] == rep].groupby(["trial", "strategy"], sort=False):
                ax.plot(tr["x"], tr["y"], "-", color=_colour(rep, i), lw=1.0, alpha=0.8,
                        label=rep if first else None, zorder=2)
                ax.plot(tr["x"].iloc[-1], tr["y"].iloc[-1], ".", color=_colour(rep, i), ms=5, zorder=2)  # where it ended
                first = False
        ax.plot(rx[-1], ry[-1], "o", ms=8, mfc="white", mec="k", label="start", zorder=3)
        ax.plot(rx[0], ry[0], "*", ms=13, color="gold", mec="k", label="home", zorder=3)
        if stop_radius_m:
            ax.add_patch(mpatches.Circle((rx[0], ry[0]), stop_radius_m, fill=False, ls="--", color="k", lw=0.8))
        if bounds is not None:
            xmin, xmax, ymin, ymax = bounds
            ax.add_patch(mpatches.Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, fill=False, color="0.5", lw=1))
        ax.set_title({"perfect": "perfect memory", "infomax": "Infomax", "mb": "mushroom body"}.get(mem, mem))
        ax.set_xlabel("x (m)")
        ax.set_aspect("equal", adjustable="box")
        ax.grid(alpha=0.3)
    # Equal-scale axes around the route and every path (the world's walls only where they are near).
    xs = np.concatenate([rx, trajectories["x"].to_numpy(float)])
    ys = np.concatenate([ry, trajectories["y"].to_numpy(float)])
    cx, cy = (xs.min() + xs.max()) / 2, (ys.min() + ys.max()) / 2
    half = max(xs.max() - xs.min(), ys.max() - ys.min()) / 2 + 0.5
    axes[0][0].set_xlim(cx - half, cx + half)
    axes[0][0].set_ylim(cy - half, cy + half)
    axes[0][0].set_ylabel("y (m)")
    axes[0][-1].legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=dpi)
    return fig


def plot_open_loop_errors(errors: pd.DataFrame, path: os.PathLike | str | None = None, title: str = "",
                          dpi: float = 110, ax=None):
    """Heading error (estimated − true, degrees) against distance along the route, per representation × memory.

    ``ax``: the Axes to draw in (default a new figure); ``path``: also write the figure and close it.
    Returns the figure.
    """
    from famcli.report.figures import _panels, save_figure

    fig, axes = _panels(ax, 1, 1, (7.0, 3.6))
    ax = axes[0, 0]
    groups = errors.groupby(["representation", "memory"], sort=False) if "memory" in errors else errors.groupby("representation")
    for i, (key, g) in enumerate(groups):
        rep, mem = key if isinstance(key, tuple) else (key, "")
        g = g.sort_values("distance_m")
        ax.plot(g["distance_m"], g["error_deg"], ".-" if mem != "infomax" else "x--", color=_colour(rep, i), lw=0.8,
                ms=4, label=f"{rep} {mem}".strip())
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xlabel("distance along the route from home (m)")
    ax.set_ylabel("heading error (deg)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=dpi)
    return fig
