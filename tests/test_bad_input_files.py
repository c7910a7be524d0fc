"""Numbers and files that are not what they claim (issue 12, items 8, 10–13), and the library's own words.

Every CLI case holds the error contract strictly (:func:`refused`): exit status 1,
exactly one ``Error:`` line — the last line of stderr — with the expected words
(file, row and column where the problem is in a file), no traceback, no
"internal error", and nothing written: the output does not exist and the
folder holds only what the test put there. Cases that matter for FFmpeg's own
messages run in a real process, since those bypass Python's ``sys.stderr``.
"""

from __future__ import annotations

import ast
import math
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import click
import cv2
import numpy as np
import pytest

from famcli.camera import Camera
from famcli.dataset import Dataset, DatasetWriter
from famcli.infra.errors import DatasetError, InputError, ParameterError

ROOT = Path(__file__).resolve().parent.parent

# -- helpers -----------------------------------------------------------------------------------------


def _lines(stderr: str) -> list[str]:
    # Progress bars redraw with \r; every piece is a line as a terminal shows it.
    return [p.strip() for p in re.split(r"[\r\n]", stderr) if p.strip()]


def refused(result, *words: str) -> str:
    """The error contract, strictly; returns the Error line."""
    lines = _lines(result.stderr)
    errors = [line for line in lines if line.startswith("Error:")]
    usage = any(line.startswith("Usage: ") for line in lines)  # a command-line mistake exits 2
    assert result.exit_code == (2 if usage else 1), result
    assert len(errors) == 1 and lines[-1] == errors[0], result.stderr
    assert "Traceback" not in result.stderr and "internal error" not in result.stderr, result.stderr
    for w in words:
        assert w in errors[0], (w, errors[0])
    return errors[0]


def only(folder: Path, *names: str) -> bool:
    """Nothing but ``names`` in ``folder`` (no output, no temporary folder left)."""
    return sorted(p.name for p in folder.iterdir()) == sorted(names)


def _image(seed: int, size=(16, 12)) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (size[1], size[0], 3), dtype=np.uint8)


#: Five places (x, y) in metres; the median nearest-neighbour spacing is 1 m.
PLACES = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (2.0, 2.0)]


def make_dataset(path: Path, size=(16, 12), headings=(0, 90, 180, 270), camera=True) -> Path:
    """Rotations (4 headings) at the five PLACES, random frames of ``size``."""
    with DatasetWriter(path, camera=Camera(size[0], size[1], 60.0) if camera else None) as w:
        for k, (x, y) in enumerate(PLACES):
            for h in headings:
                w.add(_image(100 * k + h, size), sequence=f"s{k}", x=x, y=y, heading_deg=h, place=f"p{k}")
    return path


def edit_cell(ds: Path, row: int, column: str, value: str) -> None:
    """Set one cell of frames.csv (row 1 = the first data row)."""
    lines = (ds / "frames.csv").read_text().splitlines()
    header = lines[0].split(",")
    fields = lines[row].split(",")
    fields[header.index(column)] = value
    lines[row] = ",".join(fields)
    (ds / "frames.csv").write_text("\n".join(lines) + "\n")


def write_video(path: Path, n: int = 10, size=(32, 24), fps: float = 10.0) -> Path:
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, size)
    for k in range(n):
        w.write(np.full((size[1], size[0], 3), (20 * k) % 256, np.uint8))
    w.release()
    return path


def write_panorama(path: Path, size=(64, 32)) -> Path:
    cv2.imwrite(str(path), _image(7, size))
    return path


def run_process(*args: str) -> subprocess.CompletedProcess:
    """famcli in a real process: what FFmpeg writes to file descriptor 2 shows here."""
    env = dict(os.environ, FAMCLI_QUIET="1", PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "famcli", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=120)


@pytest.fixture
def ds(tmp_path):
    return make_dataset(tmp_path / "ds")


# -- 8. every number read from a file or an X,Y option is finite -----------------------------------------


@pytest.mark.parametrize("column, value", [("x", "inf"), ("y", "-inf"), ("heading_deg", "nan"), ("t", "1e999"),
                                           ("z", "NaN"), ("pitch_deg", "Infinity")])
def test_dataset_refuses_non_finite_cells_with_row_and_column(ds, column, value):
    edit_cell(ds, 3, column, value)
    with pytest.raises(DatasetError, match=rf"frames.csv: row 3, column '{column}': '{value}' is not a finite"):
        Dataset.read(ds)


@pytest.mark.parametrize("command", [
    ["analyze", "translation", "DS", "--representations", "hsv", "--heading", "0"],
    ["simulate", "homing", "DS", "--route", "straight", "--representations", "raw"],
    ["analyze", "rotation", "DS", "--representations", "hsv", "--step", "90"],
])
def test_inf_in_frames_csv_is_an_error_not_a_crash(cli, tmp_path, ds, command):
    edit_cell(ds, 5, "x", "inf")
    out = tmp_path / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # a numpy warning would surface as an internal error
        r = cli(*[str(ds) if a == "DS" else a for a in command], "-o", out)
    refused(r, "frames.csv: row 5, column 'x': 'inf' is not a finite number")
    assert only(tmp_path, "ds")


@pytest.mark.parametrize("row, fragment", [
    ("v.avi,p,nan,0", "row 1, column 'x': 'nan' is not a finite number"),
    ("v.avi,p,0,1e999", "row 1, column 'y': '1e999' is not a finite number"),
    ("v.avi,p,,0", "row 1, column 'x': empty"),
    ("v.avi,p,0,0,inf", "row 1, column 'start_heading_deg': 'inf' is not a finite number"),
    ("v.avi,p,0,0,NaN", "row 1, column 'start_heading_deg': 'NaN' is not a finite number"),
    ("v.avi,p,0,0,0,7", "row 1 has more fields than the header"),
])
def test_placements_numbers_must_be_finite(cli, tmp_path, row, fragment):
    video = write_video(tmp_path / "v.avi")
    (tmp_path / "p.csv").write_text("video,place,x,y,start_heading_deg\n" + row + "\n")
    r = cli("extract", "video", video, "-o", tmp_path / "out", "--rotation", "--placements", tmp_path / "p.csv")
    refused(r, "p.csv", fragment)
    assert only(tmp_path, "v.avi", "p.csv")


def test_placements_empty_heading_means_the_default_heading(cli, tmp_path):
    # An empty optional cell is "not given" (the --start-heading applies); only nan/inf are errors.
    video = write_video(tmp_path / "v.avi", n=4)
    (tmp_path / "p.csv").write_text("video,place,x,y,start_heading_deg\nv.avi,p,1.5,-2,\n")
    r = cli("--quiet", "extract", "video", video, "-o", tmp_path / "out", "--rotation", "--placements",
            tmp_path / "p.csv", "--start-heading", "30")
    assert r.exit_code == 0, r.stderr
    f = Dataset.read(tmp_path / "out").frames
    # 4 frames at 10 fps turning ccw: 30 + 360·k/4.
    assert f["heading_deg"].tolist() == [30.0, 120.0, 210.0, 300.0]
    assert f["x"].tolist() == [1.5] * 4 and f["y"].tolist() == [-2.0] * 4


def test_placements_video_listed_twice_or_column_named_twice(cli, tmp_path):
    video = write_video(tmp_path / "v.avi")
    (tmp_path / "twice.csv").write_text("video,place,x,y\nv.avi,a,0,0\nv,b,1,1\n")
    refused(cli("extract", "video", video, "-o", tmp_path / "out", "--placements", tmp_path / "twice.csv"),
            "v.avi is in the placements file", "twice", "'v.avi' and 'v'")
    (tmp_path / "hdr.csv").write_text("video,x,x,y\nv.avi,0,1,0\n")
    refused(cli("extract", "video", video, "-o", tmp_path / "out", "--placements", tmp_path / "hdr.csv"),
            "hdr.csv: the header names column 'x' twice")
    assert only(tmp_path, "v.avi", "twice.csv", "hdr.csv")


def test_panorama_placements_nan_capture_heading_is_an_error(cli, tmp_path):
    pano = write_panorama(tmp_path / "pano.png")
    (tmp_path / "p.csv").write_text("file,place,x,y,heading_deg\npano.png,p,0,0,nan\n")
    r = cli("extract", "panorama", pano, "-o", tmp_path / "out", "--placements", tmp_path / "p.csv")
    refused(r, "p.csv: row 1, column 'heading_deg': 'nan' is not a finite number")
    assert only(tmp_path, "pano.png", "p.csv")


def test_poses_csv_numbers_must_be_finite(cli, tmp_path):
    folder = tmp_path / "imgs"
    folder.mkdir()
    for k in range(2):
        cv2.imwrite(str(folder / f"im{k}.png"), _image(k))
    (tmp_path / "poses.csv").write_text("file,x,y\nim0.png,0,0\nim1.png,-inf,0\n")
    r = cli("extract", "images", folder, "-o", tmp_path / "out", "--poses", tmp_path / "poses.csv")
    refused(r, "poses.csv: row 2, column 'x': '-inf' is not a finite number")
    assert only(tmp_path, "imgs", "poses.csv")


def test_bag_pose_that_is_not_finite(cli, tmp_path):
    from famcli.sources.bag_writer import write_image_bag

    bag = write_image_bag(tmp_path / "b", [(0.1 * k, _image(k)) for k in range(3)],
                          poses=[(0.0, 0.0, 0.0, 1.0, 0.0), (0.1, float("nan"), 0.0, 1.0, 0.0), (0.2, 1.0, 0.0, 1.0, 0.0)])
    r = cli("extract", "bag", bag, "-o", tmp_path / "out", "--topic", "/camera/image", "--pose-topic", "/pose")
    refused(r, "pose topic /pose", "non-finite position or orientation", "1 of 3 poses")
    assert only(tmp_path, "b")


@pytest.mark.parametrize("args, option", [
    (["extract", "video", "VIDEO", "--at", "nan,0", "--place", "p"], "--at"),
    (["extract", "panorama", "PANO", "--at", "0,inf"], "--at"),
    (["simulate", "homing", "photo-room", "--route", "straight", "--start-offset", "inf,0"], "--start-offset"),
    (["simulate", "homing", "photo-room", "--route", "straight", "--home", "nan,1"], "--home"),
])
def test_xy_options_must_be_finite(cli, tmp_path, args, option):
    video, pano = write_video(tmp_path / "v.avi"), write_panorama(tmp_path / "pano.png")
    args = [str(video) if a == "VIDEO" else str(pano) if a == "PANO" else a for a in args]
    refused(cli(*args, "-o", tmp_path / "out"), option, "must be finite numbers of metres")
    assert only(tmp_path, "v.avi", "pano.png")


# -- 10. dataset.yaml camera values and frame indexes, validated on read for every command ---------------


CAMERA_CASES = [
    ("width: abc\n  height: 12\n  hfov_deg: 60", "camera.width must be a whole number of pixels of at least 1, got 'abc'"),
    ("width: -64\n  height: 0\n  hfov_deg: 60", "camera.width must be a whole number of pixels of at least 1, got -64"),
    ("width: 16\n  height: 0\n  hfov_deg: 60", "camera.height must be a whole number of pixels of at least 1, got 0"),
    ("width: 16\n  height: 12\n  hfov_deg: 720", "camera.hfov_deg must be a number of degrees in (0, 180)"),
    ("width: 16.5\n  height: 12", "camera.width must be a whole number"),
    ("width: true\n  height: 12", "got true"),
    ("height: 12", "camera.width is missing"),
]


@pytest.mark.parametrize("camera, fragment", CAMERA_CASES)
def test_camera_values_are_validated_on_read(ds, camera, fragment):
    (ds / "dataset.yaml").write_text(f"name: ds\ncamera:\n  {camera}\n")
    with pytest.raises(DatasetError, match=re.escape(fragment)):
        Dataset.read(ds)


@pytest.mark.parametrize("command", [
    ["datasets", "info", "DS"],
    ["build-memory", "DS", "-o", "OUT", "--representation", "raw"],
    ["analyze", "rotation", "DS", "-o", "OUT", "--representations", "hsv"],
    ["simulate", "homing", "DS", "--route", "straight", "-o", "OUT", "--representations", "raw"],
])
@pytest.mark.parametrize("camera, fragment", [CAMERA_CASES[0], CAMERA_CASES[1], CAMERA_CASES[3]])
def test_every_command_refuses_a_bad_camera(cli, tmp_path, ds, command, camera, fragment):
    (ds / "dataset.yaml").write_text(f"name: ds\ncamera:\n  {camera}\n")
    out = tmp_path / "out"
    refused(cli(*[str(ds) if a == "DS" else str(out) if a == "OUT" else a for a in command]),
            "dataset.yaml", fragment)
    assert only(tmp_path, "ds")


def test_camera_as_written_reads_back(tmp_path):
    # Whole-number floats (MATLAB, YAML written by hand) are whole numbers; an empty hfov is unknown.
    ds = make_dataset(tmp_path / "ds")
    (ds / "dataset.yaml").write_text("camera:\n  width: 16.0\n  height: 12\n  hfov_deg:\n")
    d = Dataset.read(ds)
    assert d.meta["camera"] == {"width": 16, "height": 12, "hfov_deg": None}
    assert d.camera == Camera(16, 12, 90.0)  # unknown field of view: the documented 90° default


@pytest.mark.parametrize("value", ["-1", "1e30", "99999999999999999999999", "inf", "2.5"])
def test_frame_index_must_be_a_frame_number(ds, value):
    edit_cell(ds, 2, "index", value)
    with pytest.raises(DatasetError, match=rf"row 2, column 'index': '{re.escape(value)}' is not a frame number"):
        Dataset.read(ds)


def test_frame_index_up_to_the_documented_limit(ds):
    from famcli.dataset import MAX_INDEX

    edit_cell(ds, 2, "index", str(MAX_INDEX))
    assert Dataset.read(ds).frames["index"].iloc[1] == 2**53 - 1
    edit_cell(ds, 2, "index", str(MAX_INDEX + 1))
    with pytest.raises(DatasetError, match="row 2, column 'index'"):
        Dataset.read(ds)


def test_datasets_info_notices_missing_frame_files(cli, ds):
    files = sorted((ds / "frames").iterdir())
    for f in files[3:6]:
        f.unlink()
    # frames.csv lists the frames in order; the fourth row is the first one missing.
    refused(cli("datasets", "info", ds), "row 4, column 'file'", "does not exist",
            "2 more of the 20 frames are missing too")


# -- 11. files that are not videos; FFmpeg's own lines; numbers in messages ------------------------------


def test_still_image_renamed_as_video_is_refused(cli, tmp_path):
    fake = tmp_path / "turn.mp4"
    ok, buf = cv2.imencode(".png", _image(1))
    fake.write_bytes(buf.tobytes())
    refused(cli("extract", "video", fake, "-o", tmp_path / "out"), "turn.mp4 is a PNG still image, not a video")
    ok, buf = cv2.imencode(".jpg", _image(2))
    fake.write_bytes(buf.tobytes())
    refused(cli("extract", "video", fake, "-o", tmp_path / "out"), "is a JPEG still image")
    assert only(tmp_path, "turn.mp4")


def test_ffmpeg_lines_never_precede_the_error(tmp_path):
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    p = run_process("extract", "video", junk, "-o", tmp_path / "out")
    assert p.returncode == 1
    # One line only: famcli's, quoting what FFmpeg said instead of letting it print first.
    assert len(_lines(p.stderr)) == 1, p.stderr
    assert p.stderr.startswith("Error: cannot open") and "(FFmpeg: " in p.stderr, p.stderr
    assert only(tmp_path, "junk.mp4")


def test_truncated_video_warns_once_in_famcli_words(shared, tmp_path):
    # The real Bebop MJPEG AVI cut after 3000 bytes: its header announces 97 frames, one decodes, and FFmpeg
    # complains about the cut frame ("overread") on its own stderr.
    cut = tmp_path / "cut.avi"
    cut.write_bytes(shared("bebop-cyberzoo/Bebop_color_movinghand.avi").read_bytes()[:3000])
    p = run_process("extract", "video", cut, "-o", tmp_path / "out")
    assert p.returncode == 0, p.stderr
    lines = _lines(p.stderr)
    # Only famcli's warning, quoting FFmpeg: no "[mjpeg @ 0x…]" line of FFmpeg's own.
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("Warning: ") and "decoded 1 of the 97 frames" in lines[0], p.stderr
    assert "(FFmpeg: " in lines[0] and not any("@ 0x" in line for line in lines)


def test_frames_of_different_sizes_are_listed_as_sizes(cli, tmp_path):
    ds = tmp_path / "ds"
    with DatasetWriter(ds) as w:
        w.add(_image(0, (16, 12)), sequence="s")
        w.add(_image(1, (8, 6)), sequence="s")
    r = cli("build-memory", ds, "-o", tmp_path / "m.npz", "--representation", "hsv")
    line = refused(r, "frames differ in size (8x6, 16x12 pixels)")
    assert "np." not in line and "(12, 16, 3)" not in line
    assert only(tmp_path, "ds")


def test_number_messages_show_numbers():
    from famcli.dataset import _show

    assert [_show(v) for v in (np.float64("nan"), np.float64(2.5), np.int64(7), "abc", True, [1])] == \
        ["nan", "2.5", "7", "'abc'", "true", "list"]


# -- 12. recorded-world homing refuses routes it cannot fly ----------------------------------------------


def test_recorded_world_refuses_a_route_outside_the_recorded_area(cli, tmp_path, ds):
    (tmp_path / "far.csv").write_text("x,y\n10,10\n12,10\n14,10\n")
    r = cli("simulate", "homing", ds, "--route", tmp_path / "far.csv", "-o", tmp_path / "out",
            "--representations", "raw")
    # Nearest place to (10, 10) is p4 at (2, 2): √(8² + 8²) = 11.31 m; the limit is the places' median
    # nearest-neighbour spacing, 1 m (four at 1 m, p4 at √2 m).
    refused(r, "the route leaves the recorded area", "point 0 at (10.00, 10.00) m is 11.31 m",
            "p4 at (2.00, 2.00) m", "farther than the 1.00 m", "3 of its 3 points")
    assert only(tmp_path, "ds", "far.csv")


def test_recorded_world_route_partly_outside_names_the_first_point(cli, tmp_path, ds):
    (tmp_path / "r.csv").write_text("x,y\n0,0\n1,0\n3.5,0\n")
    r = cli("simulate", "homing", ds, "--route", tmp_path / "r.csv", "-o", tmp_path / "out",
            "--representations", "raw", "--max-lookup-m", "2")
    # (3.5, 0) to p4 (2, 2): √(1.5² + 2²) = 2.50 m, to p1 (1, 0): 2.50 m as well; the first such place wins.
    refused(r, "point 2 at (3.50, 0.00) m is 2.50 m", "farther than the 2.00 m", "1 of its 3 points")


@pytest.mark.parametrize("world", ["DS", "photo-room"])
def test_route_that_does_not_reach_beyond_the_stop_radius(cli, tmp_path, ds, world):
    r = cli("simulate", "homing", str(ds) if world == "DS" else world, "--route", "straight",
            "--route-length-m", "0.2", "-o", tmp_path / "out", "--representations", "raw")
    # A straight 0.2 m route starts 0.2 m from home: inside the 0.5 m stop radius, success without a step.
    refused(r, "is 0.20 m from home", "within --stop-radius-m 0.5 m", "without a step")
    assert only(tmp_path, "ds")


def test_start_offset_that_lands_on_home_is_refused(cli, tmp_path):
    r = cli("simulate", "homing", "photo-room", "--route", "straight", "--route-length-m", "2", "--home", "0,0",
            "--start-offset", "-2,0.1", "-o", tmp_path / "out", "--representations", "raw")
    # Far end (2, 0) moved by (−2, 0.1): (0, 0.1), 0.10 m from home.
    refused(r, "the start (0.00, 0.10) m", "is 0.10 m from home (0.00, 0.00) m")


# -- 13. the developer's list -------------------------------------------------------------------------


@pytest.mark.parametrize("pitch", ["90.5", "-91", "180"])
def test_pitch_is_limited_to_a_quarter_turn(cli, tmp_path, pitch):
    pano = write_panorama(tmp_path / "pano.png")
    refused(cli("extract", "panorama", pano, "-o", tmp_path / "out", "--pitch", pitch),
            "--pitch must be in [-90, 90] degrees")
    assert only(tmp_path, "pano.png")


def test_pitch_at_the_limit_looks_straight_down(cli, tmp_path):
    pano = tmp_path / "pano.png"
    img = np.zeros((32, 64, 3), np.uint8)
    img[16:] = (0, 0, 255)  # lower half red (BGR): the ground
    cv2.imwrite(str(pano), img)
    r = cli("--quiet", "extract", "panorama", pano, "-o", tmp_path / "out", "--pitch", "90", "--step", "90",
            "--size", "16x16", "--hfov", "60")
    assert r.exit_code == 0, r.stderr
    view = Dataset.read(tmp_path / "out").read_image(0)
    assert (view[..., 0] > 200).all() and (view[..., 2] < 50).all()  # all ground, nothing of the sky


def test_panorama_ratio_checked_for_every_file_before_cutting(cli, tmp_path, monkeypatch):
    good = write_panorama(tmp_path / "good.png", (64, 32))
    bad = write_panorama(tmp_path / "bad.png", (64, 40))

    def no_cutting(*args, **kwargs):
        raise AssertionError("a view was cut before every panorama was checked")

    monkeypatch.setattr("famcli.sources.panorama.PanoramaCutter", no_cutting)
    refused(cli("extract", "panorama", good, bad, "-o", tmp_path / "out"),
            "bad.png is 64x40 pixels", "twice as wide as it is high")
    assert only(tmp_path, "good.png", "bad.png")


def test_panorama_size_from_headers_matches_the_decoded_size(shared, tmp_path):
    from famcli.sources.panorama import panorama_size, read_panorama

    for path in (shared("polyhaven-hdri/lebombo_1k.hdr"), shared("pannellum-jordan-pond/examplepano.jpg"),
                 write_panorama(tmp_path / "p.png", (40, 20))):
        h, w = read_panorama(path, check_ratio=False).shape[:2]
        assert panorama_size(path) == (w, h)


@pytest.fixture
def raw_memory(cli, tmp_path, ds):
    mem = tmp_path / "m.npz"
    r = cli("--quiet", "build-memory", ds, "-o", mem, "--representation", "raw", "--size", "8x6")
    assert r.exit_code == 0, r.stderr
    return mem


def test_score_textons_with_a_memory_of_other_vectors_is_an_error(cli, tmp_path, ds, raw_memory):
    dictionary = tmp_path / "textons.npz"
    dictionary.write_bytes(b"not looked at")
    refused(cli("score", raw_memory, ds, "-o", tmp_path / "s.csv", "--textons", dictionary),
            "--textons applies to a memory of texton vectors", "holds raw vectors")
    assert only(tmp_path, "ds", "m.npz", "textons.npz")


def test_score_compares_the_memory_with_the_views_frames(cli, tmp_path, ds, raw_memory):
    square = make_dataset(tmp_path / "square", size=(12, 12))
    refused(cli("score", raw_memory, square, "-o", tmp_path / "s.csv"),
            "built from 16x12-pixel frames", "are 12x12", "another aspect ratio")
    assert only(tmp_path, "ds", "m.npz", "square")
    # Same aspect ratio, twice the size: scored, with a note.
    big = make_dataset(tmp_path / "big", size=(32, 24))
    r = cli("score", raw_memory, big, "-o", tmp_path / "s.csv")
    assert r.exit_code == 0, r.stderr
    assert "built from 16x12-pixel frames, the frames of" in r.stderr and "32x24" in r.stderr


@pytest.fixture
def no_encoding(monkeypatch):
    """Fail the test if representations are built (textons trained, frames encoded)."""
    def boom(*args, **kwargs):
        raise AssertionError("representations were built before the options were checked")

    monkeypatch.setattr("famcli.analysis.build_models", boom)


@pytest.mark.parametrize("args, words", [
    # (the step is inferred from the dataset: its turns have a frame every 90°)
    (["rotation", "--smoothing-spans", "0,400"], ["a span of 400° is wider than the full turn (4 headings of 90°)"]),
    # 360° on a 90° grid: a window of 4 samples, even, so 5 taps (half-weight ends) > 4 headings.
    (["rotation", "--step", "90", "--smoothing-spans", "360"], ["360° is wider than the full turn (4 headings"]),
    (["rotation", "--smoothing-spans", "nan"], ["--smoothing-spans", "not a finite number"]),
    (["rotation", "--example-place", "nowhere"], ["--example-place 'nowhere' is not a place"]),
    (["translation", "--heading-tolerance", "-1"], ["--heading-tolerance must be in [0, 180] degrees, got -1"]),
    (["translation", "--heading-tolerance", "200"], ["--heading-tolerance must be in [0, 180]"]),
    (["translation"], ["frames face several headings"]),
    (["translation", "--heading", "45", "--heading-tolerance", "10"], ["fewer than two places with a view"]),
])
def test_analyze_options_checked_before_encoding(cli, tmp_path, ds, no_encoding, args, words):
    r = cli("analyze", args[0], ds, "-o", tmp_path / "out", "--representations", "raw,textons", *args[1:])
    refused(r, *words)
    assert only(tmp_path, "ds")


def test_widest_smoothing_span_is_allowed(cli, tmp_path, ds):
    # 270° on a 90° grid: 3 taps of 4 headings, the widest window that fits; the run completes.
    r = cli("--quiet", "analyze", "rotation", ds, "-o", tmp_path / "o2", "--representations", "hsv", "--step", "90",
            "--smoothing-spans", "0,270")
    assert r.exit_code == 0, r.stderr


# -- the library names its own parameters; the CLI says the options ------------------------------------


def test_library_errors_name_library_parameters(tmp_path):
    from famcli.sources.panorama import extract_panoramas
    from famcli.sources.video_extract import extract_videos

    video = write_video(tmp_path / "v.avi")
    with pytest.raises(ParameterError) as err:
        extract_videos([video], tmp_path / "out", start_s=5.0, end_s=3.0)
    assert err.value.param == "end_s" and str(err.value) == "end_s (3 s) is before start_s (5 s)"
    with pytest.raises(ParameterError) as err:
        extract_videos([video], tmp_path / "out", place="p")
    assert err.value.param == "place" and "--" not in str(err.value)
    with pytest.raises(ParameterError) as err:
        extract_panoramas([write_panorama(tmp_path / "p.png")], tmp_path / "out", pitch_deg=float("nan"))
    assert err.value.param == "pitch_deg"
    assert isinstance(err.value, (InputError, ValueError))  # caught as either by library users
    assert only(tmp_path, "v.avi", "p.png")


def test_cli_maps_library_parameters_to_its_options(cli, tmp_path):
    video = write_video(tmp_path / "v.avi")
    refused(cli("extract", "video", video, "-o", tmp_path / "out", "--start", "5", "--end", "3"),
            "Error: --end (3 s) is before --start (5 s)")
    refused(cli("extract", "video", video, "-o", tmp_path / "out", "--place", "p"),
            "Error: --place needs --at X,Y, the position of that place in metres")
    refused(cli("extract", "video", video, "-o", tmp_path / "out", "--start", "4"),
            "no frames from --start 4 s to the end (the video lasts 1.000 s)")


def _command(*names: str) -> click.Command:
    """A command whose option for library parameter ``start_s`` is ``--start``, ``stop_radius_m`` ``--stop-radius-m``."""
    return click.Command("c", params=[click.Option([f"--{n.removesuffix('_s').replace('_', '-')}", n]) for n in names])


@pytest.mark.parametrize("message, param, expected", [
    ("end_s (3 s) is before start_s (5 s)", "end_s", "--end (3 s) is before --start (5 s)"),
    ("`place` needs `at` X,Y", "place", "--place needs --at X,Y"),
    ("every must be at least 1 at every step", "every", "--every must be at least 1 at every step"),
    ("`image` must be uint8", "image", "image must be uint8"),
    ("the start is 0.2 m from home, within stop_radius_m 0.5 m", "stop_radius_m",
     "the start is 0.2 m from home, within --stop-radius-m 0.5 m"),
    ("`every` must be at least 1", "every", "--every must be at least 1"),  # "at" is an option too
])
def test_option_message_by_hand(message, param, expected):
    from famcli.cli.lazy import option_message

    cmd = _command("start_s", "end_s", "place", "at", "every", "stop_radius_m")
    assert option_message(message, param, cmd) == expected


OWNED = ["dataset.py", "camera.py", "sources/video.py", "sources/bag.py", "sources/panorama.py",
         "sources/images.py", "worlds/recorded.py"]


@pytest.mark.parametrize("module", OWNED)
def test_no_raise_names_a_flag_or_is_a_bare_value_error(module):
    tree = ast.parse((ROOT / "famcli" / module).read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call):
            assert getattr(node.exc.func, "id", None) not in ("ValueError", "TypeError"), (module, node.lineno)
            for s in ast.walk(node.exc):
                if isinstance(s, ast.Constant) and isinstance(s.value, str):
                    assert not re.search(r"--[a-z][a-z-]+", s.value), (module, node.lineno, s.value)


# -- found by trying: adversarial files ----------------------------------------------------------------


def test_frames_csv_column_named_twice(ds):
    text = (ds / "frames.csv").read_text().splitlines()
    text[0] += ",x"
    (ds / "frames.csv").write_text("\n".join([text[0]] + [l + ",9" for l in text[1:]]) + "\n")
    with pytest.raises(DatasetError, match=r"header column 12: 'x' is named twice"):
        Dataset.read(ds)


def test_frames_csv_from_a_spreadsheet_reads(ds):
    # Excel writes a byte-order mark, CRLF line ends and, by hand, spaces after the commas of the header.
    lines = (ds / "frames.csv").read_text().splitlines()
    lines[0] = ", ".join(lines[0].split(","))
    (ds / "frames.csv").write_bytes(("\ufeff" + "\r\n".join(lines) + "\r\n").encode("utf-8"))
    d = Dataset.read(ds)
    assert len(d) == 20 and d.places() == ["p0", "p1", "p2", "p3", "p4"]
    assert d.frames["x"].tolist()[4:8] == [1.0] * 4 and d.frames["file"].iloc[0] == "frames/s0_000000.png"


def test_extract_video_far_above_the_video_rate_terminates(cli, tmp_path):
    # --fps 1e6 on a 10 fps video selects every frame once (it looped over a million grid points per frame
    # before; 1e300 never ended); above the documented cap it is an error.
    video = write_video(tmp_path / "v.avi", n=6)
    r = cli("--quiet", "extract", "video", video, "-o", tmp_path / "out", "--fps", "1e6")
    assert r.exit_code == 0, r.stderr
    assert Dataset.read(tmp_path / "out").frames["index"].tolist() == [0, 1, 2, 3, 4, 5]
    refused(cli("extract", "video", video, "-o", tmp_path / "o2", "--fps", "1e300"),
            "--fps must be a positive number of frames per second up to 1e+06")


def test_streaming_grid_selection_matches_the_reference(tmp_path):
    from famcli.sources.video import iter_video_frames, select_nearest_grid

    video = write_video(tmp_path / "v.avi", n=30, fps=10.0)
    times = [t for _, t, _ in iter_video_frames(video)]
    for rate in (0.7, 3.0, 4.0, 10.0, 25.0):
        got = [i for i, _, _ in iter_video_frames(video, fps=rate)]
        assert got == select_nearest_grid(np.array(times), rate).tolist(), rate
    # Far above the video's rate every frame is nearest to some grid point: all 30, once each.
    assert [i for i, _, _ in iter_video_frames(video, fps=1e5)] == list(range(30))


def test_unreadable_panorama_fails_before_the_first_view(cli, tmp_path, monkeypatch):
    good = write_panorama(tmp_path / "good.png")
    (tmp_path / "empty.hdr").write_bytes(b"")
    monkeypatch.setattr("famcli.sources.panorama.PanoramaCutter",
                        lambda *a, **k: (_ for _ in ()).throw(AssertionError("cut before checking")))
    refused(cli("extract", "panorama", good, tmp_path / "empty.hdr", "-o", tmp_path / "out"),
            "cannot read panorama", "empty.hdr")
    assert only(tmp_path, "good.png", "empty.hdr")


def test_bag_topic_that_changes_image_size_needs_a_size(cli, tmp_path):
    from famcli.sources.bag_writer import write_image_bag

    frames = [(0.0, _image(0, (16, 12))), (0.1, _image(1, (16, 12))), (0.2, _image(2, (8, 6)))]
    bag = write_image_bag(tmp_path / "b", frames)
    refused(cli("extract", "bag", bag, "-o", tmp_path / "out", "--topic", "/camera/image"),
            "has a 8x6 image", "after 16x12 ones", "give a --size WxH")
    assert only(tmp_path, "b")
    r = cli("--quiet", "extract", "bag", bag, "-o", tmp_path / "out", "--topic", "/camera/image", "--size", "8x6")
    assert r.exit_code == 0, r.stderr
    assert {Dataset.read(tmp_path / "out").read_image(i).shape for i in range(3)} == {(6, 8, 3)}


def test_resize_that_stretches_the_frames_warns(cli, tmp_path):
    video = write_video(tmp_path / "v.avi", n=3, size=(32, 24))
    r = cli("--quiet", "extract", "video", video, "-o", tmp_path / "a", "--size", "16x16")
    assert r.exit_code == 0, r.stderr
    # 32/24 = 1.33 → 16/16 = 1: one warning, even with --quiet (it says the output is distorted).
    assert _lines(r.stderr) == ["Warning: v.avi: resizing 32x24 frames to 16x16 changes the aspect ratio "
                                "(1.33 to 1): the frames are stretched"]
    r = cli("--quiet", "extract", "video", video, "-o", tmp_path / "b", "--size", "16x12")
    assert r.exit_code == 0 and r.stderr == ""


def test_aspect_change_tolerance():
    from famcli.sources import aspect_change

    assert aspect_change((640, 480), (64, 48)) is None
    assert aspect_change((640, 480), (64, 36)) is not None  # 4:3 → 16:9
    assert aspect_change((1920, 1080), (64, 36)) is None
    # The rule is 2 %: 1.9 % passes, 2.1 % does not; 64x32 (2:1) to 64x36 (16:9) is 11 % off.
    assert aspect_change((1000, 1000), (1019, 1000)) is None and aspect_change((1000, 1000), (1021, 1000))
    assert "64x32" in aspect_change((64, 32), (64, 36)) and "64x36" in aspect_change((64, 32), (64, 36))
    assert aspect_change((128, 72), (64, 36)) is None


def test_huge_start_heading_keeps_the_turn(cli, tmp_path):
    # 10,000 turns + 90°: the first frame faces 90°, four frames of one ccw turn 90° apart. 1e308 wraps exactly
    # too (fmod), instead of swallowing the 90° steps in rounding.
    video = write_video(tmp_path / "v.avi", n=4)
    for start, first in (("3600090", 90.0), ("1e308", math.fmod(1e308, 360.0))):
        out = tmp_path / f"out{first:.0f}"
        r = cli("--quiet", "extract", "video", video, "-o", out, "--rotation", "--start-heading", start)
        assert r.exit_code == 0, r.stderr
        got = Dataset.read(out).frames["heading_deg"].to_numpy()
        np.testing.assert_allclose(got, [(first + 90.0 * k) % 360.0 for k in range(4)], atol=1e-9)


def test_bag_image_without_pixels(cli, tmp_path):
    # A 0x0 sensor_msgs/Image crashed OpenCV's colour conversion (an internal error) before.
    from famcli.sources.bag_writer import write_image_bag

    bag = write_image_bag(tmp_path / "b", [(0.0, np.zeros((0, 0, 3), np.uint8))])
    refused(cli("extract", "bag", bag, "-o", tmp_path / "out", "--topic", "/camera/image"),
            "topic /camera/image: an Image of 0x0 pixels has no pixels to extract")
    assert only(tmp_path, "b")


def test_writer_refuses_an_image_without_pixels(tmp_path):
    with pytest.raises(ParameterError, match="image must be .* with pixels, got 0x5x3"):
        with DatasetWriter(tmp_path / "ds") as w:
            w.add(np.zeros((0, 5, 3), np.uint8), sequence="s")
    assert only(tmp_path)


def test_one_image_under_two_spellings_is_listed_twice(ds):
    edit_cell(ds, 2, "file", "frames/./s0_000000.png")  # row 1 names frames/s0_000000.png
    with pytest.raises(DatasetError, match=r"row 2, column 'file': 'frames/./s0_000000.png' is listed twice"):
        Dataset.read(ds)


@pytest.mark.parametrize("text, fragment", [
    ("file,x,y,x\nim0.png,0,0,5\n", "poses.csv: the header names column 'x' twice"),
    ("file,x,y\nim0.png,0,0,5\n", "poses.csv: row 1 has more fields than the header names"),
])
def test_poses_csv_header_and_rows(cli, tmp_path, text, fragment):
    folder = tmp_path / "imgs"
    folder.mkdir()
    cv2.imwrite(str(folder / "im0.png"), _image(0))
    (tmp_path / "poses.csv").write_text(text)
    refused(cli("extract", "images", folder, "-o", tmp_path / "out", "--poses", tmp_path / "poses.csv"), fragment)
    assert only(tmp_path, "imgs", "poses.csv")
