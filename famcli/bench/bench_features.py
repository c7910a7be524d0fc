"""Benchmark of the image representations (issue 3 "Speed"), famcli beside straightforward references.

Cases (480×320 frames, K = 50 textons of 5×5, medians of repeated runs in one process):

- full-patch texton histogram (150,416 patches) vs a per-patch Python loop (timed on a few
  thousand patches and scaled per patch) — target ≥ 20× faster — and vs the matrix-product
  floor, the (150,416 × 25)·(25 × 50) float32 product alone (into a kept buffer) — target within 3×;
- texton histogram of 2000 sampled patches — target ≥ 1000 frames/s;
- HSV histogram — target ≤ 1 ms — vs float HSV (matplotlib's rgb_to_hsv) + np.histogram;
- raw 64×36 and edges 64×36 per frame, vs scikit-image rgb2gray + resize;
- peak RSS of ``encode_dataset`` over 10k and 100k frames on disk (full run only), in a child
  process, to show that streaming keeps memory bounded.

Run: ``python -m famcli.bench --only features [--quick]``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from famcli.bench import BenchTable, alternating_medians, median_seconds
from famcli.features import HsvHistogram, RawPixels, TextonDictionary, TextonHistogram, VerticalEdges

__all__ = ["run"]

_W, _H, _K, _P = 480, 320, 50, 5


def _frame(seed: int = 0) -> np.ndarray:
    """A deterministic textured RGB frame (smoothed noise with saturated colour blobs)."""
    rng = np.random.default_rng(seed)
    img = rng.integers(0, 256, (_H, _W, 3), dtype=np.uint8)
    img = cv2.GaussianBlur(img, (0, 0), 2.0)
    blobs = cv2.resize(rng.integers(0, 256, (8, 12, 3), dtype=np.uint8), (_W, _H), interpolation=cv2.INTER_CUBIC)
    return cv2.addWeighted(img, 0.5, blobs, 0.5, 0)


def _loop_labels(gray: np.ndarray, textons: np.ndarray, n_patches: int) -> np.ndarray:
    """The straightforward reference: one Python iteration per patch (the first ``n_patches``)."""
    win = sliding_window_view(gray.astype(np.float32) / 255.0, (_P, _P))
    wp = win.shape[1]
    labels = np.empty(n_patches, np.int64)
    for j in range(n_patches):
        patch = win[j // wp, j % wp].ravel()
        labels[j] = np.argmin(((textons - patch) ** 2).sum(axis=1))
    return labels


def _loop_histogram(gray: np.ndarray, textons: np.ndarray, n_patches: int) -> np.ndarray:
    return np.bincount(_loop_labels(gray, textons, n_patches), minlength=len(textons)) / n_patches


def _hsv_reference(rgb: np.ndarray, bins: int = 25, min_saturation: float = 0.2) -> np.ndarray:
    """The straightforward reference: float HSV (matplotlib) and np.histogram."""
    from matplotlib.colors import rgb_to_hsv

    hsv = rgb_to_hsv(rgb.astype(np.float32) / 255.0)
    sel = hsv[..., 1] >= min_saturation
    h, _ = np.histogram(hsv[..., 0][sel], bins=bins, range=(0.0, 1.0))
    v, _ = np.histogram(hsv[..., 2][sel], bins=bins, range=(0.0, 1.0))
    n = max(int(sel.sum()), 1)
    return np.concatenate([h, v]).astype(np.float32) / n


def _skimage_raw(rgb: np.ndarray) -> np.ndarray:
    from skimage.color import rgb2gray
    from skimage.transform import resize

    return resize(rgb2gray(rgb), (36, 64), anti_aliasing=True).astype(np.float32).ravel()


_RSS_CHILD = r"""
import json, sys, time
from famcli.dataset import Dataset
from famcli.features import HsvHistogram
from famcli.frames import encode_dataset
from famcli.model import FamiliarityModel
from famcli.memory import PerfectMemory

def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key + ":"):
            return int(line.split()[1])

ds = Dataset.read(sys.argv[1])
before = status("VmRSS")
try:  # reset the high-water mark so VmHWM is the peak while encoding (Linux >= 4.0)
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")
    reset = True
except OSError:
    reset = False
t0 = time.perf_counter()
X = encode_dataset(ds, FamiliarityModel(HsvHistogram(), PerfectMemory()), chunk_size=256)
dt = time.perf_counter() - t0
print(json.dumps({"n": len(X), "before_kb": before, "peak_kb": status("VmHWM"), "reset": reset, "seconds": dt,
                  "out_bytes": X.nbytes}))
"""


def _rss_case(n_frames: int, folder: str) -> dict:
    """Write an n-frame dataset of 48×32 PNGs, encode it (hsv) in a child process, report its peak RSS."""
    from famcli.dataset import DatasetWriter

    target = os.path.join(folder, f"ds{n_frames}")
    rng = np.random.default_rng(1)
    tiles = [cv2.resize(rng.integers(0, 256, (4, 6, 3), dtype=np.uint8), (48, 32)) for _ in range(64)]
    with DatasetWriter(target, name=f"bench{n_frames}") as w:
        for i in range(n_frames):
            w.add(tiles[i % 64], sequence="s", index=i, t=i * 0.05)  # index given: no per-row recount
    out = subprocess.run([sys.executable, "-c", _RSS_CHILD, target], capture_output=True, text=True, check=True)
    shutil.rmtree(target, ignore_errors=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def run(quick: bool = False, data_dir: Path | None = None) -> BenchTable:
    table = BenchTable("Image representations (issue 3): 480x320 frames, K = 50 textons of 5x5")
    repeat = 5 if quick else 9
    rgb = _frame()
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    n_loop, n_diff, gap = _texton_rows(table, gray, repeat, quick)
    _hsv_raw_edges_rows(table, rgb, repeat)
    _streaming_rows(table, quick)
    table.notes.append(f"assignments: the fast path and the per-patch loop agree on {n_loop - n_diff} of the first "
                       f"{n_loop} patches; the others are ties (float64 distance gap {gap:.1e}: integer pixels make "
                       "exact ties between textons that are themselves patches)")
    table.notes.append("frame: deterministic smoothed noise with colour blobs; textons: 50 distinct patches of it; "
                       "BLAS threads as configured (threadpoolctl in the header)")
    return table




def _texton_rows(table: BenchTable, gray: np.ndarray, repeat: int, quick: bool) -> tuple[int, int, float]:
    """Texton histograms: all patches vs a per-patch loop and the product floor; sampled patches; the sampler.
    Returns the patches the loop checked, how many labels differed, and their float64 distance gap."""
    n_all = (_H - _P + 1) * (_W - _P + 1)
    # Textons: 50 distinct patches of the frame (timing does not depend on how they were found).
    win = sliding_window_view(gray, (_P, _P)).reshape(-1, _P * _P)
    pick = np.random.default_rng(2).choice(len(win), _K, replace=False)
    dictionary = TextonDictionary.from_textons(win[pick].astype(np.float32) / 255.0, patch_size=_P)
    full = TextonHistogram(dictionary)
    sampled = TextonHistogram(dictionary, patches_per_image=2000)

    # -- full-patch histogram: famcli, per-patch loop, matmul floor --------------------------------
    n_loop = 2000 if quick else 5000
    t_loop = median_seconds(lambda: _loop_histogram(gray, dictionary.textons_, n_loop), repeat=3, warmup=1)
    t_loop_frame = t_loop / n_loop * n_all
    P = np.ascontiguousarray(win.astype(np.float32) / 255.0)
    TT = np.ascontiguousarray(dictionary.textons_.T)
    from famcli.infra.blas import blas_threads, one_blas_thread

    # famcli and the floor alternate in one loop (the load drifts); at the default thread setting. The
    # floor writes into a kept buffer: a fresh 30 MB result would time the kernel's page faults too.
    n_blas = blas_threads()
    product = np.empty((n_all, _K), dtype=np.float32)

    def floor():
        np.matmul(P, TT, out=product)

    t_full, t_floor_default = alternating_medians([lambda: full.histogram(gray), floor],
                                                  repeat=repeat, warmup=2, min_time_s=0.05)
    with one_blas_thread():
        t_full_1, t_floor_1 = alternating_medians([lambda: full.histogram(gray), floor],
                                                  repeat=repeat, warmup=2, min_time_s=0.05)
    t_floor = t_floor_default
    # check the fast path against the loop on the patches the loop saw (same assignment rule)
    labels = full.labels(gray).ravel()[:n_loop]
    ref = _loop_labels(gray, dictionary.textons_, n_loop)
    diff = np.flatnonzero(labels != ref)
    d64 = ((P[diff, None, :].astype(np.float64) - dictionary.textons_[None].astype(np.float64)) ** 2).sum(-1)
    gap = float((d64[np.arange(len(diff)), labels[diff]] - d64[np.arange(len(diff)), ref[diff]]).max()) if len(diff) else 0.0
    table.add(f"textons, all {n_all} patches / frame", f"{t_full * 1e3:.1f} ms",
              f"{t_loop_frame * 1e3:.0f} ms (Python loop per patch, timed on {n_loop} patches, scaled)",
              f"{t_loop_frame / t_full:.0f}x faster", ">= 20x", t_loop_frame / t_full >= 20)
    table.add(f"textons, all patches vs matrix-product floor, default threads ({n_blas} BLAS threads)",
              f"{t_full * 1e3:.1f} ms",
              f"{t_floor * 1e3:.1f} ms ((150416x25)·(25x50) float32 product alone, into a kept buffer, same threads)",
              f"{t_full / t_floor:.2f}x the floor", "<= 3x", t_full / t_floor <= 3)
    table.add("  … both on one BLAS thread (one band of patch rows)", f"{t_full_1 * 1e3:.1f} ms",
              f"{t_floor_1 * 1e3:.1f} ms", f"{t_full_1 / t_floor_1:.2f}x the floor", "", None)
    t_samp = median_seconds(lambda: sampled.histogram(gray, image_index=3), repeat=repeat, warmup=3, min_time_s=0.05)
    t_samp_loop = median_seconds(lambda: _loop_histogram(gray, dictionary.textons_, 2000), repeat=3, warmup=1)
    table.add("textons, 2000 sampled patches / frame", f"{1 / t_samp:.0f} frames/s ({t_samp * 1e3:.2f} ms)",
              f"{1 / t_samp_loop:.0f} frames/s (Python loop per patch)", f"{t_samp_loop / t_samp:.0f}x faster",
              ">= 1000 frames/s", 1 / t_samp >= 1000)
    from famcli.features.sampling import frame_key, sample_positions

    t_sampler = median_seconds(lambda: sample_positions(n_all, 2000, frame_key(gray), 0), repeat=repeat, warmup=3,
                               min_time_s=0.05)
    table.add("  … of which the sampler (frame key + PCG32 draws)", f"{t_sampler * 1e3:.2f} ms", "", "", "", None)

    return n_loop, len(diff), gap


def _hsv_raw_edges_rows(table: BenchTable, rgb: np.ndarray, repeat: int) -> None:
    """HSV, raw and edges against the libraries' straightforward ways."""
    # -- HSV -----------------------------------------------------------------------------------
    hsv = HsvHistogram()
    batch = rgb[None]
    t_hsv = median_seconds(lambda: hsv.encode(batch), repeat=repeat, warmup=3, min_time_s=0.05)
    t_hsv_ref = median_seconds(lambda: _hsv_reference(rgb), repeat=repeat, warmup=1, min_time_s=0.05)
    table.add("hsv histogram / frame", f"{t_hsv * 1e3:.2f} ms",
              f"{t_hsv_ref * 1e3:.2f} ms (matplotlib rgb_to_hsv + np.histogram)", f"{t_hsv_ref / t_hsv:.0f}x faster",
              "<= 1 ms", t_hsv <= 1e-3)

    # -- raw and edges -------------------------------------------------------------------------
    raw, edges = RawPixels(size=(64, 36)), VerticalEdges(size=(64, 36))
    many = np.repeat(batch, 32, axis=0)
    t_raw = median_seconds(lambda: raw.encode(many), repeat=repeat, warmup=1, min_time_s=0.05) / len(many)
    t_edges = median_seconds(lambda: edges.encode(many), repeat=repeat, warmup=1, min_time_s=0.05) / len(many)
    t_sk = median_seconds(lambda: _skimage_raw(rgb), repeat=repeat, warmup=1, min_time_s=0.05)
    table.add("raw 64x36 / frame (batch of 32)", f"{t_raw * 1e3:.3f} ms",
              f"{t_sk * 1e3:.2f} ms (skimage rgb2gray + resize)", f"{t_sk / t_raw:.0f}x faster")
    table.add("edges 64x36 / frame (batch of 32)", f"{t_edges * 1e3:.3f} ms", "", "", "")


def _streaming_rows(table: BenchTable, quick: bool) -> None:
    """Peak memory while 10k and 100k frames on disk are encoded (not with --quick)."""
    # -- streaming memory ----------------------------------------------------------------------
    if not quick:
        folder = tempfile.mkdtemp(prefix="famcli-bench-rss-")
        try:
            for n in (10_000, 100_000):
                t0 = time.perf_counter()
                r = _rss_case(n, folder)
                growth = (r["peak_kb"] - r["before_kb"]) / 1024
                table.add(f"encode_dataset hsv, {n} frames of 48x32 on disk, peak RSS while encoding",
                          f"{r['peak_kb'] / 1024:.0f} MB (+{growth:.0f} MB over the {r['before_kb'] / 1024:.0f} MB "
                          "after opening the dataset)",
                          f"output array {r['out_bytes'] / 2**20:.1f} MB; {r['n'] / r['seconds']:.0f} frames/s",
                          "", "bounded", None)
                if not r["reset"]:
                    table.notes.append("peak RSS could not be reset; it includes opening the dataset")
                table.notes.append(f"{n}-frame case took {time.perf_counter() - t0:.0f} s including writing the PNGs")
        finally:
            shutil.rmtree(folder, ignore_errors=True)
    else:
        table.notes.append("streaming-memory cases (10k, 100k frames) run only without --quick")


if __name__ == "__main__":
    print(run(quick="--quick" in sys.argv).markdown())
