"""No silent degenerate cases (issue 13 part 3): colourless HSV, stretched resizes, unknown CSV columns,
a "rotation" that does not turn."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

import famcli.infra.progress
from conftest import assert_user_error
from famcli.camera import Camera, cut_view
from famcli.dataset import Dataset, read_image
from famcli.features import HsvHistogram, RawPixels
from famcli.sources.panorama import read_placements
from famcli.sources.video_extract import MIN_TURN_CHANGE, _thumbnail, turn_change


@pytest.fixture(autouse=True)
def _fresh_warnings():
    """Each test starts a fresh run: the once-per-run warnings have not been given yet."""
    famcli.infra.progress.set_quiet(False)


def _warnings(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith("Warning: ")]


def _write_frames(folder: Path, frames) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for i, img in enumerate(frames):
        cv2.imwrite(str(folder / f"f{i:03d}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    return folder


# -- HSV on colourless images -------------------------------------------------------------------------

def test_grey_rgb_images_give_empty_hsv_and_one_warning(capsys):
    rng = np.random.default_rng(0)
    grey = np.repeat(rng.integers(0, 256, (3, 20, 30, 1), dtype=np.uint8), 3, axis=3)  # R = G = B: S = 0
    X = HsvHistogram().encode(grey)
    assert X.shape == (3, 50) and not X.any()
    HsvHistogram().encode(grey)  # a second batch in the same run: no second warning
    warned = _warnings(capsys.readouterr().err)
    assert len(warned) == 1 and "0 % of its pixels" in warned[0] and "under 5 %" in warned[0]


def test_hsv_warns_below_five_per_cent_kept_only(capsys):
    # 100 pixels; a red pixel has S = 255. 5 red pixels keep 5 % (no warning); 4 keep 4 % (warning).
    img = np.full((1, 10, 10, 3), 128, dtype=np.uint8)
    img[0, 0, :5] = (255, 0, 0)
    assert HsvHistogram().encode(img)[0, :25].sum() == pytest.approx(1.0)
    assert _warnings(capsys.readouterr().err) == []
    img[0, 0, 4] = 128
    HsvHistogram().encode(img)
    assert "4 % of its pixels" in _warnings(capsys.readouterr().err)[0]
    # encode_windows (rotation scans) follows the same rule: columns 0-4 of 10 hold all 4 red pixels.
    famcli.infra.progress.set_quiet(False)  # a new run
    HsvHistogram().encode_windows(img[0], np.array([0]), 5)  # 4 of 50 pixels: 8 %
    assert _warnings(capsys.readouterr().err) == []
    HsvHistogram().encode_windows(img[0], np.array([5]), 5)  # 0 of 50
    assert "0 % of its pixels" in _warnings(capsys.readouterr().err)[0]


def test_memory_of_colourless_frames_is_refused(tmp_path, cli):
    rng = np.random.default_rng(1)
    frames = np.repeat(rng.integers(0, 256, (4, 36, 64, 1), dtype=np.uint8), 3, axis=3)
    _write_frames(tmp_path / "grey", frames)
    assert cli("extract", "images", tmp_path / "grey", "-o", tmp_path / "ds").exit_code == 0
    r = cli("--quiet", "build-memory", tmp_path / "ds", "-o", tmp_path / "m.npz", "--representation", "hsv")
    assert_user_error(r, "every hsv vector of the 4 frames", "empty", "no saturated colour")
    assert len(_warnings(r.stderr)) == 1  # the warning comes too, even with --quiet
    assert not (tmp_path / "m.npz").exists()
    # The same frames as raw pixels are no degenerate case.
    assert cli("build-memory", tmp_path / "ds", "-o", tmp_path / "m.npz", "--representation", "raw").exit_code == 0


# -- aspect ratio ---------------------------------------------------------------------------------------

def test_representation_resize_that_stretches_warns_once(capsys):
    raw = RawPixels((64, 36))
    raw.encode(np.zeros((2, 32, 64), dtype=np.uint8))
    raw.encode(np.zeros((1, 32, 64), dtype=np.uint8))
    warned = _warnings(capsys.readouterr().err)
    assert len(warned) == 1 and "64x32" in warned[0] and "64x36" in warned[0]
    raw.encode(np.zeros((1, 72, 128), dtype=np.uint8))  # 16:9 to 16:9
    assert _warnings(capsys.readouterr().err) == []


def test_size_width_only_keeps_the_aspect(tmp_path, cli):
    rng = np.random.default_rng(2)
    _write_frames(tmp_path / "in", rng.integers(0, 256, (2, 90, 160, 3), dtype=np.uint8))
    r = cli("extract", "images", tmp_path / "in", "-o", tmp_path / "ds", "--size", "64x")
    assert r.exit_code == 0, r.stderr
    assert _warnings(r.stderr) == []
    ds = Dataset.read(tmp_path / "ds")
    assert read_image(ds.root / ds.frames["file"].iloc[0]).shape == (36, 64, 3)  # 160 x 90 · 0.4
    r = cli("extract", "images", tmp_path / "in", "-o", tmp_path / "ds2", "--size", "64x32")
    assert r.exit_code == 0 and "160x90" in r.stderr and "64x32" in r.stderr
    assert_user_error(cli("extract", "images", tmp_path / "in", "-o", tmp_path / "ds3", "--size", "0x"), "--size")


# -- unknown CSV columns --------------------------------------------------------------------------------

def test_misspelt_placement_column_is_named(tmp_path, capsys):
    csv = tmp_path / "placements.csv"
    csv.write_text("file,place,x,y,heading_degs\npano.jpg,a,1,2,90\n")
    table = read_placements(csv)
    assert np.isnan(table["pano.jpg"]["heading_deg"])  # not read, hence the warning
    warned = _warnings(capsys.readouterr().err)
    assert len(warned) == 1 and "'heading_degs'" in warned[0]
    csv.write_text("file,place,x,y,z,heading_deg\npano.jpg,a,1,2,0,90\n")
    read_placements(csv)
    assert _warnings(capsys.readouterr().err) == []


def test_unknown_poses_column_is_named(tmp_path, cli):
    _write_frames(tmp_path / "in", np.zeros((1, 9, 16, 3), dtype=np.uint8))
    (tmp_path / "poses.csv").write_text("file,x,y,heading_degs\nf000.png,1,2,90\n")
    r = cli("--quiet", "extract", "images", tmp_path / "in", "-o", tmp_path / "ds", "--poses", tmp_path / "poses.csv")
    assert r.exit_code == 0, r.stderr
    warned = _warnings(r.stderr)
    assert len(warned) == 1 and "'heading_degs'" in warned[0] and "'x'" not in warned[0]


# -- a "rotation" that does not turn --------------------------------------------------------------------

def _video(path: Path, frames) -> Path:
    h, w = frames[0].shape[:2]
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (w, h))
    for f in frames:
        out.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    out.release()
    return path


@pytest.fixture(scope="module")
def pond(shared):
    return cv2.cvtColor(cv2.imread(str(shared("pannellum-jordan-pond/examplepano.jpg"))), cv2.COLOR_BGR2RGB)


def test_turn_change_measure(pond):
    cam = Camera(160, 90, 60.0)
    headings = np.arange(0.0, 360.0, 5.0)
    turn = np.stack([_thumbnail(cut_view(pond, cam, float(a))) for a in headings])
    rng = np.random.default_rng(3)
    still = cut_view(pond, cam, 0.0).astype(np.float64)
    static = np.stack([_thumbnail(np.clip(still + rng.normal(0, 3, still.shape), 0, 255).astype(np.uint8))
                       for _ in headings])
    assert turn_change(turn, headings) > 1.5 * MIN_TURN_CHANGE  # measured 0.59
    assert turn_change(static, headings) < 0.2 * MIN_TURN_CHANGE  # noise alone: measured ~0.02
    assert turn_change(turn[:3], headings[:3]) is None  # 3 frames: not judged


def test_static_video_labelled_rotation_warns_and_a_real_turn_does_not(pond, tmp_path, cli):
    cam = Camera(160, 90, 60.0)
    turn = [cut_view(pond, cam, float(a)) for a in np.arange(0.0, 360.0, 10.0)]
    rng = np.random.default_rng(4)
    static = [np.clip(turn[0].astype(np.int16) + rng.integers(-3, 4, turn[0].shape), 0, 255).astype(np.uint8)
              for _ in turn]
    r = cli("extract", "video", _video(tmp_path / "still.avi", static), "-o", tmp_path / "a", "--rotation")
    assert r.exit_code == 0, r.stderr
    warned = _warnings(r.stderr)
    assert len(warned) == 1 and "still.avi" in warned[0] and "does the camera turn" in warned[0]
    r = cli("extract", "video", _video(tmp_path / "turn.avi", turn), "-o", tmp_path / "b", "--rotation")
    assert r.exit_code == 0 and _warnings(r.stderr) == [], r.stderr


def test_bebop_hand_video_labelled_rotation_warns(shared, tmp_path, cli):
    # A static camera with a hand passing (the case): measured 0.28, under 0.33.
    r = cli("--quiet", "extract", "video", shared("bebop-cyberzoo/Bebop_color_movinghand.avi"), "-o", tmp_path / "a",
            "--rotation")
    assert r.exit_code == 0 and any("does the camera turn" in w for w in _warnings(r.stderr)), r.stderr
