"""Why famcli's sports-hall HSV differs from the thesis's (Table I: BoA 6.90 %, correlation 0.80): one change at a time.

HSV histograms (hue and value of the pixels with saturation ≥ 0.2) leave three choices open that the thesis
does not state or that famcli's hall makes for it:

- the normalisation: famcli divides by the pixels selected; dividing by all pixels keeps how many passed;
- the floor: famcli's wooden floor (RGB ≈ 196, 150, 96: saturation ≈ 0.51) passes the threshold, so HSV
  counts the floor, which looks alike at every heading; the variants drop the rows below the horizon, or
  raise the threshold to 0.6, above the floor's saturation;
- the photographs famcli hangs on the hall's walls (the thesis's hall shows none): the places re-rendered
  without them.

Each variant is scored at the same places with the perfect memory the table uses, and the unchanged
variant is checked against the table's own per-place numbers (it must equal them).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Mapping, Sequence

import cv2
import numpy as np

__all__ = ["hsv_histograms", "HSV_VARIANTS", "variant_metrics", "hsv_ablation_block"]


def hsv_histograms(images: np.ndarray, bins: int = 25, min_saturation: float = 0.2, by: str = "selected",
                   rows: slice | None = None) -> np.ndarray:
    """Hue and value histograms of the pixels with saturation ≥ ``min_saturation`` (famcli's HSV, with options).

    Parameters
    ----------
    images : array (n, h, w, 3) uint8, RGB
    bins : int
    min_saturation : float
        0–1 scale (thesis: 0.2).
    by : {"selected", "all"}
        Divide each histogram by the pixels selected (famcli) or by all pixels of the frame.
    rows : slice, optional
        Only these image rows (e.g. above the horizon).

    Returns
    -------
    array (n, 2 · bins) float32
    """
    from famcli.features.hsv import saturation_threshold_u8

    s_min = saturation_threshold_u8(min_saturation)
    out = np.zeros((len(images), 2 * bins), dtype=np.float32)
    for i, img in enumerate(images):
        part = np.ascontiguousarray(img[rows] if rows is not None else img)
        hsv = cv2.cvtColor(part, cv2.COLOR_RGB2HSV_FULL)
        mask = (hsv[..., 1] >= s_min).astype(np.uint8) * 255
        n_sel = int(np.count_nonzero(mask))
        if n_sel == 0:
            continue
        joint = cv2.calcHist([hsv], [0, 2], mask, [bins, bins], [0, 256] * 2)
        out[i, :bins], out[i, bins:] = joint.sum(axis=1), joint.sum(axis=0)
        out[i] /= np.float32(n_sel if by == "selected" else part.shape[0] * part.shape[1])
    return out


def _upper_half(h: int) -> slice:
    return slice(0, h // 2)  # a level camera's horizon is the middle row: above it, walls; below, the floor


#: name → (what it changes, encoder of a batch of RGB frames)
HSV_VARIANTS: dict[str, tuple[str, Callable[[np.ndarray], np.ndarray]]] = {
    "famcli": ("as the table (normalised by the pixels selected)", lambda im: hsv_histograms(im)),
    "all-pixels": ("normalised by all pixels of the frame", lambda im: hsv_histograms(im, by="all")),
    "no-floor": ("rows above the horizon only (the floor left out)",
                 lambda im: hsv_histograms(im, rows=_upper_half(im.shape[1]))),
    "saturation-0.6": ("saturation threshold 0.6 (above the floor's ≈ 0.51)",
                       lambda im: hsv_histograms(im, min_saturation=0.6)),
}


def variant_metrics(dataset_dir: Path, places: Sequence[str] | None,
                    encoders: Mapping[str, Callable[[np.ndarray], np.ndarray]],
                    trained_heading_deg: float = 180.0) -> dict[str, dict[str, dict[str, float]]]:
    """Per-place BoA, peak ratio and correlation of each encoder's histograms against the trained view's.

    Returns ``{variant: {place: {"boa_pct", "peak_ratio", "correlation"}}}``; the familiarity is the perfect
    memory's −SSD to the view at ``trained_heading_deg``, as ``analyze rotation`` scores it.
    """
    from famcli.analysis.rotation import PlaceCurves, RotationCurves, bin_headings, rotation_metrics
    from famcli.dataset import Dataset
    from famcli.memory.base import make_memory

    ds = Dataset.read(dataset_dir, check_images=False)
    frames = ds.frames
    wanted = list(dict.fromkeys(frames["place"].astype(str))) if places is None else list(places)
    curves = {name: [] for name in encoders}
    headings = None
    for place in wanted:
        pos = np.flatnonzero(frames["place"].astype(str).to_numpy() == place)
        bins = bin_headings(frames["heading_deg"].to_numpy()[pos], 5.0)
        order = pos[np.asarray(bins.frame)]
        images = np.stack([ds.read_image(int(i)) for i in order])
        trained = int(np.argmin(np.abs(((bins.headings_deg - trained_heading_deg) + 180) % 360 - 180)))
        headings = bins.headings_deg
        for name, encode in encoders.items():
            X = encode(images)
            mem = make_memory("perfect")
            mem.fit(X[trained : trained + 1])
            curves[name].append(PlaceCurves(place, order, trained, {"hsv": mem.score_samples(X).astype(float)}))
    out = {}
    for name, pcs in curves.items():
        rc = RotationCurves(np.asarray(headings), 5.0, trained_heading_deg, ["hsv"], pcs, {})
        m = rotation_metrics(rc)
        out[name] = {p: {k: v[k] for k in ("boa_pct", "peak_ratio", "correlation")}
                     for p, v in m["per_place"]["hsv"].items()}
    return out


def hsv_ablation_block(results: Mapping[str, dict], table_per_place: Mapping[str, dict],
                       meanings: Mapping[str, str]) -> str:
    """The report's HSV ablation table: each variant's means over the same places with bootstrap intervals."""
    from famcli.report.comparison import bootstrap_ci
    from famcli.report.tables import markdown_table

    rows, gaps = [], {}
    places = list(results["famcli"])
    same = all(abs(results["famcli"][p]["boa_pct"] - table_per_place[p]["boa_pct"]) < 1e-6 and
               abs(results["famcli"][p]["correlation"] - table_per_place[p]["correlation"]) < 1e-9 for p in places)
    for name, per_place in results.items():
        cells = []
        for key, unit, d in (("boa_pct", "%", 1), ("peak_ratio", "", 2), ("correlation", "", 3)):
            v, lo, hi = bootstrap_ci([per_place[p][key] for p in per_place], "mean", seed=0)
            cells.append(f"{v:.{d}f}{unit} ({lo:.{d}f}–{hi:.{d}f})")
            if key != "peak_ratio":
                gaps.setdefault(name, []).append(abs(v - {"boa_pct": 6.90, "correlation": 0.80}[key]) /
                                                 abs(np.mean([results["famcli"][p][key] for p in places]) -
                                                     {"boa_pct": 6.90, "correlation": 0.80}[key]))
        rows.append((name, meanings[name], *cells))
    rows.insert(0, ("thesis", "Table I, sports hall", "6.90%", "0.53", "0.80"))
    return ("*Sports hall HSV, one change at a time, at the " + f"{len(places)} places spread over the grid that the "
            "ablations use (means over places, 95 % bootstrap intervals)*\n\n"
            + markdown_table(["variant", "the change", "BoA", "peak ratio", "correlation"], rows) + "\n\n"
            + f"- The unchanged variant {'equals' if same else 'does NOT equal'} the table's own per-place numbers "
              "at these places (a check that the variants are scored as the table is).\n"
            + "- Share of famcli's gap to the thesis left by each change (BoA; correlation): " + "; ".join(
                f"{n} {g[0]:.0%}; {g[1]:.0%}" for n, g in gaps.items() if n != "famcli") + ". "
            + _closing(gaps) + "\n")


def _closing(gaps: Mapping[str, list]) -> str:
    closing = [n for n, g in gaps.items() if n != "famcli" and max(g) <= 0.5]
    if not closing:
        return "No single change closes half of both gaps: the HSV disagreement stays unexplained."
    return (f"{' and '.join(closing)} close{'s' if len(closing) == 1 else ''} at least half of both gaps: in this run, "
            "the measured cause of most of the hall's HSV disagreement.")


def render_without_photographs(out: Path, grid: str, spacing_m: float, size: tuple[int, int],
                               headings: int = 72, jobs: int = 2) -> Path:
    """The hall's places re-rendered with no photographs (a dataset of turns, as Table I's); returns its rotation folder."""
    from famcli.camera import Camera
    from famcli.render import CyberzooLayout, render_recording
    from famcli.worlds import load_world

    nx, ny = (int(v) for v in (str(grid).lower().split("x") * 2)[:2])
    layout = CyberzooLayout(grid=(nx, ny), spacing_m=spacing_m, headings=headings, translation_grid=1, routes=(),
                            turns="dataset", seed=0)
    render_recording(load_world("sports-hall", n_photos=0), out, Camera(size[0], size[1], 90.0), layout,
                     world_spec="sports-hall (n_photos=0)", show_progress=False, n_jobs=jobs)
    return out / "rotation"
