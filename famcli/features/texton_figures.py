"""Figures of a texton dictionary and of one histogram (thesis Fig. 5b, 5c)."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING
import numpy as np

if TYPE_CHECKING:
    from famcli.features.texton_histogram import TextonHistogram
    from famcli.features.textons import TextonDictionary

__all__ = ["texton_mosaic", "mosaic_shape_px", "save_texton_mosaic", "save_histogram_figure"]

#: Mosaic figure layout: textons per row, inches per texton cell, title band, dots per inch.
MOSAIC_COLUMNS = 10
MOSAIC_CELL_IN = 0.75
MOSAIC_TITLE_IN = 0.5
FIGURE_DPI = 100
#: Example-histogram figure size in inches (width, height).
HISTOGRAM_FIGSIZE_IN = (10.0, 3.5)


def mosaic_shape_px(n_textons: int) -> tuple[int, int]:
    """(width, height) in pixels of the PNG written by :func:`save_texton_mosaic` for K textons.

    Columns = min(K, 10), rows = ⌈K / columns⌉; each texton cell is 0.75 in and
    the title band 0.5 in, at 100 dpi: K = 50 gives 750 × 425 pixels.
    """
    cols = min(int(n_textons), MOSAIC_COLUMNS)
    rows = -(-int(n_textons) // cols)
    return int(round(cols * MOSAIC_CELL_IN * FIGURE_DPI)), int(round((rows * MOSAIC_CELL_IN + MOSAIC_TITLE_IN) * FIGURE_DPI))


def texton_mosaic(dictionary: TextonDictionary, cell_px: int = 15, gap_px: int = 2) -> np.ndarray:
    """The textons as one uint8 image (rows of up to 10), each enlarged to ``cell_px`` (nearest).

    Values keep the dictionary's absolute 0–1 scale (0 black, 1 white); gaps are white.
    """
    T = dictionary._fitted()
    k = T.shape[0]
    cols = min(k, MOSAIC_COLUMNS)
    rows = -(-k // cols)
    p = dictionary.patch_size
    rep = max(1, cell_px // p)
    cell = p * rep
    ch = 1 if dictionary.gray else 3
    out = np.full((rows * (cell + gap_px) + gap_px, cols * (cell + gap_px) + gap_px, ch), 255, dtype=np.uint8)
    tiles = np.clip(np.rint(T * 255.0), 0, 255).astype(np.uint8).reshape(k, p, p, ch)
    tiles = tiles.repeat(rep, axis=1).repeat(rep, axis=2)
    for i in range(k):  # K tiles (50), not pixels
        r, c = divmod(i, cols)
        y, x = gap_px + r * (cell + gap_px), gap_px + c * (cell + gap_px)
        out[y : y + cell, x : x + cell] = tiles[i]
    return out[..., 0] if dictionary.gray else out


def save_texton_mosaic(dictionary: TextonDictionary, path: os.PathLike | str, title: str | None = None,
                       dpi: float | None = None, figure_format: str = "png") -> None:
    """Write the textons as a mosaic (thesis Fig. 5b): PNG by default, else ``figure_format`` (svg, pdf).

    At the default ``dpi`` (:data:`FIGURE_DPI`) the PNG's size is :func:`mosaic_shape_px`; other
    resolutions scale it.

    The grey levels are stretched from the darkest to the brightest texton value for display.
    """
    from matplotlib.figure import Figure  # no pyplot: Agg renders the PNG, no global backend change

    k = dictionary._fitted().shape[0]
    w_px, h_px = mosaic_shape_px(k)
    fig = Figure(figsize=(w_px / FIGURE_DPI, h_px / FIGURE_DPI), dpi=FIGURE_DPI)
    top = 1.0 - MOSAIC_TITLE_IN * FIGURE_DPI / h_px
    ax = fig.add_axes((0.0, 0.0, 1.0, top))
    img = texton_mosaic(dictionary)
    # Stretch the textons' own range to black..white (they are means of patches: low contrast).
    lo, hi = (float(dictionary.textons_.min()) * 255.0, float(dictionary.textons_.max()) * 255.0)
    if hi - lo < 1.0:
        lo, hi = 0.0, 255.0
    shown = img.astype(np.float32) if dictionary.gray else np.clip((img.astype(np.float32) - lo) / (hi - lo), 0, 1)
    ax.imshow(shown, cmap="gray" if dictionary.gray else None, vmin=lo if dictionary.gray else None,
              vmax=hi if dictionary.gray else None, interpolation="nearest", aspect="auto")
    ax.set_axis_off()
    p = dictionary.patch_size
    fig.suptitle(title or f"{k} textons of {p}x{p} pixels ({'greyscale' if dictionary.gray else 'colour'})",
                 y=1.0 - 0.5 * (1.0 - top), va="center", fontsize=10)
    fig.savefig(path, dpi=FIGURE_DPI if dpi is None else dpi, format=figure_format)


def save_histogram_figure(representation: TextonHistogram, image: np.ndarray, path: os.PathLike | str,
                          title: str | None = None, dpi: float | None = None, figure_format: str = "png") -> np.ndarray:
    """Write one image beside its texton histogram (thesis Fig. 5a, 5c); returns the histogram.

    PNG at :data:`FIGURE_DPI` by default (``dpi``, ``figure_format`` as :func:`save_texton_mosaic`'s).
    """
    from matplotlib.figure import Figure  # no pyplot: Agg renders the PNG, no global backend change

    hist = representation.histogram(image)
    d = representation.dictionary
    from famcli.features.textons import _prepare

    shown = _prepare(image, d.gray)
    fig = Figure(figsize=HISTOGRAM_FIGSIZE_IN, dpi=FIGURE_DPI)
    ax_img = fig.add_axes((0.02, 0.12, 0.36, 0.76))
    ax_img.imshow(shown, cmap="gray" if shown.ndim == 2 else None, vmin=0, vmax=255)
    ax_img.set_axis_off()
    ax = fig.add_axes((0.45, 0.16, 0.53, 0.72))
    ax.bar(np.arange(1, len(hist) + 1), hist, width=0.8, color="0.3")
    ax.set_xlim(0.3, len(hist) + 0.7)
    ax.set_xlabel("texton")
    ax.set_ylabel("fraction of patches")
    p = d.patch_size
    n = representation.patches_per_image
    npatch = (shown.shape[0] - p + 1) * (shown.shape[1] - p + 1) if n is None else min(n, (shown.shape[0] - p + 1) * (shown.shape[1] - p + 1))
    fig.suptitle(title or f"texton histogram ({npatch} patches of {p}x{p})", fontsize=10)
    fig.savefig(path, dpi=FIGURE_DPI if dpi is None else dpi, format=figure_format)
    return hist
