"""Video extraction: famcli's frames/s against plain OpenCV decode + PNG encode of the same file.

A synthetic 640×480 MJPEG AVI (moving gradient and noise, so the codec and PNG
have real work) is written to a temporary folder. The reference decodes it with
``cv2.VideoCapture.read`` and writes every frame with ``cv2.imwrite`` as PNG;
famcli runs :func:`famcli.sources.video_extract.extract_videos` (decode, colour
conversion, PNG frames, frames.csv, dataset.yaml, run.json, atomic rename).
Target: famcli's time ≤ 1.5 × the reference's.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np

from famcli.bench import BenchTable, median_seconds

__all__ = ["make_video", "run"]


def make_video(path: Path, n_frames: int = 200, width: int = 640, height: int = 480, fps: float = 25.0) -> Path:
    """Write a synthetic MJPEG AVI: a moving colour gradient with fixed-seed noise."""
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 40, size=(height, width, 3), dtype=np.uint8)
    xx = np.arange(width, dtype=np.float32)[None, :]
    yy = np.arange(height, dtype=np.float32)[:, None]
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (width, height))
    for k in range(n_frames):
        base = np.stack([(xx + 3 * k) % 256 + 0 * yy, (yy + 2 * k) % 256 + 0 * xx, ((xx + yy) / 4 + k) % 256], -1)
        w.write(np.clip(base * 0.8, 0, 215).astype(np.uint8) + noise)
    w.release()
    return path


def _reference(video: Path, out: Path) -> int:
    if out.exists():
        shutil.rmtree(out)
    out.mkdir()
    cap = cv2.VideoCapture(str(video), cv2.CAP_FFMPEG)
    n = 0
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        cv2.imwrite(str(out / f"{n:06d}.png"), frame)
        n += 1
    cap.release()
    return n


def run(quick: bool = False, data_dir: Path | None = None) -> BenchTable:
    from famcli.infra.progress import set_quiet
    from famcli.sources.video_extract import extract_videos

    n_frames = 60 if quick else 200
    repeat = 3 if quick else 5
    table = BenchTable("Video extraction (640×480 MJPEG → PNG frames)")
    tmp = Path(tempfile.mkdtemp(prefix="famcli-bench-video-"))
    set_quiet(True)
    try:
        video = make_video(tmp / "synthetic.avi", n_frames=n_frames)
        ref_s = median_seconds(lambda: _reference(video, tmp / "ref"), repeat=repeat, warmup=1)
        fam_s = median_seconds(lambda: extract_videos([video], tmp / "ds", overwrite=True), repeat=repeat, warmup=1)
        ratio = fam_s / ref_s
        table.add(
            f"{n_frames} frames, every frame",
            f"{n_frames / fam_s:.0f} frames/s",
            f"{n_frames / ref_s:.0f} frames/s (cv2 read + imwrite PNG)",
            f"{ratio:.2f}× the time",
            "≤ 1.5×",
            ratio <= 1.5,
        )
        sel_s = median_seconds(lambda: extract_videos([video], tmp / "ds", every=10, overwrite=True), repeat=repeat, warmup=1)
        table.add(
            f"{n_frames} frames, --every 10",
            f"{n_frames / sel_s:.0f} frames/s decoded",
            f"{n_frames / ref_s:.0f} frames/s (all frames written)",
            f"{sel_s / ref_s:.2f}× the time",
        )
        table.notes.append(f"medians of {repeat} runs; OpenCV {cv2.__version__}, {os.cpu_count()} CPUs, "
                           "unselected frames are grabbed but not converted")
    finally:
        set_quiet(False)
        shutil.rmtree(tmp, ignore_errors=True)
    return table
