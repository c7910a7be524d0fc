"""BoB robotics image databases (``database_entries.csv`` + ``database_metadata.yaml`` + images).

The format, as BoB robotics (``navigation/image_database.cc``) writes and reads it:

``database_metadata.yaml``
    An OpenCV FileStorage file: ``%YAML:1.0`` header, ``---``, a top-level
    ``metadata`` map with ``time``, ``type`` (``grid`` or ``route``), ``camera``
    {``name``, ``resolution: [w, h]``, ``isPanoramic``}, ``needsUnwrapping``,
    ``isGreyscale`` and, for grids, ``grid`` {``beginAtMM``, ``separationMM``,
    ``size``}. Databases written by MATLAB have no ``%YAML`` header and store
    integers as floats (``size: [29.0, 17.0, 1.0]``); like BoB, the reader
    prepends the header and parses with OpenCV, and float-valued integers in
    the integer fields become ints.
``database_entries.csv``
    A header ``X [mm], Y [mm], Z [mm], Heading [degrees], Filename`` (grids add
    ``Grid X, Grid Y, Grid Z``; newer BoB adds ``Pitch [degrees], Roll
    [degrees]``; any other column is an extra field), values separated by
    ``", "``, empty = NaN.

Units and conventions on import (:func:`import_bob`)
    mm → m. BoB's heading is a compass-style bearing, clockwise from +y (the
    example route's headings equal ``atan2(Δx, Δy)`` of its positions, as BoB
    computes route headings from positions); famcli's heading is
    counter-clockwise from +x, so ``heading_deg = wrap(90 − bob_heading)``;
    export inverts it, ``bob_heading = wrap(90 − heading_deg)`` in [0, 360).
    Pitch and roll are copied unchanged. ``place`` is the grid cell
    ``"x_y_z"`` (grid indices) for grids, empty for routes; ``sequence`` is the
    database name; the grid indices are kept as extra columns ``grid_x``,
    ``grid_y``, ``grid_z`` and the metadata under ``bob`` in dataset.yaml, so
    :func:`export_bob` writes the database back as it was.
"""

from __future__ import annotations

import datetime as _dt
import os
import shutil
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd

from famcli.infra.atomic import atomic_dir
from famcli.infra.errors import DatasetError, InputError
from famcli.infra.provenance import sha256_file, write_run_json

__all__ = [
    "METADATA_FILE",
    "ENTRIES_FILE",
    "read_bob",
    "read_bob_metadata",
    "read_bob_entries",
    "bob_to_famcli_heading_deg",
    "famcli_to_bob_heading_deg",
    "import_bob",
    "export_bob",
    "format_bob_number",
    "route_bearings_from_positions_deg",
]

METADATA_FILE = "database_metadata.yaml"
ENTRIES_FILE = "database_entries.csv"

_COLS = {"X [mm]": "x_mm", "Y [mm]": "y_mm", "Z [mm]": "z_mm", "Heading [degrees]": "heading_deg",
         "Filename": "filename", "Grid X": "grid_x", "Grid Y": "grid_y", "Grid Z": "grid_z",
         "Pitch [degrees]": "pitch_deg", "Roll [degrees]": "roll_deg", "Frame": "frame"}
_INT_KEYS = {"size", "resolution", "isPanoramic", "needsUnwrapping", "isGreyscale"}


# -- reading -------------------------------------------------------------------------------------------


def _node_to_python(node: cv2.FileNode, key: str = "") -> Any:
    if node.isMap():
        return {k: _node_to_python(node.getNode(k), k) for k in node.keys()}
    if node.isSeq():
        return [_node_to_python(node.at(i), key) for i in range(node.size())]
    if node.isInt():
        return int(node.real())
    if node.isReal():
        v = float(node.real())
        # MATLAB writes integers as floats; restore them where BoB reads ints
        return int(v) if key in _INT_KEYS and v.is_integer() else v
    if node.isString():
        return node.string()
    return None


def read_bob_metadata(path: os.PathLike | str) -> dict:
    """Parse a ``database_metadata.yaml`` (OpenCV ``%YAML:1.0`` or header-less MATLAB YAML).

    Returns the ``metadata`` map as plain Python (dicts, lists, ints, floats, strings).
    """
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"cannot read {path}: {exc}") from None
    if not text.lstrip().startswith("%YAML"):
        text = "%YAML:1.0\n" + text  # BoB does the same for MATLAB-written files
    try:
        fs = cv2.FileStorage(text, cv2.FileStorage_READ | cv2.FileStorage_MEMORY)
        node = fs.getNode("metadata")
        meta = _node_to_python(node) if not node.empty() else None
        fs.release()
    except (cv2.error, SystemError) as exc:  # OpenCV's parser raises SystemError on some malformed files
        raise DatasetError(f"{path}: not a valid BoB metadata file ({str(exc).strip().splitlines()[-1]})") from None
    if not isinstance(meta, dict):
        raise DatasetError(f"{path}: no 'metadata' map (not a BoB database_metadata.yaml)")
    if meta.get("type") not in ("grid", "route"):
        raise DatasetError(f"{path}: metadata type must be 'grid' or 'route', got {meta.get('type')!r}")
    return meta


def read_bob_entries(path: os.PathLike | str) -> pd.DataFrame:
    """Parse ``database_entries.csv``.

    Returns a DataFrame with columns ``x_mm, y_mm, z_mm, heading_deg`` (floats,
    BoB's units and convention), ``filename`` (str), ``grid_x, grid_y, grid_z``
    (ints, grids only), ``pitch_deg, roll_deg, frame`` when present, and any
    extra field under its own name (str). ``df.attrs['columns']`` keeps the
    original header names in order.
    """
    path = Path(path)
    try:
        raw = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise DatasetError(f"cannot read {path}: {str(exc).strip().splitlines()[0]}") from None
    raw.columns = [c.strip() for c in raw.columns]
    missing = [c for c in ("X [mm]", "Y [mm]", "Z [mm]", "Heading [degrees]") if c not in raw.columns]
    if missing:
        raise DatasetError(f"{path}: missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)}")
    out = pd.DataFrame(index=raw.index)
    for col in raw.columns:
        name = _COLS.get(col, col)
        values = raw[col].str.strip()
        if name in ("x_mm", "y_mm", "z_mm", "heading_deg", "pitch_deg", "roll_deg"):
            num = pd.to_numeric(values.where(values != "", None), errors="coerce")
            bad = num.isna() & (values != "")
            if bad.any():
                i = int(np.flatnonzero(bad.to_numpy())[0])
                raise DatasetError(f"{path}: row {i + 1}, column '{col}': {values.iloc[i]!r} is not a number")
            # 1e999 parses as inf, nan as NaN: no position or angle (written back as "unknown" otherwise)
            infinite = ~np.isfinite(num.to_numpy(dtype=float)) & (values != "").to_numpy()
            if infinite.any():
                i = int(np.flatnonzero(infinite)[0])
                raise DatasetError(f"{path}: row {i + 1}, column '{col}': {values.iloc[i]!r} is not a finite number "
                                   "(leave the cell empty when it is unknown)")
            out[name] = num.astype(float)
        elif name in ("grid_x", "grid_y", "grid_z", "frame"):
            num = pd.to_numeric(values, errors="coerce")
            if num.isna().any() or (num != np.round(num)).any():
                i = int(np.flatnonzero((num.isna() | (num != np.round(num))).to_numpy())[0])
                raise DatasetError(f"{path}: row {i + 1}, column '{col}': {values.iloc[i]!r} is not a whole number")
            out[name] = num.astype(np.int64)
        else:
            out[name] = values
    out.attrs["columns"] = list(raw.columns)
    return out


def read_bob(folder: os.PathLike | str) -> tuple[dict, pd.DataFrame]:
    """Read a BoB image database folder: ``(metadata, entries)``.

    Images are not opened (metadata-only databases parse too). Without a
    metadata file the type is inferred as BoB does: a grid when the CSV has
    grid columns, else a route.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"BoB database not found: {folder} is not a folder")
    csv = folder / ENTRIES_FILE
    if not csv.is_file():
        raise DatasetError(f"{folder} is not a BoB image database: {ENTRIES_FILE} is missing")
    entries = read_bob_entries(csv)
    meta_path = folder / METADATA_FILE
    if meta_path.is_file():
        meta = read_bob_metadata(meta_path)
    else:
        meta = {"type": "grid" if "grid_x" in entries.columns else "route"}
    if meta["type"] == "grid":
        missing = [c for c in ("Grid X", "Grid Y", "Grid Z") if c not in entries.attrs["columns"]]
        if missing:
            raise DatasetError(f"{csv}: a grid database needs the columns {', '.join(missing)}")
    return meta, entries


# -- conventions ---------------------------------------------------------------------------------------


def bob_to_famcli_heading_deg(bob_heading_deg):
    """BoB bearing (clockwise from +y) → famcli heading (counter-clockwise from +x), in [0, 360)."""
    return _wrap360(90.0 - np.asarray(bob_heading_deg, dtype=float))


def famcli_to_bob_heading_deg(heading_deg):
    """famcli heading → BoB bearing in [0, 360) (the inverse of :func:`bob_to_famcli_heading_deg`)."""
    return _wrap360(90.0 - np.asarray(heading_deg, dtype=float))


def route_bearings_from_positions_deg(x, y) -> np.ndarray:
    """BoB route headings from positions: the bearing (clockwise from +y) of the step that reached each frame.

    ``b[i] = atan2(x[i] − x[i−1], y[i] − y[i−1])`` for i ≥ 1 and ``b[0] = b[1]``,
    in [0, 360) degrees; any unit, as only the direction matters. (The
    headings of BoB's ``example_route`` are exactly these.)
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if len(x) < 2:
        return np.full(len(x), np.nan)
    b = np.degrees(np.arctan2(np.diff(x), np.diff(y)))
    return _wrap360(np.concatenate([b[:1], b]))


def _wrap360(a: np.ndarray) -> np.ndarray:
    # round off float noise first so that 219.962 survives two conversions as 219.962
    w = np.mod(np.round(a, 9), 360.0)
    return np.where(w >= 360.0, 0.0, w) + 0.0


def format_bob_number(v: float) -> str:
    """A number as BoB's CSV shows it: integers without a decimal point, others shortest round-trip."""
    if v is None or not np.isfinite(v):
        return ""
    v = round(float(v), 6) + 0.0  # micrometre precision in mm; +0.0 drops a negative zero
    return str(int(v)) if v.is_integer() and abs(v) < 1e15 else repr(v)


# -- import / export -----------------------------------------------------------------------------------


def import_bob(folder: os.PathLike | str, target: os.PathLike | str, overwrite: bool = False,
               name: str | None = None, headings_from_positions: bool = False, follow_symlinks: bool = False) -> dict:
    """Import a BoB database into a famcli dataset (images copied unchanged).

    With ``headings_from_positions`` a route's headings are recomputed from its
    positions (:func:`route_bearings_from_positions_deg`), as BoB does, instead
    of taken from the CSV; the CSV's value is kept in ``bob_heading_deg``.
    Images that are symbolic links out of ``folder`` are refused unless
    ``follow_symlinks`` (recorded in run.json); the copies are files either way.

    Raises :class:`DatasetError` when images are missing (a metadata-only
    database), naming the first missing file and the count.

    Returns
    -------
    dict
        ``frames``, ``type`` and ``name``.
    """
    from famcli.dataset import DatasetWriter, resolve_image_file

    from famcli.infra.atomic import check_output

    folder = Path(folder)
    check_output(Path(target), overwrite, inputs=[folder])
    meta, entries = read_bob(folder)
    if "filename" not in entries.columns:
        raise DatasetError(f"{folder / ENTRIES_FILE}: no Filename column (video-type BoB databases are not supported)")
    files = [folder / f for f in entries["filename"]]
    missing = [f for f in files if not f.is_file()]
    if missing:
        raise DatasetError(f"{folder}: {len(missing)} of {len(files)} images listed in {ENTRIES_FILE} are missing "
                           f"(first: {missing[0].name}); a metadata-only BoB database cannot be imported")
    db_name = name or folder.resolve().name
    res = (meta.get("camera") or {}).get("resolution") if isinstance(meta.get("camera"), dict) else None
    is_grid = meta["type"] == "grid"
    bob_heading = entries["heading_deg"].to_numpy()
    if headings_from_positions and not is_grid:
        entries["bob_heading_deg"] = [format_bob_number(v) for v in bob_heading]
        bob_heading = route_bearings_from_positions_deg(entries["x_mm"], entries["y_mm"])
    heading = bob_to_famcli_heading_deg(bob_heading)
    extras = [c for c in entries.columns if c not in _COLS.values()]
    if not len(files):
        raise DatasetError(f"{folder / ENTRIES_FILE}: no entries")
    with DatasetWriter(target, name=db_name, source=str(folder), overwrite=overwrite,
                       description=f"BoB {meta['type']} database {db_name}",
                       extra_meta={"bob": {"metadata": meta, "columns": entries.attrs["columns"]}}) as w:
        for i, src in enumerate(files):
            fields: dict[str, Any] = {
                "sequence": db_name,
                "index": i,
                "x": entries["x_mm"].iat[i] / 1000.0,
                "y": entries["y_mm"].iat[i] / 1000.0,
                "z": entries["z_mm"].iat[i] / 1000.0,
                "heading_deg": float(heading[i]),
            }
            for col in ("pitch_deg", "roll_deg"):
                if col in entries.columns:
                    fields[col] = entries[col].iat[i]
            if is_grid:
                g = [int(entries[c].iat[i]) for c in ("grid_x", "grid_y", "grid_z")]
                fields["place"] = f"{g[0]}_{g[1]}_{g[2]}"
                fields.update(grid_x=g[0], grid_y=g[1], grid_z=g[2])
            if "frame" in entries.columns:
                fields["frame"] = int(entries["frame"].iat[i])
            for col in extras:
                fields[col] = entries[col].iat[i]
            # columns=: an extra BoB column may be named like a parameter (stem, src)
            w.add_existing(resolve_image_file(folder, entries["filename"].iat[i], follow_symlinks=follow_symlinks),
                           stem=src.stem, columns=fields)
        if res and len(res) == 2:
            w.meta["camera"] = {"width": int(res[0]), "height": int(res[1]), "hfov_deg": None}  # BoB records no field of view
        write_run_json(w.tmp, inputs={"database": {"path": str(folder),
                                                   "sha256": {n: sha256_file(folder / n) for n in (ENTRIES_FILE, METADATA_FILE)
                                                              if (folder / n).is_file()}}},
                       parameters={"name": name, "headings_from_positions": headings_from_positions,
                                   "follow_symlinks": follow_symlinks},
                       frames=len(files), type=meta["type"])
    return {"frames": len(files), "type": meta["type"], "name": db_name}


def _grid_names(x_mm, y_mm, z_mm) -> str:
    # BoB's getImageDatabaseFilename: image_%+07d_%+07d_%+07d (millimetres)
    return "image_" + "_".join(f"{int(round(v)):+07d}" for v in (x_mm, y_mm, z_mm))


def _write_metadata(path: Path, meta: dict) -> None:
    fs = cv2.FileStorage(".yml", cv2.FileStorage_WRITE | cv2.FileStorage_MEMORY)

    def write(key: str, value: Any) -> None:
        if isinstance(value, dict):
            fs.startWriteStruct(key, cv2.FileNode_MAP)
            for k, v in value.items():
                write(k, v)
            fs.endWriteStruct()
        elif isinstance(value, (list, tuple)):
            fs.startWriteStruct(key, cv2.FileNode_SEQ | cv2.FileNode_FLOW)
            for v in value:
                write("", v)
            fs.endWriteStruct()
        elif isinstance(value, bool):
            fs.write(key, int(value))
        elif isinstance(value, (int, np.integer)):
            fs.write(key, int(value))
        elif isinstance(value, (float, np.floating)):
            fs.write(key, float(value))
        elif value is None:
            fs.write(key, "")
        else:
            fs.write(key, str(value))

    write("metadata", meta)
    text = fs.releaseAndGetString()
    # OpenCV ≥ 5 writes "%YAML 1.2"; BoB's files (OpenCV 3/4) start "%YAML:1.0", which BoB's reader expects
    lines = text.split("\n")
    if lines and lines[0].startswith("%YAML"):
        lines[0] = "%YAML:1.0"
    path.write_text("\n".join(lines))


def _grid_metadata(x_mm, y_mm, z_mm, gx, gy, gz) -> dict:
    begin, sep, size = [], [], []
    for v, g in ((x_mm, gx), (y_mm, gy), (z_mm, gz)):
        n = int(g.max()) + 1
        b = float(np.min(v[g == g.min()]))
        s = float((np.max(v) - np.min(v)) / (g.max() - g.min())) if g.max() > g.min() else 0.0
        begin.append(b)
        sep.append(s)
        size.append(n)
    return {"beginAtMM": begin, "separationMM": sep, "size": size}


def export_bob(dataset: os.PathLike | str, target: os.PathLike | str, overwrite: bool = False) -> dict:
    """Write a famcli dataset as a BoB image database folder.

    A dataset imported from BoB is written back as it was (metadata, header,
    file names). Other datasets become a route, or a grid when they have
    ``grid_x, grid_y, grid_z`` columns; file names follow BoB's patterns
    (``image_00000.png``; ``image_+000000_+001000_+000010.png``). Frames
    without positions are an error (BoB needs X, Y, Z, Heading).
    """
    from famcli.infra.atomic import check_output
    from famcli.dataset import Dataset, resolve_image_file

    check_output(Path(target), overwrite, inputs=[dataset])  # before any work
    ds = Dataset.read(dataset)
    f = ds.frames
    bob = ds.meta.get("bob") or {}
    meta = dict(bob.get("metadata") or {})
    is_grid = meta.get("type") == "grid" if meta else all(c in f.columns for c in ("grid_x", "grid_y", "grid_z"))
    no_pos = f[["x", "y", "z"]].isna().any(axis=1)
    if no_pos.any():
        i = int(np.flatnonzero(no_pos.to_numpy())[0])
        raise InputError(f"{ds.root}: frame {i + 1} ({f['file'].iat[i]}) has no position (x, y, z); "
                         "a BoB database needs one for every frame")
    x_mm, y_mm, z_mm = (f[c].to_numpy(float) * 1000.0 for c in ("x", "y", "z"))
    heading = famcli_to_bob_heading_deg(f["heading_deg"].to_numpy(float))
    if is_grid:
        try:
            grid = {c: f[c].astype(float).astype(np.int64).to_numpy() for c in ("grid_x", "grid_y", "grid_z")}
        except (KeyError, ValueError):
            raise InputError(f"{ds.root}: a grid needs whole-number grid_x, grid_y, grid_z columns") from None
    if not meta:
        cam = ds.meta.get("camera") or {}
        meta = {"time": _dt.datetime.now().strftime("%Y-%m-%d %H:%M:%S"), "type": "grid" if is_grid else "route"}
        if is_grid:
            meta["grid"] = _grid_metadata(x_mm, y_mm, z_mm, grid["grid_x"], grid["grid_y"], grid["grid_z"])
        meta["camera"] = {"name": "famcli", "resolution": [int(cam.get("width") or 0), int(cam.get("height") or 0)],
                          "isPanoramic": 0}
        meta["needsUnwrapping"] = 0
        meta["isGreyscale"] = 0
    has_pr = f["pitch_deg"].notna().any() or f["roll_deg"].notna().any()
    header = ["X [mm]", "Y [mm]", "Z [mm]", "Heading [degrees]"]
    if has_pr:
        header += ["Pitch [degrees]", "Roll [degrees]"]
    header.append("Filename")
    if is_grid:
        header += ["Grid X", "Grid Y", "Grid Z"]
    original = bob.get("columns")
    if original and set(original) >= set(header):
        header = [c for c in original if c in header or c not in _COLS]  # keep the source's order and extras
    extras = [c for c in header if c not in _COLS]
    lines = [", ".join(header)]
    names: list[str] = []
    with atomic_dir(target, overwrite=overwrite) as tmp:
        for i in range(len(f)):
            src = resolve_image_file(ds.root, f["file"].iat[i])
            suffix = Path(f["file"].iat[i]).suffix.lower()
            if bob:
                name = Path(f["file"].iat[i]).name
            elif is_grid:
                name = _grid_names(x_mm[i], y_mm[i], z_mm[i]) + suffix
            else:
                name = f"image_{i:05d}{suffix}"
            if name in names:
                raise InputError(f"{ds.root}: two frames map to the BoB file name {name}")
            names.append(name)
            shutil.copyfile(src, tmp / name)
            values = {"X [mm]": format_bob_number(x_mm[i]), "Y [mm]": format_bob_number(y_mm[i]),
                      "Z [mm]": format_bob_number(z_mm[i]), "Heading [degrees]": format_bob_number(heading[i]),
                      "Pitch [degrees]": format_bob_number(f["pitch_deg"].iat[i]),
                      "Roll [degrees]": format_bob_number(f["roll_deg"].iat[i]), "Filename": name}
            if is_grid:
                values.update({"Grid X": str(grid["grid_x"][i]), "Grid Y": str(grid["grid_y"][i]),
                               "Grid Z": str(grid["grid_z"][i])})
            if "Frame" in header:
                values["Frame"] = str(f["frame"].iat[i])
            for c in extras:
                values[c] = str(f[c].iat[i]) if c in f.columns else ""
            lines.append(", ".join(values.get(c, "") for c in header))
        (tmp / ENTRIES_FILE).write_text("\n".join(lines) + "\n")
        _write_metadata(tmp / METADATA_FILE, meta)
    return {"frames": len(f), "type": "grid" if is_grid else "route"}
