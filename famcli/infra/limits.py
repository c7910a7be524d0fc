"""Size and count caps, checked before work starts (docs/troubleshooting.md, "Limits").

famcli works on small frames (the thesis's are 16×12 to 640×480 pixels) and
datasets of thousands of views. A frame of 60000×40000 pixels or 3.6 million
views from one panorama is a typo, not a need: it would exhaust memory or fill
the disk long after the command started. So commands estimate first and refuse:

* a frame above :data:`MAX_FRAME_PIXELS` pixels (width × height),
* more than :data:`MAX_FRAMES` frames in one output,
* a working set larger than the memory available now, or an output larger
  than the free space of its disk.

"The memory available now" is the smallest of what the machine has free
(``MemAvailable``), what is left of the process's address-space limit
(``ulimit -v``, ``RLIMIT_AS``) and what is left of its cgroup's limit
(``memory.max``): a container or a batch job gets what it was given, not what
the host has (:func:`memory_limit`). An allocation that fails anyway
(``MemoryError``, OpenCV's "Insufficient memory") is reported by the CLI with
the size asked and that limit (:func:`out_of_memory_message`).

The caps are parameters (``max_pixels``, ``max_frames``) for the rare real need.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path
from typing import NamedTuple

from famcli.infra.errors import ParameterError

__all__ = [
    "MAX_FRAME_PIXELS",
    "MAX_FRAMES",
    "MAX_COORDINATE_M",
    "VIEW_BYTES_PER_PIXEL",
    "DEFAULT_SUPERSAMPLE",
    "MAX_SUPERSAMPLE",
    "check_frame_size",
    "check_frame_count",
    "check_memory",
    "check_disk_space",
    "available_memory_bytes",
    "memory_limit",
    "format_bytes",
    "MemoryLimit",
    "out_of_memory_message",
    "worker_count",
]

MAX_FRAME_PIXELS = 1 << 26  # 67,108,864 pixels: 8192×8192, or a 16K×4K panorama strip
MAX_FRAMES = 1_000_000
#: Largest |x|, |y|, |z| of a pose, metres: 100,000 km, farther than any point on Earth from any origin
#: (UTM eastings and northings, Earth-centred coordinates: at most about 10,000 km), so a position beyond it
#: is a damaged pose; near the float limit (1e308) a figure's axes overflow matplotlib.
MAX_COORDINATE_M = 1e8
# Peak working memory per pixel of a view cut by remap (rays, tables, image):
# 89 bytes measured with tracemalloc for a 2000×1000 view of a panorama, rounded up.
VIEW_BYTES_PER_PIXEL = 96

#: Views cut from panoramas are cut at this many times their size and shrunk with ``INTER_AREA``
#: (``famcli extract panorama --supersample``): each view pixel then averages N×N bilinear samples,
#: spaced 1/N of a view pixel, as a camera pixel integrates the light falling on it. Each bilinear
#: sample reaches one panorama pixel either side, so samples up to 2 panorama pixels apart leave none
#: out: N = 4 integrates every panorama pixel under a view pixel up to 8 panorama pixels wide — the
#: thesis's 64x36 views (90°) span about 5 pixels of a catalogue 1k panorama at their centre (fewer
#: towards their edges).
DEFAULT_SUPERSAMPLE = 4
#: Larger factors are refused (a 320x180 view at 16x is already 14.7 million samples).
MAX_SUPERSAMPLE = 16


def _bytes(n: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{n / 1e3:.0f} kB"


def check_frame_size(width: int, height: int, max_pixels: int = MAX_FRAME_PIXELS, param: str = "size") -> None:
    """Refuse a frame of more than ``max_pixels`` pixels (raises :class:`ParameterError` for ``param``)."""
    pixels = int(width) * int(height)
    if pixels > max_pixels:
        raise ParameterError(param, f"a frame of {width}x{height} pixels ({pixels:,} pixels, {_bytes(3 * pixels)} as RGB) "
                                    f"is above the limit of {max_pixels:,} pixels (max_pixels): choose a smaller "
                                    "frame size, or raise max_pixels for a rare real need")


def check_frame_count(n_frames: int, max_frames: int = MAX_FRAMES, param: str = "step_deg", what: str = "frames") -> None:
    """Refuse more than ``max_frames`` frames in one output (raises :class:`ParameterError` for ``param``)."""
    if n_frames > max_frames:
        # past a trillion the digits say nothing: 1e-300° steps would print 300 of them
        count = f"{n_frames:,}" if n_frames < 10**12 else f"{float(n_frames):.3g}"
        raise ParameterError(param, f"{count} {what} are above the limit of {max_frames:,} frames in one output "
                                    f"(max_frames): choose fewer ({param}), or raise max_frames for a rare real need")


class MemoryLimit(NamedTuple):
    """Bytes a new allocation can have now, and which limit says so (``"free memory (MemAvailable)"``, …)."""

    bytes: int
    source: str


def _meminfo_available() -> int | None:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def _address_space_left() -> int | None:
    """RLIMIT_AS (soft) minus the address space the process already uses (VmSize), or None without a limit."""
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (ImportError, OSError, ValueError):
        return None
    if soft == resource.RLIM_INFINITY or soft < 0:
        return None
    used = 0
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmSize:"):
                    used = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError, IndexError):
        pass
    return max(0, soft - used)


def _read_int(path: Path) -> int | None:
    try:
        text = path.read_text().strip()
    except OSError:
        return None
    return int(text) if re.fullmatch(r"\d+", text) else None  # "max": no limit


def _cgroup_left(root: Path = Path("/sys/fs/cgroup"), proc_cgroup: Path = Path("/proc/self/cgroup")) -> int | None:
    """The smallest ``limit − usage`` of the process's cgroup and its parents (v2 memory.max, v1 limit_in_bytes)."""
    try:
        lines = proc_cgroup.read_text().splitlines()
    except OSError:
        return None
    left: list[int] = []
    for line in lines:
        hier, _, rest = line.partition(":")
        controllers, _, rel = rest.partition(":")
        if hier == "0" and controllers == "":  # v2: memory.max and memory.current
            base, limit_name, usage_name = root, "memory.max", "memory.current"
        elif "memory" in controllers.split(","):  # v1
            base, limit_name, usage_name = root / "memory", "memory.limit_in_bytes", "memory.usage_in_bytes"
        else:
            continue
        folder = base / rel.lstrip("/")
        while True:  # a parent's limit binds its children too
            limit = _read_int(folder / limit_name)
            if limit is not None and limit < (1 << 60):  # v1 writes "no limit" as a page-rounded 2^63
                left.append(max(0, limit - (_read_int(folder / usage_name) or 0)))
            if folder == base or base not in folder.parents:
                break
            folder = folder.parent
    return min(left) if left else None


def memory_limit() -> MemoryLimit | None:
    """The memory a new allocation can have now: the smallest of MemAvailable, RLIMIT_AS and the cgroup's limit.

    Each counts what is left (the address-space limit less the address space in use, the cgroup's
    ``memory.max`` less its ``memory.current``). None where none is known.
    """
    candidates = [(v, what) for v, what in ((_meminfo_available(), "free memory (MemAvailable)"),
                                           (_address_space_left(), "the address-space limit (ulimit -v)"),
                                           (_cgroup_left(), "the cgroup's memory limit (memory.max)"))
                  if v is not None]
    if not candidates:
        return None
    n, what = min(candidates, key=lambda c: c[0])
    return MemoryLimit(int(n), what)


def available_memory_bytes() -> int | None:
    """Memory available to a new allocation now (:func:`memory_limit`), or None where unknown."""
    limit = memory_limit()
    return None if limit is None else limit.bytes


def format_bytes(n: float) -> str:
    """``n`` bytes in a short human unit (``4.0 GB``)."""
    return _bytes(n)


def check_memory(n_bytes: float, what: str, param: str = "size", advice: str = "choose a smaller frame size") -> None:
    """Refuse work whose estimated memory ``n_bytes`` exceeds the memory available now (:func:`memory_limit`).

    Raises :class:`ParameterError` for ``param``: "WHAT needs about N of memory, but M is available
    (LIMIT): ADVICE".
    """
    limit = memory_limit()
    if limit is not None and n_bytes > limit.bytes:
        raise ParameterError(param, f"{what} needs about {_bytes(n_bytes)} of memory, but {_bytes(limit.bytes)} "
                                    f"is available ({limit.source}): {advice}")


_NUMPY_ASKED = re.compile(r"Unable to allocate ([\d.]+\s*\w+) for an array with shape (\([^)]*\))")
_OPENCV_ASKED = re.compile(r"Failed to allocate (\d+) bytes")


def out_of_memory_message(exc: BaseException) -> str | None:
    """The one-line message for an allocation that failed (``MemoryError``, OpenCV's out of memory), else None.

    Names the size asked where the exception says it, and :func:`memory_limit`.
    """
    text = str(exc)
    if isinstance(exc, MemoryError):
        m = _NUMPY_ASKED.search(text)
        asked = f"{m.group(1)} (an array of shape {m.group(2)})" if m else None
    elif type(exc).__module__.startswith("cv2") and (getattr(exc, "code", None) == -4
                                                     or "Insufficient memory" in text or "Failed to allocate" in text):
        m = _OPENCV_ASKED.search(text)
        asked = _bytes(int(m.group(1))) if m else None
    else:
        return None
    limit = memory_limit()
    said = f"{_bytes(limit.bytes)} is available ({limit.source})" if limit is not None else \
        "the memory available is unknown"
    return (f"out of memory: famcli asked for {asked or 'more memory than it could have'}, and {said}; "
            "choose smaller sizes or fewer frames (docs/troubleshooting.md, \"Limits\")")


def check_disk_space(n_bytes: float, folder: os.PathLike | str, what: str, param: str = "size") -> None:
    """Refuse an output whose estimated size ``n_bytes`` exceeds the free space where ``folder`` lies."""
    try:
        free = shutil.disk_usage(Path(folder).absolute()).free
    except OSError:
        return
    if n_bytes > free:
        raise ParameterError(param, f"{what} would take up to {_bytes(n_bytes)}, but {Path(folder).absolute()} has "
                                    f"{_bytes(free)} free")


def worker_count(jobs: int, n_tasks: int) -> int:
    """Worker processes to start: ``jobs``, but no more than the tasks or the machine's CPUs (at least 1)."""
    return max(1, min(int(jobs), int(n_tasks), os.cpu_count() or 1))
