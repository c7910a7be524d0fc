"""Worlds: ray-box geometry, the panorama room, the photo room / sports hall, the recorded world, load_world.

Geometry is checked against hand-worked cases and the pinhole camera model.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from famcli.camera import Camera, cut_view, equirect_to_direction
from famcli.dataset import Dataset, DatasetWriter
from famcli.infra.errors import DatasetError, InputError
from famcli.worlds import PanoramaRoom, PhotoRoom, RecordedWorld, load_world
from famcli.worlds.box import ray_box_exit, ray_vertical_cylinder

BOX = (-1.0, 3.0, -2.0, 2.0, 0.0, 2.5)


# -- ray-box geometry ---------------------------------------------------------------------
def test_ray_box_exit_hand_cases():
    o = (0.0, 0.0, 1.0)
    d = np.array([
        [1, 0, 0],      # +x wall at x = 3: t = 3
        [0, -1, 0],     # y- wall at y = -2: t = 2
        [0, 0, 1],      # ceiling at z = 2.5: t = 1.5
        [-1, 0, -2],    # floor first: s = 0.5 along (-1, 0, -2) -> (-0.5, 0, 0); x- only at s = 1
        [3, 1, 0],      # x+ at s = 1 -> (3, 1, 1); y+ only at s = 2
    ], dtype=float)
    unit = d / np.linalg.norm(d, axis=1, keepdims=True)
    t, face, hit = ray_box_exit(o, unit, BOX)
    np.testing.assert_allclose(t, [3.0, 2.0, 1.5, 0.5 * math.sqrt(5), math.sqrt(10)], rtol=1e-12)
    assert face.tolist() == [1, 2, 5, 4, 1]
    np.testing.assert_allclose(hit, [[3, 0, 1], [0, -2, 1], [0, 0, 2.5], [-0.5, 0, 0], [3, 1, 1]], atol=1e-12)


def test_ray_box_exit_matches_brute_force_marching():
    rng = np.random.default_rng(4)
    d = rng.normal(size=(300, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.array([0.4, -0.7, 1.9])
    t, face, hit = ray_box_exit(o, d.astype(np.float32), BOX)
    # March each ray in 1 mm steps until it leaves the box.
    s = np.arange(0, 8, 1e-3)
    pts = o + s[None, :, None] * d[:, None, :]
    lo, hi = np.array(BOX[0::2]), np.array(BOX[1::2])
    inside = np.all((pts >= lo) & (pts <= hi), axis=-1)
    t_bf = s[np.argmin(inside, axis=1) - 1]
    np.testing.assert_allclose(t, t_bf, atol=1.5e-3)
    # The hit lies on the face its id names.
    bounds = np.array(BOX)
    axis, side = face // 2, face % 2
    np.testing.assert_allclose(hit[np.arange(len(d)), axis], bounds[2 * axis + side], atol=1e-5)


def test_ray_box_exit_refuses_an_outside_origin():
    with pytest.raises(InputError, match="outside the room box"):
        ray_box_exit((5.0, 0.0, 1.0), np.array([[1.0, 0.0, 0.0]]), BOX)


def test_ray_vertical_cylinder_hand_cases():
    d = np.array([[1, 0, 0], [0, 1, 0], [-1, 0, 0], [1, 0, 1], [1, 0.1, 0]], dtype=float)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t, az = ray_vertical_cylinder((0, 0, 1), d, (5.0, 0.0), 0.5, (0.0, 4.0))
    assert t[0] == pytest.approx(4.5)            # front of the pole at x = 4.5
    assert az[0] == pytest.approx(math.pi)        # seen from -x
    assert np.isinf(t[1]) and np.isinf(t[2])      # beside it, behind
    assert np.isinf(t[3])                         # passes above: z = 5.5 > 4 at x = 4.5
    # Oblique ray y = 0.1 x: |(x, 0.1x) - (5, 0)| = 0.5 -> 1.01 x^2 - 10 x + 24.75 = 0.
    x = (10 - math.sqrt(100 - 4 * 1.01 * 24.75)) / (2 * 1.01)
    assert t[4] == pytest.approx(x * math.sqrt(1.01), rel=1e-9)


# -- panorama room ------------------------------------------------------------------------
def _smooth_panorama(w=1024, seed=0):
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 256, (16, 32, 3), dtype=np.uint8)
    return cv2.resize(small, (w, w // 2), interpolation=cv2.INTER_CUBIC)


@pytest.mark.parametrize("size", [(64, 36), (320, 240)])
def test_panorama_room_at_capture_point_equals_cut_view(size):
    pano = _smooth_panorama()
    cam = Camera(*size, hfov_deg=90.0)
    room = PanoramaRoom(pano, room_box_m=(-3, 4, -2.5, 5, 0, 3), capture_m=(0.5, -0.3, 1.2), cache_size=0)
    for heading, pitch in [(0.0, 0.0), (37.3, 0.0), (180.0, 10.0), (359.9, -20.0)]:
        got = room.view(0.5, -0.3, 1.2, heading, cam, pitch_deg=pitch)
        want = cut_view(pano, cam, heading, pitch)
        assert got.shape == (size[1], size[0], 3) and got.dtype == np.uint8
        assert np.abs(got.astype(int) - want).max() <= 1


def test_panorama_room_capture_heading_rotates_the_panorama():
    pano = _smooth_panorama(512)
    cam = Camera(64, 48)
    room = PanoramaRoom(pano, (-3, 3, -3, 3, -1, 2), capture_m=(0, 0, 0), capture_heading_deg=30.0)
    # World heading 100 looks along panorama heading 70.
    assert np.abs(room.view(0, 0, 0, 100.0, cam).astype(int) - cut_view(pano, cam, 70.0)).max() <= 1


def test_real_panorama_room_at_capture_equals_cut(shared):
    from famcli.sources.panorama import read_panorama

    path = shared("polyhaven-hdri/lebombo_1k.hdr")
    world = load_world(f"panorama-room:{path}")
    pano = read_panorama(path)
    assert world.capture_m[2] == pytest.approx(1.5)  # the catalog's capture height
    cam = Camera(160, 120)
    for heading in (0.0, 90.0, 225.0):
        got = world.view(0.0, 0.0, world.capture_m[2], heading, cam)
        assert np.abs(got.astype(int) - cut_view(pano, cam, heading)).max() <= 1
    # Half a metre towards the window wall (2.6 m ahead) the view differs, but stays inside the room.
    moved = world.view(0.5, 0.0, 1.5, 0.0, cam)
    assert np.abs(moved.astype(int) - cut_view(pano, cam, 0.0)).mean() > 2


def _marker_panorama(wall_x_m, half_m, w=2048):
    # A square marker of side 2*half_m centred on the wall x = wall_x_m, painted into the
    # panorama by casting every panorama pixel's ray from the capture point (the origin).
    pano = np.full((w // 2, w, 3), 90, np.uint8)
    rows, cols = np.mgrid[0 : w // 2, 0:w]
    d = equirect_to_direction(cols, rows, w, w // 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = wall_x_m / d[..., 0]
    hit_y, hit_z = s * d[..., 1], s * d[..., 2]
    mask = (d[..., 0] > 0) & (np.abs(hit_y) <= half_m) & (np.abs(hit_z) <= half_m)
    pano[mask] = (250, 20, 20)
    return pano


def _red_extent(img, axis):
    red = (img[..., 0] > 170) & (img[..., 1] < 90)
    if axis == "columns":
        line = red[img.shape[0] // 2]
    else:
        line = red[:, img.shape[1] // 2]
    idx = np.flatnonzero(line)
    return idx.max() - idx.min() + 1 if idx.size else 0


def test_walking_towards_a_wall_enlarges_a_wall_feature_by_the_distance_ratio():
    wall, half = 4.0, 0.25
    room = PanoramaRoom(_marker_panorama(wall, half), (-2, wall, -3, 3, -1.5, 1.5), capture_m=(0, 0, 0))
    cam = Camera(320, 240, 90.0)  # f = 160 px
    # The marker's edges are quantised to whole panorama pixels: half a pixel each side, which
    # the view enlarges by (view pixels per panorama pixel).
    marker_pano_px = 2 * math.atan(half / wall) / (2 * math.pi) * 2048
    widths = {}
    for x in (0.0, 2.0, 3.0):
        img = room.view(x, 0.0, 0.0, 0.0, cam)
        dist = wall - x
        widths[dist] = _red_extent(img, "columns")
        # Pinhole: a 0.5 m wide feature at distance D is f * 0.5 / D pixels wide.
        want = cam.focal_px * 2 * half / dist
        tol = 1.0 + want / marker_pano_px
        assert widths[dist] == pytest.approx(want, abs=tol)
        assert _red_extent(img, "rows") == pytest.approx(want, abs=tol)
    assert widths[2.0] / widths[4.0] == pytest.approx(4.0 / 2.0, rel=0.07)
    assert widths[1.0] / widths[4.0] == pytest.approx(4.0 / 1.0, rel=0.1)


def test_panorama_room_outside_pose_error_or_clamp_and_cache():
    pano = _smooth_panorama(256)
    cam = Camera(32, 24)
    room = PanoramaRoom(pano, (-1, 1, -1, 1, 0, 2), capture_m=(0, 0, 1))
    with pytest.raises(InputError, match=r"pose \(1.5, 0, 1\) m is outside the room box x \[-1, 1\]"):
        room.view(1.5, 0.0, 1.0, 0.0, cam)
    clamped = PanoramaRoom(pano, (-1, 1, -1, 1, 0, 2), capture_m=(0, 0, 1), outside="clamp")
    np.testing.assert_array_equal(clamped.view(1.5, 0.0, 1.0, 0.0, cam), clamped.view(1.0, 0.0, 1.0, 0.0, cam))
    a = room.view(0.2, 0.1, 1.0, 33.0, cam)
    hits = room._maps.hits
    b = room.view(0.2, 0.1, 1.0, 33.0, cam)
    assert room._maps.hits == hits + 1  # the repeated pose reused its remap table
    np.testing.assert_array_equal(a, b)
    with pytest.raises(InputError, match="capture point"):
        PanoramaRoom(pano, (-1, 1, -1, 1, 0, 2), capture_m=(0, 0, 3))
    with pytest.raises(InputError, match="twice as wide"):
        PanoramaRoom(pano[:, :200], (-1, 1, -1, 1, 0, 2), capture_m=(0, 0, 1))


# -- photo room ---------------------------------------------------------------------------
def _mask(img, rgb, tol=60):
    return np.all(np.abs(img.astype(int) - np.array(rgb)) < tol, axis=-1)


def test_photo_appears_where_the_camera_model_says():
    red = np.zeros((60, 100, 3), np.uint8)
    red[..., 0] = 255
    room = PhotoRoom(px_per_m=100, placements=[
        {"name": "red", "wall": "x+", "centre_m": (5.0, 1.0, 1.8), "size_m": (1.0, 0.6)}], images={"red": red})
    assert room.photos[0]["centre_m"] == pytest.approx((5.0, 1.0, 1.8))
    cam = Camera(320, 240, 90.0)
    x, y, z = 1.0, -0.5, 1.5
    img = room.view(x, y, z, 0.0, cam)  # facing the x+ wall squarely: its image is an undistorted rectangle
    m = _mask(img, (255, 0, 0))
    rows, cols = np.nonzero(m)
    dist = 5.0 - x
    col_want = cam.yaw_to_column(np.degrees(np.arctan2(1.0 - y, dist)))  # 20.6 degrees to the left
    row_want = (cam.height - 1) / 2 - cam.focal_px * (1.8 - z) / dist
    assert cols.mean() == pytest.approx(col_want, abs=0.5)
    assert rows.mean() == pytest.approx(row_want, abs=0.5)
    assert cols.max() - cols.min() + 1 == pytest.approx(cam.focal_px * 1.0 / dist, abs=1.5)
    assert rows.max() - rows.min() + 1 == pytest.approx(cam.focal_px * 0.6 / dist, abs=1.5)
    # The dark frame (5 cm) surrounds it.
    frame_px = cam.focal_px * 0.05 / dist
    c = int(round(col_want))
    left = int(cols.min()) - 1
    assert np.all(img[int(round(row_want)), max(left - int(frame_px) + 1, 0) : left + 1] < 60)
    assert c > 0


@pytest.mark.parametrize("wall,heading", [("x+", 0.0), ("y+", 90.0), ("x-", 180.0), ("y-", 270.0)])
def test_photos_are_not_mirrored_on_any_wall(wall, heading):
    img = np.zeros((50, 100, 3), np.uint8)
    img[:, :50] = (255, 0, 0)
    img[:, 50:] = (0, 0, 255)
    axis = {"x+": (5, 0), "x-": (-5, 0), "y+": (0, 5), "y-": (0, -5)}[wall]
    room = PhotoRoom(px_per_m=50, placements=[
        {"name": "lr", "wall": wall, "centre_m": (axis[0], axis[1], 1.5), "size_m": (2.0, 1.0)}], images={"lr": img})
    view = room.view(0.0, 0.0, 1.5, heading, Camera(160, 120))
    row = view[60]
    red, blue = np.flatnonzero(_mask(row[None], (255, 0, 0))[0]), np.flatnonzero(_mask(row[None], (0, 0, 255))[0])
    assert red.size > 5 and blue.size > 5
    assert red.mean() < 79.5 < blue.mean()  # red (the image's left half) on the left of the view


def test_photo_room_is_deterministic_for_a_seed():
    a, b, c = PhotoRoom(seed=3, px_per_m=30), PhotoRoom(seed=3, px_per_m=30), PhotoRoom(seed=4, px_per_m=30)
    np.testing.assert_array_equal(a.atlas, b.atlas)
    assert a.photos == b.photos
    assert a.photos != c.photos
    cam = Camera(64, 36)
    np.testing.assert_array_equal(a.view(1, 2, 1.5, 40, cam), b.view(1, 2, 1.5, 40, cam))
    assert np.abs(a.view(1, 2, 1.5, 40, cam).astype(int) - c.view(1, 2, 1.5, 40, cam)).mean() > 1
    assert a.describe() == b.describe() and a.describe()["seed"] == 3
    # The placement is a property of the seed, not of the texture resolution.
    assert PhotoRoom(seed=3, px_per_m=15).photos == a.photos


def test_seeded_photos_are_real_bundled_photographs_on_the_walls():
    from famcli.worlds.photo_room import available_photos, bundled_photo

    room = PhotoRoom(seed=0, px_per_m=60)
    assert len(room.photos) == 12
    assert {"astronaut", "coffee", "chelsea"} <= set(available_photos())
    L, W, H = room.size_m
    for p in room.photos:
        x, y, z = p["centre_m"]
        w, h = p["size_m"]
        on = {"x-": x == -L / 2, "x+": x == L / 2, "y-": y == -W / 2, "y+": y == W / 2}[p["wall"]]
        assert on and 0 < z - h / 2 and z + h / 2 < H
        # The aspect ratio is the photograph's own.
        img = bundled_photo(p["name"])
        assert w / h == pytest.approx(img.shape[1] / img.shape[0], rel=1e-9)
        # Look straight at the photo's centre from the middle of the room: the centre pixel
        # of the view is the photo's centre (the same colour, up to resampling).
        heading = math.degrees(math.atan2(y, x))
        dist = math.hypot(x, y)
        pitch = -math.degrees(math.atan2(z - 1.5, dist))  # REP-103 pitch is positive nose down
        view = room.view(0.0, 0.0, 1.5, heading, Camera(101, 101, 10.0), pitch_deg=pitch)
        centre = view[45:56, 45:56].reshape(-1, 3).mean(axis=0)
        ph, pw = img.shape[:2]
        # The 10 degree view spans about 2 * dist * tan(5 deg) metres of wall around the centre.
        half = 2 * dist * math.tan(math.radians(5)) * 11 / 101 / 2
        r = max(1, int(half / h * ph))
        c = max(1, int(half / w * pw))
        want = img[ph // 2 - r : ph // 2 + r + 1, pw // 2 - c : pw // 2 + c + 1].reshape(-1, 3).mean(axis=0)
        assert np.abs(centre - want).max() < 25, p["name"]


def test_sports_hall_pole_where_the_camera_model_says():
    hall = PhotoRoom(hall=True, seed=0, n_photos=0)
    assert hall.name == "sports-hall" and hall.size_m.tolist() == [30.0, 60.0, 9.0]
    assert [p["centre_m"] for p in hall.poles_m] == [(-7.5, 0.0), (7.5, 0.0)]
    cam = Camera(320, 240, 90.0)
    img = hall.view(-7.5, -5.0, 1.5, 90.0, cam)  # 5 m south of the first pole, looking at it
    orange = (img[..., 0] > 150) & (img[..., 1] > 50) & (img[..., 1] < 170) & (img[..., 2] < 60)
    cols = np.flatnonzero(orange[130])
    width_want = 2 * cam.focal_px * math.tan(math.asin(0.15 / 5.0))
    assert cols.max() - cols.min() + 1 == pytest.approx(width_want, abs=1.5)
    assert (cols.min() + cols.max()) / 2 == pytest.approx((cam.width - 1) / 2, abs=0.6)
    rows = np.flatnonzero(orange[:, 160])
    # Front of the pole at 4.85 m: top (z = 4 m) and bottom (z = 0) rows from the pinhole model.
    d = 5.0 - 0.15
    assert rows.min() == pytest.approx((cam.height - 1) / 2 - cam.focal_px * (4.0 - 1.5) / d, abs=1.5)
    assert rows.max() == pytest.approx((cam.height - 1) / 2 + cam.focal_px * 1.5 / d, abs=1.5)


def test_photo_room_bad_inputs():
    with pytest.raises(InputError, match="outside the room box"):
        PhotoRoom(px_per_m=20).view(6.0, 0.0, 1.0, 0.0, Camera(16, 12))
    with pytest.raises(InputError, match="too large for OpenCV"):
        PhotoRoom(hall=True, px_per_m=600)
    with pytest.raises(InputError, match="not on the x\\+ wall"):
        PhotoRoom(px_per_m=20, placements=[{"name": "coffee", "wall": "x+", "centre_m": (4.0, 0, 1.5), "size_m": (1, 1)}])
    with pytest.raises(InputError, match="room size"):
        PhotoRoom(size_m=(10, -1, 3))


# -- recorded world -------------------------------------------------------------------------
def _recorded(tmp_path, size=(16, 12)):
    out = tmp_path / "rec"
    places = {"p0": (0.0, 0.0), "p1": (2.0, 0.0), "p2": (0.0, 3.0)}
    colours = {}
    with DatasetWriter(out, name="rec", camera=Camera(*size)) as w:
        for k, (name, (x, y)) in enumerate(places.items()):
            for j, heading in enumerate(range(0, 360, 45)):
                colour = (40 * k + 20, 25 * j + 10, 7)
                colours[(name, heading)] = colour
                img = np.zeros((size[1], size[0], 3), np.uint8)
                img[:] = colour
                img[0, 0] = (255, 255, 255)  # a corner marker: resizing must keep the orientation
                # Small jitter around each place's centre, as a real recording has.
                w.add(img, sequence=name, x=x + 0.01 * (j % 2) - 0.005, y=y, z=1.0, heading_deg=heading, place=name)
        w.add(np.zeros((size[1], size[0], 3), np.uint8), sequence="route", x=9.0, y=9.0, heading_deg=0.0)
    return Dataset.read(out), colours


def test_recorded_world_nearest_place_and_heading(tmp_path):
    ds, colours = _recorded(tmp_path)
    world = RecordedWorld(ds)
    np.testing.assert_allclose(world.place_xy_m, [[0, 0], [2, 0], [0, 3]], atol=1e-12)
    pos, dist, err = world.lookup(1.9, 0.3, 50.0)
    assert ds.frames["place"].iat[pos] == "p1" and ds.frames["heading_deg"].iat[pos] == 45.0
    assert dist == pytest.approx(math.hypot(0.1, 0.3)) and err == pytest.approx(-5.0)
    pos, dist, err = world.lookup(0.2, 2.0, 350.0)  # nearer p2 (1.02 m) than p0 (2.01 m); wraps to 0
    assert ds.frames["place"].iat[pos] == "p2" and ds.frames["heading_deg"].iat[pos] == 0.0
    assert err == pytest.approx(10.0)
    assert world.max_lookup_distance_m == pytest.approx(math.hypot(0.2, 1.0))
    img = world.view(-0.4, -0.2, 5.0, 182.0, Camera(16, 12))
    assert tuple(img[5, 5]) == colours[("p0", 180)]
    big = world.view(-0.4, -0.2, 5.0, 182.0, Camera(32, 24))  # resized to the asked camera
    assert big.shape == (24, 32, 3) and tuple(big[12, 16]) == colours[("p0", 180)]
    assert big[0, 0].min() > 150 and big[23, 31].max() < 200
    world.lookup(10.0, 0.0, 0.0)
    assert world.max_lookup_distance_m == pytest.approx(8.0)
    assert world.describe()["places"] == 3 and world.bounds() == pytest.approx((0.0, 2.0, 0.0, 3.0))
    world.reset_stats()
    assert world.max_lookup_distance_m == 0.0


def test_recorded_world_needs_places(tmp_path):
    out = tmp_path / "route"
    with DatasetWriter(out, name="route") as w:
        w.add(np.zeros((4, 4, 3), np.uint8), sequence="r", x=0.0, y=0.0, heading_deg=0.0)
    with pytest.raises(DatasetError, match="no frames with a place"):
        RecordedWorld(Dataset.read(out))


# -- load_world -------------------------------------------------------------------------------
def test_load_world_forms(tmp_path):
    room = load_world("photo-room", px_per_m=20, seed=2)
    assert isinstance(room, PhotoRoom) and not room.hall and room.seed == 2
    hall = load_world("sports-hall", px_per_m=10)
    assert hall.hall and hall.bounds() == (-15.0, 15.0, -30.0, 30.0)
    ds, _ = _recorded(tmp_path)
    rec = load_world(str(ds.root))
    assert isinstance(rec, RecordedWorld) and len(rec.place_names) == 3


def test_load_world_errors(tmp_path):
    with pytest.raises(InputError) as exc:
        load_world("moon-base")
    msg = str(exc.value)
    assert "unknown world 'moon-base'" in msg and "photo-room" in msg and "panorama-room:NAME_OR_PATH" in msg
    with pytest.raises(InputError, match="no option 'colour'"):
        load_world("photo-room", colour="red")
    with pytest.raises(InputError, match="needs a panorama"):
        load_world("panorama-room:")
    pano_file = tmp_path / "pano.png"
    cv2.imwrite(str(pano_file), _smooth_panorama(256))
    with pytest.raises(InputError, match="has no room box"):
        load_world(f"panorama-room:{pano_file}")
    world = load_world(f"panorama-room:{pano_file}", room_box_m=[-2, 2, -2, 2, -1.2, 1.5], capture_height_m=1.2)
    assert world.room_box_m.tolist() == pytest.approx([-2, 2, -2, 2, 0.0, 2.7])
    assert world.capture_m.tolist() == [0.0, 0.0, 1.2]
    with pytest.raises(InputError):
        load_world("panorama-room:no-such-panorama")


def test_sports_hall_pole_culling_changes_nothing():
    # Views with the pole just inside / outside the field of view: skipping the pole test for
    # out-of-view poles must give the same image as testing every ray.
    hall = PhotoRoom(hall=True, n_photos=0, px_per_m=10, cache_size=0)
    cam = Camera(64, 36, 90.0)
    for heading in (90.0, 90.0 + 44.0, 90.0 + 46.5, 90.0 + 60.0, 300.0):
        fast = hall.view(-7.5, -5.0, 1.5, heading, cam)
        full = hall.view(-7.5, -5.0, 1.5, heading, cam, pitch_deg=1e-12)  # pitch != 0: no culling
        assert np.abs(fast.astype(int) - full).max() <= 1, heading


def test_cli_reports_an_unknown_world_in_one_line_and_writes_nothing(cli, tmp_path):
    from conftest import assert_user_error

    out = tmp_path / "rec"
    result = cli("datasets", "render", "moon-base", "-o", out)
    assert_user_error(result, "unknown world 'moon-base'", "photo-room", "panorama-room:NAME_OR_PATH")
    assert not out.exists() and list(tmp_path.iterdir()) == []
    pano_file = tmp_path / "pano.png"
    cv2.imwrite(str(pano_file), _smooth_panorama(256))
    result = cli("datasets", "render", f"panorama-room:{pano_file}", "-o", out)
    assert_user_error(result, "has no room box")
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["pano.png"]


def test_describe_is_json_for_run_json(tmp_path):
    import json

    ds, _ = _recorded(tmp_path)
    worlds = [PhotoRoom(px_per_m=20, seed=5), PhotoRoom(hall=True, px_per_m=8),
              PanoramaRoom(_smooth_panorama(256), (-1, 1, -1, 1, 0, 2), capture_m=(0, 0, 1)), RecordedWorld(ds)]
    for w in worlds:
        d = json.loads(json.dumps(w.describe()))
        assert d["name"] == w.name
    room = json.loads(json.dumps(worlds[0].describe()))
    assert room["seed"] == 5 and room["size_m"] == [10.0, 10.0, 3.0] and len(room["photos"]) == 12
    assert worlds[1].describe()["poles"][0] == {"centre_m": [-7.5, 0.0], "radius_m": 0.15, "height_m": 4.0}


def test_recorded_world_reads_frames_lazily_through_its_cache(tmp_path):
    ds, colours = _recorded(tmp_path)
    world = RecordedWorld(ds, cache_size=2)
    assert len(world._cache) == 0  # nothing read when the world is made
    cam = Camera(16, 12)
    pos, _, _ = world.lookup(2.0, 0.0, 90.0)
    first = world.view(2.0, 0.0, 1.0, 90.0, cam)
    ds.image_path(pos).unlink()  # served from the cache from now on
    np.testing.assert_array_equal(world.view(2.0, 0.0, 1.0, 90.0, cam), first)
    world.view(0.0, 0.0, 1.0, 0.0, cam)
    world.view(0.0, 3.0, 1.0, 0.0, cam)  # the third frame evicts the least recently used one
    assert pos not in world._cache and len(world._cache) == 2
    with pytest.raises(InputError, match="image not found"):
        world.view(2.0, 0.0, 1.0, 90.0, cam)


def test_stepping_sideways_moves_a_wall_feature_where_the_camera_model_says():
    wall, half = 4.0, 0.25
    room = PanoramaRoom(_marker_panorama(wall, half), (-2, wall, -3, 3, -1.5, 1.5), capture_m=(0, 0, 0))
    cam = Camera(320, 240, 90.0)
    for y, z in [(1.0, 0.0), (-0.5, 0.3)]:
        img = room.view(1.0, y, z, 0.0, cam)
        red = (img[..., 0] > 170) & (img[..., 1] < 90)
        rows, cols = np.nonzero(red)
        # Marker centre (4, 0, 0) seen from (1, y, z): 1 m to our right is a negative yaw.
        dist = wall - 1.0
        col_want = cam.yaw_to_column(np.degrees(np.arctan2(0.0 - y, dist)))
        row_want = (cam.height - 1) / 2 - cam.focal_px * (0.0 - z) / dist
        assert cols.mean() == pytest.approx(col_want, abs=1.0)
        assert rows.mean() == pytest.approx(row_want, abs=1.0)
