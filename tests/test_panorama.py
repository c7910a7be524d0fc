"""Panoramas: reading and tone-mapping, cutting rotation sequences, the CLI and its bad inputs."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from conftest import SHARED_DATASETS, assert_user_error
from famcli.camera import Camera, cut_view
from famcli.dataset import Dataset
from famcli.infra.errors import InputError
from famcli.sources.panorama import extract_panoramas, panorama_headings_deg, read_panorama, tonemap_reinhard

HDRS = sorted((SHARED_DATASETS / "polyhaven-hdri").glob("*.hdr"))
JPEG_PANO = "pannellum-jordan-pond/examplepano.jpg"


def _srgb(c: float) -> float:
    # IEC 61966-2-1, written out once more for the hand computations below.
    return 12.92 * c if c <= 0.0031308 else 1.055 * c ** (1 / 2.4) - 0.055


def _write_hdr(path: Path, rgb: np.ndarray) -> Path:
    assert cv2.imwrite(str(path), cv2.cvtColor(rgb.astype(np.float32), cv2.COLOR_RGB2BGR))
    return path


# -- tone mapping -------------------------------------------------------------------------------

@pytest.mark.parametrize("level", [0.01, 1.0, 250.0])
def test_uniform_hdr_maps_to_key_grey(tmp_path, level):
    # A uniform image's log-average is its own luminance (ε = 1e-6 aside), so s·L = 0.18 everywhere:
    # L_d = 0.18 / 1.18 = 0.152542, sRGB 1.055·0.152542^(1/2.4) − 0.055 = 0.42693 → 108.87 → 109.
    path = _write_hdr(tmp_path / "grey.hdr", np.full((8, 16, 3), level))
    img = read_panorama(path)
    assert img.shape == (8, 16, 3) and img.dtype == np.uint8
    assert np.all(img == 109)


def test_reinhard_against_pixelwise_hand_computation():
    rng = np.random.default_rng(3)
    rgb = rng.uniform(0.0, 4.0, size=(3, 6, 3))
    rgb[0, 0] = [8.0, 0.0, 0.0]  # saturated red: colour ratios must survive
    rgb[1, 1] = 0.0  # black stays black
    lum = [[0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2] for p in row] for row in rgb]
    logs = [np.log(1e-6 + v) for row in lum for v in row]
    s = 0.18 / np.exp(sum(logs) / len(logs))
    expected = np.zeros(rgb.shape, np.uint8)
    for i in range(rgb.shape[0]):
        for j in range(rgb.shape[1]):
            for c in range(3):
                v = rgb[i, j, c] * s / (1 + s * lum[i][j])
                expected[i, j, c] = int(np.floor(_srgb(min(max(v, 0.0), 1.0)) * 255 + 0.5))
    out = tonemap_reinhard(rgb)
    np.testing.assert_array_equal(out, expected)
    assert out[0, 0, 1] == 0 and out[0, 0, 2] == 0 and out[0, 0, 0] > 0
    assert out[1, 1].tolist() == [0, 0, 0]


def test_hdr_channel_order(tmp_path):
    # Left half pure red, right half pure blue, equal luminance weights aside: red must come back as R.
    rgb = np.zeros((4, 8, 3))
    rgb[:, :4, 0] = 1.0
    rgb[:, 4:, 2] = 1.0
    img = read_panorama(_write_hdr(tmp_path / "rb.hdr", rgb))
    assert img[0, 0, 0] > 0 and img[0, 0, 1] == 0 and img[0, 0, 2] == 0
    assert img[0, 7, 2] > 0 and img[0, 7, 0] == 0 and img[0, 7, 1] == 0


def test_read_real_panoramas(shared):
    jpg = read_panorama(shared(JPEG_PANO))
    assert jpg.shape == (2048, 4096, 3)
    ref = cv2.cvtColor(cv2.imread(str(shared(JPEG_PANO))), cv2.COLOR_BGR2RGB)
    np.testing.assert_array_equal(jpg, ref)  # 8-bit files are used as they are
    hdr = read_panorama(shared("polyhaven-hdri/lebombo_1k.hdr"))
    raw = cv2.cvtColor(cv2.imread(str(shared("polyhaven-hdri/lebombo_1k.hdr")), cv2.IMREAD_ANYDEPTH | cv2.IMREAD_COLOR),
                       cv2.COLOR_BGR2RGB)
    assert hdr.shape == (512, 1024, 3) and raw.dtype == np.float32
    np.testing.assert_array_equal(hdr, tonemap_reinhard(raw))
    # brighter in linear light stays brighter after tone mapping (a global, monotone operator)
    lum = raw @ np.array([0.2126, 0.7152, 0.0722])
    grey = hdr.astype(float) @ np.array([0.2126, 0.7152, 0.0722])
    bright, dark = lum > np.quantile(lum, 0.9), lum < np.quantile(lum, 0.1)
    assert grey[bright].mean() > grey[dark].mean() + 50


def test_headings_grid():
    np.testing.assert_allclose(panorama_headings_deg(5), np.arange(72) * 5.0)
    np.testing.assert_allclose(panorama_headings_deg(7), np.arange(52) * 7.0)  # 51·7 = 357 < 360
    np.testing.assert_allclose(panorama_headings_deg(120), [0, 120, 240])
    with pytest.raises(InputError):
        panorama_headings_deg(0)


# -- extraction on every real panorama ------------------------------------------------------------

def _block_mean(image: np.ndarray, n: int) -> np.ndarray:
    """Mean of each n×n block (float64): area averaging by a whole factor, written here without OpenCV."""
    h, w = image.shape[0] // n, image.shape[1] // n
    return image.astype(np.float64).reshape(h, n, w, n, -1).mean(axis=(1, 3)).reshape((h, w) + image.shape[2:])


@pytest.mark.slow  # every real panorama, 72 views each (make test runs it; -m 'not slow' skips it)
def test_every_real_panorama_gives_72_views_equal_to_cut_view(shared, tmp_path):
    # The default cut path is the supersampled one: each 64x36 view is the 4x4 block mean of the
    # 256x144 view cut with the same field of view (DEFAULT_SUPERSAMPLE = 4).
    paths = [shared(f"polyhaven-hdri/{p.name}") for p in HDRS] + [shared(JPEG_PANO)]
    assert len(paths) == 13
    placements = tmp_path / "placements.csv"
    placements.write_text("file,place,x,y,z\n" + "".join(f"{p.name},P{k:02d},{k},{-k / 2},1.5\n" for k, p in enumerate(paths)))
    camera = Camera(64, 36, 90.0)
    out = extract_panoramas(paths, tmp_path / "ds", camera=camera, placements=placements)
    ds = Dataset.read(out)
    assert len(ds) == 13 * 72
    assert Camera.from_dict(ds.meta["camera"]) == camera
    assert ds.meta["panorama"]["supersample"] == 4
    headings = np.arange(72) * 5.0
    direct_gap = 0
    for k, p in enumerate(paths):
        rows = ds.frames[ds.frames["sequence"] == p.stem]
        assert len(rows) == 72
        np.testing.assert_allclose(rows["heading_deg"], headings)
        assert set(rows["place"]) == {f"P{k:02d}"}
        np.testing.assert_allclose(rows[["x", "y", "z"]].to_numpy(), np.tile([k, -k / 2, 1.5], (72, 1)))
        pano = read_panorama(p)
        for pos, h in list(zip(rows.index, headings))[k % 6::6]:  # 12 views each, all 72 headings over the 13
            got = ds.read_image(int(pos)).astype(int)
            ref = _block_mean(cut_view(pano, Camera(256, 144, 90.0), float(h)), 4)
            # PanoramaCutter shifts a float64 table; cut_view recomputes it: a bilinear sample may differ by
            # 1 level, so the block mean by up to 1, and the written view is rounded (0.5 more)
            assert np.abs(got - ref).max() <= 1.5, (p.name, h)
            assert np.mean(np.abs(got - ref) > 0.5) < 0.05
            direct_gap = max(direct_gap, np.abs(cut_view(pano, camera, float(h)).astype(int) - ref).max())
    # The direct (bilinear) cut is a different image: the supersampled default is the one written.
    assert direct_gap > 20
    assert sorted(x.name for x in tmp_path.iterdir()) == ["ds", "placements.csv"]


def _marked_panorama(shared, tmp_path, azimuth_deg: float, elevation_deg: float = 0.0) -> tuple[Path, np.ndarray]:
    """A real panorama with a magenta 8×8 marker centred on a known direction.

    8 pixels: the views sample the panorama every ~4 pixels, so a smaller marker could fall between samples.
    """
    pano = read_panorama(shared("polyhaven-hdri/lebombo_1k.hdr")).copy()
    h, w = pano.shape[:2]
    col = (w / 2 - 0.5) - azimuth_deg * w / 360.0  # docs/architecture.md §3: heading 0 at the centre, increasing leftwards
    row = (0.5 - elevation_deg / 180.0) * h - 0.5
    c0, r0 = int(np.floor(col)), int(np.floor(row))
    pano[r0 - 3 : r0 + 5, c0 - 3 : c0 + 5] = [255, 0, 255]
    path = tmp_path / "marked.png"
    cv2.imwrite(str(path), cv2.cvtColor(pano, cv2.COLOR_RGB2BGR))
    return path, pano


def _marker_centre(img: np.ndarray) -> tuple[float, float]:
    score = img[..., 0].astype(float) + img[..., 2] - 2.0 * img[..., 1]
    mask = score > 0.5 * score.max()
    rows, cols = np.nonzero(mask)
    wts = score[mask]
    return float(np.average(cols, weights=wts)), float(np.average(rows, weights=wts))


@pytest.mark.parametrize("capture_heading_deg", [0.0, 30.0])
def test_marker_lands_in_centre_of_the_view_facing_it(shared, tmp_path, capture_heading_deg):
    # Marker at panorama azimuth 90° (column 255.5 of 1024): seen at world heading 90 + capture heading.
    path, _ = _marked_panorama(shared, tmp_path, azimuth_deg=90.0)
    camera = Camera(64, 36, 90.0)
    out = extract_panoramas([path], tmp_path / "ds", camera=camera, step_deg=10.0, capture_heading_deg=capture_heading_deg)
    ds = Dataset.read(out)
    facing = 90.0 + capture_heading_deg
    pos = int(np.flatnonzero(np.isclose(ds.frames["heading_deg"], facing))[0])
    col, row = _marker_centre(ds.read_image(pos))
    assert abs(col - 31.5) < 0.3 and abs(row - 17.5) < 0.3
    # Turning 10° to the right (heading − 10) puts the marker 10° to the camera's left: yaw +10° → left of centre.
    pos_r = int(np.flatnonzero(np.isclose(ds.frames["heading_deg"], facing - 10.0))[0])
    col_r, _ = _marker_centre(ds.read_image(pos_r))
    expected = camera.yaw_to_column(10.0)  # 31.5 − 32·tan 10° = 25.86
    assert expected < 31.5 and abs(col_r - expected) < 0.3
    pos_l = int(np.flatnonzero(np.isclose(ds.frames["heading_deg"], facing + 10.0))[0])
    col_l, _ = _marker_centre(ds.read_image(pos_l))
    assert abs(col_l - camera.yaw_to_column(-10.0)) < 0.3  # and to the right when turning left (CCW)


def test_pitch_brings_a_marker_below_the_horizon_to_the_centre(shared, tmp_path, cli):
    path, _ = _marked_panorama(shared, tmp_path, azimuth_deg=0.0, elevation_deg=-20.0)
    r = cli("--quiet", "extract", "panorama", path, "-o", tmp_path / "ds", "--pitch", "20", "--size", "64x48",
            "--hfov", "60", "--step", "90")
    assert r.exit_code == 0, r.stderr
    ds = Dataset.read(tmp_path / "ds")
    assert len(ds) == 4 and ds.meta["camera"] == {"width": 64, "height": 48, "hfov_deg": 60.0}
    np.testing.assert_allclose(ds.frames["pitch_deg"], 20.0)
    col, row = _marker_centre(ds.read_image(0))
    assert abs(col - 31.5) < 0.3 and abs(row - 23.5) < 0.3


# -- the CLI ------------------------------------------------------------------------------------

def test_cli_defaults_and_run_json(shared, tmp_path, cli):
    src = shared("polyhaven-hdri/studio_small_03_1k.hdr")
    r = cli("--quiet", "extract", "panorama", src, "-o", tmp_path / "studio", "--at", "1.5,-2", "--step", "30")
    assert r.exit_code == 0, r.stderr
    ds = Dataset.read(tmp_path / "studio")
    assert ds.meta["camera"] == {"width": 320, "height": 180, "hfov_deg": 90.0}
    np.testing.assert_allclose(ds.frames["heading_deg"], np.arange(12) * 30.0)
    assert set(ds.frames["place"]) == {"studio_small_03_1k"} and set(ds.frames["sequence"]) == {"studio_small_03_1k"}
    np.testing.assert_allclose(ds.frames[["x", "y"]].to_numpy(), np.tile([1.5, -2.0], (12, 1)))
    assert ds.read_image(0).shape == (180, 320, 3)
    run = json.loads((tmp_path / "studio" / "run.json").read_text())
    import hashlib

    assert run["inputs"][src.name]["sha256"] == hashlib.sha256(src.read_bytes()).hexdigest()
    assert yaml.safe_load((tmp_path / "studio" / "dataset.yaml").read_text())["panorama"]["step_deg"] == 30.0


def test_cli_placements_heading_rotates_into_the_dataset_frame(shared, tmp_path, cli):
    src = shared("polyhaven-hdri/lebombo_1k.hdr")
    (tmp_path / "p.csv").write_text("stem,place,x,y,heading_deg\nlebombo_1k,room,0.5,0.25,45\n")
    r = cli("--quiet", "extract", "panorama", src, "-o", tmp_path / "ds", "--placements", tmp_path / "p.csv",
            "--size", "32x18", "--step", "45")
    assert r.exit_code == 0, r.stderr
    ds = Dataset.read(tmp_path / "ds")
    pano = read_panorama(src)
    cam = Camera(32, 18, 90.0)
    # world heading 45 looks along the panorama's centre column (panorama heading 0)
    got = ds.read_image(int(np.flatnonzero(np.isclose(ds.frames["heading_deg"], 45.0))[0])).astype(int)
    assert np.abs(got - cut_view(pano, cam, 0.0, supersample=4).astype(int)).max() <= 1
    assert set(ds.frames["place"]) == {"room"}


# -- bad input ----------------------------------------------------------------------------------

def test_not_two_to_one_is_refused(tmp_path, cli):
    path = tmp_path / "wide.png"
    cv2.imwrite(str(path), np.zeros((60, 100, 3), np.uint8))
    r = cli("extract", "panorama", path, "-o", tmp_path / "ds")
    assert_user_error(r, "100x60", "2:1")
    assert not (tmp_path / "ds").exists() and sorted(p.name for p in tmp_path.iterdir()) == ["wide.png"]
    # within one pixel of 2:1 is accepted (201×100)
    cv2.imwrite(str(path), np.zeros((100, 201, 3), np.uint8))
    assert read_panorama(path).shape == (100, 201, 3)


def test_unreadable_and_missing_panorama(tmp_path, cli):
    bad = tmp_path / "broken.jpg"
    bad.write_bytes(b"\xff\xd8 this is not really a JPEG " * 20)
    r = cli("extract", "panorama", bad, "-o", tmp_path / "ds")
    assert_user_error(r, "broken.jpg")
    r = cli("extract", "panorama", tmp_path / "nope.hdr", "-o", tmp_path / "ds")
    assert_user_error(r, "nope.hdr", "not found")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.jpg"]


def test_existing_output_needs_overwrite(shared, tmp_path, cli):
    src = shared("polyhaven-hdri/lebombo_1k.hdr")
    out = tmp_path / "ds"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    r = cli("extract", "panorama", src, "-o", out, "--size", "16x9", "--step", "90")
    assert_user_error(r, "already exists", "--overwrite")
    assert [p.name for p in out.iterdir()] == ["keep.txt"] and len(list(tmp_path.iterdir())) == 1
    r = cli("--quiet", "extract", "panorama", src, "-o", out, "--size", "16x9", "--step", "90", "--overwrite")
    assert r.exit_code == 0, r.stderr
    assert len(Dataset.read(out)) == 4 and not (out / "keep.txt").exists()


def test_bad_placements_and_options(shared, tmp_path, cli):
    src = shared("polyhaven-hdri/lebombo_1k.hdr")
    other = shared("polyhaven-hdri/studio_small_03_1k.hdr")
    (tmp_path / "p.csv").write_text("file,place,x,y\nsomething_else.hdr,a,0,0\n")
    r = cli("extract", "panorama", src, "-o", tmp_path / "ds", "--placements", tmp_path / "p.csv")
    assert_user_error(r, "lebombo_1k.hdr", "not in the placements file")
    r = cli("extract", "panorama", src, other, "-o", tmp_path / "ds", "--at", "0,0")
    assert_user_error(r, "--at", "--placements")
    r = cli("extract", "panorama", src, "-o", tmp_path / "ds", "--hfov", "200")
    assert_user_error(r, "'--hfov'", "0<x<180")
    (tmp_path / "q.csv").write_text("file,place,x,y\nlebombo_1k.hdr,a,east,0\n")
    r = cli("extract", "panorama", src, "-o", tmp_path / "ds", "--placements", tmp_path / "q.csv")
    assert_user_error(r, "row 1, column 'x'")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.csv", "q.csv"]
