"""Turn a World into a Cyberzoo-style *recording*: videos, a still grid and bags.

The thesis validated its simulations in the TU Delft Cyberzoo with 25
rotation-on-the-spot videos on a 5 × 5 m grid, a 7 × 7 grid of stills at one
heading (49 places) and routes (van Dalen 2016, §VI, Table III, Figs. 16–20).
:func:`render_recording` renders the same kinds of files from any
:class:`~famcli.worlds.base.World`, so that everything downstream runs through
the same ``famcli extract`` path a user's own recording takes:

``OUT/rotation/<place>.mp4``
    One full turn per place, ``n`` frames at headings
    ``start + k · 360°/n`` (k = 0 … n−1, counter-clockwise), MPEG-4 (mp4v)
    through ``cv2.VideoWriter``.
``OUT/rotation/placements.csv``
    ``video, place, x, y, z, start_heading_deg`` — the format of
    ``famcli extract video --rotation --placements``.
``OUT/rotation/truth.csv``
    The pose of every rendered frame (with realism jitter, if any).
``OUT/translation/``
    A famcli dataset (docs/architecture.md §3) of stills at one heading on a grid.
``OUT/routes/<kind>/``
    ROS 2 bags (``<kind>.bag`` for ROS 1) with ``sensor_msgs/Image`` on
    ``/camera/image`` and ``geometry_msgs/PoseStamped`` on ``/pose``.
``OUT/README.md``, ``OUT/run.json``

Realism (all off by default; seeded per sequence so runs repeat exactly):
camera height wobble ``z + a·sin(2π f t + φ)``; yaw-rate jitter (per-frame
heading increments ``Δ + σ·N(0,1)`` rescaled to one full turn); exposure drift
(gain ``1 + e·sin(2π t / T + φ)`` over a sequence); Gaussian sensor noise (σ in
8-bit levels); horizontal motion blur over a fraction of the pixels swept per
frame (``f_px · Δψ``); and a JPEG round trip at a given quality.
"""

from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from famcli.camera import Camera
from famcli.infra.errors import InputError
from famcli.infra.provenance import jsonable
from famcli.render_plan import (  # re-exported: the render API as before the split
    CyberzooLayout,
    grid_places,
    plan_recording,
    Realism,
    RecordingPlan,
    rotation_headings_deg,
    RoutePlan,
)

__all__ = [
    "CyberzooLayout",
    "Realism",
    "RoutePlan",
    "RecordingPlan",
    "grid_places",
    "plan_recording",
    "rotation_headings_deg",
    "render_recording",
]

# -- writers ----------------------------------------------------------------------------


class _VideoSink:
    """An mp4v ``cv2.VideoWriter`` that fails loudly instead of writing nothing."""

    def __init__(self, path: Path, fps: float, camera: Camera):
        import cv2

        self.path = path
        self.writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), float(fps),
                                      (camera.width, camera.height))
        if not self.writer.isOpened():
            raise InputError(f"OpenCV cannot write an mp4v video at {camera.width}x{camera.height}: {path}")

    def write(self, rgb: np.ndarray) -> None:
        self.writer.write(np.ascontiguousarray(rgb[..., ::-1]))

    def close(self) -> None:
        self.writer.release()


def _blur_px(camera: Camera, heading_deg: np.ndarray, fraction: float) -> np.ndarray:
    """Horizontal pixels swept during the exposure: fraction · f_px · |Δψ| (rad)."""
    if not fraction or len(heading_deg) < 2:
        return np.zeros(len(heading_deg))
    d = np.abs((np.diff(heading_deg) + 180.0) % 360.0 - 180.0)
    d = np.concatenate([d[:1], d])
    return fraction * camera.focal_px * np.deg2rad(d)


def _turn_headings(layout: CyberzooLayout, realism: Realism, rng: np.random.Generator) -> np.ndarray:
    n = layout.headings
    step = 360.0 / n
    if not realism.yaw_jitter_deg:
        return rotation_headings_deg(n, layout.start_heading_deg)
    inc = np.maximum(step + realism.yaw_jitter_deg * rng.standard_normal(n), 0.1 * step)
    inc *= 360.0 / inc.sum()  # the turn still closes: n increments make 360°
    cum = np.concatenate([[0.0], np.cumsum(inc[:-1])])
    return np.mod(layout.start_heading_deg + cum, 360.0)


def _readme(world_spec: str, layout: CyberzooLayout, plan: RecordingPlan, camera: Camera, ros1: bool) -> str:
    pose_opt = " --pose-topic /pose"
    size = f"{camera.width}x{camera.height}"
    lines = [
        f"# Rendered recording of `{world_spec}`",
        "",
        "Written by `famcli datasets render` (a Cyberzoo-style layout after van Dalen 2016, §VI).",
        f"Camera {size} px, {camera.hfov_deg:g}° horizontal field of view, height {plan.height_m:g} m"
        + (f"; every frame rendered at {layout.supersample}× that size and area-averaged to it." if layout.supersample > 1
           else "."),
        "Coordinates: REP-103 (x forward/east, y left/north, z up, metres); headings counter-clockwise from +x.",
        "",
        "## Contents",
        "",
        (f"- `rotation/`: {len(plan.places)} MP4 videos (mp4v), one full counter-clockwise turn per place, "
         f"{layout.headings} frames at headings start + k·360/{layout.headings}; places {plan.spacing_m:g} m apart; "
         "`placements.csv` (video, place, x, y, z, start_heading_deg); `truth.csv` (the pose of every frame)."
         if layout.turns == "videos" else
         f"- `rotation/`: a famcli dataset of {len(plan.places)} turns (usable as it is), one full counter-clockwise "
         f"turn per place, {layout.headings} frames labelled with place, position and heading start + "
         f"k·360/{layout.headings}; places {plan.spacing_m:g} m apart; `places.csv` (place, x, y, z, "
         "start_heading_deg); `truth.csv` (the pose of every frame)."),
        f"- `translation/`: a famcli dataset of {len(plan.translation)} stills at heading "
        f"{layout.translation_heading_deg:g}° on a {layout.translation_grid_xy[0]}×{layout.translation_grid_xy[1]} grid "
        f"{plan.translation_spacing_m:g} m apart (usable as it is).",
        f"- `routes/`: {'ROS 1 bags' if ros1 else 'ROS 2 bags'} "
        f"({', '.join(r.kind for r in plan.routes) or 'none'}), `sensor_msgs/Image` rgb8 on `/camera/image` and "
        "`geometry_msgs/PoseStamped` on `/pose`.",
        "",
        "## Extract it" if layout.turns == "videos" else "## Extract the routes (the turns and stills are datasets)",
        "",
        "```",
        (f"famcli extract video rotation/*.mp4 -o arena --rotation --placements rotation/placements.csv "
         f"--hfov {camera.hfov_deg:g}" if layout.turns == "videos" else "famcli datasets info rotation"),
        "famcli datasets info translation",
    ]
    for r in plan.routes:
        bag = f"routes/{r.kind}.bag" if ros1 else f"routes/{r.kind}"
        lines.append(f"famcli extract bag {bag} -o route-{r.kind} --topic /camera/image{pose_opt}")
    lines += ["```", ""]
    if plan.notes:
        lines += ["## Notes", ""] + [f"- {n}" for n in plan.notes] + [""]
    return "\n".join(lines)


#: (part of the recording, label, frame) of the frames shown in preview.png.
_Preview = list[tuple[str, str, np.ndarray]]


def _frame(world, x: float, y: float, z: float, heading_deg: float, camera: Camera, supersample: int) -> np.ndarray:
    """One view of ``world``, rendered at ``supersample``× its size and area-averaged down (1: directly)."""
    if supersample == 1:
        return world.view(x, y, z, heading_deg, camera)
    import cv2

    big = Camera(camera.width * supersample, camera.height * supersample, camera.hfov_deg)
    return cv2.resize(world.view(x, y, z, heading_deg, big), (camera.width, camera.height), interpolation=cv2.INTER_AREA)


@dataclass
class _Turn:
    """One place's rendered turn: the frames it showed for the preview, and its truth rows."""

    truth_rows: list[str]
    shown: list[tuple[str, str, np.ndarray]]


def _render_turns(places: list[tuple], world, camera: Camera, layout: CyberzooLayout, realism: Realism,
                  height_m: float, folder: Path) -> list[_Turn]:
    """Render the turns of ``places`` ((index, name, x, y, frame names or None, shown?) each).

    A place with frame names writes its frames as images (into ``folder``, a dataset being written),
    one without writes ``folder/<name>.mp4``. Each place seeds its own realism: the frames do not
    depend on which worker renders which place.
    """
    from famcli.dataset import write_image

    turns = []
    t_frame = np.arange(layout.headings) / layout.fps
    for i, name, x, y, frame_names, show in places:
        rng = realism.rng(i)
        hd = _turn_headings(layout, realism, rng)
        z = height_m + realism.height_wobble_m(t_frame, rng)
        gains = realism.gains(t_frame, rng)
        blur = _blur_px(camera, hd, realism.motion_blur)
        shown_at = set(np.linspace(0, layout.headings, 5, endpoint=False).astype(int)) if show else set()
        turn = _Turn([], [])
        sink = _VideoSink(folder / f"{name}.mp4", layout.fps, camera) if frame_names is None else None
        try:
            for k in range(layout.headings):
                img = realism.degrade(_frame(world, x, y, float(z[k]), float(hd[k]), camera, layout.supersample),
                                      float(gains[k]), float(blur[k]), rng)
                if sink is not None:
                    sink.write(img)
                else:
                    write_image(folder / frame_names[k], img)
                if k in shown_at:
                    turn.shown.append(("rotation", f"{name} {hd[k]:.0f}°", img))
                turn.truth_rows.append(f"{f'{name}.mp4' if sink is not None else name},{k},{t_frame[k]:.6f},"
                                       f"{x:.6f},{y:.6f},{z[k]:.6f},{hd[k]:.6f}")
        finally:
            if sink is not None:
                sink.close()
        turns.append(turn)
    return turns


#: Places per task when turns are rendered in worker processes (few tasks: each ships the world).
_PLACES_PER_TASK = 8


def _render_rotation(folder: Path, world, camera: Camera, layout: CyberzooLayout, realism: Realism,
                     plan: RecordingPlan, tick, preview: _Preview, n_jobs: int = 1, world_spec: str = "") -> None:
    """The turns: one MP4 per place with placements.csv (as extract video reads it), or one dataset; and truth.csv.

    ``n_jobs`` worker processes render places side by side; the frames are the same for any ``n_jobs``.
    """
    import contextlib

    from famcli.dataset import DatasetWriter
    from famcli.infra.limits import worker_count

    videos = layout.turns == "videos"
    centre_i = len(plan.places) // 2
    nominal = rotation_headings_deg(layout.headings, layout.start_heading_deg)
    t_frame = np.arange(layout.headings) / layout.fps
    truth_rows = [f"{'video' if videos else 'place'},frame,t,x,y,z,heading_deg"]
    place_rows = ["video,place,x,y,z,start_heading_deg"] if videos else ["place,x,y,z,start_heading_deg"]
    if videos:
        folder.mkdir()
    writer = contextlib.nullcontext() if videos else DatasetWriter(
        folder, name="rotation", camera=camera, source={"rendered": world_spec, "layout": "cyberzoo", "turns": "dataset"},
        description=f"rotation turns rendered from {world_spec}")
    with writer as w:
        target = folder if videos else w.tmp
        places = [(i, name, x, y, None if videos else [w.frame_name(f"{name}_{k:06d}") for k in range(layout.headings)],
                   i == centre_i) for i, (name, x, y) in enumerate(plan.places)]
        tasks = [places[a:a + _PLACES_PER_TASK] for a in range(0, len(places), _PLACES_PER_TASK)]
        args = (world, camera, layout, realism, plan.height_m, target)
        jobs = worker_count(n_jobs, len(tasks))
        if jobs > 1:
            from joblib import Parallel, delayed

            from famcli.infra.threads import parallel_threads

            with parallel_threads(jobs):
                done = Parallel(n_jobs=jobs, return_as="generator")(delayed(_render_turns)(t, *args) for t in tasks)
        else:
            done = (_render_turns(t, *args) for t in tasks)
        for task, turns in zip(tasks, done):
            for (i, name, x, y, frame_names, _), turn in zip(task, turns):
                # A dataset labels each frame with the turn's nominal heading, as extract video --rotation
                # would; a jittered turn (realism) misses it, and truth.csv keeps where it really looked.
                for k, rel in enumerate(frame_names or ()):
                    w.add_row(rel, sequence=name, index=k, t=float(t_frame[k]), x=x, y=y, z=plan.height_m,
                              heading_deg=float(nominal[k]), pitch_deg=0.0, roll_deg=0.0, place=name)
                preview.extend(turn.shown)
                truth_rows.extend(turn.truth_rows)
                place_rows.append((f"{name}.mp4," if videos else "") +
                                  f"{name},{x:.6f},{y:.6f},{plan.height_m:.6f},{layout.start_heading_deg:g}")
                for _ in range(layout.headings):
                    tick()
        listing = target / ("placements.csv" if videos else "places.csv")
        listing.write_text("\n".join(place_rows) + "\n")
        (target / "truth.csv").write_text("\n".join(truth_rows) + "\n")


def _render_translation(folder: Path, world, camera: Camera, layout: CyberzooLayout, realism: Realism,
                        plan: RecordingPlan, world_spec: str, tick, preview: _Preview) -> None:
    """The translation stills, written directly as a dataset."""
    from famcli.dataset import DatasetWriter

    rng = realism.rng(10_000)
    with DatasetWriter(folder, name="translation", camera=camera, source={"rendered": world_spec, "layout": "cyberzoo"},
                       description=f"translation grid rendered from {world_spec}") as w:
        for j, (name, x, y) in enumerate(plan.translation):
            z = plan.height_m + (realism.wobble_m * rng.uniform(-1, 1) if realism.wobble_m else 0.0)
            gain = float(realism.gains(np.array([0.0, 1.0]), rng)[0]) if realism.exposure_drift else 1.0
            img = realism.degrade(_frame(world, x, y, z, layout.translation_heading_deg, camera, layout.supersample),
                                  gain, 0.0, rng)
            if j in (0, len(plan.translation) // 2, len(plan.translation) - 1):
                preview.append(("translation", f"{name} ({x:.1f}, {y:.1f})", img))
            w.add(img, stem=name, sequence="translation", index=j, t=0.0, x=x, y=y, z=z,
                  heading_deg=layout.translation_heading_deg, pitch_deg=0.0, roll_deg=0.0, place=name)
            tick()


def _render_route(routes_dir: Path, r: RoutePlan, stream: int, world, camera: Camera, realism: Realism,
                  plan: RecordingPlan, ros1: bool, tick, preview: _Preview, supersample: int = 1) -> None:
    """One route as a bag (image and pose topics) and its ``<kind>_truth.csv``."""
    from famcli.sources.bag_writer import write_image_bag

    rng = realism.rng(20_000 + stream)
    hd = r.heading_deg
    if realism.yaw_jitter_deg:
        hd = np.mod(hd + realism.yaw_jitter_deg * rng.standard_normal(len(hd)), 360.0)
    z = plan.height_m + realism.height_wobble_m(r.t_s, rng)
    gains = realism.gains(r.t_s, rng)
    blur = _blur_px(camera, hd, realism.motion_blur)
    n = len(r.t_s)

    def frames() -> Iterator[tuple[float, np.ndarray]]:
        for k in range(n):
            img = realism.degrade(_frame(world, float(r.x_m[k]), float(r.y_m[k]), float(z[k]), float(hd[k]), camera,
                                         supersample),
                                  float(gains[k]), float(blur[k]), rng)
            if k == n // 2:
                preview.append(("routes", f"{r.kind} {r.t_s[k]:.1f} s", img))
            tick()
            yield float(r.t_s[k]), img

    poses = [(float(r.t_s[k]), float(r.x_m[k]), float(r.y_m[k]), float(z[k]), float(np.deg2rad(hd[k])))
             for k in range(n)]
    bag = routes_dir / (f"{r.kind}.bag" if ros1 else r.kind)
    write_image_bag(bag, frames(), poses, image_topic="/camera/image", pose_topic="/pose",
                    kind="ros1" if ros1 else "ros2-sqlite3")
    with open(routes_dir / f"{r.kind}_truth.csv", "w") as fh:
        fh.write("t,x,y,z,heading_deg\n")
        for k in range(n):
            fh.write(f"{r.t_s[k]:.6f},{r.x_m[k]:.6f},{r.y_m[k]:.6f},{z[k]:.6f},{hd[k]:.6f}\n")


def _write_record(folder: Path, world, world_spec: str, camera: Camera, layout: CyberzooLayout, realism: Realism,
                  summary: dict[str, Any], timings: dict[str, float]) -> None:
    """run.json: the world (and its source file's checksum), the camera, layout, realism and timings."""
    from famcli.infra.provenance import sha256_file, write_run_json

    describe = world.describe()
    inputs: dict[str, Any] = {"world_spec": world_spec, "world": describe}
    src = describe.get("source") if isinstance(describe, dict) else None
    if src and Path(str(src)).is_file():
        inputs["source_sha256"] = sha256_file(src)
    write_run_json(folder, inputs=inputs,
                   parameters={"camera": camera.to_dict(), "layout": jsonable(dataclasses.asdict(layout)),
                               "realism": jsonable(dataclasses.asdict(realism))},
                   timings_s=timings, summary=summary)


def render_recording(
    world,
    out: os.PathLike | str,
    camera: Camera,
    layout: CyberzooLayout | None = None,
    realism: Realism | None = None,
    world_spec: str = "",
    overwrite: bool = False,
    show_progress: bool = True,
    figure_format: str = "png",
    dpi: float = 150,
    n_jobs: int = 1,
) -> dict[str, Any]:
    """Render a Cyberzoo-style recording of ``world`` into the folder ``out``.

    The folder is built beside ``out`` and renamed into place: on any error
    nothing is left behind.

    Parameters
    ----------
    world : World
        Anything with ``view(x, y, z, heading_deg, camera)`` and ``bounds()``.
    out : path
        Output folder (must not exist unless ``overwrite``).
    camera : Camera
        Render size and field of view.
    layout, realism : CyberzooLayout, Realism
        Defaults: the thesis's layout, no realism.
    world_spec : str
        How the world was named (README, run.json).
    figure_format : {"png", "svg", "pdf"}, dpi : float
        The contact sheet ``preview.<format>``'s file format and resolution.
    n_jobs : int
        Worker processes rendering the turns' places side by side (the frames do not depend on it).

    Returns
    -------
    dict
        Summary: counts, timings and the plan (also written to run.json).
    """
    from famcli.infra.atomic import atomic_dir
    from famcli.infra.progress import progress

    layout = layout or CyberzooLayout()
    realism = realism or Realism(seed=layout.seed)
    plan = plan_recording(world, layout)
    ros1 = layout.bag_format == "ros1"
    n_total = len(plan.places) * layout.headings + len(plan.translation) + sum(len(r.t_s) for r in plan.routes)
    timings: dict[str, float] = {}
    preview: _Preview = []
    t0 = time.perf_counter()
    bar = progress(total=n_total, desc="render", unit="frame") if show_progress else None

    def tick() -> None:
        if bar is not None:
            bar.update(1)

    with atomic_dir(out, overwrite=overwrite) as tmp:
        try:
            _render_rotation(tmp / "rotation", world, camera, layout, realism, plan, tick, preview, n_jobs, world_spec)
            timings["rotation"] = time.perf_counter() - t0
            t1 = time.perf_counter()
            _render_translation(tmp / "translation", world, camera, layout, realism, plan, world_spec, tick, preview)
            timings["translation"] = time.perf_counter() - t1
            t2 = time.perf_counter()
            (tmp / "routes").mkdir()
            for i, r in enumerate(plan.routes):
                _render_route(tmp / "routes", r, i, world, camera, realism, plan, ros1, tick, preview, layout.supersample)
            timings["routes"] = time.perf_counter() - t2
        finally:
            if bar is not None:
                bar.close()
        (tmp / "README.md").write_text(_readme(world_spec, layout, plan, camera, ros1))
        _write_preview(tmp / f"preview.{figure_format}", preview, world_spec, dpi)
        timings["total"] = time.perf_counter() - t0
        summary = {
            "world": world_spec,
            "frames": n_total,
            "places": len(plan.places),
            "spacing_m": plan.spacing_m,
            "translation_places": len(plan.translation),
            "translation_spacing_m": plan.translation_spacing_m,
            "centre_m": list(plan.centre_m),
            "height_m": plan.height_m,
            "routes": {r.kind: len(r.t_s) for r in plan.routes},
            "notes": plan.notes,
        }
        _write_record(tmp, world, world_spec, camera, layout, realism, summary, timings)
    return summary


def _write_preview(path: Path, items: list[tuple[str, str, np.ndarray]], title: str, dpi: float = 150) -> None:
    """A contact sheet of rendered frames (one row per part of the recording).

    Drawn on a bare :class:`matplotlib.figure.Figure` (no pyplot): the caller's backend is left alone.
    """
    from matplotlib.figure import Figure

    rows = [r for r in ("rotation", "translation", "routes") if any(it[0] == r for it in items)]
    ncol = max(sum(1 for it in items if it[0] == r) for r in rows)
    h, w = items[0][2].shape[:2]
    fig = Figure(figsize=(ncol * 2.0, len(rows) * 2.0 * h / w + 0.4 * len(rows)))
    axes = fig.subplots(len(rows), ncol, squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ri, r in enumerate(rows):
        for ci, (_, label, img) in enumerate(it for it in items if it[0] == r):
            axes[ri, ci].imshow(img, interpolation="nearest")
            axes[ri, ci].set_title(f"{r}: {label}", fontsize=6)
    fig.suptitle(f"famcli datasets render {title}", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi, format=path.suffix.lstrip("."))


