"""Follow-ups of the third hardening pass (issue 26): what its two parts left listed.

``import-bob --follow-symlinks``; a closed or full standard output for every command that prints on it;
unreadable inputs; a smoothing span refused before its weights are allocated; the links-out policy inside
ROS 2 bag folders; cells quoted as written; dataset.yaml's camera capped; coordinates that are not finite
or beyond ±1e8 m; an unreadable ``.npz``.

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

import numpy as np
import pytest

from harness import check_failure_of_result, write_halves_png, FAMCLI, check_failure, hashes, run, temporaries, write_panorama


_failed = check_failure_of_result
_png = write_halves_png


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
    assert output is None or not (case / output).exists()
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


@pytest.mark.parametrize("args", [["--help"], ["--version"], ["datasets", "--help"], ["analyze", "rotation", "-h"]],
                         ids=["help", "version", "group-help", "command-help"])
def test_help_and_version_on_a_closed_or_full_stdout(case, args):
    """click prints them itself: to a closed stdout nothing, and famcli exited 0; a full one raised in click."""
    check_failure(run(args, cwd=case, preexec_fn=_close_stdout), 1, ["cannot write standard output: it is closed"],
                  case)
    check_failure(run(args, cwd=case, preexec_fn=_full_stdout), 1, ["no space left on the device"], case)
    assert run(args, cwd=case).returncode == 0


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


# -- 8. coordinates that are not finite, or beyond ±1e8 m -----------------------------------------------------


@pytest.mark.parametrize("column,text", [("x", "2e8"), ("y", "-100000000.5"), ("z", "1e300"), ("x", "-1.7e308")])
def test_a_coordinate_beyond_100000_km_is_refused_on_read(cli, case, column, text):
    _set_cell(case / "GRID", 1, column, text)
    before = hashes(case / "GRID")
    _failed(cli("datasets", "info", "GRID"), 1,
            [f"GRID/frames.csv: row 2, column '{column}': '{text}' is beyond ±100,000,000 m",
             "no place on Earth is that far from any origin", "the pose is damaged"],
            case, before, [case / "GRID"])


def test_a_coordinate_of_100000_km_and_utm_positions_are_accepted(cli, case):
    _set_cell(case / "GRID", 1, "x", "1e8")
    _set_cell(case / "GRID", 2, "y", "-100000000")
    result = cli("datasets", "info", "GRID", "--json")
    assert result.exit_code == 0, result.stderr
    assert json.loads(result.stdout)["ranges"]["x"] == [0.0, 1e8]


def test_an_empty_coordinate_is_unknown_not_refused(case):
    """Empty is not NaN: an empty x, y, z, t or heading is "unknown" and reads as NaN; the text ``nan`` is refused."""
    from famcli.dataset import Dataset
    from famcli.infra.errors import DatasetError

    for column in ("x", "y", "z", "t", "heading_deg"):
        _set_cell(case / "GRID", 1, column, "")
    frames = Dataset.read(case / "GRID").frames
    assert frames.loc[1, ["x", "y", "z", "t", "heading_deg"]].isna().all()
    assert frames.loc[2, ["x", "y"]].tolist() == [2.0, 0.0]
    _set_cell(case / "GRID", 1, "z", "nan")
    with pytest.raises(DatasetError, match="row 2, column 'z': 'nan' is not a finite number"):
        Dataset.read(case / "GRID")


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


def test_extraction_refuses_a_pose_beyond_100000_km(cli, case):
    """A damaged position (5.8e8 m) in a poses CSV: refused as the dataset is written, not left for every reader."""
    _poses(case / "utm.csv", [(0, 0, 0), (1, 0, 580_000_000)])
    before = hashes(case / "DS", case / "utm.csv")
    _failed(cli("extract", "images", "DS/frames", "-o", "ds", "--poses", "utm.csv"), 1,
            ["frame pano_0001.png (sequence frames): y = 5.8e+08 m is beyond ±100,000,000 m", "the pose is damaged"],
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


# -- 3. unreadable inputs: exit 1 and one line, as every data file --------------------------------------------


def _without_root_file_permissions() -> None:
    """Drop CAP_DAC_OVERRIDE and CAP_DAC_READ_SEARCH from the child's bounding set: root then meets file
    permissions as any user does (after exec, its capabilities are the bounding set's)."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    for capability in (1, 2):
        if libc.prctl(24, capability, 0, 0, 0) != 0:  # PR_CAPBSET_DROP
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


def _run_unreadable(args, case: Path, target: Path, mode: int = 0) -> subprocess.CompletedProcess:
    """famcli ARGS with ``target`` chmod ``mode`` (000: unreadable), as a user who meets file permissions: root
    with its file capabilities dropped (the tests may run as root, who reads anything)."""
    old = target.stat().st_mode & 0o7777
    os.chmod(target, mode)
    try:
        return run(args, cwd=case, preexec_fn=_without_root_file_permissions if os.geteuid() == 0 else None)
    except subprocess.SubprocessError as exc:
        pytest.skip(f"cannot drop root's file-permission capabilities here: {exc}")
    finally:
        os.chmod(target, old)


#: name → (command line, the input made unreadable). Every input of a command is an InputPath.
UNREADABLE = {
    "export-c": (["export", "c", "m.npz", "-o", "out"], "m.npz"),
    "export-c-textons": (["export", "c", "m.npz", "-o", "out", "--textons", "t.npz"], "t.npz"),
    "score-memory": (["score", "m.npz", "DS", "-o", "out.csv"], "m.npz"),
    "score-dataset": (["score", "m.npz", "DS", "-o", "out.csv"], "DS"),
    "build-memory": (["build-memory", "DS", "-o", "out.npz", "--representation", "raw"], "DS"),
    "datasets-info": (["datasets", "info", "DS"], "DS"),
    "datasets-merge": (["datasets", "merge", "DS", "GRID", "-o", "out"], "GRID"),
    "datasets-import-bob": (["datasets", "import-bob", "db", "-o", "out"], "db"),
    "datasets-export-bob": (["datasets", "export-bob", "DS", "-o", "out"], "DS"),
    "datasets-fetch-from": (["datasets", "fetch", "bob-example-route", "--from", "db", "--cache", "out"], "db"),
    "analyze-rotation": (["analyze", "rotation", "DS", "-o", "out"], "DS"),
    "analyze-translation": (["analyze", "translation", "GRID", "-o", "out"], "GRID"),
    "analyze-route-query": (["analyze", "route", "RT", "GRID", "-o", "out", "--tolerance-m", "1"], "GRID"),
    "simulate-route-train": (["simulate", "route", "RT", "-o", "out"], "RT"),
    "simulate-route-test": (["simulate", "route", "RT", "--test", "GRID", "-o", "out"], "GRID"),
    "train-textons": (["train-textons", "DS", "-o", "out.npz"], "DS"),
    "extract-bag": (["extract", "bag", "bag", "-o", "out"], "bag"),
    "extract-images": (["extract", "images", "DS/frames", "-o", "out"], "DS/frames"),
    "extract-images-poses": (["extract", "images", "DS/frames", "-o", "out", "--poses", "poses.csv"], "poses.csv"),
    "extract-panorama": (["extract", "panorama", "pano.png", "-o", "out"], "pano.png"),
    "extract-panorama-placements": (["extract", "panorama", "pano.png", "-o", "out", "--placements",
                                     "placements.csv"], "placements.csv"),
    "extract-video": (["extract", "video", "v.avi", "-o", "out"], "v.avi"),
    "extract-video-placements": (["extract", "video", "v.avi", "-o", "out", "--placements", "placements.csv"],
                                 "placements.csv"),
    "datasets-list-cache": (["datasets", "list", "--cache", "db"], "db"),
    # not command-line paths: a world and a route are specs, read by Dataset.read and Route.from_csv
    "simulate-homing-world": (["simulate", "homing", "DS", "-o", "out", "--route", "straight"], "DS"),
    "simulate-homing-route-dataset": (["simulate", "homing", "photo-room", "--route", "RT", "-o", "out"], "RT"),
    "simulate-homing-route-csv": (["simulate", "homing", "photo-room", "--route", "r.csv", "-o", "out"], "r.csv"),
}


@pytest.mark.parametrize("name", list(UNREADABLE))
def test_an_unreadable_input_exits_1_with_one_line(case, shared, name):
    """Was click's ``Invalid value for 'MEMORY': Path 'm.npz' is not readable`` (exit 2) where famcli says
    ``<path>: permission denied`` (exit 1) for every other file it cannot read."""
    args, target = UNREADABLE[name]
    _bob(case / "db")
    shutil.copyfile(case / "m.npz", case / "t.npz")
    shutil.copyfile(shared("bebop-cyberzoo/Bebop_color_movinghand.avi"), case / "v.avi")
    (case / "poses.csv").write_text("file,x,y\npano_0000.png,0,0\n")
    (case / "placements.csv").write_text("file,place,x,y\npano.png,p,0,0\n")
    (case / "r.csv").write_text("x_m,y_m\n0,0\n1,0\n")
    before = hashes(case)
    result = _run_unreadable(args, case, case / target)
    check_failure(result, 1, [f"Error: {target}: permission denied"], case, before, [case])
    assert not (case / "out").exists() and not (case / "out.npz").exists() and not (case / "out.csv").exists()


@pytest.mark.parametrize("mode", [0o600, 0o300], ids=["no-x", "no-r"])
def test_a_folder_that_cannot_be_entered_or_listed_is_unreadable(case, mode):
    """Without x, DS/dataset.yaml looked missing ("not a famcli dataset"); without r, its frames could not be listed."""
    before = hashes(case / "DS")
    result = _run_unreadable(["datasets", "info", "DS"], case, case / "DS", mode)
    line = check_failure(result, 1, ["Error: DS: permission denied"], case, before, [case / "DS"])
    assert "missing" not in line


def test_check_readable_leaves_missing_paths_and_fifos_to_the_reader(case):
    from famcli.infra.paths import check_readable

    os.mkfifo(case / "pipe")
    check_readable(case / "pipe")  # returns at once: opening a FIFO would wait for a writer
    check_readable(case / "nowhere")
    check_readable(case / "DS")
    check_readable(case / "m.npz")


# -- 9. an unreadable .npz is said to be unreadable, not "not an .npz" -----------------------------------------


def test_read_npz_says_permission_denied(case, monkeypatch):
    """In-process (the tests may run as root, who may open anything): os.open refuses m.npz as the kernel
    refuses it to a user without read permission. zipfile.is_zipfile answers False for a file it may not open."""
    import errno

    from famcli.infra.errors import InputError
    from famcli.memory import load_memory

    real_open = os.open

    def refuse(path, flags, *args, **kwargs):
        if os.fspath(path) == str(case / "m.npz"):
            raise PermissionError(errno.EACCES, "Permission denied", os.fspath(path))
        return real_open(path, flags, *args, **kwargs)

    monkeypatch.setattr(os, "open", refuse)
    with pytest.raises(InputError) as caught:
        load_memory(case / "m.npz")
    assert str(caught.value) == f"{case / 'm.npz'}: permission denied"


def test_read_npz_says_permission_denied_for_a_real_unreadable_file(case):
    """The library, in a process that meets file permissions (root with its file capabilities dropped)."""
    import sys

    os.chmod(case / "m.npz", 0)
    try:
        proc = subprocess.run(
            [sys.executable, "-c", "from famcli.memory import load_memory\ntry:\n    load_memory('m.npz')\n"
             "except Exception as exc:\n    print(type(exc).__name__, exc)"],
            cwd=case, capture_output=True, text=True, timeout=120,
            preexec_fn=_without_root_file_permissions if os.geteuid() == 0 else None)
    except subprocess.SubprocessError as exc:
        pytest.skip(f"cannot drop root's file-permission capabilities here: {exc}")
    finally:
        os.chmod(case / "m.npz", 0o644)
    assert proc.stdout.strip() == "InputError m.npz: permission denied", proc.stdout + proc.stderr


# -- 4. a smoothing span is compared with the turn before its weights are made --------------------------------


@pytest.mark.parametrize("span,step,words", [
    (10.0, 1e-12, "a span of 10° is wider than the full turn (72 headings of 1e-12°)"),  # 10^13 weights: 80 TB
    (1e308, 1e-300, "a span of 1e+308° is wider than the full turn (72 headings of 1e-300°)"),  # was OverflowError
])
def test_a_span_of_astronomically_many_weights_is_refused_before_allocating(span, step, words):
    import time

    from famcli.analysis.curves import check_smoothing_span, circular_moving_average, moving_average_weights
    from famcli.infra.errors import ParameterError

    curves = np.zeros((2, 72))
    for call in (lambda: check_smoothing_span(span, 72, step), lambda: moving_average_weights(span, step, 72),
                 lambda: circular_moving_average(curves, span, step)):
        t0 = time.perf_counter()
        with pytest.raises(ParameterError) as caught:
            call()
        assert time.perf_counter() - t0 < 0.5
        assert caught.value.param == "span_deg" and str(caught.value) == words


def test_weights_without_a_turn_to_bound_them_are_refused_by_the_memory_they_need():
    from famcli.analysis.curves import moving_average_size, moving_average_weights
    from famcli.infra.errors import ParameterError

    assert moving_average_size(10.0, 1e-12) == 1e13 + 1  # even w: w + 1 weights
    assert moving_average_size(1e308, 1e-300) == float("inf")
    with pytest.raises(ParameterError, match=r"a smoothing window of 1e\+13 weights \(span 10° over steps of 1e-12°\) "
                                             r"needs about 80.0 TB of memory, but .* is available"):
        moving_average_weights(10.0, 1e-12)
    np.testing.assert_array_equal(moving_average_weights(20.0, 5.0), [0.125, 0.25, 0.25, 0.25, 0.125])
    for step in (0.0, -5.0, float("nan")):
        with pytest.raises(ParameterError, match="a heading step must be a positive number of degrees"):
            moving_average_weights(10.0, step)


def test_analyze_rotation_refuses_a_tiny_step_under_a_wide_span(cli, case):
    """``--step 1e-9 --smoothing-spans 360``: 3.6e11 weights were allocated (out of memory, 2.62 TiB asked)
    before they were compared with the turn; a 303-digit count of headings for --step 1e-300."""
    before = hashes(case / "DS")
    _failed(cli("analyze", "rotation", "DS", "-o", "out", "--step", "1e-9", "--smoothing-spans", "360"), 1,
            ["--smoothing-spans: a span of 360° is wider than the full turn (360000000000 headings of 1e-09°)"],
            case, before, [case / "DS"])
    _failed(cli("analyze", "rotation", "DS", "-o", "out", "--step", "1e-300", "--smoothing-spans", "360"), 1,
            ["a span of 360° is wider than the full turn (3.6e+302 headings of 1e-300°)"], case, before, [case / "DS"])
    assert not (case / "out").exists()


# -- 5. the links-out policy inside ROS 2 bag folders ---------------------------------------------------------


def _bag(case: Path, kind: str) -> tuple[Path, str]:
    """A ROS 2 bag written by famcli's bag writer (3 images, poses); returns it and its storage file's name."""
    if kind == "ros2-sqlite3":
        bag = case / "bag"
    else:
        from famcli.sources.bag_writer import write_image_bag

        rng = np.random.default_rng(1)
        frames = [(0.1 * k, rng.integers(0, 256, (18, 32, 3), dtype=np.uint8)) for k in range(3)]
        bag = write_image_bag(case / "mbag", frames, [(0.1 * k, 0.1 * k, 0.0, 0.0, 0.0) for k in range(3)], kind=kind)
    storage = [p.name for p in bag.iterdir() if p.suffix in (".db3", ".mcap")]
    assert len(storage) == 1
    return bag, storage[0]


def _move_out(bag: Path, name: str, elsewhere: Path) -> Path:
    elsewhere.mkdir(exist_ok=True)
    shutil.move(bag / name, elsewhere / name)
    (bag / name).symlink_to(elsewhere / name)
    return elsewhere / name


@pytest.mark.parametrize("kind", ["ros2-sqlite3", "ros2-mcap"])
@pytest.mark.parametrize("member", ["storage", "metadata.yaml"])
def test_a_bag_file_linked_out_of_its_folder_is_read_only_with_follow_symlinks(cli, case, kind, member):
    bag, storage = _bag(case, kind)
    name = storage if member == "storage" else member
    outside = _move_out(bag, name, case / "elsewhere")
    before = hashes(bag, outside)
    words = [f"{bag.name}: '{name}' resolves to {outside}, outside the folder: refusing to read it"]
    for args in (["extract", "bag", bag.name, "-o", "ds"], ["extract", "bag", "--list", bag.name],
                 ["extract", "bag", bag.name, "-o", "ds", "--topic", "/camera/image", "--pose-topic", "/pose"]):
        _failed(cli(*args), 1, words, case, before, [bag, outside])
    assert not (case / "ds").exists()
    listed = cli("extract", "bag", "--list", "--json", bag.name, "--follow-symlinks")
    assert listed.exit_code == 0, listed.stderr
    assert {(t["topic"], t["count"]) for t in json.loads(listed.stdout)} == {("/camera/image", 3), ("/pose", 3)}
    result = cli("-q", "extract", "bag", bag.name, "-o", "ds", "--pose-topic", "/pose", "--follow-symlinks")
    assert result.exit_code == 0, result.stderr
    run_json = json.loads((case / "ds" / "run.json").read_text())
    assert run_json["parameters"]["follow_symlinks"] is True
    assert len(list((case / "ds" / "frames").iterdir())) == 3
    assert hashes(bag, outside) == before


@pytest.mark.parametrize("problem,words", [
    ("dangling", "'metadata.yaml' is a symbolic link to nowhere.yaml, which does not exist"),
    ("loop", "'metadata.yaml' is a symbolic link that loops"),
    ("fifo", "bag/metadata.yaml is not a regular file (a FIFO): refusing to read it"),
])
def test_a_broken_bag_metadata_is_named(cli, case, problem, words):
    meta = case / "bag" / "metadata.yaml"
    meta.unlink()
    if problem == "fifo":
        os.mkfifo(meta)  # rosbags would wait on it for ever
    else:
        meta.symlink_to("nowhere.yaml" if problem == "dangling" else "metadata.yaml")
    line = _failed(cli("extract", "bag", "bag", "-o", "ds"), 1, [words], case)
    assert "missing" not in line and not (case / "ds").exists()


def test_a_link_that_stays_inside_the_bag_folder_is_fine(cli, case):
    bag, storage = _bag(case, "ros2-sqlite3")
    (bag / "store").mkdir()
    shutil.move(bag / storage, bag / "store" / storage)
    (bag / storage).symlink_to(Path("store") / storage)
    result = cli("-q", "extract", "bag", "bag", "-o", "ds")
    assert result.exit_code == 0, result.stderr
    assert json.loads((case / "ds" / "run.json").read_text())["parameters"]["follow_symlinks"] is False
