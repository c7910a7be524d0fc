"""Image files: read as RGB ``uint8`` (sized from the header first), written by suffix.

OpenCV's BGR order never leaves this module (and ``sources/``). Before an image is decoded its width
and height are read from the header (a PNG's IHDR; other formats through Pillow's lazy open) and
checked against the pixel cap and the free memory (:mod:`famcli.infra.limits`): a PNG of a few hundred
kB can declare 30000x30000 pixels. An empty file, a FIFO, a broken link or running out of memory is
an :class:`~famcli.infra.errors.InputError` naming the file, never an internal error.
"""

from __future__ import annotations

import errno
import io
import os
import stat
import struct
import warnings
from pathlib import Path

import cv2
import numpy as np

from famcli.infra.errors import InputError, ParameterError
from famcli.infra.limits import MAX_FRAME_PIXELS, check_frame_size, check_memory
from famcli.infra.paths import file_kind, link_problem, resolve_inside

__all__ = ["image_header_size", "read_image", "write_image", "resolve_image_file"]


def image_header_size(source: os.PathLike | str | bytes | memoryview | np.ndarray) -> tuple[int, int] | None:
    """(width, height) of an image from its header alone (Pillow's lazy open), never decoding it.

    ``source`` is a file or the file's bytes. None when Pillow cannot tell (a format it does not
    know, a damaged header: decoding will say). Raises :class:`ParameterError` (``max_pixels``) via
    :func:`_check_header` callers for a header of more pixels than Pillow's own bomb limit
    (``PIL.Image.MAX_IMAGE_PIXELS`` × 2, 178,956,970 by default), whose exact size Pillow does not give.
    """
    from PIL import Image

    if isinstance(source, np.ndarray):
        source = memoryview(source)
    if isinstance(source, (bytes, memoryview)) and bytes(source[:8]) == _PNG_SIGNATURE and bytes(source[12:16]) == b"IHDR":
        # famcli's own frames are PNGs, read by the thousand: their IHDR (always the first chunk, width and
        # height big-endian) costs a microsecond, Pillow's open fifty; Pillow reads every other format
        width, height = struct.unpack(">II", bytes(source[16:24]))
        return int(width), int(height)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)  # famcli's own cap applies below
            with Image.open(io.BytesIO(source) if isinstance(source, (bytes, memoryview)) else source) as im:
                return int(im.size[0]), int(im.size[1])
    except Image.DecompressionBombError:
        raise _HugeHeader(2 * (Image.MAX_IMAGE_PIXELS or 0)) from None
    except Exception:  # not a format Pillow reads, or a damaged header: OpenCV's decode decides
        return None


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


class _HugeHeader(Exception):
    def __init__(self, pixels: int):
        super().__init__(pixels)
        self.pixels = pixels


#: Below this many bytes decoded, a frame is not checked against the free memory (reading
#: /proc/meminfo for every small frame would cost more than decoding it).
_MEMORY_CHECK_BYTES = 64 << 20


def _check_header(path: Path, data: np.ndarray, channels: int, max_pixels: int) -> tuple[int, int] | None:
    """Refuse an image whose header asks for more pixels than ``max_pixels`` or more memory than is free.

    A PNG of a few hundred kB can declare 30000x30000 pixels (2.7 GB decoded): the size is read
    from the header in ``data`` (the file's bytes), before OpenCV allocates anything.
    """
    try:
        size = image_header_size(data)
    except _HugeHeader as exc:
        if exc.pixels and max_pixels < exc.pixels:
            raise ParameterError("max_pixels", f"{path}: its header declares more than {exc.pixels:,} pixels, above "
                                               f"the limit of {max_pixels:,} pixels (max_pixels): not a frame famcli "
                                               "decodes (a damaged or hostile file?)") from None
        return None
    if size is None:
        return None
    try:
        check_frame_size(size[0], size[1], max_pixels, param="max_pixels")
        needed = 2.0 * channels * size[0] * size[1]  # decoded (BGR) and converted (RGB): two copies at once
        if needed > _MEMORY_CHECK_BYTES:
            check_memory(needed, f"decoding the image ({size[0]}x{size[1]} pixels)", param="max_pixels")
    except ParameterError as exc:
        raise ParameterError(exc.param, f"{path}: {exc}") from None
    return size


def _out_of_memory(exc: BaseException) -> bool:
    return isinstance(exc, MemoryError) or (isinstance(exc, cv2.error) and getattr(exc, "code", None) == cv2.Error.StsNoMem)


def read_image(path: os.PathLike | str, gray: bool = False, max_pixels: int = MAX_FRAME_PIXELS) -> np.ndarray:
    """Read an image file as RGB uint8 (h, w, 3), or greyscale (h, w) with ``gray``.

    The header's size is checked against ``max_pixels`` (:mod:`famcli.infra.limits`) and the free
    memory before the image is decoded.

    Raises :class:`InputError` naming the file when it is missing, empty, not a regular file, too
    large or cannot be decoded (:class:`ParameterError` for ``max_pixels`` when it is too large).
    """
    path = Path(path)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        problem = link_problem(path)
        raise InputError(f"image not found: {path}{f' ({problem})' if problem else ''}") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError(f"image {path} is a symbolic link that loops") from None
        raise
    if not stat.S_ISREG(info.st_mode):
        raise InputError(f"image {path} is not a regular file ({file_kind(info.st_mode)})")
    if info.st_size == 0:
        raise InputError(f"image {path} is empty (0 bytes)")
    data = np.fromfile(path, dtype=np.uint8)
    size = _check_header(path, data, 1 if gray else 3, max_pixels)
    try:
        img = cv2.imdecode(data, cv2.IMREAD_GRAYSCALE if gray else cv2.IMREAD_COLOR)
        if img is not None and not gray:
            img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    except (cv2.error, MemoryError) as exc:
        if not _out_of_memory(exc):
            raise InputError(f"cannot decode image {path}") from None
        shown = f" ({size[0]}x{size[1]} pixels)" if size else ""
        raise InputError(f"not enough memory to decode image {path}{shown}: free memory or raise the process's "
                         "memory limit (ulimit -v)") from None
    if img is None:
        raise InputError(f"cannot decode image {path}")
    return img


def write_image(path: os.PathLike | str, image: np.ndarray, jpeg_quality: int = 95) -> None:
    """Write an RGB or greyscale uint8 image; the format follows the suffix (.png, .jpg)."""
    path = Path(path)
    img = np.asarray(image)
    if img.dtype != np.uint8:
        raise ParameterError("image", f"image must be uint8 to be written, got {img.dtype}")
    if img.ndim not in (2, 3) or img.size == 0 or (img.ndim == 3 and img.shape[2] not in (3, 4)):
        raise ParameterError("image", f"image must be (h, w) or (h, w, 3) with pixels, got "
                                      f"{'x'.join(str(v) for v in img.shape)} for {path.name}")
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    suffix = path.suffix.lower()
    params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)] if suffix in (".jpg", ".jpeg") else []
    ok, buf = cv2.imencode(suffix, img, params)
    if not ok:
        raise InputError(f"cannot encode image as {suffix}: {path}")
    with open(path, "wb") as fh:  # not ndarray.tofile: a short write there is an OSError without errno
        fh.write(buf.tobytes())


def resolve_image_file(root: os.PathLike | str, rel: str, follow_symlinks: bool = False,
                       max_pixels: int = MAX_FRAME_PIXELS) -> Path:
    """:func:`resolve_inside`, and the file must exist and decode as an image (InputError naming it)."""
    real = resolve_inside(root, rel, follow_symlinks=follow_symlinks)
    if not real.is_file():
        raise InputError(f"image not found: {Path(root) / rel}")
    if real.stat().st_size == 0:
        raise InputError(f"image {Path(root) / rel} is empty (0 bytes)")
    data = np.fromfile(real, dtype=np.uint8)
    _check_header(real, data, 4, max_pixels)
    try:
        ok = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) is not None
    except (cv2.error, MemoryError) as exc:
        if _out_of_memory(exc):
            raise InputError(f"not enough memory to decode image {Path(root) / rel}: free memory or raise the "
                             "process's memory limit (ulimit -v)") from None
        ok = False
    if not ok:
        raise InputError(f"cannot decode image {Path(root) / rel}")
    return real
