"""Videos → frames with container timestamps; rotation-on-the-spot labelling.

Videos are decoded sequentially with ``cv2.VideoCapture`` through OpenCV's
FFmpeg backend, so every container and codec that FFmpeg build reads works
(MP4/H.264/mp4v, AVI/MJPEG, MKV, …). There is no seeking: OpenCV's seeking is
inexact for most codecs, so frames before ``start_s`` are decoded and dropped.

Timestamps come from the container (``CAP_PROP_POS_MSEC`` after each frame),
made relative to the first frame; when the container gives none (or a value
that does not increase), ``t = previous t + 1/fps`` is used instead.

Truncated or corrupt files: FFmpeg decodes what it can and then stops. A file
from which no frame decodes is an error; a file that yields fewer frames than
its container announces is extracted as far as it decodes, with a warning on
stderr giving both counts.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Iterable, Iterator

import cv2
import numpy as np

from famcli.angles import wrap_deg
from famcli.camera import Camera
from famcli.dataset import DatasetWriter
from famcli.limits import MAX_FRAME_PIXELS, check_frame_size
from famcli.errors import InputError
from famcli.progress import progress
from famcli.provenance import sha256_file, write_run_json
from famcli.sources.panorama import lookup_placement, read_placements

__all__ = [
    "video_info",
    "iter_video_frames",
    "select_nearest_grid",
    "rotation_headings_deg",
    "read_video_placements",
    "extract_videos",
]

_STILL_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm", ".hdr", ".exr"}
_TEXT_CODECS = {"ansi"}  # FFmpeg's tty demuxer shows .txt files as "video"


def _fourcc_text(value: float) -> str:
    v = int(value) if np.isfinite(value) and value > 0 else 0
    return "".join(chr((v >> (8 * i)) & 0xFF) for i in range(4)).strip("\x00") if v else ""


def _open(path: os.PathLike | str) -> cv2.VideoCapture:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"video not found: {path}")
    if path.suffix.lower() in _STILL_SUFFIXES:
        raise InputError(f"{path} is a still image, not a video (use 'famcli extract images' for image folders)")
    # OpenCV logs a WARN line for files FFmpeg cannot open; the InputError below says it once.
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    try:
        cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    finally:
        cv2.utils.logging.setLogLevel(level)
    if not cap.isOpened():
        raise InputError(f"cannot open {path} as a video: not a container/codec OpenCV's FFmpeg reads")
    if _fourcc_text(cap.get(cv2.CAP_PROP_FOURCC)).lower() in _TEXT_CODECS:
        cap.release()
        raise InputError(f"{path} is not a video (FFmpeg reads it as text)")
    return cap


def video_info(path: os.PathLike | str) -> dict:
    """What the container says about a video (without decoding it).

    Returns
    -------
    dict with ``path``, ``width``, ``height`` (pixels), ``fps``, ``frame_count``
    (as announced: may be approximate or 0 for streams), ``duration_s``
    (``frame_count / fps``) and ``codec`` (FourCC text).
    """
    cap = _open(path)
    try:
        fps = float(cap.get(cv2.CAP_PROP_FPS))
        count = float(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        count_i = int(count) if np.isfinite(count) and count > 0 else 0
        fps = fps if np.isfinite(fps) and fps > 0 else 0.0
        return {
            "path": str(path),
            "width": int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
            "height": int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
            "fps": fps,
            "frame_count": count_i,
            "duration_s": count_i / fps if fps and count_i else float("nan"),
            "codec": _fourcc_text(cap.get(cv2.CAP_PROP_FOURCC)),
        }
    finally:
        cap.release()


def _decode(cap: cv2.VideoCapture, fps: float, stats: dict, path: Path) -> Iterator[tuple[int, float, "_Frame"]]:
    """Grab frames in order; yield (index, t_s, lazy frame). ``stats['decoded']`` counts them."""
    period_s = 1.0 / fps if fps > 0 else 0.0
    t_first = None
    t_prev = None
    index = 0
    while cap.grab():
        pos_ms = cap.get(cv2.CAP_PROP_POS_MSEC)
        t_abs = pos_ms / 1000.0 if np.isfinite(pos_ms) and pos_ms >= 0 else None
        if t_abs is not None and t_first is None:
            t_first = t_abs
        t_s = None if t_abs is None else t_abs - t_first
        if t_s is None or (t_prev is not None and t_s <= t_prev):
            # No usable container stamp: step on from the last one by the nominal period.
            t_s = index * period_s if t_prev is None else t_prev + period_s
        t_prev = t_s
        stats["decoded"] = index + 1
        yield index, t_s, _Frame(cap, path, index)
        index += 1


class _Frame:
    """The frame just grabbed; converted to pixels (``retrieve``) only when selected."""

    __slots__ = ("_cap", "_img", "_where")

    def __init__(self, cap: cv2.VideoCapture, path: Path, index: int):
        self._cap, self._img, self._where = cap, None, (path, index)

    def bgr(self) -> np.ndarray:
        if self._img is None:
            ok, img = self._cap.retrieve()
            if not ok or img is None:
                raise InputError(f"{self._where[0]}: frame {self._where[1]} was read but could not be decoded")
            self._img = img
        return self._img


def select_nearest_grid(times_s: np.ndarray, rate_hz: float, t0_s: float | None = None) -> np.ndarray:
    """Indices of the frames nearest to the grid ``t0 + j / rate_hz`` (j = 0, 1, …), each once.

    The grid runs from ``t0`` (default: the first time) to the last time; a
    frame that is nearest to several grid points (``rate_hz`` above the video's
    rate) is selected once. Ties go to the earlier frame. This is the reference
    for the streaming selection in :func:`iter_video_frames`.
    """
    t = np.asarray(times_s, dtype=np.float64)
    if t.size == 0:
        return np.empty(0, dtype=np.int64)
    t0 = t[0] if t0_s is None else float(t0_s)
    n = int(np.floor((t[-1] - t0) * rate_hz + 1e-9)) + 1
    grid = t0 + np.arange(max(n, 0)) / rate_hz
    right = np.clip(np.searchsorted(t, grid, side="left"), 0, len(t) - 1)
    left = np.clip(right - 1, 0, len(t) - 1)
    pick = np.where(np.abs(t[left] - grid) <= np.abs(t[right] - grid), left, right)
    return np.unique(pick)


def _check_selection(every: int, fps: float | None, start_s: float, end_s: float | None) -> None:
    if every < 1:
        raise InputError(f"--every must be at least 1, got {every}")
    if fps is not None and not fps > 0:
        raise InputError(f"--fps must be positive, got {fps:g}")
    if start_s < 0:
        raise InputError(f"--start must not be negative, got {start_s:g}")
    if end_s is not None and end_s < start_s:
        raise InputError(f"--end ({end_s:g} s) is before --start ({start_s:g} s)")


def iter_video_frames(
    path: os.PathLike | str,
    every: int = 1,
    fps: float | None = None,
    start_s: float = 0.0,
    end_s: float | None = None,
    gray: bool = False,
    size: tuple[int, int] | None = None,
    stats: dict | None = None,
) -> Iterator[tuple[int, float, np.ndarray]]:
    """Decode a video sequentially and yield the selected frames.

    Selection: frames with ``start_s ≤ t ≤ end_s`` (``t`` in seconds from the
    first frame); of those, every ``every``-th counted from the first one in the
    span, or (``fps``) the frames nearest to the grid ``t_first + j / fps``
    (see :func:`select_nearest_grid`).

    Parameters
    ----------
    path : the video file.
    every : keep every N-th frame (≥ 1).
    fps : keep the frames nearest to a 1/fps grid instead (> 0).
    start_s, end_s : the time span in seconds (inclusive).
    gray : yield greyscale (h, w) frames.
    size : (width, height) to resize to with ``cv2.INTER_AREA``.
    stats : if given, filled with ``decoded`` (frames decoded), ``announced``
        (the container's frame count), ``fps`` (container rate), ``t_first_s``
        and ``t_last_s`` (first and last time in the span, selected or not),
        ``reached_end`` (decoding ran to the end of the file).

    Yields
    ------
    (index, t_s, image) : frame number in the video (0-based), its time in
        seconds, RGB uint8 (h, w, 3) or greyscale (h, w).
    """
    _check_selection(every, fps, start_s, end_s)
    stats = {} if stats is None else stats
    cap = _open(path)
    try:
        container_fps = float(cap.get(cv2.CAP_PROP_FPS))
        container_fps = container_fps if np.isfinite(container_fps) and container_fps > 0 else 0.0
        announced = cap.get(cv2.CAP_PROP_FRAME_COUNT)
        stats.update(decoded=0, announced=int(announced) if np.isfinite(announced) and announced > 0 else 0,
                     fps=container_fps, t_first_s=None, t_last_s=None, reached_end=True)

        def convert(bgr: np.ndarray) -> np.ndarray:
            img = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY if gray else cv2.COLOR_BGR2RGB)
            if size is not None and (img.shape[1], img.shape[0]) != tuple(size):
                img = cv2.resize(img, tuple(int(v) for v in size), interpolation=cv2.INTER_AREA)
            return img

        eps = 1e-9
        span_count = 0
        grid_j = 0
        prev = None  # fps mode: (index, t, bgr) of the previous frame in the span
        last_emitted = -1
        for index, t_s, frame in _decode(cap, container_fps, stats, Path(path)):
            if t_s < start_s - eps:
                continue
            if end_s is not None and t_s > end_s + eps:
                stats["reached_end"] = False
                break
            if stats["t_first_s"] is None:
                stats["t_first_s"] = t_s
            stats["t_last_s"] = t_s
            if fps is None:
                if span_count % every == 0:
                    yield index, t_s, convert(frame.bgr())
                span_count += 1
                continue
            # Streaming nearest-to-grid: a grid point g is settled once a frame at t ≥ g arrives.
            bgr = frame.bgr()
            t_grid0 = stats["t_first_s"]
            while t_grid0 + grid_j / fps <= t_s + eps:
                g = t_grid0 + grid_j / fps
                if prev is not None and abs(prev[1] - g) <= abs(t_s - g):
                    choice = prev
                else:
                    choice = (index, t_s, bgr)
                if choice[0] != last_emitted:
                    last_emitted = choice[0]
                    yield choice[0], choice[1], convert(choice[2])
                grid_j += 1
            prev = (index, t_s, bgr)
    finally:
        cap.release()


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
    if direction not in ("ccw", "cw"):
        raise InputError(f"--direction must be ccw or cw, got {direction!r}")
    span_s = float(t_last_s) - float(t_first_s) + float(period_s)
    if not span_s > 0:
        raise InputError("the selected span is too short to label a turn")
    sign = 1.0 if direction == "ccw" else -1.0
    return wrap_deg(start_heading_deg + sign * 360.0 * (np.asarray(times_s, dtype=np.float64) - t_first_s) / span_s)


def read_video_placements(path: os.PathLike | str) -> dict[str, dict]:
    """A placements CSV for videos: ``video`` (file name or stem), ``place``, ``x``, ``y``[, ``z``, ``start_heading_deg``].

    Returns ``{video: {"place", "x", "y", "z", "heading_deg"}}`` (``heading_deg``
    holds the start heading, NaN when not given).
    """
    return read_placements(path, key_columns=("video", "file", "stem"), heading_column="start_heading_deg")


def _warn(message: str) -> None:
    # A warning must reach the user even with --quiet: it says the output is incomplete.
    print(f"Warning: {message}", file=sys.stderr)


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
    hfov_deg : horizontal field of view to record in dataset.yaml (if known).
    image_format : ``png`` (lossless) or ``jpg``.

    Returns
    -------
    Path of the dataset.
    """
    paths = [Path(p) for p in paths]
    if not paths:
        raise InputError("no videos given")
    if size is not None:
        check_frame_size(size[0], size[1], max_pixels)  # famcli.limits: max_pixels caps a frame's pixels
    if place is not None and at is None:
        raise InputError("--place needs --at X,Y (the position of that place)")
    if (place is not None or at is not None) and placements is not None:
        raise InputError("give either --place/--at or --placements, not both")
    if (place is not None or at is not None) and len(paths) > 1:
        raise InputError(f"--place/--at describe one video, but {len(paths)} were given: use --placements")
    if fps is not None and every != 1:
        raise InputError("give either --every or --fps, not both")
    _check_selection(every, fps, start_s, end_s)
    stems = [p.stem for p in paths]
    dup = sorted({s for s in stems if stems.count(s) > 1})
    if dup:
        raise InputError(f"two videos share the name {dup[0]!r}: sequences are named by file stem")
    table = read_video_placements(placements) if placements is not None else None
    jobs = []
    for p in paths:
        info = video_info(p)  # opens each file now, so a bad one fails before anything is written
        row = lookup_placement(table, p, placements) if table is not None else {}
        sh = row.get("heading_deg", float("nan"))
        jobs.append({
            "path": p, "info": info,
            "place": place or row.get("place") or (p.stem if rotation else ""),
            "x": at[0] if at is not None else row.get("x", float("nan")),
            "y": at[1] if at is not None else row.get("y", float("nan")),
            "z": row.get("z", float("nan")),
            "start_heading_deg": float(sh) if np.isfinite(sh) else float(start_heading_deg),
        })
    if rotation:
        rotation_headings_deg([0.0], 0.0, 0.0, 1.0, direction=direction)  # validates direction early

    camera = None
    if size is not None:
        camera_size = size
    else:
        sizes = {(j["info"]["width"], j["info"]["height"]) for j in jobs}
        if len(sizes) > 1:
            listed = ", ".join(f"{j['path'].name} {j['info']['width']}x{j['info']['height']}" for j in jobs[:4])
            raise InputError(f"the videos differ in size ({listed}{', …' if len(jobs) > 4 else ''}): "
                             "give --size WxH so that one dataset has one camera")
        camera_size = sizes.pop()
        check_frame_size(camera_size[0], camera_size[1], max_pixels, param="paths")
    if hfov_deg is not None:
        try:
            camera = Camera(int(camera_size[0]), int(camera_size[1]), float(hfov_deg))
        except ValueError as exc:
            raise InputError(f"--hfov: {exc}") from None
    t0 = time.perf_counter()
    per_video = {}
    with DatasetWriter(
        out, name=name, camera=camera, overwrite=overwrite, image_format=image_format,
        source=[str(p) for p in paths], description="frames extracted from video",
    ) as w:
        total = sum(j["info"]["frame_count"] for j in jobs) or None
        bar = progress(total=total, desc="video frames", unit="frame")
        try:
            for job in jobs:
                p = job["path"]
                stats: dict = {}
                first_row = len(w.rows)
                times = []
                decoded_before = 0
                for index, t_s, img in iter_video_frames(p, every=every, fps=fps, start_s=start_s, end_s=end_s,
                                                         gray=gray, size=size, stats=stats):
                    w.add(img, stem=f"{p.stem}_{index:06d}", sequence=p.stem, index=index, t=t_s,
                          x=job["x"], y=job["y"], z=job["z"], place=job["place"])
                    times.append(t_s)
                    bar.update(stats["decoded"] - decoded_before)
                    decoded_before = stats["decoded"]
                bar.update(stats.get("decoded", 0) - decoded_before)
                if stats.get("decoded", 0) == 0:
                    raise InputError(f"no frame of {p} could be decoded (corrupt or truncated file)")
                if not times:
                    dur = f"{stats['decoded'] / stats['fps']:.3f} s" if stats.get("fps") else f"{stats['decoded']} frames"
                    raise InputError(
                        f"{p}: no frames from --start {start_s:g} s to "
                        f"{'the end' if end_s is None else f'--end {end_s:g} s'} (the video lasts {dur})"
                    )
                if stats["reached_end"] and stats["announced"] and stats["decoded"] < stats["announced"]:
                    _warn(f"{p}: decoded {stats['decoded']} of the {stats['announced']} frames its container "
                          "announces (truncated or corrupt file?); extracted what decodes")
                if rotation:
                    period_s = 1.0 / stats["fps"] if stats["fps"] else (
                        float(np.median(np.diff(times))) if len(times) > 1 else 1.0)
                    headings = rotation_headings_deg(np.array(times), stats["t_first_s"], stats["t_last_s"], period_s,
                                                     job["start_heading_deg"], direction)
                    # The span's end is known only after decoding it, so headings are filled in afterwards.
                    for row, h in zip(w.rows[first_row:], headings):
                        row["heading_deg"] = float(h)
                per_video[p.name] = {"decoded": stats["decoded"], "announced": stats["announced"],
                                     "selected": len(times), "fps": stats["fps"]}
        finally:
            bar.close()
        write_run_json(
            w.tmp,
            inputs={p.name: {"path": str(p), "sha256": sha256_file(p)} for p in paths},
            parameters={"every": every, "fps": fps, "start_s": start_s, "end_s": end_s,
                        "size": list(size) if size else None, "gray": gray, "rotation": rotation,
                        "start_heading_deg": start_heading_deg, "direction": direction, "place": place,
                        "at": list(at) if at else None, "placements": str(placements) if placements else None,
                        "image_format": image_format},
            timings_s={"extract": time.perf_counter() - t0},
            videos=per_video,
        )
    return Path(out)
