"""The dataset catalog: YAML manifests of known datasets, fetched with checksums.

Each manifest in the repository's top-level ``datasets/`` folder describes one
dataset famcli knows by name: where to download it, its licence, the SHA-256 of
every file, and for indoor panoramas an *assumed* room box around the capture
point (used by the ``panorama-room`` world for approximate parallax).

Manifest keys
-------------
name, kind (one of :data:`KINDS`), title, licence, attribution, collection
(the folder name in the cache and in a local copy; ``famcli datasets fetch
COLLECTION`` fetches every entry of it), file (a file name, or a folder name for multi-file datasets), url,
sha256, size_bytes, indoor, and for multi-file datasets ``files``: a list of
{file, url, sha256, size_bytes} with ``file`` relative to the collection folder.
Indoor panoramas add ``room_box_m`` = [xmin, xmax, ymin, ymax, zmin, zmax],
metres relative to the capture point (REP-103 axes, heading 0 at the
panorama's centre column), and ``capture_height_m`` (camera height above the
floor; ``zmin == -capture_height_m``).

Where files go: ``cache_dir/<collection>/<file>``; ``cache_dir`` is the
``cache_dir`` argument, else ``$FAMCLI_CACHE``, else pooch's OS cache folder
for ``famcli``.  ``$FAMCLI_CATALOG_BASE_URL`` (or ``base_url=``) replaces every
download URL by ``BASE/<file>`` — a mirror, or a local test server.
``$FAMCLI_DATASETS_PATH`` (``os.pathsep``-separated folders) is searched by
:func:`resolve_panorama` for local copies not yet imported into the cache.
"""

from __future__ import annotations

import functools
import logging
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import yaml

from famcli.infra.errors import DatasetError, InputError, ParameterError

__all__ = [
    "KINDS",
    "catalog_dirs",
    "entries",
    "entry_names",
    "get_entry",
    "expand_names",
    "default_cache_dir",
    "cached_path",
    "fetch",
    "resolve_panorama",
]

KINDS = ("panorama", "bob-database", "bob-metadata", "video", "image", "bag", "world")
_REQUIRED = ("name", "kind", "licence")


def catalog_dirs() -> list[Path]:
    """Folders holding the manifests: the repository's ``datasets/`` (editable
    installs, a clone) and ``famcli/_catalog`` (a wheel, if packaged there)."""
    here = Path(__file__).resolve().parent
    dirs = [here.parent / "datasets", here / "_catalog"]
    return [d for d in dirs if d.is_dir() and any(d.glob("*.yaml"))][:1]


def _norm(name: str) -> str:
    return name.strip().lower().replace("-", "_")


def _validate(manifest: Any, path: Path) -> dict:
    if not isinstance(manifest, dict):
        raise DatasetError(f"catalog manifest {path} is not a YAML mapping")
    missing = [k for k in _REQUIRED if k not in manifest]
    if missing:
        raise DatasetError(f"catalog manifest {path} lacks {', '.join(missing)}")
    if manifest["kind"] not in KINDS:
        raise DatasetError(f"catalog manifest {path}: kind {manifest['kind']!r} is not one of {', '.join(KINDS)}")
    entry = dict(manifest)
    entry.setdefault("indoor", False)
    entry.setdefault("collection", entry["name"])
    if entry["kind"] != "world" and "files" not in entry:
        for key in ("file", "url", "sha256"):
            if key not in entry:
                raise DatasetError(f"catalog manifest {path} lacks {key}")
        entry["files"] = [{k: entry[k] for k in ("file", "url", "sha256", "size_bytes") if k in entry}]
    entry.setdefault("files", [])
    entry["size_bytes"] = int(sum(int(f.get("size_bytes", 0)) for f in entry["files"])) or entry.get("size_bytes", 0)
    if "room_box_m" in entry:
        box = [float(v) for v in entry["room_box_m"]]
        if len(box) != 6 or not (box[0] < 0 < box[1] and box[2] < 0 < box[3] and box[4] < 0 < box[5]):
            raise DatasetError(f"catalog manifest {path}: room_box_m must be [xmin<0<xmax, ymin<0<ymax, zmin<0<zmax]")
        entry["room_box_m"] = box
        entry["capture_height_m"] = float(entry.get("capture_height_m", -box[4]))
    entry["manifest"] = str(path)
    return entry


@functools.lru_cache(maxsize=1)
def _load() -> tuple[dict, ...]:
    out = []
    for folder in catalog_dirs():
        for path in sorted(folder.glob("*.yaml")):
            with open(path, encoding="utf-8") as fh:
                out.append(_validate(yaml.safe_load(fh), path))
    return tuple(sorted(out, key=lambda e: e["name"]))


def entries() -> list[dict]:
    """All catalog entries (copies), sorted by name."""
    return [_copy(e) for e in _load()]


def _copy(entry: dict) -> dict:
    out = dict(entry)
    out["files"] = [dict(f) for f in entry["files"]]
    if "room_box_m" in out:
        out["room_box_m"] = list(out["room_box_m"])
    return out


def entry_names() -> list[str]:
    """Names of every catalog entry."""
    return [e["name"] for e in _load()]


def _find(name: str) -> dict | None:
    key = _norm(name)
    for e in _load():
        aliases = {_norm(e["name"]), _norm(str(e.get("file", "")))}
        if e["kind"] == "panorama":
            stem = Path(str(e["file"])).stem
            aliases |= {_norm(stem)}
        if key in aliases:
            return e
    return None


def get_entry(name: str) -> dict:
    """The catalog entry called ``name`` (case-insensitive; ``-``/``_`` alike; a
    panorama's file name or stem also works, e.g. ``lebombo_1k.hdr``).

    Returns a dict with at least name, kind, licence, indoor, collection, files,
    size_bytes and, for downloadable entries, file, url, sha256; indoor
    panoramas carry room_box_m and capture_height_m.

    Raises
    ------
    InputError
        Unknown name; the message lists the known names.
    """
    e = _find(name)
    if e is None:
        raise InputError(f"unknown dataset {name!r}; known datasets: {', '.join(entry_names())}")
    return _copy(e)


def expand_names(names: list[str] | tuple[str, ...] = (), fetch_all: bool = False) -> list[str]:
    """Entry names to fetch: each name as :func:`get_entry` reads it, or a collection
    name (e.g. ``polyhaven-hdri``) standing for all its entries; ``fetch_all`` adds
    every entry with files. Order kept, duplicates dropped.

    Raises
    ------
    InputError
        A name that is neither an entry nor a collection; the message lists both.
    """
    out: list[str] = []
    if fetch_all:
        out += [e["name"] for e in _load() if e["kind"] != "world"]
    for name in names:
        e = _find(name)
        if e is not None:
            out.append(e["name"])
            continue
        members = [x["name"] for x in _load() if x["kind"] != "world" and _norm(x["collection"]) == _norm(name)]
        if not members:
            collections = sorted({x["collection"] for x in _load() if x["kind"] != "world"})
            raise InputError(f"unknown dataset {name!r}; known datasets: {', '.join(entry_names())}; "
                             f"collections: {', '.join(collections)}")
        out += members
    return list(dict.fromkeys(out))


def default_cache_dir() -> Path:
    """``$FAMCLI_CACHE`` if set, else pooch's per-user cache folder for famcli."""
    env = os.environ.get("FAMCLI_CACHE")
    if env:
        return Path(env).expanduser()
    import pooch

    return Path(pooch.os_cache("famcli"))


def _dest(entry: dict, cache_dir: Path) -> Path:
    return cache_dir / entry["collection"] / str(entry["file"])


def cached_path(name_or_entry: str | dict, cache_dir: os.PathLike | str | None = None) -> Path | None:
    """Path of the dataset in the cache (file, or folder for multi-file entries),
    or None if any of its files is missing there. Sizes are checked, not hashes."""
    entry = get_entry(name_or_entry) if isinstance(name_or_entry, str) else name_or_entry
    if entry["kind"] == "world":
        return None
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    for f in entry["files"]:
        p = cache / entry["collection"] / f["file"]
        if not p.is_file() or ("size_bytes" in f and p.stat().st_size != int(f["size_bytes"])):
            return None
    return _dest(entry, cache)


def _sha256(path: Path) -> str:
    from famcli.infra.provenance import sha256_file

    return sha256_file(path)


def _local_candidates(from_dir: Path, entry: dict, rel: str) -> list[Path]:
    return [from_dir / rel, from_dir / entry["collection"] / rel]


def _find_local(from_dir: Path, entry: dict, rel: str) -> Path | None:
    for cand in _local_candidates(from_dir, entry, rel):
        if cand.is_file():
            return cand
    return None


def _url(f: dict, base_url: str | None) -> str:
    if base_url:
        return base_url.rstrip("/") + "/" + f["file"]
    return f["url"]


def _download(url: str, sha256: str, staging: Path, rel: str, show_progress: bool) -> None:
    import pooch

    target = staging / rel
    target.parent.mkdir(parents=True, exist_ok=True)
    logger = pooch.get_logger()
    level = logger.level
    logger.setLevel(logging.WARNING)  # our own progress/notes go to stderr; pooch's INFO lines are noise
    try:
        # pooch downloads into a temporary file and moves it into place only if the hash matches.
        pooch.retrieve(url, known_hash=f"sha256:{sha256}", fname=target.name, path=target.parent,
                       progressbar=show_progress)
    except ValueError as exc:
        if "hash" in str(exc).lower():
            raise DatasetError(f"checksum mismatch for {url}: expected sha256 {sha256}; the download was discarded") from None
        raise InputError(f"could not download {url}: {exc}") from None
    except Exception as exc:  # network errors from requests/urllib: the user's connection or URL
        raise InputError(f"could not download {url}: {type(exc).__name__}: {exc}") from None
    finally:
        logger.setLevel(level)


def fetch(
    name: str,
    cache_dir: os.PathLike | str | None = None,
    from_dir: os.PathLike | str | None = None,
    base_url: str | None = None,
    force: bool = False,
    show_progress: bool = False,
) -> Path:
    """Put a catalog dataset into the cache (verifying SHA-256) and return its path.

    Parameters
    ----------
    name : str
        Catalog name (see :func:`get_entry`).
    cache_dir : path, optional
        Cache folder; default :func:`default_cache_dir`.
    from_dir : path, optional
        Import from a local copy instead of downloading: each file is looked
        for as ``from_dir/<file>`` and ``from_dir/<collection>/<file>``.
    base_url : str, optional
        Download ``BASE/<file>`` instead of the manifest URL; default
        ``$FAMCLI_CATALOG_BASE_URL`` if set.
    force : bool
        Fetch again even if a verified copy is already cached.
    show_progress : bool
        Show pooch's download progress bar.

    Returns
    -------
    Path
        The cached file (or folder, for multi-file datasets).

    Raises
    ------
    InputError
        Unknown name, a world (nothing to fetch), a file missing from
        ``from_dir``, or a download that failed.
    DatasetError
        A checksum mismatch. Nothing is kept in the cache in either case.
    """
    entry = get_entry(name)
    if entry["kind"] == "world":
        raise InputError(f"{entry['name']!r} is a built-in world: nothing to fetch (use it directly, e.g. "
                         f"famcli datasets render {entry.get('world', entry['name'])} -o OUT)")
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    if base_url is None:
        base_url = os.environ.get("FAMCLI_CATALOG_BASE_URL") or None
    dest = _dest(entry, cache)
    if not force and cached_path(entry, cache) is not None:
        if all(_sha256(cache / entry["collection"] / f["file"]) == f["sha256"] for f in entry["files"]):
            return dest
    if from_dir is not None:
        from_dir = Path(from_dir)
        if not from_dir.is_dir():
            raise ParameterError("from_dir", f"the `from_dir` folder does not exist: {from_dir}")
        sources = []
        for f in entry["files"]:
            src = _find_local(from_dir, entry, f["file"])
            if src is None:
                where = " or ".join(str(c) for c in _local_candidates(from_dir, entry, f["file"]))
                raise InputError(f"{entry['name']}: {f['file']} not found in {where}")
            got = _sha256(src)
            if got != f["sha256"]:
                raise DatasetError(f"checksum mismatch for {src}: sha256 {got}, the catalog expects {f['sha256']}; "
                                   f"nothing was imported")
            sources.append((src, f))
    collection = cache / entry["collection"]
    # The folders this fetch creates (outermost first), so that a failed fetch removes them again.
    created = [p for p in reversed([collection, *collection.parents]) if not p.exists()]
    try:
        collection.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _remove_empty(created)
        raise InputError(f"cannot create the cache folder {cache}: {exc.strerror}") from None
    # Stage everything in one temporary folder inside the cache, then rename into place:
    # a failed or mismatched fetch leaves nothing behind, not even the folders it made.
    staging = Path(tempfile.mkdtemp(prefix=f".fetch-{entry['name']}-", dir=collection))
    done = False
    try:
        if from_dir is not None:
            for src, f in sources:
                out = staging / f["file"]
                out.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(src, out)
        else:
            for f in entry["files"]:
                _download(_url(f, base_url), f["sha256"], staging, f["file"], show_progress)
        staged = staging / str(entry["file"])
        if dest.exists():
            shutil.rmtree(dest) if dest.is_dir() else dest.unlink()
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staged, dest)
        done = True
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        if not done:
            _remove_empty(created)
    return dest


def _remove_empty(folders: list[Path]) -> None:
    """Remove ``folders`` (outermost first) from the innermost out, each only while it is empty."""
    for folder in reversed(folders):
        try:
            folder.rmdir()
        except OSError:  # not empty (another fetch filled it meanwhile) or already gone
            return


def _search_path_dirs() -> list[Path]:
    env = os.environ.get("FAMCLI_DATASETS_PATH", "")
    return [Path(p).expanduser() for p in env.split(os.pathsep) if p]


def resolve_panorama(name_or_path: os.PathLike | str, cache_dir: os.PathLike | str | None = None) -> tuple[Path, dict | None]:
    """Find a panorama file by path or catalog name.

    An existing path is returned as it is, with the catalog entry whose file
    name matches (or None). A catalog name is looked up in the cache, then in
    the folders of ``$FAMCLI_DATASETS_PATH`` (as ``DIR/<file>`` and
    ``DIR/<collection>/<file>``).

    Returns
    -------
    (Path, dict or None)

    Raises
    ------
    InputError
        Neither an existing file nor a catalog panorama, a catalog entry that
        is not a panorama, or a panorama that has not been fetched.
    """
    text = str(name_or_path)
    path = Path(text).expanduser()
    if path.is_file():
        e = _find(path.name)
        entry = _copy(e) if e is not None and e["kind"] == "panorama" and str(e["file"]) == path.name else None
        return path, entry
    e = _find(text)
    if e is None:
        panos = [x["name"] for x in _load() if x["kind"] == "panorama"]
        raise InputError(f"panorama {text!r} is neither an existing file nor a catalog name; "
                         f"catalog panoramas: {', '.join(panos)}")
    if e["kind"] != "panorama":
        raise InputError(f"catalog entry {e['name']!r} is a {e['kind']}, not a panorama")
    entry = _copy(e)
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    hit = cached_path(entry, cache)
    if hit is not None:
        return hit, entry
    for folder in _search_path_dirs():
        hit = _find_local(folder, entry, str(entry["file"]))
        if hit is not None:
            return hit, entry
    raise InputError(f"panorama {entry['name']!r} is not in the cache {cache}; fetch it first: "
                     f"famcli datasets fetch {entry['name']} (which can also import a local copy)")
