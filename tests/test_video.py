"""Video extraction: real Bebop MJPEG, VideoWriter-made videos of known content, selections, rotation labels, errors."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from conftest import assert_user_error
from famcli.dataset import Dataset
from famcli.sources.video import iter_video_frames, select_nearest_grid, video_info
from famcli.sources.video_extract import extract_videos, rotation_headings_deg

BEBOP = "bebop-cyberzoo/Bebop_color_movinghand.avi"
N_SYN, FPS_SYN, W_SYN, H_SYN = 30, 10.0, 160, 120


def _level(k: int) -> int:
    return 20 + 7 * k


def _write_video(path: Path, fourcc: str, n: int = N_SYN, fps: float = FPS_SYN) -> Path:
    """Frame k: uniform grey 20 + 7k with a white 4-pixel bar at columns 4k … 4k+3."""
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (W_SYN, H_SYN))
    assert w.isOpened()
    for k in range(n):
        f = np.full((H_SYN, W_SYN, 3), _level(k), np.uint8)
        f[:, 4 * k : 4 * k + 4] = 255
        w.write(f)
    w.release()
    return path


def _frame_number(img: np.ndarray) -> int:
    """Which synthetic frame this is, from its grey level (right of every bar), rounded to the nearest level."""
    level = float(img[:, 130:].mean())
    k = int(round((level - 20) / 7))
    assert abs(level - _level(k)) < 3.5, level
    return k


@pytest.fixture(scope="module")
def videos(tmp_path_factory):
    d = tmp_path_factory.mktemp("videos")
    return {"avi": _write_video(d / "syn.avi", "MJPG"), "mp4": _write_video(d / "syn.mp4", "mp4v")}


def _plain_decode(path) -> tuple[list[np.ndarray], list[float]]:
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    frames, times = [], []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
        times.append(cap.get(cv2.CAP_PROP_POS_MSEC) / 1000.0)
    return frames, times


# -- real data ----------------------------------------------------------------------------------

def test_bebop_all_frames_times_and_pixels(shared, tmp_path):
    src = shared(BEBOP)
    info = video_info(src)
    assert (info["width"], info["height"], info["frame_count"], info["codec"]) == (240, 520, 97, "MJPG")
    assert abs(info["fps"] - 17.64) < 0.01
    out = extract_videos([src], tmp_path / "ds")
    ds = Dataset.read(out)
    assert len(ds) == 97
    np.testing.assert_array_equal(ds.frames["index"], np.arange(97))
    np.testing.assert_allclose(ds.frames["t"], np.arange(97) / info["fps"], atol=1e-3)
    assert set(ds.frames["sequence"]) == {"Bebop_color_movinghand"} and set(ds.frames["place"]) == {""}
    assert np.isnan(ds.frames["heading_deg"]).all()
    ref, _ = _plain_decode(src)
    assert len(ref) == 97
    for i in range(97):  # PNG is lossless: exactly OpenCV's own decode
        np.testing.assert_array_equal(ds.read_image(i), cv2.cvtColor(ref[i], cv2.COLOR_BGR2RGB))
    run = json.loads((out / "run.json").read_text())
    assert run["videos"][src.name] == {"decoded": 97, "announced": 97, "selected": 97, "fps": info["fps"]}


def test_bebop_fps_selection_matches_brute_force(shared):
    src = shared(BEBOP)
    _, times = _plain_decode(src)
    for rate in (5.0, 17.64, 40.0):
        got = [i for i, _, _ in iter_video_frames(src, fps=rate)]
        # brute force: for each grid time the nearest frame, each frame once
        grid = np.arange(0, times[-1] + 1e-9, 1 / rate)
        want = sorted({int(np.argmin(np.abs(np.array(times) - g))) for g in grid})
        assert got == want, rate
        assert got == select_nearest_grid(np.array(times), rate).tolist()
    assert len([1 for _ in iter_video_frames(src, fps=40.0)]) == 97  # above the video's rate: every frame once


def test_bebop_gray_and_size(shared, tmp_path):
    src = shared(BEBOP)
    ds = Dataset.read(extract_videos([src], tmp_path / "ds", gray=True, size=(60, 130), every=10))
    ref, _ = _plain_decode(src)
    assert len(ds) == 10 and list(ds.frames["index"]) == list(range(0, 97, 10))
    for i, k in enumerate(range(0, 97, 10)):
        img = ds.read_image(i, gray=True)
        want = cv2.resize(cv2.cvtColor(ref[k], cv2.COLOR_BGR2GRAY), (60, 130), interpolation=cv2.INTER_AREA)
        np.testing.assert_array_equal(img, want)
    assert ds.meta["camera"]["width"] == 60 and ds.meta["camera"]["height"] == 130


def test_truncated_bebop_extracts_prefix_with_warning(shared, tmp_path, cli):
    data = shared(BEBOP).read_bytes()
    trunc = tmp_path / "trunc.avi"
    trunc.write_bytes(data[:100_000])
    ref, _ = _plain_decode(trunc)
    assert 1 < len(ref) < 97
    r = cli("--quiet", "extract", "video", trunc, "-o", tmp_path / "ds")
    assert r.exit_code == 0, r.stderr
    assert f"decoded {len(ref)} of the 97 frames" in r.stderr and "Warning:" in r.stderr
    ds = Dataset.read(tmp_path / "ds")
    assert len(ds) == len(ref)
    np.testing.assert_array_equal(ds.read_image(0), cv2.cvtColor(ref[0], cv2.COLOR_BGR2RGB))


# -- synthetic videos of known content ----------------------------------------------------------

@pytest.mark.parametrize("kind", ["avi", "mp4"])
def test_synthetic_content_and_times(videos, kind):
    frames = list(iter_video_frames(videos[kind]))
    assert [i for i, _, _ in frames] == list(range(N_SYN))
    np.testing.assert_allclose([t for _, t, _ in frames], np.arange(N_SYN) / FPS_SYN, atol=1e-6)
    for k, _, img in frames:
        assert img.shape == (H_SYN, W_SYN, 3)
        assert _frame_number(img) == k
        excess = img[H_SYN // 2, :, 1].astype(float) - _level(k)
        cols = np.flatnonzero(excess > (255 - _level(k)) / 2)
        # the white bar is where frame k put it: columns 4k … 4k+3, centre 4k + 1.5 (codec ringing aside)
        assert abs(cols.mean() - (4 * k + 1.5)) <= 0.5 and len(cols) in (3, 4, 5), (k, cols)


@pytest.mark.parametrize("kind", ["avi", "mp4"])
def test_selections(videos, kind):
    path = videos[kind]

    def picked(**kw):
        out = [(i, _frame_number(img)) for i, _, img in iter_video_frames(path, **kw)]
        assert all(i == k for i, k in out)  # the index is the frame actually decoded there
        return [i for i, _ in out]

    assert picked(every=3) == list(range(0, 30, 3))
    # 1/3 s grid on a 10 fps video: nearest frames round(10 j / 3) = 0, 3, 7, 10, 13, 17, 20, 23, 27
    assert picked(fps=3.0) == [0, 3, 7, 10, 13, 17, 20, 23, 27]
    assert picked(start_s=1.0, end_s=2.0) == list(range(10, 21))
    assert picked(start_s=1.05, end_s=1.95) == list(range(11, 20))
    assert picked(start_s=1.0, end_s=2.0, every=4) == [10, 14, 18]
    assert picked(start_s=2.5) == list(range(25, 30))


def test_rotation_headings_hand_computed(videos, tmp_path):
    # 30 frames at 10 fps over the whole video: heading = 360·t/(2.9 + 0.1) = 12·k
    ds = Dataset.read(extract_videos([videos["avi"]], tmp_path / "a", rotation=True))
    np.testing.assert_allclose(ds.frames["heading_deg"], 12.0 * np.arange(30), atol=1e-6)
    assert set(ds.frames["place"]) == {"syn"}
    # every 3rd frame of the same turn: the turn still spans the video
    ds = Dataset.read(extract_videos([videos["avi"]], tmp_path / "b", rotation=True, every=3))
    np.testing.assert_allclose(ds.frames["heading_deg"], 36.0 * np.arange(10), atol=1e-6)
    # the span 1.0 … 2.0 s (frames 10 … 20), clockwise from 90°: 90 − 360·(k − 10)/11
    ds = Dataset.read(extract_videos([videos["mp4"]], tmp_path / "c", rotation=True, start_s=1.0, end_s=2.0,
                                     start_heading_deg=90.0, direction="cw", place="p7", at=(2.0, -1.0)))
    k = np.arange(10, 21)
    np.testing.assert_allclose(ds.frames["heading_deg"], np.mod(90.0 - 360.0 * (k - 10) / 11, 360.0), atol=1e-6)
    assert set(ds.frames["place"]) == {"p7"}
    np.testing.assert_allclose(ds.frames[["x", "y"]].to_numpy(), np.tile([2.0, -1.0], (11, 1)))
    # the formula itself, n frames at t_k = k/f: 360 k / n
    np.testing.assert_allclose(rotation_headings_deg(np.arange(8) / 4.0, 0.0, 7 / 4.0, 0.25), 45.0 * np.arange(8))


def test_several_videos_on_a_grid_one_dataset(tmp_path, cli):
    names = ["turn_0_0", "turn_0_1", "turn_1_0"]
    for n in names:
        _write_video(tmp_path / f"{n}.avi", "MJPG", n=12, fps=6.0)
    (tmp_path / "placements.csv").write_text(
        "video,place,x,y,z,start_heading_deg\n"
        "turn_0_0.avi,p00,0,0,1.0,\n"
        "turn_0_1,p01,0,1.5,1.0,180\n"
        "turn_1_0.avi,p10,1.5,0,,\n"
    )
    r = cli("--quiet", "extract", "video", *[tmp_path / f"{n}.avi" for n in names], "-o", tmp_path / "grid",
            "--rotation", "--placements", tmp_path / "placements.csv", "--size", "40x30", "--jpeg")
    assert r.exit_code == 0, r.stderr
    ds = Dataset.read(tmp_path / "grid")
    assert len(ds) == 36 and ds.sequences() == names and ds.places() == ["p00", "p01", "p10"]
    assert all(f.endswith(".jpg") for f in ds.frames["file"])
    f = ds.frames
    np.testing.assert_allclose(f.loc[f.place == "p00", "heading_deg"], 30.0 * np.arange(12), atol=1e-6)
    np.testing.assert_allclose(f.loc[f.place == "p01", "heading_deg"], np.mod(180 + 30.0 * np.arange(12), 360), atol=1e-6)
    np.testing.assert_allclose(f.loc[f.place == "p01", ["x", "y", "z"]].to_numpy(), np.tile([0, 1.5, 1.0], (12, 1)))
    assert np.isnan(f.loc[f.place == "p10", "z"]).all()
    assert ds.read_image(0).shape == (30, 40, 3)


# -- bad input ----------------------------------------------------------------------------------

def _only(tmp_path, *names):
    return sorted(p.name for p in tmp_path.iterdir()) == sorted(names)


def test_not_a_video(tmp_path, cli):
    (tmp_path / "notes.txt").write_text("hello " * 500)
    (tmp_path / "noise.mp4").write_bytes(np.random.default_rng(0).integers(0, 256, 20000, dtype=np.uint8).tobytes())
    cv2.imwrite(str(tmp_path / "still.png"), np.zeros((8, 8, 3), np.uint8))
    assert_user_error(cli("extract", "video", tmp_path / "notes.txt", "-o", tmp_path / "ds"), "notes.txt", "not a video")
    assert_user_error(cli("extract", "video", tmp_path / "noise.mp4", "-o", tmp_path / "ds"), "noise.mp4", "cannot open")
    assert_user_error(cli("extract", "video", tmp_path / "still.png", "-o", tmp_path / "ds"), "still image")
    assert_user_error(cli("extract", "video", tmp_path / "gone.avi", "-o", tmp_path / "ds"), "gone.avi", "not found")
    assert _only(tmp_path, "notes.txt", "noise.mp4", "still.png")


def test_corrupt_video_with_no_decodable_frame(shared, tmp_path, cli):
    data = shared(BEBOP).read_bytes()
    movi = data.find(b"movi") + 4
    bad = tmp_path / "zeroed.avi"
    bad.write_bytes(data[:movi] + bytes(len(data) - movi))  # header intact, every frame zeroed
    assert _plain_decode(bad)[0] == []
    r = cli("extract", "video", bad, "-o", tmp_path / "ds")
    assert_user_error(r, "zeroed.avi", "could be decoded")
    assert _only(tmp_path, "zeroed.avi")


def test_empty_span_and_option_errors(videos, tmp_path, cli):
    v = videos["avi"]
    assert_user_error(cli("extract", "video", v, "-o", tmp_path / "ds", "--start", "10"), "no frames from --start 10 s",
                      "lasts 3.000 s")
    assert_user_error(cli("extract", "video", v, "-o", tmp_path / "ds", "--start", "2", "--end", "1"), "--end")
    assert_user_error(cli("extract", "video", v, "-o", tmp_path / "ds", "--place", "p1"), "--place needs --at")
    assert_user_error(cli("extract", "video", v, videos["mp4"], "-o", tmp_path / "ds", "--at", "0,0"), "one video")
    assert_user_error(cli("extract", "video", v, videos["mp4"], "-o", tmp_path / "ds"), "share the name 'syn'")
    assert_user_error(cli("extract", "video", v, "-o", tmp_path / "ds", "--every", "2", "--fps", "3"), "--every or --fps")
    assert_user_error(cli("extract", "video", v, "-o", tmp_path / "ds", "--at", "zero"), "X,Y")
    assert_user_error(cli("extract", "video", v, "-o", tmp_path / "ds", "--fps", "-2"), "--fps must be a positive", "got -2")
    assert_user_error(cli("extract", "video", v, "-o", tmp_path / "ds", "--rotation", "--hfov", "0"), "--hfov")
    assert _only(tmp_path)


def test_video_missing_from_placements(videos, tmp_path, cli):
    (tmp_path / "p.csv").write_text("video,place,x,y\nother.avi,p0,0,0\n")
    r = cli("extract", "video", videos["avi"], "-o", tmp_path / "ds", "--rotation", "--placements", tmp_path / "p.csv")
    assert_user_error(r, "syn.avi is not in the placements file", "other.avi")
    (tmp_path / "q.csv").write_text("place,x,y\np0,0,0\n")
    r = cli("extract", "video", videos["avi"], "-o", tmp_path / "ds", "--placements", tmp_path / "q.csv")
    assert_user_error(r, "q.csv", "'video'")
    assert _only(tmp_path, "p.csv", "q.csv")


def test_existing_output_needs_overwrite(videos, tmp_path, cli):
    out = tmp_path / "ds"
    assert cli("--quiet", "extract", "video", videos["avi"], "-o", out, "--every", "10").exit_code == 0
    before = (out / "frames.csv").read_text()
    r = cli("extract", "video", videos["mp4"], "-o", out)
    assert_user_error(r, "already exists", "--overwrite")
    assert (out / "frames.csv").read_text() == before and _only(tmp_path, "ds")
    r = cli("--quiet", "extract", "video", videos["mp4"], "-o", out, "--every", "15", "--overwrite")
    assert r.exit_code == 0 and Dataset.read(out).sequences() == ["syn"] and len(Dataset.read(out)) == 2


def test_videos_of_different_sizes_need_size(videos, tmp_path, cli):
    small = tmp_path / "small.avi"
    w = cv2.VideoWriter(str(small), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (80, 60))
    for k in range(5):
        w.write(np.full((60, 80, 3), _level(k), np.uint8))
    w.release()
    r = cli("extract", "video", videos["avi"], small, "-o", tmp_path / "ds")
    assert_user_error(r, "differ in size", "syn.avi 160x120", "small.avi 80x60", "--size")
    assert _only(tmp_path, "small.avi")
    r = cli("--quiet", "extract", "video", videos["avi"], small, "-o", tmp_path / "ds", "--size", "40x30")
    assert r.exit_code == 0, r.stderr
    ds = Dataset.read(tmp_path / "ds")
    assert len(ds) == 35 and ds.sequences() == ["syn", "small"]
    assert {ds.read_image(i).shape for i in (0, 34)} == {(30, 40, 3)}
    assert _frame_number(np.pad(ds.read_image(34), ((0, 0), (130, 0), (0, 0)), mode="edge")) == 4


# -- turning a sideways camera: --rotate (clockwise) and --flip -----------------------------------


def test_orient_frame_by_hand():
    from famcli.sources.video import orient_frame

    # 2 rows × 3 columns; clockwise by 90° the left column (1, 4) becomes the top row read right to left.
    a = np.array([[1, 2, 3], [4, 5, 6]], np.uint8)
    np.testing.assert_array_equal(orient_frame(a, 90), [[4, 1], [5, 2], [6, 3]])
    np.testing.assert_array_equal(orient_frame(a, 180), [[6, 5, 4], [3, 2, 1]])
    np.testing.assert_array_equal(orient_frame(a, 270), [[3, 6], [2, 5], [1, 4]])
    np.testing.assert_array_equal(orient_frame(a, 0, flip=True), [[3, 2, 1], [6, 5, 4]])
    np.testing.assert_array_equal(orient_frame(a, 90), np.rot90(a, k=-1))  # numpy's k=-1 is clockwise


def _corner_video(path: Path, n: int = 4) -> Path:
    """Asymmetric frames (160×120): a white 20×10 block at the top left, a grey bar down the left edge."""
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (W_SYN, H_SYN))
    for k in range(n):
        f = np.full((H_SYN, W_SYN, 3), 30 + 20 * k, np.uint8)
        f[:10, :20] = 255
        f[:, :4] = 128
        w.write(f)
    w.release()
    return path


def test_rotate_and_flip_extract(tmp_path, cli):
    video = _corner_video(tmp_path / "side.avi")
    r = cli("--quiet", "extract", "video", video, "-o", tmp_path / "plain", "--hfov", "60")
    assert r.exit_code == 0, r.stderr
    plain = Dataset.read(tmp_path / "plain")
    for args, name in ((["--rotate", "90"], "r90"), (["--rotate", "270"], "r270"), (["--flip"], "flip"),
                       (["--rotate", "90", "--flip"], "r90f")):
        r = cli("--quiet", "extract", "video", video, "-o", tmp_path / name, "--hfov", "60", *args)
        assert r.exit_code == 0, r.stderr
    turned = {n: Dataset.read(tmp_path / n) for n in ("r90", "r270", "flip", "r90f")}
    for i in range(len(plain)):
        img = plain.read_image(i)
        np.testing.assert_array_equal(turned["r90"].read_image(i), np.rot90(img, k=-1))
        np.testing.assert_array_equal(turned["r270"].read_image(i), np.rot90(img, k=1))
        np.testing.assert_array_equal(turned["flip"].read_image(i), np.fliplr(img))
        np.testing.assert_array_equal(turned["r90f"].read_image(i), np.fliplr(np.rot90(img, k=-1)))
    # Clockwise, checked by hand: the block at the top left is at the top right, the left edge's bar on top.
    r90 = turned["r90"].read_image(0).astype(int)
    assert r90.shape == (160, 120, 3)
    assert r90[6:16, -8:-2].min() > 230 and r90[6:16, 2:8].max() < 100
    assert abs(r90[1:3, 40:100].mean() - 128) < 10
    # The camera is the turned frame's: 120 wide, 160 high, the given hfov across that width.
    assert turned["r90"].meta["camera"] == {**turned["r90"].meta["camera"], "width": 120, "height": 160, "hfov_deg": 60.0}
    assert plain.meta["camera"]["width"] == 160
    run = json.loads((tmp_path / "r90f" / "run.json").read_text())
    assert run["parameters"]["rotate_deg"] == 90 and run["parameters"]["flip"] is True


def test_rotate_before_size(tmp_path, cli):
    video = _corner_video(tmp_path / "side.avi")
    r = cli("extract", "video", video, "-o", tmp_path / "small", "--rotate", "90", "--size", "60x80", "--hfov", "60")
    assert r.exit_code == 0, r.stderr
    assert "Warning" not in r.stderr  # 120×160 turned → 60×80 keeps the aspect ratio
    ds = Dataset.read(tmp_path / "small")
    assert ds.read_image(0).shape == (80, 60, 3)
    assert (ds.meta["camera"]["width"], ds.meta["camera"]["height"]) == (60, 80)
    assert ds.read_image(0)[4:8, -4:].astype(int).min() > 200  # the block went to the top right before shrinking
    res = cli("extract", "video", video, "-o", tmp_path / "bad", "--rotate", "45")
    assert_user_error(res, "--rotate", "45")
    assert not (tmp_path / "bad").exists()
