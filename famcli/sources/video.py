"""Reading videos: frames with container timestamps (extraction into a dataset: famcli.sources.video_extract).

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
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from famcli.infra.errors import InputError, ParameterError

__all__ = [
    "MAX_FPS",
    "video_info",
    "iter_video_frames",
    "select_nearest_grid",
    "ROTATIONS_DEG",
    "orient_frame",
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
