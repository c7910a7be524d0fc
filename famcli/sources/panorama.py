"""Equirectangular panoramas → rotation-on-the-spot sequences of pinhole views.

A panorama is read as RGB ``uint8``: 8-bit JPEG/PNG as they are, 16-bit PNG
scaled to 8 bit, and Radiance ``.hdr`` (float32, linear light) tone-mapped by
:func:`tonemap_reinhard`. Each panorama becomes one sequence of views at
headings 0, step, 2·step, … < 360° (docs/architecture.md §3 convention: heading 0° at the
panorama's centre column, heading increasing towards smaller columns), cut with
:class:`famcli.camera.PanoramaCutter` (one remap table per camera and pitch) at
``supersample`` times their size and shrunk with ``INTER_AREA``.
"""

from __future__ import annotations

import csv
import os
import time
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import cv2
import numpy as np

from famcli.angles import wrap_deg
from famcli.sources import (check_position_m, check_unique_stems, csv_header, csv_number, csv_rows, open_text_csv,
                            warn_unknown_columns)
from famcli.camera import DEFAULT_SUPERSAMPLE, Camera, PanoramaCutter, check_supersample
from famcli.dataset import DatasetWriter
from famcli.infra.limits import (MAX_FRAME_PIXELS, MAX_FRAMES, VIEW_BYTES_PER_PIXEL, check_disk_space, check_frame_count,
                           check_frame_size, check_memory)
from famcli.infra.errors import InputError, ParameterError
from famcli.infra.progress import progress
from famcli.infra.provenance import sha256_file, write_run_json

__all__ = [
    "PANORAMA_SUFFIXES",
    "REINHARD_KEY",
    "read_panorama",
    "panorama_size",
    "tonemap_reinhard",
    "srgb_encode",
    "panorama_headings_deg",
    "read_placements",
    "lookup_placement",
    "extract_panoramas",
]

PANORAMA_SUFFIXES = (".hdr", ".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp", ".webp")  # what read_panorama decodes
#: Reinhard's "key": the log-average luminance is mapped to this middle grey.
REINHARD_KEY = 0.18
_LOG_EPS = 1e-6  # keeps log(0) finite for black pixels in the log-average
_REC709_LUMA = np.array([0.2126, 0.7152, 0.0722], dtype=np.float64)


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """The sRGB transfer function (IEC 61966-2-1) on linear values in [0, 1].

    ``12.92·c`` for ``c ≤ 0.0031308``, else ``1.055·c^(1/2.4) − 0.055``.
    """
    c = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)


def tonemap_reinhard(rgb_linear: np.ndarray, key: float = REINHARD_KEY) -> np.ndarray:
    """Tone-map linear-light RGB to 8-bit sRGB with Reinhard et al.'s (2002) global operator.

    With luminance ``L = 0.2126 R + 0.7152 G + 0.0722 B`` (Rec. 709) and its
    log-average ``L̄ = exp(mean(log(ε + L)))`` (ε = 1e-6), the scale
    ``s = key / L̄`` maps the log-average to middle grey and each pixel's
    luminance is compressed as ``L_d = s·L / (1 + s·L)``. Colours keep their
    ratios: ``C_d = C · L_d / L = C · s / (1 + s·L)``. ``C_d`` is clipped to
    [0, 1], sRGB-encoded (:func:`srgb_encode`) and rounded to ``uint8``.

    The operator is global and has no free parameter besides ``key`` (0.18, as
    Reinhard's paper), so the same file always gives the same image.

    Parameters
    ----------
    rgb_linear : ndarray (h, w, 3), float
        Linear-light RGB (a Radiance .hdr as read, converted from BGR).
    key : float
        Middle grey the log-average luminance maps to.

    Returns
    -------
    ndarray (h, w, 3), uint8
    """
    rgb = np.asarray(rgb_linear, dtype=np.float64)
    rgb = np.where(np.isfinite(rgb), np.maximum(rgb, 0.0), 0.0)
    lum = rgb @ _REC709_LUMA
    log_avg = float(np.exp(np.mean(np.log(_LOG_EPS + lum))))
    s = key / log_avg
    out = rgb * (s / (1.0 + s * lum))[..., None]
    return np.rint(srgb_encode(out) * 255.0).astype(np.uint8)


def read_panorama(path: os.PathLike | str, check_ratio: bool = True) -> np.ndarray:
    """Read an equirectangular panorama as RGB ``uint8`` (h, w, 3).

    Radiance ``.hdr`` (and other float images) are tone-mapped with
    :func:`tonemap_reinhard`; 16-bit images are scaled by 255/65535; greyscale
    images become three equal channels; alpha is dropped.

    Raises
    ------
    InputError
        The file is missing or cannot be decoded, or (``check_ratio``) its
        width is not twice its height within one pixel.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"panorama not found: {path}")
    size = panorama_size(path)
    if size is not None:  # the header's size against the free memory, before OpenCV allocates it
        per_pixel = 2 * 3 * (4 if path.suffix.lower() in (".hdr", ".exr") else 1)  # decoded + converted
        check_memory(per_pixel * size[0] * size[1], f"decoding the panorama {path} ({size[0]}x{size[1]} pixels)",
                     param="path")
    # imread, not imdecode: OpenCV decodes an HDR buffer through a temporary file, which fails on a full disk
    try:
        img = cv2.imread(os.fsdecode(path), cv2.IMREAD_ANYDEPTH | cv2.IMREAD_COLOR) if path.stat().st_size else None
    except (cv2.error, MemoryError) as exc:
        if isinstance(exc, MemoryError) or getattr(exc, "code", None) == cv2.Error.StsNoMem:  # not a damaged file
            shown = f" ({size[0]}x{size[1]} pixels)" if size else ""
            raise InputError(f"not enough memory to decode panorama {path}{shown}: free memory or raise the "
                             "process's memory limit (ulimit -v)") from None
        img = None
    if img is None:
        raise InputError(f"cannot read panorama {path}: not an image OpenCV can decode")
    rgb = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    if rgb.dtype == np.uint8:
        pass
    elif rgb.dtype == np.uint16:
        rgb = np.rint(rgb.astype(np.float64) * (255.0 / 65535.0)).astype(np.uint8)
    else:
        rgb = tonemap_reinhard(rgb)
    if check_ratio:
        _check_ratio(path, rgb.shape[1], rgb.shape[0])
    return np.ascontiguousarray(rgb)


def _check_ratio(path: Path, width: int, height: int) -> None:
    if abs(width - 2 * height) > 1:
        raise InputError(
            f"{path} is {width}x{height} pixels: an equirectangular panorama must be twice as wide as it is high (2:1)"
        )


def _hdr_size(path: Path) -> tuple[int, int] | None:
    """(width, height) from a Radiance header (``-Y h +X w`` after the blank line), or None."""
    with open(path, "rb") as fh:
        head = fh.read(65536)
    _, sep, rest = head.partition(b"\n\n")
    fields = rest.split(b"\n", 1)[0].split() if sep else []
    if len(fields) == 4 and fields[0] in (b"-Y", b"+Y") and fields[2] in (b"+X", b"-X"):
        try:
            return int(fields[3]), int(fields[1])
        except ValueError:
            return None
    return None


def panorama_size(path: os.PathLike | str) -> tuple[int, int] | None:
    """(width, height) in pixels of an image file from its header, without decoding it; None if unknown.

    Radiance ``.hdr`` headers are parsed here; other formats through Pillow's
    lazy open. None means the size shows only when the file is decoded.
    """
    import warnings

    from PIL import Image

    from famcli.imagefile import image_header_size

    path = Path(path)
    if path.suffix.lower() == ".hdr":
        return _hdr_size(path)
    with open(path, "rb") as fh:
        head = fh.read(24)
    try:
        png = image_header_size(head)  # a PNG's IHDR, exactly, even beyond Pillow's bomb limit
    except Exception:
        png = None
    if png is not None:
        return png
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a decompression-bomb warning: sizes are checked elsewhere
            with Image.open(path) as im:
                w, h = int(im.size[0]), int(im.size[1])
                # OpenCV applies an EXIF rotation when decoding; orientations 5–8 swap width and height.
                rotated = im.getexif().get(0x0112) in (5, 6, 7, 8)
        return (h, w) if rotated else (w, h)
    except Exception:  # not a format Pillow knows, or a damaged header: decoding will say
        return None


def panorama_headings_deg(step_deg: float) -> np.ndarray:
    """Headings 0, step, 2·step, … strictly below 360° (degrees)."""
    if not (0 < step_deg <= 360):
        raise ParameterError("step_deg", f"step_deg must be in (0, 360] degrees, got {step_deg:g}")
    n = int(np.ceil(360.0 / step_deg - 1e-9))
    return np.arange(n, dtype=np.float64) * float(step_deg)


def read_placements(
    path: os.PathLike | str, key_columns: Sequence[str] = ("file", "stem"), heading_column: str = "heading_deg"
) -> dict[str, dict]:
    """Read a placements CSV: which recording was made where.

    Columns: one of ``key_columns`` (a file name or its stem), ``place``, ``x``,
    ``y``, optionally ``z`` and ``heading_column``. Returns
    ``{key: {"place", "x", "y", "z", "heading_deg"}}`` keyed by the value as
    written (look recordings up with :func:`lookup_placement`). ``x`` and ``y``
    must be given in every row; an empty ``z`` or heading is NaN (not given: the
    caller's default applies); a missing place is ``""``.

    Raises
    ------
    InputError
        Missing file or columns; an empty x or y; a number that is not a finite
        one (``nan``, ``inf``); a row with more fields than the header; a key
        given twice. Messages name row and column.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"placements file not found: {path}")
    with open_text_csv(path) as fh:
        reader = csv.DictReader(fh)
        header = csv_header(reader, path)
        key = next((k for k in key_columns if k in header), None)
        if key is None:
            raise InputError(f"{path}: needs a column {' or '.join(repr(k) for k in key_columns)} (has {', '.join(header) or 'no header'})")
        missing = [c for c in ("x", "y") if c not in header]
        if missing:
            raise InputError(f"{path}: missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)}")
        warn_unknown_columns(path, header, [key, "place", "x", "y", "z", heading_column])
        out: dict[str, dict] = {}
        for row_no, row in csv_rows(reader, path):
            name = (row.get(key) or "").strip()
            if not name:
                raise InputError(f"{path}: row {row_no}, column '{key}': empty")
            if name in out:
                raise InputError(f"{path}: row {row_no}: {name!r} appears twice")
            where = f"{path}: row {row_no}"
            out[name] = {
                "place": (row.get("place") or "").strip(),
                "x": csv_number(row.get("x"), where + ", column 'x'", required=True),
                "y": csv_number(row.get("y"), where + ", column 'y'", required=True),
                "z": csv_number(row.get("z"), where + ", column 'z'"),
                "heading_deg": csv_number(row.get(heading_column), where + f", column '{heading_column}'"),
            }
    if not out:
        raise InputError(f"{path}: no rows")
    return out


def lookup_placement(placements: Mapping[str, dict], path: Path, source: os.PathLike | str) -> dict:
    """The placements row for a recording: matched by file name, by stem, or by the path as given.

    Raises :class:`InputError` naming the recording and what the file lists
    when no row matches, or when two rows match (one by name, one by stem).
    """
    keys = [k for k in dict.fromkeys((path.name, path.stem, str(path))) if k in placements]
    if len(keys) > 1:
        raise InputError(f"{path.name} is in the placements file {source} twice (as "
                         f"{' and '.join(repr(k) for k in keys)}): keep one row")
    if keys:
        return placements[keys[0]]
    raise InputError(
        f"{path.name} is not in the placements file {source} "
        f"(it lists {', '.join(sorted(placements)[:10])}{', …' if len(placements) > 10 else ''})"
    )


def extract_panoramas(
    paths: Iterable[os.PathLike | str],
    out: os.PathLike | str,
    camera: Camera = Camera(320, 180, 90.0),
    step_deg: float = 5.0,
    pitch_deg: float = 0.0,
    at: tuple[float, float] | None = None,
    placements: os.PathLike | str | None = None,
    capture_heading_deg: float = 0.0,
    gray: bool = False,
    image_format: str = "png",
    overwrite: bool = False,
    name: str | None = None,
    max_pixels: int = MAX_FRAME_PIXELS,
    max_frames: int = MAX_FRAMES,
    supersample: int = DEFAULT_SUPERSAMPLE,
) -> Path:
    """Cut every panorama into one rotation-on-the-spot sequence and write one dataset.

    Frame ``k`` of a panorama is the pinhole view at world heading
    ``ψ_k = k·step_deg``; since the panorama's centre column faces the capture
    heading ``ψ_c``, that is the view at panorama heading ``ψ_k − ψ_c``.

    Parameters
    ----------
    paths : panorama files (see :func:`read_panorama`).
    out : the dataset folder to write (atomically).
    camera : the pinhole camera of the views (recorded in dataset.yaml).
    step_deg : heading step; headings are 0, step, … < 360.
    pitch_deg : camera pitch (REP-103: positive looks down).
    at : (x, y) in metres, for a single panorama.
    placements : CSV with columns ``file`` (or ``stem``), ``place``, ``x``, ``y``
        and optionally ``z`` and ``heading_deg`` (the capture heading, overriding
        ``capture_heading_deg``).
    capture_heading_deg : capture heading of panoramas without one in ``placements``.
    gray : write greyscale frames.
    image_format : ``"png"`` or ``"jpg"``.
    max_pixels, max_frames : caps on a view's pixels and on the number of views
        (:mod:`famcli.infra.limits`), checked with the memory and disk space needed
        before anything is read.
    supersample : each view is cut at this many times its width and height and
        shrunk with ``cv2.INTER_AREA`` (:data:`famcli.camera.DEFAULT_SUPERSAMPLE`);
        1 looks each view pixel up directly (bilinear).

    Returns
    -------
    Path of the dataset.
    """
    paths = [Path(p) for p in paths]
    _check_panorama_arguments(paths, at, placements, pitch_deg, capture_heading_deg)
    check_frame_size(camera.width, camera.height, max_pixels, param="camera")
    supersample = check_supersample(supersample)
    n_views = len(paths) * int(np.ceil(360.0 / step_deg - 1e-9)) if 0 < step_deg <= 360 else 0
    check_frame_count(n_views, max_frames, param="step_deg", what=f"views ({len(paths)} panorama(s) at a {step_deg:g}° step)")
    check_memory(camera.width * camera.height * supersample ** 2 * VIEW_BYTES_PER_PIXEL,
                 f"cutting a view ({supersample}x supersampled)", param="camera")
    check_disk_space(n_views * camera.width * camera.height * (1 if gray else 3), Path(out).absolute().parent,
                     f"{n_views:,} views of {camera.width}x{camera.height} (uncompressed)", param="step_deg")
    headings = panorama_headings_deg(step_deg)
    jobs = _plan_panoramas(paths, at, placements, capture_heading_deg)
    t0 = time.perf_counter()
    with DatasetWriter(
        out, name=name, camera=camera, overwrite=overwrite, image_format=image_format,
        source=[str(p) for p in paths], description="rotation-on-the-spot views cut from equirectangular panoramas",
        extra_meta={"panorama": {"step_deg": float(step_deg), "pitch_deg": float(pitch_deg), "supersample": supersample,
                                 "tonemap": f"Reinhard global, key {REINHARD_KEY}, sRGB (HDR only)"}},
    ) as w:
        bar = progress(total=len(jobs) * len(headings), desc="panorama views", unit="view")
        try:
            for job in jobs:
                pano = read_panorama(job["path"])
                cutter = PanoramaCutter(pano, camera, pitch_deg=pitch_deg, supersample=supersample)
                for k, heading in enumerate(headings):
                    view = cutter.view(heading - job["capture_heading_deg"])
                    if gray:
                        view = cv2.cvtColor(view, cv2.COLOR_RGB2GRAY)
                    w.add(view, stem=f"{job['path'].stem}_{k:04d}", sequence=job["path"].stem, index=k,
                          x=job["x"], y=job["y"], z=job["z"], heading_deg=heading, pitch_deg=float(pitch_deg),
                          roll_deg=0.0, place=job["place"])
                    bar.update(1)
        finally:
            bar.close()
        write_run_json(
            w.tmp,
            inputs={p.name: {"path": str(p), "sha256": sha256_file(p)} for p in paths},
            parameters={"camera": camera.to_dict(), "step_deg": step_deg, "pitch_deg": pitch_deg,
                        "at": list(at) if at else None, "placements": str(placements) if placements else None,
                        "capture_heading_deg": capture_heading_deg, "gray": gray, "image_format": image_format,
                        "supersample": supersample},
            timings_s={"extract": time.perf_counter() - t0},
        )
    return Path(out)


def _check_panorama_arguments(paths: list[Path], at, placements, pitch_deg: float, capture_heading_deg: float) -> None:
    """Refuse argument combinations and values that cannot work, before any file is read."""
    if not paths:
        raise ParameterError("paths", "no panoramas given")
    if at is not None and placements is not None:
        raise ParameterError("placements", "give either `at` or `placements`, not both")
    if at is not None and len(paths) > 1:
        raise ParameterError("placements", f"`at` places one panorama, but {len(paths)} were given: "
                                           "give `placements` instead")
    check_position_m(at)
    if not -90.0 <= pitch_deg <= 90.0:  # also refuses NaN
        raise ParameterError("pitch_deg", f"pitch_deg must be in [-90, 90] degrees (90 looks straight down), "
                                          f"got {pitch_deg:g}")
    if not np.isfinite(capture_heading_deg):
        raise ParameterError("capture_heading_deg", f"capture_heading_deg must be finite, got {capture_heading_deg:g}")
    check_unique_stems(paths, "panoramas")


def _plan_panoramas(paths: list[Path], at, placements, capture_heading_deg: float) -> list[dict]:
    """Every panorama checked before anything is written (cheap compared with cutting): present, placed, 2:1."""
    table = read_placements(placements) if placements is not None else None
    jobs = []
    for p in paths:
        if not p.is_file():
            raise InputError(f"panorama not found: {p}")
        size = panorama_size(p)
        if size is None:  # no header famcli or Pillow can read: decode it now rather than fail half-way
            size = read_panorama(p, check_ratio=False).shape[1::-1]
        _check_ratio(p, *size)
        row = lookup_placement(table, p, placements) if table is not None else {}
        cap = row.get("heading_deg", float("nan"))  # NaN: the placements file gives none for this panorama
        jobs.append({
            "path": p,
            "place": row.get("place") or p.stem,
            "x": at[0] if at is not None else row.get("x", float("nan")),
            "y": at[1] if at is not None else row.get("y", float("nan")),
            "z": row.get("z", float("nan")),
            # Wrapped first (exactly, by fmod), so that a huge heading keeps the views' own headings.
            "capture_heading_deg": float(wrap_deg(cap if np.isfinite(cap) else capture_heading_deg)),
        })
    return jobs
