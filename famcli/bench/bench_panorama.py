"""Panorama view cutting: PanoramaCutter (remap table once per camera) against cut_view per view.

Views are cut from a 1024×512 panorama (the real Poly Haven ``lebombo_1k.hdr``
when the team's real-data folder is present (docs/developing.md), else a seeded random one of that size) at
72 headings. The reference recomputes the remap table for every view
(:func:`famcli.camera.cut_view`). Target: ≥ 500 views/s at 64×36.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from famcli.bench import BenchTable, median_seconds, real_data
from famcli.camera import Camera, PanoramaCutter, cut_view

__all__ = ["load_panorama", "run"]


def load_panorama(data_dir: Path | None = None) -> tuple[np.ndarray, str]:
    """The benchmark panorama (1024×512 RGB uint8) and where it came from."""
    found = real_data(data_dir, "lebombo_1k.hdr")
    if found:
        path = found[0]
        from famcli.sources.panorama import read_panorama

        return read_panorama(path), path.name
    return np.random.default_rng(0).integers(0, 256, (512, 1024, 3), dtype=np.uint8), "random 1024×512"


def run(quick: bool = False, data_dir: Path | None = None) -> BenchTable:
    pano, origin = load_panorama(data_dir)
    headings = np.arange(72) * 5.0
    repeat = 3 if quick else 7
    table = BenchTable(f"Panorama view cutting (72 headings from {origin})")
    for size, target in (((64, 36), 500.0), ((320, 180), None)):
        cam = Camera(size[0], size[1], 90.0)

        def famcli_views():
            cutter = PanoramaCutter(pano, cam)  # table built once per camera: included in the time
            return [cutter.view(h) for h in headings]

        def reference_views():
            return [cut_view(pano, cam, h) for h in headings]

        fam_s = median_seconds(famcli_views, repeat=repeat, warmup=1)
        ref_s = median_seconds(reference_views, repeat=repeat, warmup=1)
        fam_vps, ref_vps = len(headings) / fam_s, len(headings) / ref_s
        table.add(
            f"{size[0]}×{size[1]}, hfov 90°",
            f"{fam_vps:.0f} views/s",
            f"{ref_vps:.0f} views/s (cut_view, table per view)",
            f"{fam_vps / ref_vps:.1f}× faster",
            f"≥ {target:.0f} views/s" if target else "",
            (fam_vps >= target) if target else None,
        )
    table.notes.append(f"medians of {repeat} runs of 72 views; cutter construction included; OpenCV {cv2.__version__}, "
                       f"{os.cpu_count()} CPUs shared")
    return table
