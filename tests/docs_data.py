"""The small working folder the docs' runnable examples (```console blocks) run in.

The pages are run as a user on a fresh clone would run them: with nothing beside the checkout,
real data only through the dataset catalogue. ``build_docs_base(folder, shared_datasets)`` makes,
once per test session::

    folder/
      cache/                every catalogue dataset, imported with ``famcli datasets fetch --all
                            --from ../shared/datasets`` (checksums verified); each page gets a
                            hard-linked copy as its ``$FAMCLI_CACHE``, so the page's own ``famcli
                            datasets fetch NAME`` finds it there and nothing is downloaded
      work/
        rec/                  a tiny rendered photo-room recording (2×2 turns of 72 headings, 64×36,
                              a 3×3 translation grid, straight/turns/half-circle routes of 2 m), with
                              the arena, textons and route-* below also inside it
        rotation/ translation/ routes/ README.md   the same recording's contents, for the examples
                              that run from inside a recording (after ``cd rec``)
        arena/                rec's rotation videos through ``famcli extract video --rotation``
        textons.npz           ``famcli train-textons arena`` (few patches)
        route-straight/ route-turns/ route-half-circle/   rec's route bags through ``extract bag``
        walk/                 the ROS 2 MCAP odometry bag docs/extract-bag.md writes with write_image_bag
        walk_ds/              that bag extracted as docs/extract-bag.md does (docs/datasets-info.md uses it)
        route_poses.csv       the BoB example route's poses in metres (docs/extract-images.md)
        rooms.csv             the placements file of docs/extract-panorama.md

Everything is made here, in the test's temporary folder, by the same famcli commands the docs
show. No page's folder has ../shared beside it: a page naming it fails.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import numpy as np

__all__ = ["build_docs_base", "prepare_page_folder", "docs_env", "FAMCLI", "GRID", "HEADINGS"]

FAMCLI = str(Path(sys.executable).with_name("famcli"))

ROUTE_POSES_CSV = """file,x,y,z,heading_deg
image_00000.png,6.3,8.45,0.01,219.962
image_00001.png,6.29358,8.44234,0.01,219.962
image_00002.png,6.28726,8.43458,0.01,219.159
"""

ROOMS_CSV = """file,place,x,y,z,heading_deg
lebombo_1k.hdr,apartment,0,0,1.2,
empty_warehouse_01_1k.hdr,warehouse,10,0,1.5,90
"""

ROUTES = ("straight", "turns", "half-circle")
GRID, HEADINGS = 2, 72  # the rendered recording: GRID × GRID turning places, HEADINGS views each


def docs_env(root: Path) -> dict[str, str]:
    """The environment the docs' commands run in: famcli on PATH, quiet, a private dataset cache."""
    env = dict(os.environ)
    env["PATH"] = str(Path(FAMCLI).parent) + os.pathsep + env.get("PATH", "")
    env["FAMCLI_QUIET"] = "1"
    env["FAMCLI_CACHE"] = str(root / "cache")
    env["MPLBACKEND"] = "Agg"
    env.pop("FAMCLI_DATASETS_PATH", None)
    return env


def _famcli(cwd: Path, *args: object) -> None:
    """``famcli -q ARGS`` in ``cwd``, in-process through the real entry point."""
    from conftest import run_cli

    saved = os.getcwd()
    os.chdir(cwd)
    try:
        result = run_cli("-q", *map(str, args))
    finally:
        os.chdir(saved)
    if result.exit_code != 0:
        raise RuntimeError(f"famcli {' '.join(map(str, args))} failed:\n{result.stderr}")


def _write_walk_bag(path: Path) -> None:
    """The odometry bag of docs/extract-bag.md, exactly as that page's Python block writes it."""
    from famcli.sources.bag_writer import write_image_bag

    yy, xx = np.mgrid[0:24, 0:32]
    frames = [(0.1 * i, np.dstack([xx * 8, yy * 10, np.full_like(xx, 10 * i)]).astype(np.uint8)) for i in range(20)]
    poses = [(t, 0.5 * t, 0.0, 1.0, np.radians(165 + 30 * t)) for t in 0.07 * np.arange(30)]
    write_image_bag(str(path), frames, poses, kind="ros2-mcap", pose_topic="/odom", pose_type="Odometry")


def build_docs_base(root: Path, shared_datasets: Path) -> Path:
    """Build the prepared folder under ``root`` (see the module docstring); returns ``root/work``."""
    root = Path(root)
    work = root / "work"
    work.mkdir(parents=True)
    _famcli(root, "datasets", "fetch", "--all", "--from", shared_datasets, "--cache", root / "cache")
    _famcli(work, "datasets", "render", "photo-room", "-o", "rec", "--grid", GRID, "--headings", HEADINGS,
            "--size", "64x36", "--translation-grid", 3, "--routes", ",".join(ROUTES), "--route-length-m", 2,
            "--seed", 0)
    rec = work / "rec"
    for name in ("rotation", "translation", "routes", "README.md"):
        src = rec / name
        (shutil.copytree if src.is_dir() else shutil.copyfile)(src, work / name)
    videos = sorted((rec / "rotation").glob("*.mp4"))
    _famcli(work, "extract", "video", *[v.relative_to(work) for v in videos], "-o", "arena", "--rotation",
            "--placements", "rec/rotation/placements.csv", "--hfov", 90)
    _famcli(work, "train-textons", "arena", "-o", "textons.npz", "--patches-per-image", 100, "--n-init", 1,
            "--seed", 0)
    for kind in ROUTES:
        _famcli(work, "extract", "bag", f"rec/routes/{kind}", "-o", f"route-{kind}", "--topic", "/camera/image",
                "--pose-topic", "/pose")
    _write_walk_bag(work / "walk")
    _famcli(work, "extract", "bag", "walk", "-o", "walk_ds", "--topic", "/camera/image", "--pose-topic", "/odom",
            "--every", 4)
    (work / "route_poses.csv").write_text(ROUTE_POSES_CSV)
    (work / "rooms.csv").write_text(ROOMS_CSV)
    # the extracted data also inside rec/, for the examples that `cd rec` first
    for item in work.iterdir():
        if item.name.startswith(("arena", "textons", "route-")):
            _copy(item, rec / item.name)
    return work


def _copy(src: Path, dst: Path, ignore=None) -> None:
    if src.is_dir():
        # hard links: cheap, and famcli never rewrites a file in place (outputs are renamed in)
        shutil.copytree(src, dst, symlinks=True, copy_function=os.link, ignore=ignore)
    else:
        shutil.copyfile(src, dst)


def _created(rel: str, creates: set[str]) -> bool:
    """``rel`` (a path relative to the working folder) is written by the page: it is one of its
    ``-o`` targets, or a file beside a created ``X.npz`` (X.png, X-histogram.png, X.run.json)."""
    if rel in creates:
        return True
    stems = {c[: -len(".npz")] for c in creates if c.endswith(".npz")}
    return any(rel.startswith(stem + ".") or rel.startswith(stem + "-") for stem in stems)


def prepare_page_folder(base_work: Path, root: Path, creates: set[str]) -> Path:
    """A fresh working folder for one page (``root/work``): copies of the prepared items, except
    those it creates, and ``root/cache``, the page's copy of the filled dataset cache.

    ``creates`` holds the paths (relative to the working folder, e.g. ``arena`` or ``rec/arena``)
    that the page's own commands write with ``-o``, so that a page which builds its own ``arena``
    does not meet an existing one.
    """
    work = root / "work"
    work.mkdir(parents=True, exist_ok=True)
    if not (root / "cache").exists():
        _copy(base_work.parent / "cache", root / "cache")

    def ignore(folder: str, names: list[str]) -> set[str]:
        rel = Path(folder).relative_to(base_work).as_posix()
        return {n for n in names if _created(f"{rel}/{n}", creates)}

    for item in base_work.iterdir():
        if _created(item.name, creates) or (work / item.name).exists():
            continue
        _copy(item, work / item.name, ignore=ignore)
    return work
