"""The dataset format, atomic outputs, angles, the camera model and the CLI's error contract."""

from __future__ import annotations

import math

import numpy as np
import pytest

from famcli.angles import angle_diff_deg, wrap_deg
from famcli.camera import Camera, PanoramaCutter, cut_view, direction_to_equirect, equirect_to_direction
from famcli.dataset import Dataset, DatasetWriter
from famcli.infra.errors import DatasetError, InputError, OutputExistsError
from conftest import assert_user_error


def test_angles_wrap():
    assert wrap_deg(-10.0) == 350.0
    assert wrap_deg(720.0) == 0.0
    assert wrap_deg(-1e-17) == 0.0
    assert float(angle_diff_deg(350.0, 0.0)) == -10.0
    assert float(angle_diff_deg(10.0, 350.0)) == 20.0
    np.testing.assert_allclose(wrap_deg(np.array([-90.0, 450.0])), [270.0, 90.0])


def _write(tmp_path, n=3, **kw):
    out = tmp_path / "ds"
    with DatasetWriter(out, name="t", **kw) as w:
        for i in range(n):
            img = np.full((4, 6, 3), 10 * i, np.uint8)
            w.add(img, sequence="s", t=i * 0.5, heading_deg=-90.0 * i, place="p")
    return out


def test_dataset_roundtrip(tmp_path):
    out = _write(tmp_path)
    ds = Dataset.read(out)
    assert len(ds) == 3
    np.testing.assert_allclose(ds.frames["heading_deg"], [0.0, 270.0, 180.0])
    np.testing.assert_allclose(ds.frames["t"], [0.0, 0.5, 1.0])
    assert list(ds.frames["index"]) == [0, 1, 2]
    assert ds.places() == ["p"]
    assert ds.read_image(2)[0, 0].tolist() == [20, 20, 20]
    assert np.isnan(ds.frames["x"]).all()
    # no temporary folder is left beside it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]


def test_dataset_subset_keeps_the_chosen_frames_in_their_order(tmp_path):
    ds = Dataset.read(_write(tmp_path))
    sub = ds.subset([2, 0])
    # the frames written with grey level 10·i: positions 2 and 0 are levels 20 and 0, in that order
    assert [sub.read_image(k)[0, 0, 0] for k in range(len(sub))] == [20, 0]
    np.testing.assert_allclose(sub.frames["heading_deg"], [180.0, 0.0])
    assert list(sub.frames.index) == [0, 1] and sub.root == ds.root and sub.meta is ds.meta


def test_dataset_writer_failure_leaves_nothing(tmp_path):
    with pytest.raises(RuntimeError):
        with DatasetWriter(tmp_path / "ds") as w:
            w.add(np.zeros((2, 2, 3), np.uint8))
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_dataset_exists_needs_overwrite(tmp_path):
    out = _write(tmp_path)
    with pytest.raises(OutputExistsError):
        _write(tmp_path)
    _write(tmp_path, n=2, overwrite=True)
    assert len(Dataset.read(out)) == 2


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda t: t.replace("frames/s_000000.png", "../../etc/passwd"), "row 1, column 'file'"),
        (lambda t: t.replace(",heading_deg,", ",heading,"), "missing column heading_deg"),
        (lambda t: t.replace("frames/s_000001.png", "frames/s_000000.png"), "row 2, column 'file'"),
        (lambda t: t.replace("frames/s_000002.png", "frames/nope.png"), "does not exist"),
        (lambda t: t.replace(",270,", ",east,"), "row 2, column 'heading_deg'"),
    ],
)
def test_dataset_validation_names_row_and_column(tmp_path, edit, message):
    out = _write(tmp_path)
    csv = out / "frames.csv"
    csv.write_text(edit(csv.read_text()))
    with pytest.raises(DatasetError, match=message.replace("(", r"\(")):
        Dataset.read(out)


def test_frames_csv_numbers_are_rounded_to_nine_decimals_before_the_whole_number_test():
    from famcli.dataset import _fmt

    # a heading computed from a quaternion lands a few ulps off a whole degree
    assert _fmt(201.00000000000003) == "201" and _fmt(-3.9999999999) == "-4"
    assert _fmt(1.2) == "1.2" and _fmt(0.1 + 0.2) == "0.3" and _fmt(1e-10) == "0" and _fmt(7) == "7"
    assert _fmt(float("nan")) == "" and _fmt("") == ""


def test_camera_column_yaw_roundtrip():
    cam = Camera(64, 36, 90.0)
    assert cam.focal_px == pytest.approx(32.0)
    # the left edge of the image (column -0.5) looks 45° to the left
    assert cam.column_to_yaw_deg(-0.5) == pytest.approx(45.0)
    assert cam.yaw_to_column(cam.column_to_yaw_deg(10.3)) == pytest.approx(10.3)


def test_equirect_convention():
    w, h = 360, 180
    # heading 0 at the centre column, heading increasing towards smaller columns
    col, row = direction_to_equirect(np.array([1.0, 0.0, 0.0]), w, h)
    assert col == pytest.approx(179.5) and row == pytest.approx(89.5)
    col, _ = direction_to_equirect(np.array([0.0, 1.0, 0.0]), w, h)  # 90° left
    assert col == pytest.approx(89.5)
    _, row = direction_to_equirect(np.array([0.0, 0.0, 1.0]), w, h)  # straight up: top edge
    assert row == pytest.approx(-0.5)
    d = equirect_to_direction(np.array(37.25), np.array(120.0), w, h)
    c2, r2 = direction_to_equirect(d, w, h)
    assert (c2, r2) == (pytest.approx(37.25), pytest.approx(120.0))


def test_equirect_to_direction_hand_worked_for_arrays_of_any_dtype():
    # an 8 × 4 panorama: column 3.5 (between the centre pixels) is heading 0°, each column 45°,
    # towards smaller columns counter-clockwise; row 1.5 the horizon, row −0.5 the top edge (up)
    expected = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    cols, rows = [3.5, 1.5, 5.5, 7.5, 3.5], [1.5, 1.5, 1.5, 1.5, -0.5]
    for dtype in (np.float64, np.float32):  # float32 pixel grids (cv2 maps) are computed in float64
        d = equirect_to_direction(np.array(cols, dtype), np.array(rows, dtype), 8, 4)
        assert d.shape == (5, 3)
        np.testing.assert_allclose(d, expected, atol=1e-12)


def test_cut_view_feature_lands_in_centre():
    w, h = 720, 360
    pano = np.zeros((h, w, 3), np.uint8)
    # a bright vertical stripe at azimuth 60° (counter-clockwise): column (w/2 - 0.5) - 60 * w/360
    col = int(round(w / 2 - 0.5 - 60 * w / 360))
    pano[:, col - 1 : col + 2] = 255
    cam = Camera(65, 33, 60.0)
    view = cut_view(pano, cam, heading_deg=60.0)
    centre_col = int(np.argmax(view[16, :, 0]))
    assert centre_col == 32
    # turning the camera further left (larger heading) moves the stripe to the right of the image
    view2 = PanoramaCutter(pano, cam).view(70.0)
    assert int(np.argmax(view2[16, :, 0])) > 32
    np.testing.assert_array_equal(PanoramaCutter(pano, cam).view(60.0), view)


def test_cli_version_and_unknown_dataset(cli, tmp_path):
    r = cli("--version")
    assert r.exit_code == 0 and "0.1.0" in r.stdout
    r = cli("--help")
    assert r.exit_code == 0 and "analyze" in r.stdout and "train-textons" in r.stdout
    assert_user_error(cli("datasets", "info", tmp_path / "nope"), "dataset not found", "nope")


def test_outputs_get_the_usual_permissions(tmp_path):
    import os
    import stat

    from famcli.infra.atomic import atomic_file

    out = _write(tmp_path)
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~mask
    with atomic_file(tmp_path / "x.csv") as tmp:
        tmp.write_text("a\n")
    assert stat.S_IMODE((tmp_path / "x.csv").stat().st_mode) == 0o666 & ~mask


def test_writer_indexes_frames_per_sequence(tmp_path):
    with DatasetWriter(tmp_path / "ds") as w:
        for seq in ("a", "b", "a", "a", "b"):
            w.add(np.zeros((2, 2, 3), np.uint8), sequence=seq)
    ds = Dataset.read(tmp_path / "ds")
    assert list(ds.frames["index"]) == [0, 0, 1, 2, 1]


def test_numbers_a_hair_below_a_whole_number_are_written_whole(tmp_path):
    # an interpolated pose can give the float just below 201°: frames.csv says 201, as for 201.0 (it said 201.0)
    import math

    heading = math.nextafter(201.0, 0.0)
    assert heading != 201.0 and round(heading, 9) == 201.0
    with DatasetWriter(tmp_path / "ds") as w:
        w.add(np.zeros((2, 2, 3), np.uint8), sequence="a", heading_deg=heading, x=0.30000000000000004)
        w.add(np.zeros((2, 2, 3), np.uint8), sequence="a", heading_deg=201.0, x=1.25)
    rows = (tmp_path / "ds" / "frames.csv").read_text().splitlines()[1:]
    header = (tmp_path / "ds" / "frames.csv").read_text().splitlines()[0].split(",")
    cells = [dict(zip(header, r.split(","))) for r in rows]
    assert [c["heading_deg"] for c in cells] == ["201", "201"]
    assert [c["x"] for c in cells] == ["0.3", "1.25"]


# -- issue 17, second pass: camera survivors of the full mutmut run on 1a4361e --------------------

def test_aspect_change_words_and_threshold():
    from famcli.camera import aspect_change

    assert aspect_change((64, 48), (32, 24)) is None  # 4:3 to 4:3
    assert aspect_change((640, 480), (128, 95)) is None  # 1.347 / 1.333: 1.05 % off, within 2 %
    assert aspect_change((64, 48), (64, 24)) == ("resizing 64x48 frames to 64x24 changes the aspect ratio "
                                                "(1.33 to 2.67): the frames are stretched")
    # the tolerance is inclusive: 3:2 against 1:1 is exactly 50 % off
    assert aspect_change((1, 1), (3, 2), tolerance=0.5) is None
    assert aspect_change((1, 1), (3, 2), tolerance=0.49) is not None


def test_warn_aspect_change_once_per_pair_of_shapes(monkeypatch):
    import famcli.infra.progress
    from famcli.camera import warn_aspect_change

    said = []
    monkeypatch.setattr(famcli.infra.progress, "warn", said.append)  # what warn_once passes on, whatever the logging set-up
    famcli.infra.progress.set_quiet(False)  # a new run: nothing warned yet
    warn_aspect_change((64, 48), (64, 24))
    warn_aspect_change((64, 48), (64, 24))
    warn_aspect_change((64, 48), (64, 16), where="frames")
    warn_aspect_change((64, 48), (32, 24))  # no stretch: no warning
    assert said == ["resizing 64x48 frames to 64x24 changes the aspect ratio (1.33 to 2.67): the frames are stretched",
                    "frames: resizing 64x48 frames to 64x16 changes the aspect ratio (1.33 to 4): the frames are stretched"]
    famcli.infra.progress.set_quiet(False)


def test_size_keeping_aspect_keeps_at_least_one_row():
    from famcli.camera import size_keeping_aspect

    assert size_keeping_aspect((4, None), (100, 10)) == (4, 1)  # 0.4 rows round to 0: one row
    assert size_keeping_aspect((64, None), (640, 480)) == (64, 48)


def test_camera_accepts_one_pixel_and_refuses_its_bounds():
    cam = Camera(1, 1, 0.5)  # one pixel, half a degree: valid
    assert cam.focal_px == pytest.approx(0.5 / np.tan(np.radians(0.25)))
    assert Camera(2, 2, 179.0).focal_px == pytest.approx(1.0 / np.tan(np.radians(89.5)))
    for bad in [(0, 1, 90.0), (1, 0, 90.0), (0, 0, 90.0), (4, 4, 0.0), (4, 4, 180.0), (4, 4, 180.5)]:
        with pytest.raises(InputError):
            Camera(*bad)


def _rodrigues(axis, angle):
    """Right-handed rotation by ``angle`` (rad) about a unit ``axis``: I cos θ + sin θ [k]× + (1 − cos θ) k kᵀ."""
    k = np.asarray(axis, dtype=float)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) * np.cos(angle) + np.sin(angle) * kx + (1 - np.cos(angle)) * np.outer(k, k)


def test_rotation_matrix_is_yaw_pitch_roll_about_the_body_axes():
    from famcli.camera import rotation_matrix

    h, p, r = 0.7, -0.4, 1.1
    want = _rodrigues([0, 0, 1], h) @ _rodrigues([0, 1, 0], p) @ _rodrigues([1, 0, 0], r)
    np.testing.assert_allclose(rotation_matrix(h, p, r), want, atol=1e-15)
    np.testing.assert_allclose(rotation_matrix(h), _rodrigues([0, 0, 1], h), atol=1e-15)  # no pitch, no roll
    # pitch positive nose down: forward (1, 0, 0) tips to (cos p, 0, −sin p)
    np.testing.assert_allclose(rotation_matrix(0.0, 0.3) @ [1, 0, 0], [np.cos(0.3), 0, -np.sin(0.3)], atol=1e-15)


def test_world_rays_of_the_top_centre_pixel():
    from famcli.camera import world_rays

    # 3 × 3 pixels at 90°: focal 1.5 px; the top-centre pixel looks along (1.5, 0, 1) in the body frame
    cam = Camera(3, 3, 90.0)
    up = np.array([1.5, 0.0, 1.0]) / np.sqrt(3.25)
    np.testing.assert_allclose(world_rays(cam, 90.0)[0, 1], [0.0, up[0], up[2]], atol=1e-15)  # turned left 90°
    # rolled 90° (right side down): up in the body is to the right, −y, in the world
    np.testing.assert_allclose(world_rays(cam, 0.0, 0.0, 90.0)[0, 1], [up[0], -up[2], 0.0], atol=1e-15)


def test_direction_to_equirect_in_double_precision():
    d32 = np.array([0.3, 0.7, 0.2], dtype=np.float32)
    x, y, z = (float(v) for v in d32)
    col, row = direction_to_equirect(d32, 2048, 1024)
    assert float(col) == pytest.approx((1024 - 0.5 - math.atan2(y, x) * 2048 / (2 * math.pi)) % 2048, abs=1e-9)
    assert float(row) == pytest.approx((0.5 - math.atan2(z, math.hypot(x, y)) / math.pi) * 1024 - 0.5, abs=1e-9)


def test_equirect_maps_default_to_heading_0_and_level():
    from famcli.camera import equirect_maps

    map_x, map_y = equirect_maps(Camera(3, 3, 90.0), 360, 180)
    # the centre pixel looks along +x: the panorama's centre column, the horizon row
    assert (float(map_x[1, 1]), float(map_y[1, 1])) == (179.5, 89.5)


def test_remap_wrapped_is_bilinear_and_replicates_the_poles():
    from famcli.camera import remap_wrapped

    pano = np.array([[0.0, 100.0], [0.0, 100.0]], dtype=np.float32)
    # halfway between columns 0 and 1: their mean; half a row above the top row: the top row itself
    got = remap_wrapped(pano, np.array([[0.5, 0.5]], np.float32), np.array([[0.0, -0.5]], np.float32))
    np.testing.assert_allclose(got, [[50.0, 50.0]], rtol=1e-6)


def test_check_supersample_bounds():
    from famcli.camera import MAX_SUPERSAMPLE, check_supersample

    assert check_supersample(MAX_SUPERSAMPLE) == MAX_SUPERSAMPLE and check_supersample(2.0) == 2
    for bad in (True, 1.5, 0, MAX_SUPERSAMPLE + 1):
        with pytest.raises(InputError):
            check_supersample(bad)


def test_supersampled_camera():
    from famcli.camera import supersampled

    cam = Camera(5, 3, 60.0)
    assert supersampled(cam, 1) == Camera(5, 3, 60.0)
    assert supersampled(cam, 2) == Camera(10, 6, 60.0)
    assert supersampled(cam, 3) == Camera(15, 9, 60.0)


def test_supersampled_view_is_the_block_mean_and_pitch_tilts_it():
    from famcli.camera import supersampled

    rng = np.random.default_rng(4)
    pano = rng.random((90, 180, 3)).astype(np.float32)
    cam = Camera(4, 3, 60.0)
    big = cut_view(pano, supersampled(cam, 3), 40.0)
    blocks = big.reshape(3, 3, 4, 3, 3).mean(axis=(1, 3))  # (rows, 3, cols, 3, rgb) → the 3 × 3 block means
    np.testing.assert_allclose(cut_view(pano, cam, 40.0, supersample=3), blocks, rtol=1e-5, atol=1e-6)
    # a panorama whose value is its row: the centre of a 3 × 3 view pitched 30° down sees elevation −30°,
    # row (0.5 + 30 / 180) · 180 − 0.5 = 119.5
    rows = np.repeat(np.arange(180, dtype=np.float32)[:, None], 360, axis=1)
    assert float(cut_view(rows, Camera(3, 3, 90.0), 0.0, pitch_deg=30.0)[1, 1]) == pytest.approx(119.5, abs=1e-3)


def test_panorama_cutter_keeps_its_inputs():
    pano = np.arange(8 * 16, dtype=np.float32).reshape(8, 16)
    cutter = PanoramaCutter(pano, Camera(3, 3, 90.0), pitch_deg=10)
    np.testing.assert_array_equal(cutter.panorama, pano)
    assert cutter.pitch_deg == 10.0 and isinstance(cutter.pitch_deg, float)
