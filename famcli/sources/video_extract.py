"""``famcli extract video``: videos into a dataset — frames on a time grid, poses, turns labelled with
their headings (and checked for turning: :func:`turn_change`). Reading a video is :mod:`famcli.sources.video`.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import cv2
import numpy as np

from famcli.angles import wrap_deg
from famcli.camera import Camera, size_keeping_aspect, warn_aspect_change
from famcli.dataset import DatasetWriter
from famcli.infra.limits import MAX_FRAME_PIXELS, check_frame_size
from famcli.infra.errors import InputError, ParameterError
from famcli.infra.progress import progress
from famcli.infra.provenance import sha256_file, write_run_json
from famcli.sources import check_position_m, check_unique_stems
from famcli.sources.panorama import lookup_placement, read_placements
from famcli.sources.video import _check_selection, _oriented_size, iter_video_frames, orient_frame, video_info

__all__ = ["rotation_headings_deg", "read_video_placements", "turn_change", "extract_videos", "MIN_TURN_CHANGE", "QUARTER_TURN_DEG", "TURN_PERCENTILE"]


def rotation_headings_deg(
    times_s: np.ndarray, t_first_s: float, t_last_s: float, period_s: float,
    start_heading_deg: float = 0.0, direction: str = "ccw",
) -> np.ndarray:
    """Headings of frames of one uniform 360° turn over a time span.

    ``heading = start + d · 360 · (t − t_first) / (t_last − t_first + period)``,
    wrapped to [0, 360), with ``d = +1`` for ``ccw`` (REP-103 positive yaw,
    turning left) and ``−1`` for ``cw``. The extra ``period`` (one frame
    interval of the video) makes the turn end one frame after the last frame, so
    that the last frame is not a second copy of the first: ``n`` frames at
    ``t_k = k·period`` get headings ``360·k/n``.
    """
    _check_direction(direction)
    span_s = float(t_last_s) - float(t_first_s) + float(period_s)
    if not span_s > 0:
        raise InputError(f"the selected span ({span_s:g} s) is too short to label a turn")
    sign = 1.0 if direction == "ccw" else -1.0
    return wrap_deg(start_heading_deg + sign * 360.0 * (np.asarray(times_s, dtype=np.float64) - t_first_s) / span_s)


def _check_direction(direction: str) -> None:
    if direction not in ("ccw", "cw"):
        raise ParameterError("direction", f"`direction` must be ccw or cw, got {direction!r}")


def read_video_placements(path: os.PathLike | str) -> dict[str, dict]:
    """A placements CSV for videos: ``video`` (file name or stem), ``place``, ``x``, ``y``[, ``z``, ``start_heading_deg``].

    Returns ``{video: {"place", "x", "y", "z", "heading_deg"}}`` (``heading_deg``
    holds the start heading, NaN when not given).
    """
    return read_placements(path, key_columns=("video", "file", "stem"), heading_column="start_heading_deg")


def _warn(message: str) -> None:
    # A warning must reach the user even with --quiet: it says the output is incomplete (famcli.infra.progress.warn:
    # the logger "famcli", above an open progress bar).
    from famcli.infra.progress import warn

    warn(message)


@dataclass(frozen=True)
class _Selection:
    """Which frames of each video are kept, and how they are written (see :func:`iter_video_frames`)."""

    every: int = 1
    fps: float | None = None
    start_s: float = 0.0
    end_s: float | None = None
    gray: bool = False
    size: tuple[int, int] | None = None
    rotate_deg: int = 0
    flip: bool = False


@dataclass
class _VideoJob:
    """One video of an extraction: where it was recorded, and what its container says."""

    path: Path
    info: dict
    place: str
    x: float
    y: float
    z: float
    start_heading_deg: float


def extract_videos(
    paths: Iterable[os.PathLike | str],
    out: os.PathLike | str,
    every: int = 1,
    fps: float | None = None,
    start_s: float = 0.0,
    end_s: float | None = None,
    size: tuple[int, int] | None = None,
    gray: bool = False,
    rotation: bool = False,
    start_heading_deg: float = 0.0,
    direction: str = "ccw",
    place: str | None = None,
    at: tuple[float, float] | None = None,
    placements: os.PathLike | str | None = None,
    hfov_deg: float | None = None,
    image_format: str = "png",
    overwrite: bool = False,
    name: str | None = None,
    rotate_deg: int = 0,
    flip: bool = False,
    max_pixels: int = MAX_FRAME_PIXELS,
) -> Path:
    """Extract frames of one or more videos into one dataset (one sequence per video, named by its stem).

    Parameters
    ----------
    paths : video files.
    out : dataset folder to write (atomically: nothing is left on error).
    every, fps, start_s, end_s, size, gray : frame selection and format, see
        :func:`iter_video_frames`.
    rotation : label each video's selected span as one uniform 360° turn on the
        spot (:func:`rotation_headings_deg`); each video is then one place.
    start_heading_deg, direction : heading of the first frame (degrees) and
        turn direction (``ccw`` or ``cw``); a ``start_heading_deg`` column in
        ``placements`` overrides the former per video.
    place, at : place name and (x, y) in metres of a single video.
    placements : CSV with ``video``, ``place``, ``x``, ``y``[, ``z``,
        ``start_heading_deg``] for several videos.
    hfov_deg : horizontal field of view to record in dataset.yaml (if known), across
        the width of the frames as written, i.e. after ``rotate_deg``.
    image_format : ``png`` (lossless) or ``jpg``.
    rotate_deg, flip : turn every frame clockwise by 0, 90, 180 or 270 degrees,
        then mirror it left-right (:func:`orient_frame`), before resizing to
        ``size``; the recorded camera has the turned frame's width and height.

    Every video is opened (and the placements read) before anything is written,
    so a bad input fails first.

    Returns
    -------
    Path of the dataset.
    """
    paths = [Path(p) for p in paths]
    if size is not None and size[1] is not None:
        check_frame_size(size[0], size[1], max_pixels)  # famcli.infra.limits: max_pixels caps a frame's pixels
    selection = _Selection(every, fps, start_s, end_s, gray, size, rotate_deg, flip)
    _check_arguments(paths, selection, place, at, placements, start_heading_deg, direction, hfov_deg)
    jobs = _plan(paths, rotation, start_heading_deg, place, at, placements)
    if size is not None and size[1] is None:  # a width: the height keeps the (first) video's aspect ratio
        size = size_keeping_aspect(size, _oriented_size(jobs[0].info["width"], jobs[0].info["height"], rotate_deg))
        check_frame_size(size[0], size[1], max_pixels)
        selection = _Selection(every, fps, start_s, end_s, gray, size, rotate_deg, flip)
    if size is None:
        for job in jobs:
            check_frame_size(job.info["width"], job.info["height"], max_pixels, param="paths")
    camera = _camera(jobs, size, hfov_deg, rotate_deg)
    t0 = time.perf_counter()
    per_video = {}
    with DatasetWriter(
        out, name=name, camera=camera, overwrite=overwrite, image_format=image_format,
        source=[str(p) for p in paths], description="frames extracted from video",
    ) as w:
        bar = progress(total=sum(j.info["frame_count"] for j in jobs) or None, desc="video frames", unit="frame")
        try:
            for job in jobs:
                per_video[job.path.name] = _extract_one(w, job, selection, rotation, direction, bar)
        finally:
            bar.close()
        write_run_json(
            w.tmp,
            inputs={p.name: {"path": str(p), "sha256": sha256_file(p)} for p in paths},
            parameters={"every": every, "fps": fps, "start_s": start_s, "end_s": end_s,
                        "size": list(size) if size else None, "gray": gray, "rotation": rotation,
                        "start_heading_deg": start_heading_deg, "direction": direction, "place": place,
                        "at": list(at) if at else None, "placements": str(placements) if placements else None,
                        "image_format": image_format, "rotate_deg": rotate_deg, "flip": flip},
            timings_s={"extract": time.perf_counter() - t0},
            videos=per_video,
        )
    return Path(out)


def _check_arguments(paths: list[Path], selection: _Selection, place, at, placements, start_heading_deg,
                     direction: str, hfov_deg) -> None:
    """Refuse argument combinations and values that cannot work, before any video is opened."""
    if not paths:
        raise ParameterError("paths", "no videos given")
    if place is not None and at is None:
        raise ParameterError("place", "`place` needs `at` X,Y, the position of that place in metres")
    if (place is not None or at is not None) and placements is not None:
        raise ParameterError("placements", "give either `place`/`at` or `placements`, not both")
    if (place is not None or at is not None) and len(paths) > 1:
        raise ParameterError("placements", f"`place`/`at` describe one video, but {len(paths)} were given: "
                                           "give `placements` instead")
    check_position_m(at)
    if selection.fps is not None and selection.every != 1:
        raise ParameterError("fps", "give either `every` or `fps`, not both")
    _check_selection(selection.every, selection.fps, selection.start_s, selection.end_s)
    orient_frame(np.zeros((1, 1), np.uint8), selection.rotate_deg)  # refuses a bad rotate_deg
    if not np.isfinite(start_heading_deg):
        raise ParameterError("start_heading_deg", f"start_heading_deg must be finite, got {start_heading_deg:g}")
    _check_direction(direction)
    if hfov_deg is not None and not 0 < hfov_deg < 180:
        raise ParameterError("hfov_deg", f"hfov_deg must be in (0, 180) degrees, got {hfov_deg:g}")
    check_unique_stems(paths, "videos")


def _plan(paths: list[Path], rotation: bool, start_heading_deg: float, place, at, placements) -> list[_VideoJob]:
    """Open every video (so that a bad one fails before anything is written) and find its placement."""
    table = read_video_placements(placements) if placements is not None else None
    jobs = []
    for p in paths:
        info = video_info(p)
        row = lookup_placement(table, p, placements) if table is not None else {}
        heading = row.get("heading_deg", float("nan"))  # NaN: the placements file gives none for this video
        jobs.append(_VideoJob(
            path=p, info=info,
            place=place or row.get("place") or (p.stem if rotation else ""),
            x=at[0] if at is not None else row.get("x", float("nan")),
            y=at[1] if at is not None else row.get("y", float("nan")),
            z=row.get("z", float("nan")),
            # Wrapped first (exactly, by fmod): 1e308 + a turn would lose the turn to rounding.
            start_heading_deg=float(wrap_deg(heading if np.isfinite(heading) else start_heading_deg)),
        ))
    return jobs


def _camera(jobs: list[_VideoJob], size: tuple[int, int] | None, hfov_deg: float | None,
            rotate_deg: int = 0) -> Camera | None:
    """The dataset's camera: one frame size for all (turned) videos (``size``, or theirs when they agree)."""
    turned = {j.path: _oriented_size(j.info["width"], j.info["height"], rotate_deg) for j in jobs}
    for j in jobs if size is not None else ():
        warn_aspect_change(turned[j.path], size, j.path.name)
    if size is None:
        sizes = set(turned.values())
        if len(sizes) > 1:
            listed = ", ".join(f"{j.path.name} {turned[j.path][0]}x{turned[j.path][1]}" for j in jobs[:4])
            raise ParameterError("size", f"the videos differ in size ({listed}{', …' if len(jobs) > 4 else ''}): "
                                         "give a `size` WxH so that one dataset has one camera")
        size = sizes.pop()
    return Camera(int(size[0]), int(size[1]), float(hfov_deg)) if hfov_deg is not None else None


def _extract_one(w: DatasetWriter, job: _VideoJob, sel: _Selection, rotation: bool, direction: str, bar) -> dict:
    """Write the selected frames of one video (and, with ``rotation``, their headings); return its counts."""
    p = job.path
    stats: dict = {}
    first_row = len(w.rows)
    times = []
    thumbs = []  # small grey copies, to check that a labelled turn turns
    decoded_before = 0
    for index, t_s, img in iter_video_frames(p, every=sel.every, fps=sel.fps, start_s=sel.start_s, end_s=sel.end_s,
                                             gray=sel.gray, size=sel.size, stats=stats,
                                             rotate_deg=sel.rotate_deg, flip=sel.flip):
        w.add(img, stem=f"{p.stem}_{index:06d}", sequence=p.stem, index=index, t=t_s,
              x=job.x, y=job.y, z=job.z, place=job.place)
        times.append(t_s)
        if rotation:
            thumbs.append(_thumbnail(img))
        bar.update(stats["decoded"] - decoded_before)
        decoded_before = stats["decoded"]
    bar.update(stats.get("decoded", 0) - decoded_before)
    ffmpeg = f" (FFmpeg: {stats['ffmpeg']})" if stats.get("ffmpeg") else ""
    if stats.get("decoded", 0) == 0:
        raise InputError(f"no frame of {p} could be decoded (corrupt or truncated file){ffmpeg}")
    if not times:
        dur = f"{stats['decoded'] / stats['fps']:.3f} s" if stats.get("fps") else f"{stats['decoded']} frames"
        end = "the end" if sel.end_s is None else f"end_s {sel.end_s:g} s"
        raise ParameterError("start_s", f"{p}: no frames from start_s {sel.start_s:g} s to {end} "
                                        f"(the video lasts {dur})")
    if stats["reached_end"] and stats["announced"] and stats["decoded"] < stats["announced"]:
        _warn(f"{p}: decoded {stats['decoded']} of the {stats['announced']} frames its container "
              f"announces (truncated or corrupt file?); extracted what decodes{ffmpeg}")
    if rotation and not stats["t_last_s"] > stats["t_first_s"]:
        # One frame is no turn: the formula would still give it a heading (its own frame period as the span).
        raise ParameterError("rotation", f"{p}: the selected span (0 s, one frame) is too short to label a turn: "
                                         "`rotation` needs at least two frames in the span")
    if rotation:
        # The span's end is known only after decoding it, so headings are filled in afterwards.
        headings = _turn_headings_deg(times, stats, job.start_heading_deg, direction)
        for row, h in zip(w.rows[first_row:], headings):
            row["heading_deg"] = float(h)
        change = turn_change(np.stack(thumbs), headings)
        if change is not None and change < MIN_TURN_CHANGE:
            _warn(f"{p}: labelled as a turn, but frames {QUARTER_TURN_DEG:g}° apart differ by only {change:.2g} of "
                  f"a frame's contrast (under {MIN_TURN_CHANGE:g}): does the camera turn?")
    return {"decoded": stats["decoded"], "announced": stats["announced"], "selected": len(times), "fps": stats["fps"]}


#: The heading step over which a turning camera's view has changed (a quarter turn).
QUARTER_TURN_DEG = 90.0
#: Percentile of the quarter-turn pair differences that :func:`turn_change` uses.
TURN_PERCENTILE = 10.0
#: Below this :func:`turn_change`, a video labelled as a turn is a warning. Measured (64-px-wide grey
#: views, hfov 60°, 5° steps): the Bebop video (static camera, a hand passing) 0.28; turns cut from the
#: 13 shared panoramas 0.40 (a small studio) to 1.14, most near 1.
MIN_TURN_CHANGE = 0.33


def _thumbnail(img: np.ndarray, width_px: int = 64) -> np.ndarray:
    gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img
    h = max(1, round(gray.shape[0] * width_px / gray.shape[1]))
    return cv2.resize(gray, (width_px, h), interpolation=cv2.INTER_AREA).astype(np.float32)


def turn_change(frames: np.ndarray, headings_deg: np.ndarray) -> float | None:
    """How much a labelled turn's view changes: frames a quarter turn apart, relative to a frame's contrast.

    A turn shifts the view sideways, so each frame is summed to its column
    profile (the mean of each column, less the frame's mean: a sky-to-ground
    gradient, which no turn changes, drops out). For each pair of frames whose
    headings differ by the step closest to :data:`QUARTER_TURN_DEG` (or the
    whole span, if shorter), the mean absolute difference of their profiles;
    its 10th percentile over pairs (in a real turn *every* such pair differs; in
    a static scene the pairs a passing hand does not touch are alike), divided
    by the median mean absolute profile (what two unrelated views differ by).
    About 0 for a camera that does not turn, of order 1 for one that does.

    Parameters
    ----------
    frames : (n, h, w) float
        Grey frames (any one scale).
    headings_deg : (n,) float
        Their labelled headings, a uniform turn.

    Returns
    -------
    The ratio, or None when it cannot be judged (fewer than 4 frames per
    quarter turn, or frames without contrast).
    """
    n = len(frames)
    step_deg = abs(float(np.median(np.diff(headings_deg)))) if n > 1 else 0.0
    if step_deg == 0.0:
        return None
    lag = min(int(round(QUARTER_TURN_DEG / step_deg)), n - 1)
    if lag < 4:
        return None
    profiles = frames.mean(axis=1)
    profiles = profiles - profiles.mean(axis=1, keepdims=True)
    contrast = float(np.median(np.abs(profiles).mean(axis=1)))
    if contrast <= 0.0:
        return None
    diff = np.percentile(np.abs(profiles[lag:] - profiles[:-lag]).mean(axis=1), TURN_PERCENTILE)
    return float(diff) / contrast


def _turn_headings_deg(times: list[float], stats: dict, start_heading_deg: float, direction: str) -> np.ndarray:
    """Headings of one video's selected frames as one uniform turn (the frame period from the container)."""
    period_s = 1.0 / stats["fps"] if stats["fps"] else (float(np.median(np.diff(times))) if len(times) > 1 else 1.0)
    return rotation_headings_deg(np.array(times), stats["t_first_s"], stats["t_last_s"], period_s,
                                 start_heading_deg, direction)
