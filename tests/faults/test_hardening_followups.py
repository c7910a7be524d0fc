"""Follow-ups of the third hardening pass (issue 26): what its two parts left listed.

``import-bob --follow-symlinks``; a closed or full standard output for every command that prints on it;
unreadable inputs; a smoothing span refused before its weights are allocated; the links-out policy inside
ROS 2 bag folders; cells quoted as written; dataset.yaml's camera capped; coordinates that are not finite
or beyond ±1e6 m; an unreadable ``.npz``.

Every failing case goes through :func:`harness.check_failure`: the exit status, exactly one ``Error:``
line with the expected words, no traceback, no temporary output left, every input byte-identical. Most
run in-process (``cli``); a closed or full stdout, and unreadable files under root, need a process of
their own (the venv's ``famcli``).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest

from harness import FAMCLI, check_failure, hashes, run, temporaries, write_panorama


def _failed(result, code: int, words, folder: Path, before=None, inputs=()) -> str:
    """check_failure for an in-process run (conftest's Result)."""
    done = subprocess.CompletedProcess([], result.exit_code, result.stdout, result.stderr)
    return check_failure(done, code, words, folder, before, inputs)


def _png(path: Path, value: int = 90, size=(32, 18)) -> Path:
    img = np.full((size[1], size[0], 3), value, np.uint8)
    img[:, : size[0] // 2] = 255 - value
    assert cv2.imwrite(str(path), img)
    return path


def _poses(path: Path, rows) -> Path:
    path.write_text("file,x,y,heading_deg\n" + "".join(f"pano_{k:04d}.png,{x},{y},0\n" for k, x, y in rows))
    return path


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    """Inputs made once: DS (12 views of 32x18 cut from one panorama), m.npz (a raw perfect memory of DS),
    GRID (9 of DS's views on a 3x3 grid, one heading), RT (DS's views along a 1.1 m route), pano.png, and a
    ROS 2 bag (bag: 3 images and poses)."""
    from conftest import run_cli
    from famcli.camera import Camera
    from famcli.sources.bag_writer import write_image_bag
    from famcli.sources.panorama import extract_panoramas

    root = tmp_path_factory.mktemp("followups")
    write_panorama(root / "pano.png", width=256)
    extract_panoramas([root / "pano.png"], root / "DS", camera=Camera(32, 18, 90.0), step_deg=30.0)
    old = os.getcwd()
    os.chdir(root)
    try:
        for args in (["build-memory", "DS", "-o", "m.npz", "--representation", "raw"],
                     ["extract", "images", "DS/frames", "-o", "GRID", "--poses",
                      _poses(root / "grid.csv", [(k, k % 3, k // 3) for k in range(9)])],
                     ["extract", "images", "DS/frames", "-o", "RT", "--poses",
                      _poses(root / "route.csv", [(k, round(0.1 * k, 1), 0) for k in range(12)])]):
            result = run_cli("-q", *map(str, args))
            assert result.exit_code == 0, result.stderr
    finally:
        os.chdir(old)
    rng = np.random.default_rng(0)
    frames = [(0.1 * k, rng.integers(0, 256, (18, 32, 3), dtype=np.uint8)) for k in range(3)]
    write_image_bag(root / "bag", frames, [(0.1 * k, 0.1 * k, 0.0, 0.0, 0.0) for k in range(3)])
    return root


@pytest.fixture
def case(base, tmp_path, monkeypatch) -> Path:
    """A private copy of the base inputs in tmp_path, the working folder."""
    for name in ("DS", "GRID", "RT", "bag"):
        shutil.copytree(base / name, tmp_path / name, symlinks=True)
    for name in ("m.npz", "pano.png"):
        shutil.copyfile(base / name, tmp_path / name)
    monkeypatch.chdir(tmp_path)
    return tmp_path


# -- 1. import-bob --follow-symlinks --------------------------------------------------------------------------


def _bob(db: Path) -> None:
    db.mkdir()
    _png(db / "image_00000.png", 10)
    _png(db / "image_00001.png", 20)
    (db / "database_entries.csv").write_text("X [mm], Y [mm], Z [mm], Heading [degrees], Filename\n"
                                             "0, 0, 10, 90, image_00000.png\n100, 0, 10, 90, image_00001.png\n")


@pytest.mark.parametrize("command", [["datasets", "import-bob"], ["extract", "bob"]], ids=["import-bob", "extract-bob"])
def test_import_bob_follows_a_link_out_only_with_follow_symlinks(cli, case, command):
    _bob(case / "db")
    shutil.move(case / "db" / "image_00001.png", case / "elsewhere.png")
    (case / "db" / "image_00001.png").symlink_to(case / "elsewhere.png")
    before = hashes(case / "db", case / "elsewhere.png")
    _failed(cli(*command, "db", "-o", "ds"), 1,
            [f"db: 'image_00001.png' resolves to {case / 'elsewhere.png'}, outside the folder: refusing to read it"],
            case, before, [case / "db", case / "elsewhere.png"])
    assert not (case / "ds").exists()
    result = cli("-q", *command, "db", "-o", "ds", "--follow-symlinks")
    assert result.exit_code == 0, result.stderr
    assert json.loads((case / "ds" / "run.json").read_text())["parameters"]["follow_symlinks"] is True
    copied = case / "ds" / "frames" / "image_00001.png"
    assert not copied.is_symlink() and copied.read_bytes() == (case / "elsewhere.png").read_bytes()
    assert hashes(case / "db", case / "elsewhere.png") == before


# -- 2. a closed or full standard output, for every command that prints on it ---------------------------------

#: name → (command line, the output it writes or None). ``{bob}`` and ``{video}`` are real data
#: (../shared/datasets); every output is written into the working folder as ``out`` (``out.npz``).
PRINTERS = {
    "datasets-info": (["datasets", "info", "DS"], None),
    "datasets-info-json": (["datasets", "info", "DS", "--json"], None),
    "datasets-list": (["datasets", "list", "--cache", "cache"], None),
    "datasets-list-json": (["datasets", "list", "--cache", "cache", "--json"], None),
    "datasets-fetch": (["datasets", "fetch", "bob-example-route", "--from", "{bob}", "--cache", "out"], "out"),
    "doctor": (["doctor"], None),
    "doctor-json": (["doctor", "--json"], None),
    "bag-list": (["extract", "bag", "--list", "bag"], None),
    "bag-list-json": (["extract", "bag", "--list", "bag", "--json"], None),
    "help": ([], None),
    "analyze-rotation-json": (["analyze", "rotation", "DS", "-o", "out", "--representations", "raw", "--step", "30",
                               "--json"], "out"),
    "analyze-translation-json": (["analyze", "translation", "GRID", "-o", "out", "--representations", "raw",
                                  "--json"], "out"),
    "analyze-route-json": (["analyze", "route", "RT", "RT", "-o", "out", "--representations", "raw",
                            "--tolerance-m", "0.15", "--json"], "out"),
    "extract-images": (["extract", "images", "DS/frames", "-o", "out"], "out"),
    "extract-video": (["extract", "video", "{video}", "-o", "out", "--every", "20", "--size", "24x52"], "out"),
    "extract-panorama": (["extract", "panorama", "pano.png", "-o", "out", "--size", "32x18", "--step", "90"], "out"),
    "export-c": (["export", "c", "m.npz", "-o", "out"], "out"),
    "simulate-homing": (["simulate", "homing", "photo-room", "--route", "straight", "-o", "out", "--size", "48x24",
                         "--route-length-m", "1", "--home=-2,0", "--representations", "raw", "--max-steps", "1",
                         "--trials", "1"], "out"),
    "simulate-route": (["simulate", "route", "RT", "-o", "out", "--representations", "raw"], "out"),
    "train-textons": (["train-textons", "DS", "-o", "out.npz", "--n-textons", "4"], "out.npz"),
    "sweep": (["sweep", "-o", "out", "--param", "step=30,60", "--", "analyze", "rotation", "DS", "--representations",
               "raw"], "out"),
}


def _printer(name: str, shared) -> list[str]:
    args = PRINTERS[name][0]
    real = {"{bob}": "bob-example-databases", "{video}": "bebop-cyberzoo/Bebop_color_movinghand.avi"}
    return [str(shared(real[a])) if a in real else a for a in args]


def _close_stdout() -> None:
    os.close(1)


def _full_stdout() -> None:
    os.dup2(os.open("/dev/full", os.O_WRONLY), 1)


def _inputs(case: Path) -> list[Path]:
    return [case / n for n in ("DS", "GRID", "RT", "bag", "m.npz", "pano.png")]


@pytest.mark.parametrize("name", list(PRINTERS))
def test_a_closed_stdout_is_refused_before_any_work(case, shared, name):
    args, output = _printer(name, shared), PRINTERS[name][1]
    before = hashes(*_inputs(case))
    result = run(["-q", *args] if args else args, cwd=case, preexec_fn=_close_stdout)
    check_failure(result, 1, ["cannot write standard output: it is closed"], case, before, _inputs(case))
    assert not (case / "out").exists() and not (case / "out.npz").exists()
    assert not (case / "cache").exists()  # datasets list makes no cache folder either


@pytest.mark.parametrize("name", list(PRINTERS))
def test_a_full_stdout_is_an_error_after_the_output_is_whole(case, shared, name):
    args, output = _printer(name, shared), PRINTERS[name][1]
    before = hashes(*_inputs(case))
    result = run(["-q", *args] if args else args, cwd=case, preexec_fn=_full_stdout)
    words = ["cannot write standard output: no space left on the device"]
    if output is not None:
        shown = "out/bob-example-databases/example_route" if name == "datasets-fetch" else output
        words.append(f"({shown} was written in full; only this report is lost)")
    check_failure(result, 1, words, case, before, _inputs(case))
    if output is not None:
        made = case / output
        assert made.is_file() if output.endswith(".npz") else any(made.iterdir())
        assert temporaries(made.parent) == [] and (made.is_file() or temporaries(made) == [])
    if output in ("out",) and name not in ("datasets-fetch", "export-c"):
        assert (case / "out" / "run.json").is_file()  # the whole output: its record is written last


def test_a_reader_that_closed_the_pipe_is_an_error(case):
    """``famcli datasets info DS --json | true``: the write fails with EPIPE; said, exit 1, no Python noise."""
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        proc = subprocess.run([str(FAMCLI), "datasets", "info", "DS", "--json"],
                              cwd=case, stdout=write_end, stderr=subprocess.PIPE, text=True, timeout=60)
    finally:
        os.close(write_end)
    result = subprocess.CompletedProcess(proc.args, proc.returncode, "", proc.stderr)
    check_failure(result, 1, ["cannot write standard output: the reader closed it"], case)
    assert "Exception ignored" not in proc.stderr


# -- 6. numbers in messages as the user wrote them ------------------------------------------------------------


def _set_cell(dataset: Path, row: int, column: str, text: str) -> None:
    import pandas as pd

    table = pd.read_csv(dataset / "frames.csv", dtype=str, keep_default_na=False)
    table.loc[row, column] = text
    table.to_csv(dataset / "frames.csv", index=False)


@pytest.mark.parametrize("text,problem", [
    ("nan", "'nan' is not a finite number"), ("inf", "'inf' is not a finite number"),
    ("-1e999", "'-1e999' is not a finite number"), ("abc", "'abc' is not a number"),
    ("NaN", "'NaN' is not a finite number"),
])
@pytest.mark.parametrize("column", ["x", "heading_deg", "t"])
def test_a_frames_csv_cell_is_quoted_as_written(cli, case, text, problem, column):
    _set_cell(case / "DS", 1, column, text)
    before = hashes(case / "DS")
    line = _failed(cli("datasets", "info", "DS"), 1,
                   [f"DS/frames.csv: row 2, column '{column}': {problem} (leave the cell empty when it is unknown)"],
                   case, before, [case / "DS"])
    assert "np." not in line


@pytest.mark.parametrize("text,problem", [
    ("nan", "'nan' is not a finite number"), ("inf", "'inf' is not a finite number"),
    ("1e999", "'1e999' is not a finite number"), ("abc", "'abc' is not a number"),
    ("", "empty (a number is needed)"),
])
@pytest.mark.parametrize("column", ["x_m", "heading_deg"])
def test_a_route_csv_cell_is_quoted_as_written(cli, case, text, problem, column):
    cells = {"x_m": ["0", "1", "2"], "y_m": ["0", "0", "0"], "heading_deg": ["0", "0", "0"]}
    cells[column][2] = text
    (case / "r.csv").write_text("x_m,y_m,heading_deg\n" + "".join(
        f"{cells['x_m'][i]},{cells['y_m'][i]},{cells['heading_deg'][i]}\n" for i in range(3)))
    before = hashes(case / "r.csv")
    line = _failed(cli("simulate", "homing", "photo-room", "--route", "r.csv", "-o", "out"), 1,
                   [f"r.csv: row 3, column '{column}': {problem}"], case, before, [case / "r.csv"])
    assert "np." not in line and not (case / "out").exists()


# -- 7. dataset.yaml's camera is capped -----------------------------------------------------------------------


def _camera(dataset: Path, width, height) -> None:
    import yaml

    meta = yaml.safe_load((dataset / "dataset.yaml").read_text())
    meta["camera"].update(width=width, height=height)
    (dataset / "dataset.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))


@pytest.mark.parametrize("args", [["datasets", "info", "DS"], ["score", "m.npz", "DS", "-o", "out.csv"],
                                  ["analyze", "rotation", "DS", "-o", "out", "--representations", "raw"]],
                         ids=["info", "score", "analyze"])
def test_a_camera_header_above_the_frame_cap_is_refused_when_opened(cli, case, args):
    _camera(case / "DS", 100000, 100000)
    before = hashes(case / "DS", case / "m.npz")
    _failed(cli(*args), 1, ["DS/dataset.yaml: camera.width x camera.height is 100000x100000 (10,000,000,000 pixels)",
                            "above the limit of 67,108,864 pixels a frame may have"], case, before,
            [case / "DS", case / "m.npz"])
    assert not (case / "out.csv").exists() and not (case / "out").exists()


def test_the_camera_cap_is_the_frames_cap_given_to_read(case):
    """An extraction given a larger --max-pixels reads back what it wrote (its summary line)."""
    from famcli.dataset import Dataset
    from famcli.infra.errors import DatasetError

    _camera(case / "DS", 8193, 8192)  # one column above 8192x8192, the cap
    with pytest.raises(DatasetError, match=r"camera.width x camera.height is 8193x8192 \(67,117,056 pixels\)"):
        Dataset.read(case / "DS")
    assert Dataset.read(case / "DS", max_pixels=8193 * 8192).meta["camera"]["width"] == 8193
    _camera(case / "DS", 8192, 8192)
    assert Dataset.read(case / "DS").meta["camera"]["height"] == 8192


# -- 8. coordinates that are not finite, or beyond ±1e6 m -----------------------------------------------------


@pytest.mark.parametrize("column,text", [("x", "2e6"), ("y", "-1000000.5"), ("z", "1e300"), ("x", "-1.7e308")])
def test_a_coordinate_beyond_a_million_metres_is_refused_on_read(cli, case, column, text):
    _set_cell(case / "GRID", 1, column, text)
    before = hashes(case / "GRID")
    _failed(cli("datasets", "info", "GRID"), 1,
            [f"GRID/frames.csv: row 2, column '{column}': '{text}' is beyond ±1,000,000 m",
             "nothing famcli renders, flies or draws is that large", "in a local frame (subtract an origin)"],
            case, before, [case / "GRID"])


def test_a_coordinate_of_a_million_metres_is_accepted(cli, case):
    _set_cell(case / "GRID", 1, "x", "1e6")
    _set_cell(case / "GRID", 2, "y", "-1000000")
    result = cli("datasets", "info", "GRID", "--json")
    assert result.exit_code == 0, result.stderr
    assert json.loads(result.stdout)["ranges"]["x"] == [0.0, 1e6]


@pytest.mark.parametrize("cells", [{1: "-1.7e308"}, {1: "1e308", 2: "-1e308"}, {1: "inf"}],
                         ids=["-1.7e308", "1e308-and-minus", "inf"])
def test_analyze_translation_of_absurd_coordinates_is_one_error_line(cli, case, cells):
    """Were internal errors from matplotlib (``cannot convert float NaN to integer``, ``'box_aspect' and
    'fig_aspect' must be positive``), or a figure drawn over an overflowed range."""
    for row, text in cells.items():
        _set_cell(case / "GRID", row, "x", text)
        _set_cell(case / "GRID", row, "y", text)
    before = hashes(case / "GRID")
    line = _failed(cli("analyze", "translation", "GRID", "-o", "out", "--representations", "raw"), 1,
                   ["GRID/frames.csv: row 2, column 'x'"], case, before, [case / "GRID"])
    assert "internal error" not in line and not (case / "out").exists()


def test_extraction_refuses_a_pose_beyond_a_million_metres(cli, case):
    """A UTM northing (5.8e6 m) in a poses CSV: refused as the dataset is written, not left for every reader."""
    _poses(case / "utm.csv", [(0, 0, 0), (1, 0, 5_800_000)])
    before = hashes(case / "DS", case / "utm.csv")
    _failed(cli("extract", "images", "DS/frames", "-o", "ds", "--poses", "utm.csv"), 1,
            ["frame pano_0001.png (sequence frames): y = 5.8e+06 m is beyond ±1,000,000 m", "subtract an origin"],
            case, before, [case / "DS", case / "utm.csv"])
    assert not (case / "ds").exists()


def test_the_dataset_writer_refuses_an_infinite_value(case):
    """NaN is "unknown" (an empty cell); inf was written as unknown too, silently."""
    from famcli.dataset import DatasetWriter
    from famcli.infra.errors import DatasetError

    with pytest.raises(DatasetError, match=r"frame a.png \(sequence s\): heading_deg = inf is not a finite number"):
        with DatasetWriter(case / "ds") as w:
            w.add(np.zeros((4, 4, 3), np.uint8), stem="a", sequence="s", x=float("nan"), heading_deg=float("inf"))
    assert not (case / "ds").exists() and temporaries(case) == []
