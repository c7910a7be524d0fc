"""Size and count caps, checked before work starts (docs/troubleshooting.md, "Limits").

famcli works on small frames (the thesis's are 16×12 to 640×480 pixels) and
datasets of thousands of views. A frame of 60000×40000 pixels or 3.6 million
views from one panorama is a typo, not a need: it would exhaust memory or fill
the disk long after the command started. So commands estimate first and refuse:

* a frame above :data:`MAX_FRAME_PIXELS` pixels (width × height),
* more than :data:`MAX_FRAMES` frames in one output,
* a working set larger than the memory available now, or an output larger
  than the free space of its disk.

The caps are parameters (``max_pixels``, ``max_frames``) for the rare real need.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from famcli.infra.errors import ParameterError

__all__ = [
    "MAX_FRAME_PIXELS",
    "MAX_FRAMES",
    "VIEW_BYTES_PER_PIXEL",
    "DEFAULT_SUPERSAMPLE",
    "MAX_SUPERSAMPLE",
    "check_frame_size",
    "check_frame_count",
    "check_memory",
    "check_disk_space",
    "available_memory_bytes",
    "worker_count",
]

MAX_FRAME_PIXELS = 1 << 26  # 67,108,864 pixels: 8192×8192, or a 16K×4K panorama strip
MAX_FRAMES = 1_000_000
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


def available_memory_bytes() -> int | None:
    """Memory available to a new allocation now (Linux ``MemAvailable``), or None where unknown."""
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


def check_memory(n_bytes: float, what: str, param: str = "size") -> None:
    """Refuse work whose estimated memory ``n_bytes`` exceeds the memory available now."""
    available = available_memory_bytes()
    if available is not None and n_bytes > available:
        raise ParameterError(param, f"{what} needs about {_bytes(n_bytes)} of memory, but {_bytes(available)} "
                                    "is available: choose a smaller frame size")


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
