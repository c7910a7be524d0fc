"""Benchmark: route recognition at survey scale (issue 30): time per query and peak memory as traversals grow.

Two traversals are rendered in the embedded photo room along one long Lissajous path (headings
along it, 64×32 frames, 2 cm apart): the reference at 1.5 m, the query half a frame further on,
10 cm lower, with a slow ±20 % exposure drift and sensor noise σ = 6 grey levels; the path crosses
itself, so some true matches are far apart in time. Writing them is not timed.

- **Growth:** ``famcli analyze route`` (the command, in a fresh process; raw 64×32, perfect memory,
  ground truth within 5 cm, sequences of 30 over 11 speeds 0.8 … 1.2, ``--no-figures``) at N × N
  frames. Time per query, and per query and 1,000 reference frames (the work of a query grows with
  the reference: every pair is scored); peak RSS (the command's VmHWM at exit); recall@1 against the whole-matrix
  path (famcli's float64 reference functions on the same vectors) where that fits.
- **Stages at 3,576 × 3,576** (the C++ peer's sample size): the blocked path (its run.json stages)
  against the whole-matrix path of famcli 0.1 run in this process on the same vectors: the score
  matrix, contrast enhancement, the sequence search and the metrics, alternating, medians.

``python -m famcli.bench --only route [--quick] [--scale small|default|large]``: quick (or small)
runs 500 and 2,000 frames; default 1k, 5k and 20k; large adds 35k.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import famcli.bench as bench
from famcli.bench import BenchTable

__all__ = ["run", "write_traversals"]

SPEEDS = ",".join(f"{v:.2f}" for v in np.linspace(0.8, 1.2, 11))
SEQUENCE_LENGTH = 30
TOLERANCE_M = 0.05
SPACING_M = 0.02


def _path(n: int, shift: float = 0.0) -> np.ndarray:
    """x, y, heading of ``n`` frames ``SPACING_M`` apart along a Lissajous curve inside ±4 m."""
    t = np.linspace(0, 2 * np.pi, 20001)
    x, y = 3.8 * np.sin(3 * t), 3.8 * np.sin(4 * t + 0.7)
    arc = np.r_[0.0, np.cumsum(np.hypot(np.diff(x), np.diff(y)))]
    s = (np.arange(n) + shift) * SPACING_M % arc[-1]
    tt = np.interp(s, arc, t)
    px, py = 3.8 * np.sin(3 * tt), 3.8 * np.sin(4 * tt + 0.7)
    heading = np.degrees(np.arctan2(4 * 3.8 * np.cos(4 * tt + 0.7), 3 * 3.8 * np.cos(3 * tt)))
    return np.stack([px, py, heading], axis=1)


def write_traversals(folder: Path, n: int, seed: int = 0) -> tuple[Path, Path]:
    """Render the reference and query traversals of ``n`` frames into ``folder`` (datasets ``ref``, ``qry``)."""
    from famcli.camera import Camera
    from famcli.dataset import DatasetWriter
    from famcli.worlds import load_world

    world, camera = load_world("photo-room"), Camera(64, 32, 90.0)
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for name, shift, z, drift, noise in (("ref", 0.0, 1.5, 0.0, 0.0), ("qry", 0.5, 1.4, 0.2, 6.0)):
        poses = _path(n, shift)
        with DatasetWriter(folder / name, camera=camera) as w:
            for k, (x, y, h) in enumerate(poses):
                img = world.view(x, y, z, h, camera).astype(np.float64)
                if noise:
                    img = img * (1 + drift * np.sin(2 * np.pi * k / 997)) + rng.normal(0, noise, img.shape)
                w.add(np.clip(img, 0, 255).astype(np.uint8), sequence="route", x=float(x), y=float(y), z=z,
                      heading_deg=float(h))
        out.append(folder / name)
    return out[0], out[1]


# The command's own peak: /proc/self/status's VmHWM, written at exit. (wait4's ru_maxrss would not do:
# Linux carries a process's peak across exec, so a child forked from this process, which holds the
# whole-matrix reference's arrays, would report this process's peak.)
_PEAK_WRAPPER = """
import atexit, sys
def _peak(path=sys.argv[1]):
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            open(path, "w").write(line.split()[1])
atexit.register(_peak)
from famcli.cli.main import main
main(sys.argv[2:])
"""


def _cli(ref: Path, qry: Path, out: Path, *extra: str) -> tuple[float, int, dict]:
    """Wall time, peak RSS (bytes) and run.json of one ``famcli analyze route`` in a fresh process."""
    peak_file = out.with_name(out.name + ".peak")
    argv = [sys.executable, "-c", _PEAK_WRAPPER, str(peak_file), "--quiet", "analyze", "route", str(ref), str(qry),
            "-o", str(out), "--overwrite", "--tolerance-m", str(TOLERANCE_M), "--representations", "raw",
            "--raw-size", "64x32", "--sequence-length", str(SEQUENCE_LENGTH), "--speeds", SPEEDS, *extra]
    t0 = time.perf_counter()
    proc = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"analyze route failed: {proc.stderr.strip().splitlines()[-1:] or proc.returncode}")
    return wall, int(peak_file.read_text()) * 1024, json.loads((out / "run.json").read_text())


def _whole_matrix(ref: Path, qry: Path) -> dict[str, float]:
    """famcli 0.1's path on one matrix: seconds per stage, and recall@1 single and after sequences."""
    from famcli.analysis.route import (route_metrics, route_ground_truth, score_matrix, local_contrast_normalise,
                                       sequence_scores)
    from famcli.dataset import Dataset
    from famcli.frames import encode_frames
    from famcli.model import ModelSpec, build_model

    r_ds, q_ds = Dataset.read(ref), Dataset.read(qry)
    models = {"raw": build_model(ModelSpec("raw", "perfect", representation_params={"size": (64, 32)}))}
    R, Q = (encode_frames(ds, None, models)["raw"] for ds in (r_ds, q_ds))
    truth = route_ground_truth(r_ds, q_ds, tolerance_m=TOLERANCE_M)
    times = {}
    t = time.perf_counter()
    S = score_matrix(models["raw"].new_memory, R, Q)
    times["scores"] = time.perf_counter() - t
    t = time.perf_counter()
    D = local_contrast_normalise(0.0 - S.astype(np.float64), 5)
    times["contrast"] = time.perf_counter() - t
    t = time.perf_counter()
    seq, _ = sequence_scores(D, SEQUENCE_LENGTH, [float(v) for v in SPEEDS.split(",")])
    times["sequences"] = time.perf_counter() - t
    t = time.perf_counter()
    single, after = route_metrics(S, truth, 10), route_metrics(seq, truth, 10)
    times["metrics"] = time.perf_counter() - t
    return {**times, "recall1": float(single.recall_at_k[0]), "seq_recall1": float(after.recall_at_k[0])}


def _growth(table: BenchTable, tmp: Path, sizes) -> None:
    first = None
    for n in sizes:
        ref, qry = write_traversals(tmp / f"n{n}", n)
        wall, rss, run = _cli(ref, qry, tmp / f"out{n}", "--no-figures")
        summary = json.loads((tmp / f"out{n}" / "summary.json").read_text())
        r1, s1 = summary["recall_at_k"]["raw"][0], summary["sequence"]["recall_at_k"]["raw"][0]
        per_query = wall / n
        per_pair_us = 1e6 * run["timings_s"]["score"] / (n * n) * 1000  # per query and 1,000 references
        first = first or per_pair_us
        check = ""
        if n <= 5000:
            whole = _whole_matrix(ref, qry)
            check = f"whole matrix: {whole['recall1']:.3f} / {whole['seq_recall1']:.3f}"
        table.add(f"N = {n:,}: {wall:.1f} s, {per_query * 1e3:.2f} ms per query, "
                  f"scoring {per_pair_us:.0f} µs per query per 1k references ({per_pair_us / first:.2f}× N = "
                  f"{sizes[0]:,}), recall@1 {r1:.3f}, sequences {s1:.3f}",
                  f"peak RSS {rss / 1e9:.2f} GB", check, f"block of {run['parameters']['block_rows']} rows",
                  "RSS < 2.5 GB at 20k; growth ≤ 1.3×", rss < 2.5e9 and per_pair_us / first <= 1.3)
        for p in (tmp / f"n{n}", tmp / f"out{n}"):
            import shutil

            shutil.rmtree(p, ignore_errors=True)


def _stages(table: BenchTable, tmp: Path, n: int, repeats: int) -> None:
    ref, qry = write_traversals(tmp / "peer", n)
    blocked, whole, total, with_figures = [], [], [], []
    for _ in range(repeats):  # alternating: both paths see the same drift of the load
        wall, _, run = _cli(ref, qry, tmp / "peer-out", "--no-figures")
        blocked.append(run["timings_s"])
        total.append(wall)
        wall_fig, _, _ = _cli(ref, qry, tmp / "peer-fig")
        with_figures.append(wall_fig)
        whole.append(_whole_matrix(ref, qry))
    med = lambda rows, key: float(np.median([r[key] for r in rows]))  # noqa: E731
    w = {k: med(whole, k) for k in ("scores", "contrast", "sequences", "metrics")}
    b_score = med(blocked, "score")
    table.add(f"{n:,} × {n:,}: scores, contrast, sequences, top-k (blocked) vs scores + contrast + sequences + "
              "metrics (whole matrix)", f"{b_score:.2f} s", f"{sum(w.values()):.2f} s "
              f"({', '.join(f'{k} {v:.2f}' for k, v in w.items())})", f"{sum(w.values()) / b_score:.1f}× faster")
    table.add(f"{n:,} × {n:,}: analyze route end to end", f"{np.median(total):.2f} s (no figures); "
              f"{np.median(with_figures):.2f} s with figures", "", f"encode {med(blocked, 'encode'):.2f} s, "
              f"report {med(blocked, 'report'):.2f} s")


def run(quick: bool = False, data_dir=None) -> BenchTable:
    scale = getattr(bench, "SCALE", "default")
    sizes = [500, 2000] if quick or scale == "small" else [1000, 5000, 20000]
    if scale == "large" and not quick:
        sizes.append(35000)
    table = BenchTable("Route recognition at survey scale (issue 30): analyze route in blocks")
    with tempfile.TemporaryDirectory(prefix="famcli-bench-route-") as tmp:
        _growth(table, Path(tmp), sizes)
        _stages(table, Path(tmp), 1000 if quick else 3576, 1 if quick else 3)
    table.notes += [
        "Traversals rendered in the photo room along a self-crossing Lissajous path, 64×32 frames 2 cm apart; the "
        "query half a frame on, 10 cm lower, ±20 % exposure drift, noise σ = 6; ground truth within 5 cm.",
        f"Every command: raw 64×32, perfect memory, sequences of {SEQUENCE_LENGTH} over the 11 speeds {SPEEDS}.",
        "Peak RSS: the command's VmHWM (/proc/self/status) at its exit: Python, numpy, OpenCV, the encoded frames "
        "and the memory included.",
        "Time per query per 1k references: the scoring stage (products, contrast, sequence search, top-k) over "
        "N² / 1000; every query is scored against every reference frame, so per query alone it grows with N.",
    ]
    return table
