"""Benchmark: rendering world views, famcli against straightforward references (one run, medians).

``python -m famcli.bench --only worlds [--quick]``.

Every case renders views at new poses (the per-pose remap cache is switched
off), with the camera's ray table already made (the first view of a camera).
References, measured side by side on the same poses:

- panorama room: the textbook pipeline from :mod:`famcli.camera` in float64:
  ``world_rays`` (a BLAS 3x3 product), :func:`~famcli.worlds.box.ray_box_exit`
  on (…, 3) arrays, ``direction_to_equirect`` and one remap.
- photo room / sports hall: the same float64 rays, then one ``cv2.remap`` per
  face from that face's own texture (six remaps, masked and combined) instead
  of one remap of the atlas.
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np

from famcli.bench import BenchTable, median_seconds
from famcli.camera import Camera, _wrap_pad, direction_to_equirect, world_rays
from famcli.worlds.box import ray_box_exit
from famcli.worlds.panorama_room import PanoramaRoom
from famcli.worlds.photo_room import PhotoRoom

__all__ = ["run"]

_TARGET_S = {(64, 36): 1e-3, (320, 240): 5e-3}


def _ms(t: float) -> str:
    return f"{t * 1e3:.3f} ms" if t < 1e-3 else f"{t * 1e3:.2f} ms"


def _poses(world, n: int = 64, z: float = 1.5):
    xmin, xmax, ymin, ymax = world.bounds()
    rng = np.random.default_rng(0)
    return [(rng.uniform(0.6 * xmin, 0.6 * xmax), rng.uniform(0.6 * ymin, 0.6 * ymax), z, rng.uniform(0, 360))
            for _ in range(n)]


class _Cycle:
    """Call ``fn`` on the next pose each time (so no two timed calls share a pose)."""

    def __init__(self, fn, poses):
        self.fn, self.poses, self.i = fn, poses, 0

    def __call__(self):
        p = self.poses[self.i % len(self.poses)]
        self.i += 1
        return self.fn(*p)


def _cpu_seconds(fn, n: int) -> float:
    # Median process CPU time per call: what the view costs this process, whatever else runs
    # on the machine (both threads of OpenCV's remap are counted).
    samples = []
    for _ in range(n):
        t0 = time.process_time()
        fn()
        samples.append(time.process_time() - t0)
    return float(np.median(samples))


def _ref_panorama(room: PanoramaRoom, camera: Camera):
    padded = _wrap_pad(room.panorama)
    h, w = room.panorama.shape[:2]

    def render(x, y, z, heading):
        rays = world_rays(camera, heading)
        _, _, hit = ray_box_exit((x, y, z), rays, room.room_box_m)
        col, row = direction_to_equirect(hit - room.capture_m, w, h)
        return cv2.remap(padded, col.astype(np.float32), row.astype(np.float32), cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)

    return render


def _ref_photo(room: PhotoRoom, camera: Camera):
    tiles = []
    for f in range(6):  # each face's texture on its own, with its one-pixel border
        ox, oy, w, h = room.tiles[f]
        tiles.append(np.ascontiguousarray(room.atlas[oy - 1 : oy + h + 1, ox - 1 : ox + w + 1]))
    A, B = room._A.astype(np.float64), room._B.astype(np.float64)

    def render(x, y, z, heading):
        rays = world_rays(camera, heading)
        _, face, hit = ray_box_exit((x, y, z), rays, room.room_box_m)
        out = np.zeros((camera.height, camera.width, 3), np.uint8)
        hom = np.concatenate([hit, np.ones(hit.shape[:-1] + (1,))], axis=-1)
        for f in range(6):
            m = face == f
            if not m.any():
                continue
            ox, oy, _, _ = room.tiles[f]
            col = (hom @ A[f] - ox + 1).astype(np.float32)
            row = (hom @ B[f] - oy + 1).astype(np.float32)
            img = cv2.remap(tiles[f], col, row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            out[m] = img[m]
        return out

    return render


def _case(table: BenchTable, label: str, world, ref_factory, quick: bool, poles: bool = False) -> None:
    world._maps.maxsize = 0  # every timed view is a new pose
    for size in ((64, 36), (320, 240)):
        cam = Camera(*size, hfov_deg=90.0)
        poses = _poses(world)
        ref = ref_factory(world, cam)
        fam = lambda x, y, z, h: world.view(x, y, z, h, cam)  # noqa: E731
        # Same image both ways (up to float32 vs float64 rounding in the lookup).
        worst = 0
        for p in poses[:8]:
            a, b = fam(*p), ref(*p)
            if not poles:
                worst = max(worst, int(np.abs(a.astype(int) - b).max()))
        fam(*poses[0])  # the camera's ray table exists before timing
        repeat = 5 if quick else 11
        min_t = 0.02 if quick else 0.1
        t = median_seconds(_Cycle(fam, poses), repeat=repeat, min_time_s=min_t)
        t_ref = median_seconds(_Cycle(ref, poses), repeat=repeat, min_time_s=min_t)
        cpu = _cpu_seconds(_Cycle(fam, poses), n=60 if quick else 200)
        target = _TARGET_S[size]
        ref_note = "float64 rays + per-face remaps" if isinstance(world, PhotoRoom) else "float64 camera.py pipeline"
        agree = "" if poles else f"; max abs diff {worst}"
        table.add(f"{label}: {size[0]}×{size[1]} view, new pose (CPU {_ms(cpu)})", _ms(t),
                  f"{_ms(t_ref)} ({ref_note}{agree})", f"{t_ref / t:.1f}× faster", f"≤ {target * 1e3:g} ms", t <= target)
    cam = Camera(320, 240)
    world._maps.maxsize = 16
    p = _poses(world)[0]
    world.view(*p, cam)
    t_hit = median_seconds(lambda: world.view(*p, cam), repeat=5 if quick else 11, min_time_s=0.02)
    table.add(f"{label}: 320×240 view, repeated pose (cached remap table)", _ms(t_hit), "", "", "", None)
    world._maps.maxsize = 64


def run(quick: bool = False, data_dir: Path | None = None) -> BenchTable:
    table = BenchTable("Worlds: rendering views (panorama room, photo room, sports hall)")
    rng = np.random.default_rng(0)
    pano = cv2.resize(rng.integers(0, 256, (32, 64, 3), dtype=np.uint8), (1024, 512), interpolation=cv2.INTER_CUBIC)
    room = PanoramaRoom(pano, (-3.0, 2.6, -3.4, 3.0, 0.0, 3.1), capture_m=(0.0, 0.0, 1.5))
    _case(table, "panorama-room (1024×512 panorama)", room, _ref_panorama, quick)
    _case(table, "photo-room (100 px/m atlas)", PhotoRoom(), _ref_photo, quick)
    hall = PhotoRoom(hall=True)
    _case(table, "sports-hall (25 px/m, 2 poles)", hall, _ref_photo, quick, poles=True)
    table.notes.append("Views at 64 poses cycled so no two timed calls share one; remap cache off except in the "
                       "repeated-pose row. The sports-hall reference draws no poles (walls only), so it is a lower bound.")
    table.notes.append("famcli and reference columns are wall-clock medians; 'CPU' is the median process CPU time per "
                       "view (OpenCV's remap runs on 2 threads, both counted), which other jobs on the machine affect less.")
    return table
