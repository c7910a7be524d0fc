"""A folder of images → dataset, in natural sort order, with optional poses.

Images (``.png``, ``.jpg``, ``.jpeg``, ``.bmp``, ``.tif``, ``.tiff``, any case)
directly inside the folder are taken in natural order (``img2`` before
``img10``), decoded (so a corrupt file is reported by name) and written as the
dataset's frames. A symbolic link that leads out of the folder is refused unless
``follow_symlinks`` is given; a dangling or looping link, or an image name that is
not a regular file (a FIFO), is left out with a warning naming it. A poses CSV is joined by file name: its ``file`` column names
an image in the folder, any frame column (``t``, ``x``, ``y``, ``z``,
``heading_deg``, ``pitch_deg``, ``roll_deg``, ``place``, ``sequence``,
``index``) fills that column, and any other column is kept as an extra column.
"""

from __future__ import annotations

import csv
import os
import re
import stat
import time
from pathlib import Path

import cv2

from famcli.camera import size_keeping_aspect, warn_aspect_change
from famcli.sources import warn_unknown_columns, csv_header, csv_number, csv_rows, open_text_csv
from famcli.infra.atomic import check_output
from famcli.dataset import FRAME_COLUMNS, MAX_INDEX, NUMERIC_COLUMNS, DatasetWriter
from famcli.imagefile import read_image
from famcli.infra.paths import link_problem, resolve_inside
from famcli.infra.limits import MAX_FRAME_PIXELS, check_frame_size
from famcli.infra.errors import InputError
from famcli.infra.progress import progress, warn
from famcli.infra.provenance import sha256_file, write_run_json

__all__ = ["IMAGE_SUFFIXES", "natural_key", "list_images", "read_poses", "extract_images"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
_DIGITS = re.compile(r"(\d+)")


def natural_key(name: str) -> tuple:
    """Sort key that orders digit runs by value: ``img2`` < ``img10`` (case-insensitive)."""
    parts = _DIGITS.split(name.lower())
    # Alternate (text, number) pairs; the raw name breaks ties (img01 vs img1) deterministically.
    return tuple((0, int(p)) if p.isdigit() else (1, p) for p in parts if p != "") + (name,)


def list_images(directory: os.PathLike | str) -> list[Path]:
    """Image files directly in ``directory``, in natural order.

    Raises :class:`InputError` when the folder is missing or holds no image.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise InputError(f"image folder not found: {directory}")
    files = []
    for p in directory.iterdir():
        if p.suffix.lower() not in IMAGE_SUFFIXES:
            continue
        problem = link_problem(p)
        if problem:  # said, not skipped silently: the user may expect that image in the dataset
            warn(f"{p} is {problem}: left out")
            continue
        try:
            mode = p.stat().st_mode
        except OSError:
            continue
        if stat.S_ISREG(mode):
            files.append(p)
        elif not stat.S_ISDIR(mode):
            warn(f"{p} is not a regular file (a FIFO, socket or device): left out")
    if not files:
        raise InputError(f"no images ({', '.join(s[1:] for s in IMAGE_SUFFIXES)}) in {directory}")
    return sorted(files, key=lambda p: natural_key(p.name))


def read_poses(path: os.PathLike | str) -> dict[str, dict]:
    """Read a poses CSV keyed by its ``file`` column (file names, as in the folder).

    Numeric frame columns are parsed as floats (empty → NaN), ``index`` as an
    integer; other columns are kept as text.

    Raises
    ------
    InputError
        Missing file or ``file`` column, a value that is not a number (naming
        row and column), a file named twice.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"poses file not found: {path}")
    with open_text_csv(path) as fh:
        reader = csv.DictReader(fh)
        header = csv_header(reader, path)
        if "file" not in header:
            raise InputError(f"{path}: needs a column 'file' naming the images (has {', '.join(header) or 'no header'})")
        warn_unknown_columns(path, header, FRAME_COLUMNS, effect="kept as text columns, not read as a pose")
        out: dict[str, dict] = {}
        for row_no, row in csv_rows(reader, path):
            name = Path((row.get("file") or "").strip()).name
            if not name:
                raise InputError(f"{path}: row {row_no}, column 'file': empty")
            if name in out:
                raise InputError(f"{path}: row {row_no}: {name!r} appears twice")
            fields: dict = {}
            for col in header:
                if col == "file" or col == "":
                    continue
                text = (row.get(col) or "").strip()
                if col in NUMERIC_COLUMNS:
                    fields[col] = csv_number(text, f"{path}: row {row_no}, column '{col}'")
                elif col == "index":
                    if text:
                        try:
                            fields[col] = int(text)
                        except ValueError:
                            raise InputError(f"{path}: row {row_no}, column 'index': {text!r} is not a whole number") from None
                        if not 0 <= fields[col] <= MAX_INDEX:
                            raise InputError(f"{path}: row {row_no}, column 'index': {text!r} is not a frame number "
                                             f"(0 to {MAX_INDEX})")
                else:
                    fields[col] = text
            out[name] = fields
    return out


def extract_images(
    directory: os.PathLike | str,
    out: os.PathLike | str,
    poses: os.PathLike | str | None = None,
    size: tuple[int, int] | None = None,
    gray: bool = False,
    image_format: str = "png",
    overwrite: bool = False,
    name: str | None = None,
    max_pixels: int = MAX_FRAME_PIXELS,
    follow_symlinks: bool = False,
) -> Path:
    """Write the images of a folder as a dataset (sequence = the folder's name).

    Parameters
    ----------
    directory : folder of images (see :func:`list_images`).
    out : dataset folder to write (atomically).
    poses : optional CSV joined by file name (see :func:`read_poses`). Every
        file it names must be in the folder; images it does not name get empty
        poses (a warning says how many).
    size : (width, height) to resize to with ``cv2.INTER_AREA``.
    gray : write greyscale frames.
    image_format : ``png`` or ``jpg``.
    max_pixels : cap on a frame's pixels (:mod:`famcli.infra.limits`), for ``size``
        and for every image read (from its header, before it is decoded).
    follow_symlinks : read images that are symbolic links to files outside
        ``directory`` (a folder of links into a larger collection); recorded in run.json.

    Without ``follow_symlinks`` every image must lie inside ``directory`` after symlinks.

    Returns
    -------
    Path of the dataset.
    """
    directory = Path(directory)
    check_output(out, overwrite, inputs=[directory, poses])
    if size is not None and size[1] is not None:
        check_frame_size(size[0], size[1], max_pixels)
    files = list_images(directory)
    for path in files:
        resolve_inside(directory, path.name, follow_symlinks=follow_symlinks)  # a symlink out is refused unless followed
    table = read_poses(poses) if poses is not None else {}
    names = {p.name for p in files}
    unknown = [n for n in table if n not in names]
    if unknown:
        raise InputError(
            f"{poses} names {len(unknown)} file{'s' if len(unknown) > 1 else ''} not in {directory}: "
            f"{', '.join(unknown[:5])}{', …' if len(unknown) > 5 else ''}"
        )
    missing = [n for n in names if n not in table] if poses is not None else []
    if missing:
        warn(f"{len(missing)} of {len(files)} images have no row in {poses}; their poses are left empty")
    sequence = directory.resolve().name
    t0 = time.perf_counter()
    with DatasetWriter(out, name=name, overwrite=overwrite, image_format=image_format, source=str(directory),
                       description=f"images from the folder {directory.name}") as w:
        shapes: set[tuple[int, int]] = set()
        for k, path in enumerate(progress(files, desc="images", unit="image")):
            img = read_image(path, gray=gray, max_pixels=max_pixels)  # the header's size is checked before decoding
            target = None if size is None else size_keeping_aspect(size, (img.shape[1], img.shape[0]))
            if target is not None and (img.shape[1], img.shape[0]) != target:
                warn_aspect_change((img.shape[1], img.shape[0]), target, str(directory))
                check_frame_size(target[0], target[1], max_pixels)
                img = cv2.resize(img, target, interpolation=cv2.INTER_AREA)
            fields = {"sequence": sequence, "index": k}
            fields.update(table.get(path.name, {}))
            w.add(img, stem=path.stem, columns=fields)  # a mapping: a column may be named stem, image, self …
            shapes.add(img.shape[:2])
        if len(shapes) > 1:
            warn(f"the images in {directory} differ in size ({len(shapes)} sizes); "
                 "give --size WxH for a dataset with one camera")
        write_run_json(
            w.tmp,
            inputs={"images": str(directory), **({"poses": {"path": str(poses), "sha256": sha256_file(poses)}} if poses else {})},
            parameters={"size": list(size) if size else None, "gray": gray, "image_format": image_format,
                        "max_pixels": max_pixels, "follow_symlinks": follow_symlinks},
            timings_s={"extract": time.perf_counter() - t0},
        )
    return Path(out)
