"""Benchmark: rendering the default Cyberzoo recording (``famcli datasets render photo-room``).

Target (issue 4): the default 5 × 5 layout with its routes (2,173 frames at
160 × 90: 25 turns × 72 headings, 49 stills, four 4 m routes) in under a
minute on the project machine. Measured side by side with two references in
the same run: the same poses rendered with ``World.view`` only (the floor: no
files at all), and a straightforward script that renders every pose and writes
each frame as its own PNG with ``cv2.imwrite`` (no videos, no bags).
``--quick`` renders a 2 × 2 grid with a 3 × 3 still grid and 1 m routes and
scales the time by the frame count to the full layout (said in the table).
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from famcli.bench import BenchTable, median_seconds

__all__ = ["run"]


def _poses(plan, layout) -> list[tuple[float, float, float, float]]:
    from famcli.render import rotation_headings_deg

    out = []
    hd = rotation_headings_deg(layout.headings, layout.start_heading_deg)
    for _, x, y in plan.places:
        out += [(x, y, plan.height_m, float(h)) for h in hd]
    out += [(x, y, plan.height_m, layout.translation_heading_deg) for _, x, y in plan.translation]
    for r in plan.routes:
        out += [(float(a), float(b), plan.height_m, float(h)) for a, b, h in zip(r.x_m, r.y_m, r.heading_deg)]
    return out


def run(quick: bool = False, data_dir: Path | None = None) -> BenchTable:
    import cv2

    from famcli.camera import Camera
    from famcli.render import CyberzooLayout, plan_recording, render_recording
    from famcli.worlds import load_world

    world = load_world("photo-room")
    camera = Camera(160, 90, 90.0)
    full = CyberzooLayout()
    layout = CyberzooLayout(grid=2, translation_grid=3, route_length_m=1.0) if quick else full
    plan = plan_recording(world, layout)
    poses = _poses(plan, layout)
    n = len(poses)
    n_full = len(_poses(plan_recording(world, full), full))
    scale = n_full / n
    tmp = Path(tempfile.mkdtemp(prefix="famcli-bench-render-"))
    repeat = 3
    try:
        def famcli_render() -> None:
            out = tmp / "rec"
            render_recording(world, out, camera, layout, world_spec="photo-room", overwrite=True, show_progress=False)

        def views_only() -> None:
            for p in poses:
                world.view(*p, camera)

        def naive_pngs() -> None:
            folder = tmp / "pngs"
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir()
            for i, p in enumerate(poses):
                cv2.imwrite(str(folder / f"{i:06d}.png"), np.ascontiguousarray(world.view(*p, camera)[..., ::-1]))

        t_famcli = median_seconds(famcli_render, repeat=repeat, warmup=1)
        t_views = median_seconds(views_only, repeat=repeat, warmup=0)
        t_pngs = median_seconds(naive_pngs, repeat=repeat, warmup=0)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    what = "measured" if not quick else f"measured on {n} frames, × {scale:.2f} to {n_full}"
    table = BenchTable("datasets render: default Cyberzoo layout (photo-room, 160×90)")
    full_s = t_famcli * scale
    table.add(f"full layout, {n_full} frames ({what})", f"{full_s:.1f} s", f"{t_pngs * scale:.1f} s (PNG per frame)",
              f"{t_famcli / t_pngs:.2f}", "< 60 s", full_s < 60.0)
    table.add("per frame: render + encode (mp4v / bag / PNG dataset)", f"{1e3 * t_famcli / n:.2f} ms",
              f"{1e3 * t_views / n:.2f} ms (World.view only)", f"{t_famcli / t_views:.2f}", "", None)
    table.notes.append(f"medians of {repeat} runs; famcli writes videos, a dataset, ROS 2 bags, README, run.json "
                       "and preview.png; the PNG reference writes one PNG per frame and nothing else")
    return table


if __name__ == "__main__":
    import sys

    print(run(quick="--quick" in sys.argv).markdown())
