"""``famcli datasets render``: layout geometry, realism, and rendered recordings that extract back."""

from __future__ import annotations

import glob
import shlex
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from famcli.camera import Camera, cut_view
from famcli.dataset import Dataset
from famcli.infra.errors import InputError, ParameterError
from famcli.render import CyberzooLayout, Realism, grid_places, plan_recording, render_recording, rotation_headings_deg
from famcli.worlds import PhotoRoom
from conftest import assert_user_error

CAM = Camera(64, 36, 90.0)


def _mad(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a.astype(np.float64) - b.astype(np.float64)).mean())


def _video_frames(path: Path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    out = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        out.append(frame[..., ::-1])
    cap.release()
    return out


def _leftovers(folder: Path, name: str) -> list[str]:
    return [p.name for p in folder.iterdir() if name in p.name]


# -- geometry of the layout ----------------------------------------------------------------


def test_grid_places_by_hand():
    assert grid_places(2, 1.0, (0.0, 0.0), "p") == [
        ("p0000", -0.5, -0.5), ("p0001", 0.5, -0.5), ("p0100", -0.5, 0.5), ("p0101", 0.5, 0.5)]
    g = grid_places(5, 1.0, (1.0, 2.0), "p")
    assert g[0] == ("p0000", -1.0, 0.0) and g[12] == ("p0202", 1.0, 2.0) and g[-1] == ("p0404", 3.0, 4.0)
    np.testing.assert_allclose(rotation_headings_deg(72)[:3], [0.0, 5.0, 10.0])
    np.testing.assert_allclose(rotation_headings_deg(4, 300.0), [300.0, 30.0, 120.0, 210.0])


def test_rectangular_grid_of_the_thesis_sports_hall():
    # nx along x, ny along y, row-major from the smallest y: worked by hand for 3 × 2 at 2 m
    assert grid_places((3, 2), 2.0, (0.0, 0.0), "p") == [
        ("p0000", -2.0, -1.0), ("p0001", 0.0, -1.0), ("p0002", 2.0, -1.0),
        ("p0100", -2.0, 1.0), ("p0101", 0.0, 1.0), ("p0102", 2.0, 1.0)]
    hall = PhotoRoom(hall=True, seed=0)  # 30 × 60 m: 29.5 × 59.5 m free inside the 0.25 m margin
    plan = plan_recording(hall, CyberzooLayout(grid=(11, 21), spacing_m=2.9, routes=()))
    xs, ys = sorted({p[1] for p in plan.places}), sorted({p[2] for p in plan.places})
    assert len(plan.places) == 231 == len(xs) * len(ys) and (len(xs), len(ys)) == (11, 21)  # thesis Fig. 8
    assert (xs[0], xs[-1], ys[0], ys[-1]) == pytest.approx((-14.5, 14.5, -29.0, 29.0))
    # 3 m (231 places over the whole 30 m width) would stand on the walls: refused, naming the limit
    with pytest.raises(ParameterError, match=r"11×21 grid .* 30.00 m .* 29.50 m free; use a spacing_m of at most 2.95"):
        plan_recording(hall, CyberzooLayout(grid=(11, 21), spacing_m=3.0, routes=()))
    with pytest.raises(ParameterError, match="grid must be at least 1"):
        CyberzooLayout(grid=(0, 3))


def test_plan_default_layout_in_the_photo_room():
    plan = plan_recording(PhotoRoom(seed=0), CyberzooLayout())
    xs = sorted({p[1] for p in plan.places})
    assert xs == [-2.0, -1.0, 0.0, 1.0, 2.0] and len(plan.places) == 25  # thesis: 5 × 5, 1 m apart
    assert len(plan.translation) == 49 and plan.translation_spacing_m == pytest.approx(4.0 / 6.0)
    assert [r.kind for r in plan.routes] == ["straight", "turns", "alternating", "half-circle"]
    for r in plan.routes:
        # 4 m at 0.5 m/s sampled at 10 fps: a pose every 5 cm, 4 m of path in 8 s.
        assert np.hypot(np.diff(r.x_m), np.diff(r.y_m)).sum() == pytest.approx(4.0, abs=1e-3)  # chords of an arc
        assert r.t_s[-1] == pytest.approx(8.0, abs=1e-6)
        assert np.all(np.abs(r.x_m) <= 4.75) and np.all(np.abs(r.y_m) <= 4.75)
    assert plan.notes == [] and plan.height_m == 1.5  # the photo room's default camera height


def test_plan_shrinks_defaults_to_a_small_world_and_rejects_explicit_misfits():
    room = PhotoRoom(size_m=(3.0, 3.0, 3.0), seed=0)  # 3 m - 2 × 0.25 m margin = 2.5 m free
    plan = plan_recording(room, CyberzooLayout(routes=("straight",)))
    assert plan.spacing_m == 0.62  # floor(2.5 / 4, 2 decimals)
    assert any("0.62 m apart" in n for n in plan.notes)
    straight = plan.routes[0]
    assert np.ptp(straight.x_m) <= 2.5 and np.ptp(straight.x_m) == pytest.approx(2.45, abs=0.051)
    with pytest.raises(InputError, match="at most 0.62"):
        plan_recording(room, CyberzooLayout(spacing_m=1.0, routes=()))
    with pytest.raises(ParameterError, match="shorter route_length_m"):
        plan_recording(room, CyberzooLayout(routes=("straight",), route_length_m=3.0))


def test_yaw_jitter_keeps_one_full_turn():
    from famcli.render import _turn_headings

    lay = CyberzooLayout(headings=72, start_heading_deg=30.0)
    real = Realism(yaw_jitter_deg=2.0, seed=1)
    hd = _turn_headings(lay, real, real.rng(0))
    unwrapped = np.unwrap(np.deg2rad(hd))
    steps = np.rad2deg(np.diff(unwrapped))
    assert hd[0] == 30.0 and np.all(steps > 0) and steps.std() > 1.0
    # n increments make 360°: the last frame is one (jittered, positive) increment short of a full turn.
    assert 360.0 - 5 * 0.1 > np.rad2deg(unwrapped[-1] - unwrapped[0]) > 360.0 - 5 - 4 * 2.0 * 2


def test_realism_degrade_by_hand():
    rng = np.random.default_rng(0)
    flat = np.full((60, 80, 3), 100, np.uint8)
    off = Realism()
    assert off.degrade(flat, 1.0, 0.0, rng) is flat and not off.active
    assert int(Realism().degrade(flat, 1.2, 0.0, rng)[0, 0, 0]) == 120
    noisy = Realism(noise_sigma=5.0).degrade(flat, 1.0, 0.0, rng).astype(float) - 100.0
    assert noisy.std() == pytest.approx(5.0, rel=0.05) and abs(noisy.mean()) < 0.2
    edge = np.zeros((4, 6, 3), np.uint8)
    edge[:, 3:] = 255
    blurred = Realism(motion_blur=1.0).degrade(edge, 1.0, 3.0, rng)
    # A 3-wide box across the step: (0 + 0 + 255) / 3 = 85 at column 2, (0 + 255 + 255) / 3 = 170 at column 3.
    assert blurred[0, :, 0].tolist() == [0, 0, 85, 170, 255, 255]
    ramp = np.tile(np.linspace(0, 255, 80, dtype=np.uint8)[None, :, None], (60, 1, 3))
    mad_lo = _mad(Realism(jpeg_quality=5).degrade(ramp, 1.0, 0.0, rng), ramp)
    mad_hi = _mad(Realism(jpeg_quality=95).degrade(ramp, 1.0, 0.0, rng), ramp)
    assert 0 <= mad_hi < mad_lo and mad_lo > 1.0
    t = np.linspace(0, 10, 11)
    g = Realism(exposure_drift=0.1).gains(t, np.random.default_rng(2))
    assert np.all(np.abs(g - 1) <= 0.1 + 1e-12) and np.ptp(g) > 0.02
    assert np.all(Realism().gains(t, rng) == 1.0)
    with pytest.raises(ParameterError, match="jpeg_quality must be within 1–100"):
        Realism(jpeg_quality=0)


# -- a small rendered recording, extracted back ------------------------------------------------


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    from conftest import run_cli

    out = tmp_path_factory.mktemp("render") / "rec"
    r = run_cli("--quiet", "datasets", "render", "photo-room", "-o", out, "--grid", "2", "--headings", "72",
                "--size", "64x36", "--translation-grid", "3", "--routes", "straight,half-circle",
                "--route-length-m", "1.0")
    assert r.exit_code == 0, r.stderr
    return out


def test_render_writes_the_layout(small):
    assert sorted(p.name for p in (small / "rotation").glob("*.mp4")) == ["p0000.mp4", "p0001.mp4", "p0100.mp4",
                                                                          "p0101.mp4"]
    placements = pd.read_csv(small / "rotation" / "placements.csv")
    assert list(placements.columns) == ["video", "place", "x", "y", "z", "start_heading_deg"]
    assert placements[["x", "y"]].values.tolist() == [[-0.5, -0.5], [0.5, -0.5], [-0.5, 0.5], [0.5, 0.5]]
    assert (placements["z"] == 1.5).all() and (placements["start_heading_deg"] == 0).all()
    assert (small / "routes" / "straight" / "metadata.yaml").is_file()
    assert (small / "run.json").is_file() and (small / "preview.png").is_file()
    import json

    run = json.loads((small / "run.json").read_text())
    assert run["parameters"]["layout"]["grid"] == 2 and run["parameters"]["camera"]["width"] == 64


def _readme_commands(folder: Path) -> list[list[str]]:
    text = (folder / "README.md").read_text()
    block = text.split("```")[1]
    cmds = []
    for line in block.strip().splitlines():
        args = shlex.split(line)
        assert args[0] == "famcli"
        expanded = []
        for a in args[1:]:
            expanded += sorted(glob.glob(a)) if "*" in a else [a]
        cmds.append(expanded)
    return cmds


@pytest.mark.slow  # a whole pipeline (make test runs it; -m 'not slow' skips it)
def test_readme_commands_extract_the_rendered_poses_and_frames(small, cli, monkeypatch, tmp_path):
    import shutil

    rec = tmp_path / "rec"
    shutil.copytree(small, rec)
    monkeypatch.chdir(rec)
    cmds = _readme_commands(rec)
    assert any(c[:2] == ["extract", "video"] for c in cmds) and any(c[:2] == ["extract", "bag"] for c in cmds)
    for c in cmds:
        r = cli("--quiet", *c)
        assert r.exit_code == 0, (c, r.stderr)
    world = PhotoRoom(seed=0)  # what `photo-room` loads

    # Rotation videos: headings 5 k, positions exact, frames within codec tolerance of direct renders.
    arena = Dataset.read(rec / "arena")
    f = arena.frames
    assert len(f) == 4 * 72 and sorted(arena.places()) == ["p0000", "p0001", "p0100", "p0101"]
    assert arena.camera.hfov_deg == 90.0
    for place, x, y in (("p0000", -0.5, -0.5), ("p0101", 0.5, 0.5)):
        sel = f[f["place"] == place].sort_values("index")
        np.testing.assert_allclose(sel[["x", "y", "z"]].values, np.tile([x, y, 1.5], (72, 1)))
        err = (sel["heading_deg"].to_numpy() - 5.0 * np.arange(72) + 180) % 360 - 180
        assert np.abs(err).max() < 0.1 * 5.0  # within a tenth of a step
        for k in (0, 13, 36, 71):
            got = arena.read_image(int(sel.index[k]))
            same = _mad(got, world.view(x, y, 1.5, 5.0 * k, CAM))
            other = _mad(got, world.view(x, y, 1.5, 5.0 * k + 10.0, CAM))
            assert same < 8.0 and same < other / 2, (place, k, same, other)

    # Route bags: PoseStamped back exactly; rgb8 frames are lossless.
    route = Dataset.read(rec / "route-straight")
    truth = pd.read_csv(rec / "routes" / "straight_truth.csv")
    rf = route.frames
    assert len(rf) == len(truth) == 21  # 1 m at 5 cm steps
    # By hand: a 1 m straight route heading 0, centred on the room's centre.
    np.testing.assert_allclose(rf["x"], np.linspace(-0.5, 0.5, 21), atol=1e-6)
    np.testing.assert_allclose(rf["y"], 0.0, atol=1e-9)
    np.testing.assert_allclose(rf["heading_deg"], 0.0, atol=1e-6)
    np.testing.assert_allclose(rf["t"], np.arange(21) * 0.1, atol=1e-6)
    for k in (0, 10, 20):
        assert _mad(route.read_image(k), world.view(rf["x"][k], rf["y"][k], 1.5, 0.0, CAM)) < 0.01
    half = Dataset.read(rec / "route-half-circle").frames
    # Half circle of length 1 m: radius 1/π, heading turning 0 → 180° (left), ends 2R away across.
    assert half["heading_deg"].iloc[0] == pytest.approx(0.0, abs=1e-6)
    assert half["heading_deg"].iloc[-1] == pytest.approx(180.0, abs=1e-6)
    assert np.hypot(half["x"].iloc[-1] - half["x"].iloc[0], half["y"].iloc[-1] - half["y"].iloc[0]) == \
        pytest.approx(2 / np.pi, abs=1e-6)

    # Translation stills: a dataset already, on a 3 × 3 grid over the rotation grid's 1 m extent.
    tr = Dataset.read(rec / "translation")
    assert sorted(set(tr.frames["x"])) == [-0.5, 0.0, 0.5] and sorted(set(tr.frames["y"])) == [-0.5, 0.0, 0.5]
    assert (tr.frames["heading_deg"] == 0).all() and tr.camera.width == 64
    for i in (0, 4, 8):
        x, y = tr.frames["x"].iat[i], tr.frames["y"].iat[i]
        assert _mad(tr.read_image(i), world.view(x, y, 1.5, 0.0, CAM)) == 0.0


def test_render_is_deterministic_for_a_seed(cli, tmp_path):
    args = ["--quiet", "datasets", "render", "photo-room", "--grid", "1", "--headings", "8", "--size", "32x18",
            "--translation-grid", "1", "--routes", "straight", "--route-length-m", "0.3", "--yaw-jitter-deg", "3",
            "--wobble-m", "0.05", "--exposure-drift", "0.1", "--noise-sigma", "4", "--motion-blur", "0.5",
            "--quality", "60"]
    for name, seed in (("a", "3"), ("b", "3"), ("c", "4")):
        r = cli(*args, "-o", tmp_path / name, "--seed", seed)
        assert r.exit_code == 0, r.stderr
    ta, tb, tc = (pd.read_csv(tmp_path / n / "rotation" / "truth.csv") for n in "abc")
    pd.testing.assert_frame_equal(ta, tb)
    assert not np.allclose(ta["heading_deg"], tc["heading_deg"])
    assert not np.allclose(ta["heading_deg"], np.arange(8) * 45.0)  # jitter was applied
    assert ta["z"].std() > 0
    fa, fb, fc = (_video_frames(tmp_path / n / "rotation" / "p0000.mp4") for n in "abc")
    assert len(fa) == 8 and all(np.array_equal(a, b) for a, b in zip(fa, fb))
    assert not all(np.array_equal(a, c) for a, c in zip(fa, fc))
    sa = cv2.imread(str(next((tmp_path / "a" / "translation" / "frames").iterdir())))
    sb = cv2.imread(str(next((tmp_path / "b" / "translation" / "frames").iterdir())))
    assert np.array_equal(sa, sb)


def test_ros1_bags(cli, tmp_path):
    out = tmp_path / "rec"
    r = cli("--quiet", "datasets", "render", "photo-room", "-o", out, "--grid", "1", "--headings", "8",
            "--size", "32x18", "--translation-grid", "1", "--routes", "turns", "--route-length-m", "1.0",
            "--bag-format", "ros1")
    assert r.exit_code == 0, r.stderr
    bag = out / "routes" / "turns.bag"
    assert bag.is_file() and "famcli extract bag routes/turns.bag" in (out / "README.md").read_text()
    r = cli("--quiet", "extract", "bag", bag, "-o", tmp_path / "ds", "--topic", "/camera/image", "--pose-topic", "/pose")
    assert r.exit_code == 0, r.stderr
    got = Dataset.read(tmp_path / "ds").frames
    truth = pd.read_csv(out / "routes" / "turns_truth.csv")
    np.testing.assert_allclose(got[["x", "y"]].values, truth[["x", "y"]].values, atol=2e-6)
    err = (got["heading_deg"].values - truth["heading_deg"].values + 180) % 360 - 180
    assert np.abs(err).max() < 1e-3
    assert np.ptp(truth["heading_deg"]) > 0  # σ = 15° turns happened


def test_panorama_room_recording_matches_the_panorama_cut_at_the_capture_point(cli, shared, tmp_path, monkeypatch):
    from famcli.sources.panorama import read_panorama

    pano_path = shared("polyhaven-hdri/lebombo_1k.hdr")
    monkeypatch.setenv("FAMCLI_DATASETS_PATH", str(pano_path.parent.parent))
    monkeypatch.setenv("FAMCLI_CACHE", str(tmp_path / "empty-cache"))
    out = tmp_path / "rec"
    r = cli("--quiet", "datasets", "render", "panorama-room:lebombo", "-o", out, "--grid", "1", "--headings", "8",
            "--size", "64x36", "--translation-grid", "3", "--routes", "none", "--heading", "90")
    assert r.exit_code == 0, r.stderr
    tr = Dataset.read(out / "translation")
    centre = tr.frames.index[(tr.frames["x"] == 0) & (tr.frames["y"] == 0)][0]
    assert tr.frames["z"].iat[centre] == 1.5  # the catalog's capture height
    # At the capture point the room box changes nothing: the view is the panorama's pinhole cut.
    ref = cut_view(read_panorama(pano_path), CAM, 90.0, 0.0)
    assert _mad(tr.read_image(int(centre)), ref) < 2.0
    frames = _video_frames(out / "rotation" / "p0000.mp4")
    assert len(frames) == 8
    assert _mad(frames[2], ref) < 8.0  # frame 2 of 8 looks along 90°
    import hashlib
    import json

    run = json.loads((out / "run.json").read_text())
    assert run["inputs"]["source_sha256"] == hashlib.sha256(pano_path.read_bytes()).hexdigest()


# -- bad input --------------------------------------------------------------------------------


def test_bad_inputs_leave_nothing(cli, tmp_path):
    base = ["--quiet", "datasets", "render"]
    small = ["--grid", "1", "--headings", "8", "--size", "32x18", "--translation-grid", "1", "--routes", "none"]
    out = tmp_path / "rec"
    r = cli(*base, "photo-room", "-o", out, "--grid", "5", "--spacing", "5")
    assert_user_error(r, "--spacing", "at most 2.38")  # (10 - 0.5) / 4
    for bad in ("0x3", "11x", "3x4x5"):
        r = cli(*base, "photo-room", "-o", out, *small[2:], "--grid", bad)
        assert_user_error(r, "--grid")
    r = cli(*base, "no-such-world", "-o", out, *small)
    assert_user_error(r, "unknown world 'no-such-world'")
    r = cli(*base, "photo-room", "-o", out, *small[:-2], "--routes", "zigzag")
    assert_user_error(r, "zigzag")
    r = cli(*base, "photo-room", "-o", out, *small, "--quality", "0")
    assert_user_error(r, "--quality")
    r = cli(*base, "photo-room", "-o", out, *small, "--motion-blur", "2")
    assert_user_error(r, "--motion-blur")
    r = cli(*base, "photo-room", "-o", out, *small, "--noise-sigma", "-1")
    assert_user_error(r, "--noise-sigma must not be negative")
    r = cli(*base, "photo-room", "-o", out, *small[:-2], "--routes", "straight", "--route-length-m", "30")
    assert_user_error(r, "shorter --route-length-m")
    r = cli(*base, "photo-room", "-o", tmp_path / "missing" / "rec", *small)
    assert_user_error(r, "does not exist")
    assert _leftovers(tmp_path, "rec") == []
    # An existing output is refused without --overwrite and kept as it was.
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    r = cli(*base, "photo-room", "-o", out, *small)
    assert_user_error(r, "already exists", "--overwrite")
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    r = cli(*base, "photo-room", "-o", out, *small, "--overwrite")
    assert r.exit_code == 0 and not (out / "keep.txt").exists() and (out / "README.md").is_file()


def test_outdoor_panorama_without_a_room_box_is_refused(cli, shared, tmp_path, monkeypatch):
    root = shared("polyhaven-hdri").parent
    monkeypatch.setenv("FAMCLI_DATASETS_PATH", str(root))
    r = cli("--quiet", "datasets", "render", "panorama-room:forest_slope", "-o", tmp_path / "rec", "--grid", "1")
    assert_user_error(r, "no room box")
    assert _leftovers(tmp_path, "rec") == []


def test_a_failure_while_rendering_leaves_nothing(tmp_path):
    class Failing(PhotoRoom):
        calls = 0

        def view(self, *a, **k):
            Failing.calls += 1
            if Failing.calls > 20:
                raise InputError("simulated failure")
            return super().view(*a, **k)

    with pytest.raises(InputError, match="simulated"):
        render_recording(Failing(seed=0), tmp_path / "rec", Camera(32, 18, 90),
                         CyberzooLayout(grid=2, headings=8, translation_grid=2, routes=("straight",),
                                        route_length_m=0.5), show_progress=False)
    assert list(tmp_path.iterdir()) == []


def test_panorama_file_rendered_with_room_box_and_capture_height(cli, tmp_path):
    import json

    import cv2

    from famcli.worlds.panorama_room import PanoramaRoom

    rng = np.random.default_rng(4)
    pano = cv2.resize(rng.integers(0, 256, (16, 32, 3), dtype=np.uint8), (256, 128), interpolation=cv2.INTER_NEAREST)
    path = tmp_path / "pano.png"
    cv2.imwrite(str(path), cv2.cvtColor(pano, cv2.COLOR_RGB2BGR))
    args = ("--grid", "1", "--headings", "8", "--size", "32x18", "--translation-grid", "3", "--translation-spacing",
            "0.5", "--routes", "none")
    # An image file has no catalog room box: simulate homing's options give one, here too.
    assert_user_error(cli("datasets", "render", f"panorama-room:{path}", "-o", tmp_path / "x", *args), "no room box")
    out = tmp_path / "rec"
    r = cli("--quiet", "datasets", "render", f"panorama-room:{path}", "-o", out, *args,
            "--room-box", "-3,3,-2,2,-1,1.5", "--capture-height", "1.2")
    assert r.exit_code == 0, r.stderr
    world = json.loads((out / "run.json").read_text())["inputs"]["world"]
    # The box is given around the capture point; the world's origin is the floor below it (z + 1.2 m).
    assert world["room_box_m"] == pytest.approx([-3, 3, -2, 2, 0.2, 2.7])
    assert world["capture_m"] == pytest.approx([0, 0, 1.2])
    tr = Dataset.read(out / "translation")
    assert np.allclose(tr.frames["z"], 1.2)  # recorded at the capture height
    room = PanoramaRoom(pano, (-3, 3, -2, 2, 0.2, 2.7), capture_m=(0, 0, 1.2))
    cam = Camera(32, 18, 90.0)
    for i in range(len(tr)):
        f = tr.frames.iloc[i]
        want = room.view(f["x"], f["y"], 1.2, f["heading_deg"], cam)
        assert _mad(tr.read_image(i), want) < 1.0, (f["x"], f["y"])
    assert_user_error(cli("datasets", "render", "photo-room", "-o", tmp_path / "y", *args, "--room-box",
                          "-3,3,-2,2,-1,1.5"), "--room-box", "panorama-room")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pano.png", "rec"]


def test_render_preview_figure_format_and_dpi(tmp_path, cli):
    """The contact sheet follows --figure-format (preview.svg, no PNG) and --dpi (pixels ∝ dpi: 2× at 2× the dpi)."""
    base = ["--quiet", "datasets", "render", "photo-room", "--grid", "1", "--headings", "4", "--size", "32x18",
            "--translation-grid", "1", "--routes", "none"]
    r = cli(*base, "-o", tmp_path / "svg", "--figure-format", "svg")
    assert r.exit_code == 0, r.stderr
    assert (tmp_path / "svg" / "preview.svg").read_text().lstrip().startswith("<?xml")
    assert not (tmp_path / "svg" / "preview.png").exists()
    sizes = []
    for dpi in (40, 80):
        assert cli(*base, "-o", tmp_path / f"d{dpi}", "--dpi", str(dpi)).exit_code == 0
        img = cv2.imread(str(tmp_path / f"d{dpi}" / "preview.png"))
        sizes.append(np.array(img.shape[:2]))
    assert np.abs(sizes[1] - 2 * sizes[0]).max() <= 1, sizes


# -- turns as a dataset, supersampling, parallel places -------------------------------------------------


@pytest.fixture(scope="module")
def room():
    return PhotoRoom()


def test_turns_as_a_dataset_hold_the_world_views_at_their_labels(cli, tmp_path, room):
    """`--turns dataset`: every frame is the world's own view at the place and nominal heading it is labelled with,
    byte for byte (no video between), and two workers write the same bytes as one."""
    args = ["--quiet", "datasets", "render", "photo-room", "--grid", "2", "--spacing", "1", "--headings", "8",
            "--size", "32x18", "--translation-grid", "1", "--routes", "none", "--turns", "dataset"]
    for name, jobs in (("one", "1"), ("two", "2")):
        r = cli(*args, "-o", tmp_path / name, "--jobs", jobs)
        assert r.exit_code == 0, r.stderr
    assert not list((tmp_path / "one" / "rotation").glob("*.mp4"))
    ds = Dataset.read(tmp_path / "one" / "rotation")
    assert len(ds) == 4 * 8 and sorted(ds.places()) == ["p0000", "p0001", "p0100", "p0101"]
    world, cam = room, Camera(32, 18, 90.0)
    frames = ds.frames
    for i in range(len(ds)):
        row = frames.iloc[i]
        k = int(row["index"])
        assert row["heading_deg"] == pytest.approx(45.0 * k)  # 8 frames of a counter-clockwise turn from 0°
        assert (row["x"], row["y"]) in {(-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)}
        expected = world.view(float(row["x"]), float(row["y"]), float(row["z"]), 45.0 * k, cam)
        assert np.array_equal(ds.read_image(i), expected)
    one, two = (sorted((tmp_path / n / "rotation" / "frames").iterdir()) for n in ("one", "two"))
    assert [p.name for p in one] == [p.name for p in two]
    assert all(a.read_bytes() == b.read_bytes() for a, b in zip(one, two))
    places = pd.read_csv(tmp_path / "one" / "rotation" / "places.csv")
    assert places["place"].tolist() == ["p0000", "p0001", "p0100", "p0101"]


def test_jittered_turns_as_a_dataset_keep_nominal_labels_and_true_poses(cli, tmp_path, room):
    """With yaw jitter the labels stay the nominal turn (what a user's `extract video --rotation` assigns) and
    truth.csv records where each frame really looked; the frames are the views at the true headings."""
    r = cli("--quiet", "datasets", "render", "photo-room", "--grid", "1", "--headings", "8", "--size", "32x18",
            "--translation-grid", "1", "--routes", "none", "--turns", "dataset", "--yaw-jitter-deg", "4",
            "-o", tmp_path / "rec")
    assert r.exit_code == 0, r.stderr
    ds = Dataset.read(tmp_path / "rec" / "rotation")
    truth = pd.read_csv(tmp_path / "rec" / "rotation" / "truth.csv")
    assert ds.frames["heading_deg"].tolist() == pytest.approx(list(np.arange(8) * 45.0))
    assert not np.allclose(truth["heading_deg"], np.arange(8) * 45.0)
    world, cam = room, Camera(32, 18, 90.0)
    for i, h in enumerate(truth["heading_deg"]):
        assert np.array_equal(ds.read_image(i), world.view(0.0, 0.0, float(truth["z"][i]), float(h), cam))


def test_supersampled_frames_are_block_means_of_the_larger_render(cli, tmp_path, room):
    """`--supersample 2`: each frame is the mean of 2×2 pixel blocks of the view rendered at twice the size."""
    r = cli("--quiet", "datasets", "render", "photo-room", "--grid", "1", "--headings", "4", "--size", "32x18",
            "--translation-grid", "1", "--routes", "none", "--turns", "dataset", "--supersample", "2",
            "-o", tmp_path / "rec")
    assert r.exit_code == 0, r.stderr
    ds = Dataset.read(tmp_path / "rec" / "rotation")
    world = room
    for i in range(4):
        big = world.view(0.0, 0.0, float(ds.frames["z"][i]), 90.0 * i, Camera(64, 36, 90.0)).astype(np.float64)
        means = big.reshape(18, 2, 32, 2, 3).mean(axis=(1, 3))
        frame = ds.read_image(i).astype(np.float64)
        assert frame.shape == (18, 32, 3) and np.abs(frame - means).max() <= 0.5 + 1e-9  # rounded to 8 bits
    still = Dataset.read(tmp_path / "rec" / "translation")
    assert still.read_image(0).shape == (18, 32, 3)
    assert "2× that size" in (tmp_path / "rec" / "README.md").read_text()


def test_bad_turns_supersample_and_jobs_leave_nothing(cli, tmp_path):
    base = ["--quiet", "datasets", "render", "photo-room", "--grid", "1", "--headings", "8", "--size", "32x18",
            "--translation-grid", "1", "--routes", "none", "-o", tmp_path / "rec"]
    assert_user_error(cli(*base, "--turns", "frames"), "--turns")
    assert_user_error(cli(*base, "--supersample", "0"), "--supersample")
    assert_user_error(cli(*base, "--jobs", "0"), "--jobs")
    # The frame actually rendered (size × supersample) is what --max-pixels limits.
    assert_user_error(cli(*base, "--supersample", "4", "--max-pixels", "5000"), "--max-pixels")
    assert _leftovers(tmp_path, "rec") == []


def test_rectangular_translation_grid_covers_each_axis_at_its_spacing(cli, tmp_path):
    """--translation-grid NXxNY: NX stills along x, NY along y, one spacing, centred on the room (thesis Table II)."""
    out = tmp_path / "rec"
    r = cli("--quiet", "datasets", "render", "photo-room", "-o", out, "--grid", "1", "--headings", "8", "--size",
            "32x18", "--translation-grid", "3x5", "--translation-spacing", "2", "--routes", "none", "--turns", "dataset")
    assert r.exit_code == 0, r.stderr
    tr = Dataset.read(out / "translation")
    xs, ys = np.unique(tr.frames["x"].round(6)), np.unique(tr.frames["y"].round(6))
    # the photo room is centred on (0, 0): 3 columns at −2, 0, 2 and 5 rows at −4 … 4
    assert xs.tolist() == pytest.approx([-2, 0, 2]) and ys.tolist() == pytest.approx([-4, -2, 0, 2, 4])
    assert len(tr) == 15
    # a grid wider than the room along one axis is refused with the axis's free width, nothing written
    bad = cli("datasets", "render", "photo-room", "-o", tmp_path / "bad", "--grid", "1", "--headings", "8", "--size",
              "32x18", "--translation-grid", "3x9", "--translation-spacing", "2", "--routes", "none")
    assert_user_error(bad, "3×9 grid", "--translation-spacing", "9.50 m free")
    assert not (tmp_path / "bad").exists()
