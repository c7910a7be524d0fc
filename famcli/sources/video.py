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

FFmpeg writes its own messages (``moov atom not found``) straight to file
descriptor 2. They are captured while a video is opened and decoded, and the
last one is quoted in famcli's error or warning instead of appearing above it.
A still image (PNG, JPEG, … recognised by its first bytes, whatever its suffix)
is refused: FFmpeg would read it as a one-frame video.
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator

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

__all__ = [
    "MAX_FPS",
    "video_info",
    "iter_video_frames",
    "select_nearest_grid",
    "ROTATIONS_DEG",
    "orient_frame",
    "rotation_headings_deg",
    "read_video_placements",
    "turn_change",
    "extract_videos",
]

#: Highest selection rate accepted (frames per second): far above any camera's, and low enough that grid
#: indices stay exact in float arithmetic over any video's length.
MAX_FPS = 1e6
#: Clockwise frame rotations ``rotate_deg`` accepts (cv2.rotate's codes).
ROTATIONS_DEG = {0: None, 90: cv2.ROTATE_90_CLOCKWISE, 180: cv2.ROTATE_180, 270: cv2.ROTATE_90_COUNTERCLOCKWISE}

_STILL_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm", ".hdr", ".exr"}
_TEXT_CODECS = {"ansi"}  # FFmpeg's tty demuxer shows .txt files as "video"
#: First bytes of still-image formats FFmpeg would read as a one-frame "video".
_STILL_MAGIC = (
    (b"\x89PNG\r\n\x1a\n", "PNG"), (b"\xff\xd8\xff", "JPEG"), (b"BM", "BMP"), (b"II*\x00", "TIFF"),
    (b"MM\x00*", "TIFF"), (b"#?RADIANCE", "Radiance HDR"), (b"#?RGBE", "Radiance HDR"), (b"v/1\x01", "OpenEXR"),
    (b"\x00\x00\x00\x0cjP  ", "JPEG 2000"), (b"qoif", "QOI"),
)
_FFMPEG_PREFIX = re.compile(r"^\[[^\]]*@ 0x[0-9a-f]+\]\s*")


def _fourcc_text(value: float) -> str:
    v = int(value) if np.isfinite(value) and value > 0 else 0
    return "".join(chr((v >> (8 * i)) & 0xFF) for i in range(4)).strip("\x00") if v else ""


def _still_image_kind(path: Path) -> str | None:
    """The still-image format a file's first bytes announce (``"PNG"``…), or None."""
    with open(path, "rb") as fh:
        head = fh.read(16)
    if head[:4] == b"RIFF" and head[8:12] == b"WEBP":
        return "WebP"
    return next((kind for magic, kind in _STILL_MAGIC if head.startswith(magic)), None)


class _FFmpegLog:
    """Captures what FFmpeg writes to file descriptor 2 while OpenCV calls run.

    FFmpeg's messages bypass Python's ``sys.stderr``; left alone they appear
    above famcli's own ``Error:`` line. :meth:`last` gives the most recent one,
    without FFmpeg's ``[demuxer @ 0x…]`` prefix, for famcli's messages.
    """

    _KEEP_BYTES = 1 << 20

    def __init__(self) -> None:
        self._file = tempfile.TemporaryFile()
        self._last = ""

    @contextlib.contextmanager
    def capture(self) -> Iterator[None]:
        with contextlib.suppress(Exception):
            sys.stderr.flush()
        try:
            saved = os.dup(2)
        except OSError:  # no fd 2 at all: nothing to protect
            yield
            return
        os.dup2(self._file.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            if self._file.tell() > self._KEEP_BYTES:
                self._last = self.last()
                self._file.seek(0)
                self._file.truncate()

    def last(self) -> str:
        self._file.seek(0)
        text = self._file.read().decode("utf-8", "replace")
        lines = [_FFMPEG_PREFIX.sub("", line).strip() for line in text.splitlines()]
        lines = [line for line in lines if line]
        return lines[-1] if lines else self._last

    def detail(self) -> str:
        """`` (FFmpeg: …)`` for a message, or ``""`` when FFmpeg said nothing."""
        last = self.last()
        return f" (FFmpeg: {last})" if last else ""

    def close(self) -> None:
        self._file.close()


def _open(path: os.PathLike | str, log: _FFmpegLog | None = None) -> cv2.VideoCapture:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"video not found: {path}")
    if path.suffix.lower() in _STILL_SUFFIXES:
        raise InputError(f"{path} is a still image, not a video (use 'famcli extract images' for image folders)")
    kind = _still_image_kind(path)
    if kind is not None:
        raise InputError(f"{path} is a {kind} still image, not a video (whatever its suffix says); "
                         "use 'famcli extract images' for image folders")
    own_log = log is None
    log = _FFmpegLog() if own_log else log
    # OpenCV logs a WARN line for files FFmpeg cannot open; the InputError below says it once.
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    try:
        with log.capture():
            cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
        if not cap.isOpened():
            raise InputError(f"cannot open {path} as a video: not a container/codec OpenCV's FFmpeg reads"
                             + log.detail())
    finally:
        cv2.utils.logging.setLogLevel(level)
        if own_log:
            log.close()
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


def _decode(cap: cv2.VideoCapture, fps: float, stats: dict, path: Path,
            log: _FFmpegLog) -> Iterator[tuple[int, float, "_Frame"]]:
    """Grab frames in order; yield (index, t_s, lazy frame). ``stats['decoded']`` counts them."""
    period_s = 1.0 / fps if fps > 0 else 0.0
    t_first = None
    t_prev = None
    index = 0
    while True:
        with log.capture():
            grabbed = cap.grab()
        if not grabbed:
            break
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
        yield index, t_s, _Frame(cap, path, index, log)
        index += 1


class _Frame:
    """The frame just grabbed; converted to pixels (``retrieve``) only when selected."""

    __slots__ = ("_cap", "_img", "_where", "_log")

    def __init__(self, cap: cv2.VideoCapture, path: Path, index: int, log: _FFmpegLog):
        self._cap, self._img, self._where, self._log = cap, None, (path, index), log

    def bgr(self) -> np.ndarray:
        if self._img is None:
            with self._log.capture():
                ok, img = self._cap.retrieve()
            if not ok or img is None:
                raise InputError(f"{self._where[0]}: frame {self._where[1]} was read but could not be decoded"
                                 + self._log.detail())
            self._img = img
        return self._img


def orient_frame(image: np.ndarray, rotate_deg: int = 0, flip: bool = False) -> np.ndarray:
    """Turn a frame clockwise (as displayed, row 0 on top) by ``rotate_deg``, then mirror it left-right.

    Parameters
    ----------
    image : (h, w[, c]) ndarray.
    rotate_deg : 0, 90, 180 or 270, clockwise (90: the top row becomes the right column).
    flip : mirror horizontally (column order reversed) after the rotation.

    Returns
    -------
    ndarray, (w, h[, c]) for 90 and 270, else (h, w[, c]).
    """
    if rotate_deg not in ROTATIONS_DEG:
        raise ParameterError("rotate_deg", f"rotate_deg must be 0, 90, 180 or 270 (clockwise), got {rotate_deg!r}")
    if ROTATIONS_DEG[rotate_deg] is not None:
        image = cv2.rotate(image, ROTATIONS_DEG[rotate_deg])
    return cv2.flip(image, 1) if flip else image


def _oriented_size(width: int, height: int, rotate_deg: int) -> tuple[int, int]:
    """(width, height) of a frame after :func:`orient_frame` turns it by ``rotate_deg``."""
    return (height, width) if rotate_deg in (90, 270) else (width, height)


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
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise ParameterError("every", f"`every` must be a whole number of at least 1, got {every}")
    if fps is not None and not (np.isfinite(fps) and 0 < fps <= MAX_FPS):
        raise ParameterError("fps", f"`fps` must be a positive number of frames per second up to {MAX_FPS:g}, "
                                    f"got {fps:g}")
    if not np.isfinite(start_s) or start_s < 0:
        raise ParameterError("start_s", f"start_s must be a finite, non-negative number of seconds, got {start_s:g}")
    if end_s is not None and not np.isfinite(end_s):
        raise ParameterError("end_s", f"end_s must be a finite number of seconds, got {end_s:g}")
    if end_s is not None and end_s < start_s:
        raise ParameterError("end_s", f"end_s ({end_s:g} s) is before start_s ({start_s:g} s)")


def _last_grid_index(t0_s: float, rate_hz: float, t_s: float, first: int) -> int:
    """The largest j with ``t0 + j / rate ≤ t`` (at least ``first − 1``), as the grid's own arithmetic decides."""
    j = max(first - 1, int(np.floor((t_s - t0_s) * rate_hz)))
    while t0_s + (j + 1) / rate_hz <= t_s:
        j += 1
    while j >= first and t0_s + j / rate_hz > t_s:
        j -= 1
    return j


def iter_video_frames(
    path: os.PathLike | str,
    every: int = 1,
    fps: float | None = None,
    start_s: float = 0.0,
    end_s: float | None = None,
    gray: bool = False,
    size: tuple[int, int] | None = None,
    stats: dict | None = None,
    rotate_deg: int = 0,
    flip: bool = False,
    _log: _FFmpegLog | None = None,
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
    size : (width, height) to resize to with ``cv2.INTER_AREA`` (after turning).
    rotate_deg, flip : turn each frame clockwise, then mirror it (:func:`orient_frame`).
    stats : if given, filled with ``decoded`` (frames decoded), ``announced``
        (the container's frame count), ``fps`` (container rate), ``t_first_s``
        and ``t_last_s`` (first and last time in the span, selected or not),
        ``reached_end`` (decoding ran to the end of the file) and ``ffmpeg``
        (FFmpeg's last message, ``""`` if none).

    Yields
    ------
    (index, t_s, image) : frame number in the video (0-based), its time in
        seconds, RGB uint8 (h, w, 3) or greyscale (h, w).
    """
    _check_selection(every, fps, start_s, end_s)
    orient_frame(np.zeros((1, 1), np.uint8), rotate_deg)  # refuses a bad rotate_deg before decoding
    stats = {} if stats is None else stats
    log = _FFmpegLog() if _log is None else _log
    try:
        cap = _open(path, log)
    except BaseException:
        if _log is None:
            log.close()
        raise
    try:
        container_fps = float(cap.get(cv2.CAP_PROP_FPS))
        container_fps = container_fps if np.isfinite(container_fps) and container_fps > 0 else 0.0
        announced = cap.get(cv2.CAP_PROP_FRAME_COUNT)
        stats.update(decoded=0, announced=int(announced) if np.isfinite(announced) and announced > 0 else 0,
                     fps=container_fps, t_first_s=None, t_last_s=None, reached_end=True)

        def convert(bgr: np.ndarray) -> np.ndarray:
            img = orient_frame(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY if gray else cv2.COLOR_BGR2RGB), rotate_deg, flip)
            if size is not None and (img.shape[1], img.shape[0]) != tuple(size):
                img = cv2.resize(img, tuple(int(v) for v in size), interpolation=cv2.INTER_AREA)
            return img

        eps = 1e-9
        span_count = 0
        grid_j = 0
        prev = None  # fps mode: (index, t, bgr) of the previous frame in the span
        last_emitted = -1
        for index, t_s, frame in _decode(cap, container_fps, stats, Path(path), log):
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
            j_last = _last_grid_index(t_grid0, fps, t_s + eps, grid_j)
            if j_last >= grid_j:
                # The points grid_j … j_last lie between the previous frame and this one. Each goes to
                # the nearer frame (ties to the earlier), so their choices run prev…prev, this…this:
                # the first and last point say which of the two frames are selected. (A loop over the
                # points would take forever when fps is far above the video's rate.)
                def nearer(j: int) -> tuple:
                    g = t_grid0 + j / fps
                    return prev if prev is not None and abs(prev[1] - g) <= abs(t_s - g) else (index, t_s, bgr)

                for choice in (nearer(grid_j), nearer(j_last)):
                    if choice[0] != last_emitted:
                        last_emitted = choice[0]
                        yield choice[0], choice[1], convert(choice[2])
                grid_j = j_last + 1
            prev = (index, t_s, bgr)
    finally:
        cap.release()
        stats["ffmpeg"] = log.last()
        if _log is None:
            log.close()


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
