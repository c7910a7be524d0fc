"""The famcli dataset format (docs/architecture.md §3): read, validate, write atomically, merge.

A dataset is a folder::

    arena/
      dataset.yaml   name, description, source, licence, created, camera, conventions
      frames.csv     one row per frame (columns: FRAME_COLUMNS + any extras, kept)
      frames/        the images (PNG by default), paths relative to the folder

Images in the library are RGB ``uint8`` arrays of shape (h, w, 3), or (h, w)
for greyscale, read and written by :mod:`famcli.imagefile` (OpenCV's BGR order
never leaves it and ``sources/``). Every file of a dataset is read after its
symbolic links are resolved, and only inside the folder (:mod:`famcli.infra.paths`).
"""

from __future__ import annotations

import csv
import datetime as _dt
import math
import os
import stat
import warnings
import shutil
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Iterator, Mapping, Sequence

import numpy as np
import yaml

import famcli
from famcli.angles import wrap_deg
from famcli.infra.atomic import atomic_dir, check_output
from famcli.camera import Camera
from famcli.imagefile import image_header_size, read_image, resolve_image_file, write_image
from famcli.infra.errors import DatasetError, InputError, ParameterError
from famcli.infra.limits import MAX_COORDINATE_M, MAX_FRAME_PIXELS, check_frame_size
from famcli.infra.paths import (RealPaths, check_readable, file_kind, is_inside_as_written, is_under, link_problem,
                                resolve_inside)
from famcli.infra.provenance import command_line, jsonable

if TYPE_CHECKING:  # pandas is imported where a table is read: writing a dataset (every extraction) needs none
    import pandas as pd

__all__ = ["FRAME_COLUMNS", "MAX_INDEX", "NUMERIC_COLUMNS", "CONVENTIONS", "Dataset", "DatasetWriter", "frame_counts",
           "read_image", "image_header_size", "write_image", "merge_datasets", "resolve_inside", "resolve_image_file",
           "link_problem"]

FRAME_COLUMNS: tuple[str, ...] = (
    "file", "sequence", "index", "t", "x", "y", "z", "heading_deg", "pitch_deg", "roll_deg", "place",
)
NUMERIC_COLUMNS: tuple[str, ...] = ("t", "x", "y", "z", "heading_deg", "pitch_deg", "roll_deg")
#: Positions, metres: at most MAX_COORDINATE_M from the origin (famcli/infra/limits.py says why).
COORDINATE_COLUMNS: tuple[str, ...] = ("x", "y", "z")
STRING_COLUMNS: tuple[str, ...] = ("file", "sequence", "place")
CONVENTIONS = {
    "frame": "REP-103: x forward/east, y left/north, z up, metres",
    "heading": "yaw counter-clockwise from +x, degrees, wrapped to [0, 360)",
    "t": "seconds from the start of the sequence",
    "images": "RGB (or greyscale), 8 bit",
}


def _dataset_file(root: Path, name: str) -> None:
    """dataset.yaml or frames.csv of ``root``: a regular file inside the folder after symlinks (DatasetError)."""
    path = root / name
    if not os.path.lexists(path):
        raise DatasetError(f"{root} is not a famcli dataset: {name} is missing")
    problem = link_problem(path)
    if problem:
        raise DatasetError(f"{path} is {problem}")
    real = os.path.realpath(path)
    if not is_under(real, os.path.realpath(root)):
        raise DatasetError(f"{path} is a symbolic link to {real}, outside the folder: refusing to read it")
    mode = os.stat(real).st_mode
    if not stat.S_ISREG(mode):
        raise DatasetError(f"{path} is not a regular file ({file_kind(mode)}): refusing to read it")


#: Largest frame ``index`` accepted (2**53 − 1: every index up to it is exact as a float too).
MAX_INDEX = 2**53 - 1


def _checked_header(csv_path: Path, parsed: list[str]) -> list[str]:
    """frames.csv's column names as written (stripped); a name given twice is an error.

    pandas renames a repeated column (``x``, ``x.1``) silently, so the header
    line is read again here.
    """
    with open(csv_path, encoding="utf-8-sig", newline="") as fh:
        names = [n.strip() for n in next(csv.reader(fh), [])]
    if len(names) != len(parsed):
        return [str(n).strip() for n in parsed]
    seen: set[str] = set()
    for k, n in enumerate(names, start=1):
        if n in seen:
            raise DatasetError(f"{csv_path}: header column {k}: {n!r} is named twice")
        seen.add(n)
    return names


def _validated_camera(cam: Any, yaml_path: Path, max_pixels: int = MAX_FRAME_PIXELS) -> dict | None:
    """dataset.yaml's ``camera`` checked once on read: whole positive width and height of at most ``max_pixels``
    pixels (a header is never trusted: no frame famcli reads is larger), hfov in (0, 180) or unknown.

    Returns the mapping with ``width``/``height`` as int and ``hfov_deg`` as
    float or None (other keys kept), or None when the dataset records no camera.
    """
    if cam is None or cam == {}:
        return None
    if not isinstance(cam, dict):
        raise DatasetError(f"{yaml_path}: camera must be a mapping with width, height and hfov_deg")
    out = dict(cam)
    for key in ("width", "height"):
        v = cam.get(key)
        if v is None or v == "":
            raise DatasetError(f"{yaml_path}: camera.{key} is missing (a whole number of pixels)")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v != int(v) or v < 1:
            raise DatasetError(f"{yaml_path}: camera.{key} must be a whole number of pixels of at least 1, "
                               f"got {_show(v)}")
        out[key] = int(v)
    try:
        check_frame_size(out["width"], out["height"], max_pixels)
    except ParameterError:
        w, h = out["width"], out["height"]
        raise DatasetError(f"{yaml_path}: camera.width x camera.height is {w}x{h} ({w * h:,} pixels), above the limit "
                           f"of {max_pixels:,} pixels a frame may have: the header is damaged") from None
    hfov = cam.get("hfov_deg")
    if hfov is None or hfov == "":
        out["hfov_deg"] = None
    elif isinstance(hfov, bool) or not isinstance(hfov, (int, float)) or not 0 < hfov < 180:
        raise DatasetError(f"{yaml_path}: camera.hfov_deg must be a number of degrees in (0, 180) or empty "
                           f"(unknown), got {_show(hfov)}")
    else:
        out["hfov_deg"] = float(hfov)
    return out


def _cell_problem(text: str) -> str:
    """Why a numeric cell of frames.csv is refused, quoting it as written: not a number, not a finite one, or a
    coordinate beyond :data:`~famcli.infra.limits.MAX_COORDINATE_M`."""
    import pandas as pd

    value = float(pd.to_numeric(pd.Series([text]), errors="coerce").iloc[0])  # as the column was parsed
    if math.isnan(value) and text.strip().lstrip("+-").lower() != "nan":
        return f"{text!r} is not a number (leave the cell empty when it is unknown)"
    if not math.isfinite(value):
        return f"{text!r} is not a finite number (leave the cell empty when it is unknown)"
    return f"{text!r} is beyond ±{MAX_COORDINATE_M:,.0f} m: {_COORDINATE_WHY}"


#: Why a coordinate beyond MAX_COORDINATE_M is refused, and what to do (the reader's and the writer's message).
_COORDINATE_WHY = ("no place on Earth is that far from any origin (UTM and Earth-centred coordinates stay within "
                   "10,000 km): the pose is damaged; positions are in metres")


def _show(v: Any) -> str:
    """A value from a user's file, for a message: numbers as numbers (never ``np.float64(…)``), text quoted."""
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v)).lower()
    if isinstance(v, (int, float, np.integer, np.floating)):
        return f"{float(v):g}" if isinstance(v, (float, np.floating)) else str(int(v))
    return repr(v) if isinstance(v, str) else type(v).__name__


class Dataset:
    """A dataset folder: its metadata (``meta``) and its frame table (``frames``, a DataFrame).

    Use :meth:`read` to open one. String columns hold ``""`` where empty;
    numeric columns hold NaN where empty.
    """

    def __init__(self, root: os.PathLike | str, meta: dict, frames: pd.DataFrame):
        self.root = Path(root)
        self.meta = meta
        self.frames = frames

    # -- reading -----------------------------------------------------------------
    @classmethod
    def read(cls, path: os.PathLike | str, check_images: bool = True,
             max_pixels: int = MAX_FRAME_PIXELS) -> "Dataset":
        """Open and validate a dataset folder.

        Raises :class:`DatasetError` naming the file, row (1-based data rows, as a
        spreadsheet shows them after the header) and column of the first problem.
        ``max_pixels`` caps the camera's width × height in dataset.yaml (the frames'
        own cap when they are read): an extraction given a larger cap reads back what it wrote.
        """
        root = Path(path)
        if not root.is_dir():
            raise DatasetError(f"dataset not found: {root} is not a folder")
        check_readable(root)  # else a folder without r or x looks empty: "dataset.yaml is missing"
        yaml_path, csv_path = root / "dataset.yaml", root / "frames.csv"
        # Both are checked to lie inside the folder after symlinks and to be regular files (a FIFO would hang),
        # then read under the names the user gave (for messages).
        _dataset_file(root, "dataset.yaml")
        _dataset_file(root, "frames.csv")
        try:
            meta = yaml.safe_load(yaml_path.read_text(encoding="utf-8")) or {}
        except UnicodeDecodeError:
            raise DatasetError(f"{yaml_path}: not a UTF-8 text file") from None
        except yaml.YAMLError as exc:
            raise DatasetError(f"{yaml_path}: not valid YAML ({str(exc).splitlines()[0]})") from None
        if not isinstance(meta, dict):
            raise DatasetError(f"{yaml_path}: expected a mapping at the top level")
        meta["camera"] = _validated_camera(meta.get("camera"), yaml_path, max_pixels)
        import pandas as pd

        try:
            # index_col=False: a row with more fields than the header is an error, not a silent shift.
            with warnings.catch_warnings():
                warnings.simplefilter("error", pd.errors.ParserWarning)
                frames = pd.read_csv(csv_path, dtype=str, keep_default_na=False, index_col=False, encoding="utf-8-sig")
        except pd.errors.ParserWarning:
            raise DatasetError(f"{csv_path}: some rows have more fields than the header names") from None
        except pd.errors.EmptyDataError:
            raise DatasetError(f"{csv_path}: empty file (needs a header with {', '.join(FRAME_COLUMNS)})") from None
        except (pd.errors.ParserError, UnicodeDecodeError, ValueError) as exc:
            raise DatasetError(f"{csv_path}: cannot parse CSV ({str(exc).splitlines()[0]})") from None
        frames.columns = _checked_header(csv_path, list(frames.columns))
        frames = cls._validate_table(root, frames, check_images=check_images)
        from famcli.infra.progress import debug

        debug(f"read dataset {root}: {len(frames)} frames")
        return cls(root, meta, frames)

    @staticmethod
    def _validate_table(root: Path, frames: pd.DataFrame, check_images: bool) -> pd.DataFrame:
        import pandas as pd

        csv_name = root / "frames.csv"
        missing = [c for c in FRAME_COLUMNS if c not in frames.columns]
        if missing:
            raise DatasetError(
                f"{csv_name}: missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
                f"(needs {', '.join(FRAME_COLUMNS)})"
            )
        for col in NUMERIC_COLUMNS:
            values = frames[col].str.strip()
            numeric = pd.to_numeric(values.where(values != "", None), errors="coerce").astype(float)
            # nan, inf and 1e999 parse as numbers but are no position, time or angle: empty means unknown.
            bad = ~np.isfinite(numeric.to_numpy()) & (values != "").to_numpy()
            if col in COORDINATE_COLUMNS:
                with np.errstate(invalid="ignore"):
                    bad |= np.abs(numeric.to_numpy()) > MAX_COORDINATE_M
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise DatasetError(f"{csv_name}: row {i + 1}, column '{col}': {_cell_problem(values.iloc[i])}")
            frames[col] = numeric
        idx = frames["index"].str.strip()
        idx_num = pd.to_numeric(idx.where(idx != "", None), errors="coerce").astype(float).to_numpy()
        given = (idx != "").to_numpy()
        with np.errstate(invalid="ignore"):
            bad = given & ~(np.isfinite(idx_num) & (idx_num == np.round(idx_num)) & (idx_num >= 0) & (idx_num <= MAX_INDEX))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise DatasetError(f"{csv_name}: row {i + 1}, column 'index': {idx.iloc[i]!r} is not a frame number "
                               f"(a whole number from 0 to {MAX_INDEX})")
        frames["index"] = np.where(given, np.nan_to_num(idx_num, nan=-1.0), -1.0).astype(np.int64)
        files = frames["file"].to_numpy()
        resolver = RealPaths(root)
        reals = []
        for i, rel in enumerate(files):
            if not rel:
                raise DatasetError(f"{csv_name}: row {i + 1}, column 'file': empty")
            if not is_inside_as_written(root, rel):
                raise DatasetError(f"{csv_name}: row {i + 1}, column 'file': {rel!r} points outside the dataset folder")
            real = resolver.real(rel)
            if not is_under(real, resolver.root_real):  # a frame, or frames/ itself, linked out of the folder
                raise DatasetError(f"{csv_name}: row {i + 1}, column 'file': {rel!r} resolves to {real}, outside the "
                                   "folder (through a symbolic link): refusing to read it")
            reals.append(real)
        # frames/a.png and frames/./a.png name one image: compare normalised paths.
        dup = pd.Series([os.path.normpath(rel) for rel in files]).duplicated()
        if dup.any():
            i = int(np.flatnonzero(dup.to_numpy())[0])
            raise DatasetError(f"{csv_name}: row {i + 1}, column 'file': {files[i]!r} is listed twice")
        if check_images:
            missing = [i for i, real in enumerate(reals) if not os.path.isfile(real)]
            if missing:
                i = missing[0]
                problem = link_problem(root / files[i])
                if problem:
                    raise DatasetError(f"{csv_name}: row {i + 1}, column 'file': image {files[i]!r} is {problem}")
                if os.path.exists(reals[i]):
                    raise DatasetError(f"{csv_name}: row {i + 1}, column 'file': image {files[i]!r} is not a regular "
                                       f"file ({file_kind(os.stat(reals[i]).st_mode)})")
                more = f" ({len(missing) - 1} more of the {len(files)} frames are missing too)" if len(missing) > 1 else ""
                raise DatasetError(f"{csv_name}: row {i + 1}, column 'file': image {files[i]!r} does not exist{more}")
        finite = frames["heading_deg"].notna()
        frames.loc[finite, "heading_deg"] = wrap_deg(frames.loc[finite, "heading_deg"].to_numpy())
        return frames.reset_index(drop=True)

    # -- access ------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.frames)

    def __repr__(self) -> str:
        return f"Dataset({str(self.root)!r}, {len(self)} frames)"

    @property
    def name(self) -> str:
        return str(self.meta.get("name") or self.root.name)

    @property
    def camera(self) -> Camera | None:
        """The camera recorded in dataset.yaml, if any."""
        cam = _validated_camera(self.meta.get("camera"), self.root / "dataset.yaml")
        if cam is None:
            return None
        return Camera(cam["width"], cam["height"], cam["hfov_deg"] or 90.0)

    def image_path(self, i: int) -> Path:
        """Frame ``i``'s file as the dataset names it (root / file); :meth:`read_image` reads it after symlinks."""
        return self.root / self.frames["file"].iat[i]

    def frame_file(self, i: int) -> str:
        """Frame ``i``'s real path (after symlinks), refused (DatasetError) when it leads out of the folder."""
        frames = self.frames
        rel = frames.iat[i, frames.columns.get_loc("file")]
        resolver = self.__dict__.get("_resolver")
        if resolver is None or resolver.root != self.root:  # folders' real paths looked up once, not per frame
            resolver = self._resolver = RealPaths(self.root)
        real = resolver.real(rel)
        if not is_inside_as_written(self.root, rel) or not is_under(real, resolver.root_real):
            raise DatasetError(f"{self.root}: frame {rel!r} resolves to {real}, outside the folder: refusing to read it")
        return real

    def read_image(self, i: int, gray: bool = False) -> np.ndarray:
        """Frame ``i`` (positional) as RGB uint8, or greyscale with ``gray``.

        The file is resolved again as it is read: a link that leads out of the dataset folder
        (made since :meth:`read`, or in a Dataset built by hand) is refused (DatasetError).
        """
        real = self.frame_file(i)
        try:
            return read_image(real, gray=gray)
        except InputError as exc:
            # name the frame as the dataset lists it, not its real path
            exc.args = (str(exc).replace(real, str(self.image_path(i))),)
            raise

    def iter_images(
        self, indices: Sequence[int] | None = None, chunk_size: int = 256, gray: bool = False
    ) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Yield ``(positions, images)`` chunks so large datasets never sit in memory at once.

        ``images`` is an array (n, h, w[, 3]) when the chunk's frames share one size.
        """
        positions = np.arange(len(self)) if indices is None else np.asarray(indices, dtype=np.int64)
        for start in range(0, len(positions), chunk_size):
            pos = positions[start : start + chunk_size]
            imgs = [self.read_image(int(i), gray=gray) for i in pos]
            shapes = {im.shape for im in imgs}
            if len(shapes) > 1:
                listed = ", ".join(f"{s[1]}x{s[0]}{'' if len(s) > 2 else ' grey'}" for s in sorted(shapes)[:3])
                raise DatasetError(f"{self.root}: frames differ in size ({listed} pixels); resize them to one size "
                                   "when extracting")
            yield pos, np.stack(imgs) if imgs else np.empty((0,))

    def places(self) -> list[str]:
        """Place names in order of first appearance (empty names left out)."""
        p = self.frames["place"]
        return list(dict.fromkeys(p[p != ""]))

    def sequences(self) -> list[str]:
        s = self.frames["sequence"]
        return list(dict.fromkeys(s[s != ""]))

    def select(self, mask: np.ndarray | pd.Series) -> np.ndarray:
        """Positions of frames where ``mask`` holds."""
        return np.flatnonzero(np.asarray(mask, dtype=bool))

    def subset(self, positions: Sequence[int]) -> "Dataset":
        """The frames at ``positions`` (in that order) as a dataset of the same folder and metadata."""
        return Dataset(self.root, self.meta, self.frames.iloc[np.asarray(positions, dtype=np.int64)].reset_index(drop=True))

    def summary(self) -> dict:
        """Counts, places, sequences, heading coverage per place and pose ranges (``datasets info``)."""
        f = self.frames
        out: dict[str, Any] = {
            "name": self.name,
            "path": str(self.root),
            "frames": int(len(f)),
            "sequences": {s: int((f["sequence"] == s).sum()) for s in self.sequences()},
            "camera": self.meta.get("camera"),
        }
        places = {}
        for p in self.places():
            sel = f[f["place"] == p]
            hd = np.sort(sel["heading_deg"].dropna().to_numpy())
            gap = float(np.max(np.diff(np.concatenate([hd, hd[:1] + 360.0])))) if len(hd) > 1 else 360.0
            places[p] = {
                "frames": int(len(sel)),
                "x": _nan_to_none(sel["x"].mean()),
                "y": _nan_to_none(sel["y"].mean()),
                "headings": int(len(hd)),
                "largest_heading_gap_deg": gap if len(hd) else None,
            }
        out["places"] = places
        ranges = {}
        for col in ("t", "x", "y", "z", "heading_deg"):
            v = f[col].dropna()
            if len(v):
                ranges[col] = [float(v.min()), float(v.max())]
        out["ranges"] = ranges
        return out


def _nan_to_none(v: float) -> float | None:
    return None if v is None or not np.isfinite(v) else float(v)


class DatasetWriter:
    """Write a dataset atomically: frames go into a temporary folder beside ``target``.

    Use as a context manager; on success the folder is renamed into place, on any
    error nothing is left behind::

        with DatasetWriter(out, name="arena", source="video.mp4", overwrite=False) as w:
            w.add(image, sequence="turn01", t=0.0, heading_deg=0.0, place="p00")
    """

    def __init__(
        self,
        target: os.PathLike | str,
        name: str | None = None,
        description: str = "",
        source: str | Mapping | list = "",
        licence: str = "",
        camera: Camera | None = None,
        overwrite: bool = False,
        image_format: str = "png",
        jpeg_quality: int = 95,
        extra_meta: Mapping[str, Any] | None = None,
    ):
        self.target = Path(target)
        fmt = image_format.lower().lstrip(".")
        if fmt not in ("png", "jpg", "jpeg"):
            raise InputError(f"unknown image format {image_format!r} (choose png or jpg)")
        self.suffix = ".jpg" if fmt in ("jpg", "jpeg") else ".png"
        self.jpeg_quality = jpeg_quality
        self.meta: dict[str, Any] = {
            "name": name or self.target.name,
            "description": description,
            "source": source,
            "licence": licence,
            "created": {
                "famcli_version": famcli.__version__,
                "command": command_line(),
                "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            },
            "camera": camera.to_dict() if camera else None,
            "conventions": dict(CONVENTIONS),
        }
        if extra_meta:
            self.meta.update(extra_meta)
        self.overwrite = overwrite
        self.rows: list[dict] = []
        self._ctx = None
        self.tmp: Path | None = None
        self._names: set[str] = set()
        self._count_by_sequence: dict[str, int] = {}

    def __enter__(self) -> "DatasetWriter":
        self._ctx = atomic_dir(self.target, overwrite=self.overwrite)
        self.tmp = self._ctx.__enter__()
        (self.tmp / "frames").mkdir()
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        assert self._ctx is not None
        if exc_type is None:
            try:
                if not self.rows:
                    raise InputError("no frames were selected: nothing to write")
                self._finish()
            except BaseException as err:
                self._ctx.__exit__(type(err), err, err.__traceback__)
                raise
            self._ctx.__exit__(None, None, None)
            return False
        self._ctx.__exit__(exc_type, exc, tb)
        return False

    def _unique_name(self, stem: str, suffix: str | None = None) -> str:
        suffix = suffix or self.suffix
        name = f"frames/{stem}{suffix}"
        k = 1
        while name in self._names:
            name = f"frames/{stem}_{k}{suffix}"
            k += 1
        self._names.add(name)
        return name

    def add(self, image: np.ndarray, /, stem: str | None = None, *, columns: Mapping[str, Any] | None = None,
            **fields: Any) -> str:
        """Write one frame and record its row; returns its relative file name.

        ``fields`` are frame columns (``sequence``, ``index``, ``t``, ``x``, …)
        and any extra columns; ``heading_deg`` is wrapped to [0, 360).
        ``columns`` gives more of them as a mapping (after ``fields``), for names
        a user's file chose: ``stem`` or ``columns`` would clash as keywords.
        """
        assert self.tmp is not None, "use DatasetWriter as a context manager"
        if self.meta.get("camera") is None and image is not None:
            self.meta["camera"] = {"width": int(image.shape[1]), "height": int(image.shape[0]), "hfov_deg": None}
        seq = str(fields.get("sequence", "") or "")
        if stem is None:
            stem = f"{_safe(seq) + '_' if seq else ''}{len(self.rows):06d}"
        rel = self._unique_name(_safe(stem))
        write_image(self.tmp / rel, image, self.jpeg_quality)
        self.add_row(rel, columns={**fields, **(columns or {})})
        return rel

    def frame_name(self, stem: str) -> str:
        """Reserve the relative file name (``frames/…``) of a frame that someone else writes, e.g. a worker
        process writing into ``self.tmp``; record it with :meth:`add_row` once it is written."""
        assert self.tmp is not None, "use DatasetWriter as a context manager"
        return self._unique_name(_safe(stem))

    def add_existing(self, src: os.PathLike | str, /, stem: str | None = None, *,
                     columns: Mapping[str, Any] | None = None, **fields: Any) -> str:
        """Copy an already-encoded image file into the dataset unchanged (``columns`` as in :meth:`add`)."""
        assert self.tmp is not None
        src = Path(src)
        rel = self._unique_name(_safe(stem or src.stem), src.suffix.lower())
        shutil.copyfile(src, self.tmp / rel)
        self.add_row(rel, columns={**fields, **(columns or {})})
        return rel

    def add_row(self, rel: str, /, *, columns: Mapping[str, Any] | None = None, **fields: Any) -> None:
        """Record the row of a frame written as ``rel`` (``columns`` as in :meth:`add`)."""
        row = {c: "" for c in FRAME_COLUMNS}
        row["file"] = rel
        given = {**fields, **(columns or {})}
        for key, value in given.items():
            _check_written(key, value, rel, given.get("sequence"))
            if value is None or (isinstance(value, float) and not np.isfinite(value)):
                value = ""
            elif key == "heading_deg" and value != "":
                value = wrap_deg(float(value))
            row[key] = value
        seq = str(row["sequence"])
        if row["index"] == "":
            row["index"] = self._count_by_sequence.get(seq, 0)
        self._count_by_sequence[seq] = self._count_by_sequence.get(seq, 0) + 1
        self.rows.append(row)

    def _finish(self) -> None:
        assert self.tmp is not None
        extras = []
        for r in self.rows:
            for k in r:
                if k not in FRAME_COLUMNS and k not in extras:
                    extras.append(k)
        header = list(FRAME_COLUMNS) + extras
        with open(self.tmp / "frames.csv", "w", encoding="utf-8", newline="") as f:
            out = csv.writer(f, lineterminator="\n")  # the dialect pandas' to_csv writes, which Dataset.read reads
            out.writerow(header)
            for r in self.rows:
                out.writerow([_fmt(r.get(c, "")) if c in NUMERIC_COLUMNS else _text(r.get(c, ""))
                              for c in header])
        (self.tmp / "dataset.yaml").write_text(yaml.safe_dump(jsonable(self.meta), sort_keys=False, allow_unicode=True))


def frame_counts(path: os.PathLike | str) -> tuple[int, int, int]:
    """(frames, sequences, places) of a dataset's frames.csv, read as text: what an extraction reports of what it
    wrote, without pandas (:meth:`Dataset.read` validates; the writer writes nothing that it would refuse)."""
    with open(Path(path) / "frames.csv", encoding="utf-8-sig", newline="") as f:
        rows = list(csv.DictReader(f))
    sequences, places = ({r[column] for r in rows if r[column]} for column in ("sequence", "place"))
    return len(rows), len(sequences), len(places)


def _check_written(key: str, value: Any, rel: str, sequence: Any) -> None:
    """Refuse a value Dataset.read would refuse, rather than write a dataset nothing can open: an infinite number
    (NaN is "unknown", an empty cell), a coordinate beyond MAX_COORDINATE_M."""
    if key not in NUMERIC_COLUMNS or not isinstance(value, (int, float, np.number)) or isinstance(value, bool):
        return
    where = f"frame {Path(rel).name}" + (f" (sequence {sequence})" if sequence else "")
    if math.isinf(value):
        raise DatasetError(f"{where}: {key} = {float(value)} is not a finite number")
    if key in COORDINATE_COLUMNS and abs(value) > MAX_COORDINATE_M:
        raise DatasetError(f"{where}: {key} = {float(value):g} m is beyond ±{MAX_COORDINATE_M:,.0f} m: {_COORDINATE_WHY}")


def _fmt(v: Any) -> str:
    if v == "" or v is None:
        return ""
    f = float(v)
    if not np.isfinite(f):
        return ""
    f = round(f, 9)  # before the integer test: 200.99999999999997 is written 201, as 201.0 would be
    if f == int(f) and abs(f) < 1e15:
        return str(int(f))
    return repr(f)


def _text(v: Any) -> str:
    """A text cell as written: a string as it is, a number as Python prints it (NumPy's as Python's), nothing
    for unknown (None, NaN)."""
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):  # str: the shortest digits that read back (NumPy's repr names its type)
        return str(v) if np.isfinite(v) else ""
    return str(v)


def _safe(stem: str) -> str:
    keep = "".join(c if c.isalnum() or c in "-_.+" else "_" for c in stem)
    return keep.strip("._") or "frame"


def merge_datasets(
    sources: Iterable[os.PathLike | str], target: os.PathLike | str, overwrite: bool = False, name: str | None = None
) -> Path:
    """Merge datasets into one (images copied; sequences prefixed by their dataset's name when they clash)."""
    sources = list(sources)
    check_output(target, overwrite, inputs=sources)
    datasets = [Dataset.read(s) for s in sources]
    if not datasets:
        raise InputError("nothing to merge")
    cameras = {tuple(sorted((d.meta.get("camera") or {}).items())) for d in datasets}
    camera = datasets[0].camera if len(cameras) == 1 else None
    seen: set[str] = set()
    with DatasetWriter(target, name=name, camera=camera, overwrite=overwrite,
                       source=[str(d.root) for d in datasets], description="merged by famcli") as w:
        if len(cameras) == 1:  # keep the camera as recorded (an unknown hfov stays unknown)
            w.meta["camera"] = datasets[0].meta.get("camera")
        for d in datasets:
            clash = bool(seen & set(d.sequences()))
            for i in range(len(d)):
                row = d.frames.iloc[i].to_dict()
                rel = row.pop("file")
                if clash and row.get("sequence"):
                    row["sequence"] = f"{d.name}/{row['sequence']}"
                w.add_existing(resolve_image_file(d.root, rel), stem=f"{_safe(d.name)}_{Path(rel).stem}", columns=row)
            seen |= set(d.sequences())
    return Path(target)
