"""Figures in the style of the thesis (matplotlib).

Every ``plot_*`` function draws into axes a caller gives (``ax=``: one Axes, or one per
panel) or, without them, into a new figure, and returns the
:class:`~matplotlib.figure.Figure`. Where pyplot is in use (imported, as in a notebook
or a script that calls ``plt.show()``) the new figure is a pyplot figure and shows on
pyplot's backend; otherwise it is a bare ``Figure`` that only writes files (the CLI's
case: importing pyplot costs every command 0.4 s). Importing this module never changes
the backend. :func:`save_figure` writes a figure to PNG, SVG or PDF (by the path's
suffix or ``figure_format``) and closes it; the report writers use it.

- :func:`plot_mean_curves` — Figs. 8, 9, 16: average curve (blue), ±2σ (red dashed),
  grey example curves, scaled so that the average lies in 0..1 (the thesis: "the
  results are scaled such that the average line lies between 0 and 1").
- :func:`plot_single_place` — Fig. 6: one place's curve, its BoA bounds (red dashed
  verticals) and its mean (green dashed).
- :func:`plot_boa_vs_smoothing` — Figs. 10, 12: mean BoA against the smoothing span.
- :func:`plot_smoothed_curves` — Fig. 11: one curve at several smoothing spans.
- :func:`plot_familiarity_maps` — Figs. 13, 14, 17: familiarity maps with arrows
  along the steepest increase.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

__all__ = ["scale_to_mean", "plot_mean_curves", "plot_single_place", "plot_boa_vs_smoothing",
           "plot_boa_vs_smoothing_readings", "plot_smoothed_curves", "plot_familiarity_maps", "DPI",
           "FIGURE_FORMATS", "save_figure", "figure_name"]

#: Resolution of the figures the CLI writes (``--dpi``), dots per inch.
DPI = 100
#: The file formats a figure can be written in (``--figure-format``).
FIGURE_FORMATS = ("png", "svg", "pdf")
_LABELS = {"raw": "Raw pixels", "textons": "Texton histograms", "hsv": "HSV histograms", "edges": "Edge histograms"}


def _label(rep: str) -> str:
    return _LABELS.get(rep, rep)


def scale_to_mean(curves: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Scale curves (n_places, n) by one affine map so their mean over places spans 0..1.

    Returns the scaled curves and the (offset, scale) used: ``(F − offset) / scale``.
    A flat mean is left unscaled (scale 1).
    """
    F = np.asarray(curves, dtype=float)
    mean = F.mean(axis=0)
    lo, hi = float(mean.min()), float(mean.max())
    scale = hi - lo if hi > lo else 1.0
    return (F - lo) / scale, lo, scale


def figure_name(name: str, figure_format: str = "png") -> str:
    """A figure's file name in ``figure_format``: ``figure_name("fig16-mean-curves.png", "svg")`` → ``…svg``."""
    return f"{Path(name).stem}.{figure_format}"


def save_figure(fig, path: os.PathLike | str, dpi: float | None = None, figure_format: str | None = None) -> Path:
    """Write ``fig`` to ``path`` (format from ``figure_format`` or the suffix; ``dpi`` default :data:`DPI`) and close it."""
    path = Path(path)
    fig.savefig(path, dpi=DPI if dpi is None else dpi, format=figure_format or path.suffix.lstrip(".") or "png")
    if "matplotlib.pyplot" in sys.modules:  # a bare Figure has nothing to close; pyplot's would stay open
        sys.modules["matplotlib.pyplot"].close(fig)
    return path


def _panels(ax, nrows: int, ncols: int, figsize: tuple[float, float], **kwargs):
    """(figure, 2-D array of axes): the caller's ``ax`` (one Axes, or one per panel) or a new figure, pyplot's
    when pyplot is in use and a bare one otherwise (the module docstring says why)."""
    if ax is None:
        if "matplotlib.pyplot" in sys.modules:
            return sys.modules["matplotlib.pyplot"].subplots(nrows, ncols, figsize=figsize, squeeze=False, **kwargs)
        from matplotlib.figure import Figure

        fig = Figure(figsize=figsize)
        return fig, fig.subplots(nrows, ncols, squeeze=False, **kwargs)
    axes = np.asarray(ax, dtype=object).reshape(-1)
    if axes.size != nrows * ncols:
        raise ValueError(f"ax: this figure draws {nrows * ncols} panel(s), got {axes.size} axes")
    return axes[0].figure, axes.reshape(nrows, ncols)


def _heading_axis(ax, step_deg: float | None = None):
    ax.set_xlim(0, 360)
    ax.set_xticks(np.arange(0, 361, 45))
    ax.set_xlabel("heading [deg]")
    ax.grid(True, alpha=0.3)


def _bottom_label_only(axes) -> None:
    """Stacked panels share the heading axis: label only the bottom one."""
    if axes.shape[1] == 1:
        for ax in axes[:-1, 0]:
            ax.set_xlabel("")


def plot_mean_curves(headings_deg: np.ndarray, curves: Mapping[str, np.ndarray], n_examples: int = 5,
                     trained_heading_deg: float | None = None, title: str = "", ax=None):
    """Average familiarity curve per representation with ±2σ band and grey example curves (Fig. 16).

    Parameters
    ----------
    headings_deg : array (n,)
    curves : mapping representation → array (n_places, n) of familiarity
    ax : Axes or sequence of Axes, optional
        One per representation (stacked panels); default a new figure.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np
    >>> from matplotlib.figure import Figure
    >>> headings = np.arange(0, 360, 5.0)
    >>> curves = {"raw": -np.abs(np.sin(np.radians(headings - 180) / 2))[None].repeat(3, axis=0)}
    >>> fig = Figure()
    >>> plot_mean_curves(headings, curves, ax=fig.subplots()) is fig
    True
    >>> fig.axes[0].get_title()
    'Raw pixels (3 places)'
    >>> plot_mean_curves(headings, {"raw": curves["raw"][:1]}, ax=Figure().subplots()).axes[0].get_title()
    'Raw pixels (1 place)'
    """
    reps = list(curves)
    fig, axes = _panels(ax, len(reps), 1, (7, 2.4 * len(reps)), sharex=True)
    h = np.append(headings_deg, 360.0)  # close the circle for drawing
    for ax, rep in zip(axes[:, 0], reps):
        S, _, _ = scale_to_mean(curves[rep])
        S = np.concatenate([S, S[:, :1]], axis=1)
        mean, sd = S.mean(axis=0), S.std(axis=0, ddof=1) if len(S) > 1 else np.zeros(S.shape[1])
        idx = np.linspace(0, len(S) - 1, min(n_examples, len(S))).round().astype(int)
        for k, i in enumerate(np.unique(idx)):
            ax.plot(h, S[i], color="0.65", lw=0.8, label="example places" if k == 0 else None)
        ax.plot(h, mean, color="tab:blue", lw=2, label="average")
        ax.plot(h, mean + 2 * sd, "r--", lw=1, label="±2σ")
        ax.plot(h, mean - 2 * sd, "r--", lw=1)
        if trained_heading_deg is not None:
            ax.axvline(trained_heading_deg, color="k", lw=0.5, alpha=0.5)
        ax.set_ylabel("familiarity (scaled)")
        n = len(curves[rep])
        ax.set_title(f"{_label(rep)} ({n} place{'s' * (n != 1)})", fontsize=10)
        _heading_axis(ax)
    axes[0, 0].legend(fontsize=7, loc="lower left", ncol=3)
    if title:
        fig.suptitle(title, fontsize=11)
    _bottom_label_only(axes)
    fig.tight_layout()
    return fig


def plot_single_place(headings_deg: np.ndarray, curves: Mapping[str, np.ndarray],
                      bounds_deg: Mapping[str, tuple[float, float, float]], place: str, ax=None):
    """One place's curve per representation, BoA bounds (red dashed) and mean (green dashed), as Fig. 6.

    ``bounds_deg[rep]`` = (left_deg, right_deg, boa_pct). Each curve is scaled to 0..1. ``ax``: one
    Axes per representation (default a new figure). Returns the figure.
    """
    reps = list(curves)
    fig, axes = _panels(ax, len(reps), 1, (7, 2.2 * len(reps)), sharex=True)
    for ax, rep in zip(axes[:, 0], reps):
        f = np.asarray(curves[rep], dtype=float)
        span = f.max() - f.min()
        s = (f - f.min()) / (span if span > 0 else 1.0)
        ax.plot(np.append(headings_deg, 360.0), np.append(s, s[0]), color="tab:blue", marker=".", ms=3, lw=1.2)
        left, right, pct = bounds_deg[rep]
        if pct < 100:
            ax.axvline(left, color="r", ls="--", lw=1.2)
            ax.axvline(right, color="r", ls="--", lw=1.2)
        ax.axhline(s.mean(), color="g", ls="--", lw=1.2)
        ax.set_title(f"{_label(rep)} — place {place}: BoA {pct:.1f} %", fontsize=10)
        ax.set_ylabel("familiarity (scaled)")
        _heading_axis(ax)
    _bottom_label_only(axes)
    fig.tight_layout()
    return fig


def plot_boa_vs_smoothing(spans: Sequence[float], mean_boa_pct: Mapping[str, Sequence[float]],
                          span_label: str = "smoothing span [deg]", title: str | None = None, ax=None):
    """Mean BoA [%] against the moving-average span, one line per representation (Fig. 10).

    ``span_label`` names the spans' unit (degrees or samples, by smoothing reading). ``ax``: the
    Axes to draw in (default a new figure). Returns the figure.
    """
    fig, axes = _panels(ax, 1, 1, (6, 3.5))
    ax = axes[0, 0]
    for rep, values in mean_boa_pct.items():
        ax.plot(spans, values, marker="o", ms=4, label=_label(rep))
    ax.set_xlabel(span_label)
    if title:
        ax.set_title(title, fontsize=10)
    ax.set_ylabel("BoA average [%]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_boa_vs_smoothing_readings(spans: Sequence[float], by_reading: Mapping[str, Mapping[str, Sequence[float]]],
                                   ax=None):
    """Fig. 10 under several smoothing readings side by side: ``by_reading[axis label][rep]`` = mean BoA per span.

    ``ax``: one Axes per reading (default a new figure). Returns the figure.
    """
    fig, axes = _panels(ax, 1, len(by_reading), (5.5 * len(by_reading), 3.6), sharey=True)
    for ax, (label, mean_boa_pct) in zip(axes[0], by_reading.items()):
        for rep, values in mean_boa_pct.items():
            ax.plot(spans, values, marker="o", ms=4, label=_label(rep))
        ax.set_xlabel(label)
        ax.grid(True, alpha=0.3)
    axes[0, 0].set_ylabel("BoA average [%]")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_smoothed_curves(headings_deg: np.ndarray, smoothed: Mapping[str, Mapping[float, np.ndarray]], place: str,
                         span_unit: str = "°", ax=None):
    """One place's curves smoothed at several spans, one panel per representation (Fig. 11).

    ``smoothed[rep][span]`` = curve (n,); each is scaled to 0..1 for display; the
    legend reads ``span {span}{span_unit}`` (``"°"`` or ``" samples"``). ``ax``: one Axes per
    representation (default a new figure). Returns the figure.
    """
    reps = list(smoothed)
    fig, axes = _panels(ax, len(reps), 1, (7, 2.2 * len(reps)), sharex=True)
    h = np.append(headings_deg, 360.0)
    for ax, rep in zip(axes[:, 0], reps):
        for span, f in smoothed[rep].items():
            f = np.asarray(f, dtype=float)
            rng = f.max() - f.min()
            s = (f - f.min()) / (rng if rng > 0 else 1.0)
            ax.plot(h, np.append(s, s[0]), lw=1.2, label="no smoothing" if span == 0 else f"span {span:g}{span_unit}")
        ax.set_title(f"{_label(rep)} — place {place}", fontsize=10)
        ax.set_ylabel("familiarity (scaled)")
        ax.legend(fontsize=7, loc="lower left")
        _heading_axis(ax)
    _bottom_label_only(axes)
    fig.tight_layout()
    return fig


def plot_familiarity_maps(result, title: str = "", ax=None):
    """Familiarity maps with steepest-ascent arrows and local optima, one panel per representation.

    ``result`` is a :class:`famcli.analysis.translation.TranslationResult`; ``ax``: one Axes per
    representation (default a new figure). Returns the figure.
    """
    reps = list(result.familiarity)
    fig, axes = _panels(ax, 1, len(reps), (4.2 * len(reps), 4.0))
    pts = result.points_xy
    ref = result.places.index(result.reference)
    for ax, rep in zip(axes[0], reps):
        F = result.familiarity[rep]
        rng = np.nanmax(F) - np.nanmin(F)
        S = (F - np.nanmin(F)) / (rng if rng > 0 else 1.0)
        if result.layout.is_grid:
            xs, ys = result.layout.xs_m, result.layout.ys_m
            dx = (xs[1] - xs[0]) / 2 if len(xs) > 1 else 0.5
            dy = (ys[1] - ys[0]) / 2 if len(ys) > 1 else 0.5
            im = ax.imshow(result.grid(S), origin="lower", cmap="viridis", vmin=0, vmax=1,
                           extent=(xs[0] - dx, xs[-1] + dx, ys[0] - dy, ys[-1] + dy), aspect="equal")
        else:
            im = ax.scatter(pts[:, 0], pts[:, 1], c=S, cmap="viridis", vmin=0, vmax=1, s=120)
            ax.set_aspect("equal")
        A = result.arrows[rep]
        ax.quiver(pts[:, 0], pts[:, 1], A[:, 0], A[:, 1], angles="xy", scale_units="xy", scale=2.0,
                  color="w", width=0.006)
        opt = result.optima[rep]
        ax.plot(pts[ref, 0], pts[ref, 1], "kx", ms=7, mew=2, label="reference", zorder=3)
        ax.plot(pts[opt, 0], pts[opt, 1], "o", mfc="none", mec="r", ms=12, mew=2, label="local optimum", zorder=4)
        ax.set_title(f"{_label(rep)}: {int(opt.sum())} local optim{'um' if opt.sum() == 1 else 'a'}", fontsize=10)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label="familiarity (scaled)")
    axes[0, 0].legend(fontsize=7, loc="upper left")
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig
