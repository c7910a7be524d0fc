"""famcli.homing: kinematics, strategies, trials, open loop (thesis §VII, Baddeley §III)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pandas as pd
import pytest

from famcli.camera import Camera
from famcli.homing.agent import AgentState, limit_turn_deg, step_agent
from famcli.features import crop
from famcli.features.base import Representation
from famcli.homing.strategies import ScanStrategy, WindowStrategy
from famcli.homing.trial import (
    HomingParams, TrainingRoute, distance_to_polyline_m, rate_from_step_time_hz, run_trial, run_trials,
    summarise_trials, training_views, wilson_interval,
)
from famcli.model import FamiliarityModel


class GreyPixels(Representation):
    """Independent reference representation: greyscale (mean of RGB) flattened, scaled to [0, 1]."""

    name = "grey"

    def encode(self, images, first_index=0):
        a = np.asarray(images, dtype=np.float32)
        if a.ndim == 4:
            a = a.mean(axis=-1)
        return (a.reshape(len(a), -1) / 255.0).astype(np.float32)

    def get_params(self):
        return {"name": self.name}


def perfect():
    from famcli.memory.perfect import PerfectMemory

    return PerfectMemory()


def grey_model(memory=None):
    """Grey pixels of the centre third (the thesis's stored part) and a memory (perfect by default)."""
    return FamiliarityModel(GreyPixels(), memory if memory is not None else perfect(), crop="centre-third")


@pytest.fixture(scope="module")
def lebombo_room(shared):
    """A real Poly Haven panorama on its room box (approximate parallax)."""
    import yaml
    from famcli.sources.panorama import read_panorama
    from famcli.worlds.panorama_room import PanoramaRoom

    from conftest import ROOT

    manifest = yaml.safe_load((ROOT / "datasets" / "lebombo.yaml").read_text())
    pano = read_panorama(shared("polyhaven-hdri/lebombo_1k.hdr"))
    return PanoramaRoom(pano, manifest["room_box_m"], (0.0, 0.0, 0.0))


# --------------------------------------------------------------------------- kinematics
def test_speed_times_time_is_distance():
    s = AgentState(1.0, 2.0, 30.0)
    for _ in range(40):
        s = step_agent(s, 30.0, speed_m_s=0.5, dt_s=0.2)
    # 40 steps × 0.2 s = 8 s at 0.5 m/s = 4 m along 30°.
    assert s.t_s == pytest.approx(8.0)
    assert s.x_m == pytest.approx(1.0 + 4.0 * math.cos(math.radians(30)))
    assert s.y_m == pytest.approx(2.0 + 4.0 * math.sin(math.radians(30)))


def test_turn_rate_limit_holds_and_goes_the_short_way():
    # 30°/s at 0.5 s per step: at most 15° per step; target 90° → 15, 30, …, 90 then stays.
    s = AgentState(0.0, 0.0, 0.0)
    headings = []
    for _ in range(8):
        s = step_agent(s, 90.0, speed_m_s=1.0, dt_s=0.5, max_turn_rate_deg_s=30.0)
        headings.append(s.heading_deg)
    assert headings == pytest.approx([15, 30, 45, 60, 75, 90, 90, 90])
    # Hand-worked positions: sum of 0.5 m steps along each heading.
    expect_x = sum(0.5 * math.cos(math.radians(h)) for h in headings)
    assert s.x_m == pytest.approx(expect_x)
    assert limit_turn_deg(350.0, 10.0, 5.0) == pytest.approx(355.0)  # across 0°, the short way
    assert limit_turn_deg(10.0, 350.0, 100.0) == pytest.approx(350.0)


def test_heading_noise_has_the_requested_spread():
    rng = np.random.default_rng(3)
    s0 = AgentState(0.0, 0.0, 100.0)
    turns = [step_agent(s0, 100.0, 0.5, 0.1, noise_deg=5.0, rng=rng).heading_deg - 100.0 for _ in range(4000)]
    assert np.std(turns) == pytest.approx(5.0, rel=0.05)
    assert abs(np.mean(turns)) < 0.3


# --------------------------------------------------------------------------- strategies
def test_centre_third_is_centred():
    for w in (48, 60, 64, 90, 97):
        x0, x1 = crop.bounds(w, "centre-third")
        assert abs((x1 - x0) - w / 3) <= 1
        assert (x0 + x1 - 1) / 2 == (w - 1) / 2  # centre column = image centre
    assert crop.bounds(100, (0.25, 0.75)) == (25, 75)
    assert crop.bounds(100, "full") == (0, 100)


@pytest.mark.parametrize("shift_px", [-9, -1, 0, 3, 12])
def test_window_angle_for_a_shifted_view_is_the_camera_models(shift_px):
    rng = np.random.default_rng(0)
    texture = rng.integers(0, 256, size=(24, 260, 3), dtype=np.uint8)
    camera = Camera(96, 24, 90.0)
    train = texture[None, :, 80:176]
    model = grey_model().fit(train)
    # The camera turned right by shift_px columns: the stored scene is now shift_px columns
    # further left, so the agent must turn left (positive yaw) by atan(shift / f), f = 48 px.
    view = texture[:, 80 + shift_px:176 + shift_px]
    d = WindowStrategy(step_px=1).decide_image(view, camera, model)
    assert d.yaw_deg == pytest.approx(math.degrees(math.atan(shift_px / 48.0)), abs=1e-9)
    assert d.familiarity == pytest.approx(0.0, abs=1e-3)  # exact match: SSD 0


def test_windows_are_symmetric_and_include_straight_on():
    camera = Camera(64, 36, 90.0)
    x0, x1 = crop.bounds(64, "centre-third")
    starts, yaw = WindowStrategy(step_px=2).windows(camera, (x0, x1))
    assert x0 in starts
    assert yaw[list(starts).index(x0)] == 0.0
    assert starts.min() >= 0 and starts.max() + (x1 - x0) <= 64
    assert np.all(np.diff(starts) == 2)


def test_scan_recovers_a_heading_offset(lebombo_room):
    camera = Camera(60, 20, 90.0)
    route = TrainingRoute.from_travel([0.0, -0.5], [0.0, 0.0], [180.0, 180.0])
    model = grey_model().fit(training_views(lebombo_room, route, camera, 0.0))
    view_at = lambda offs: lebombo_room.views(
        np.array([[-0.5, 0.0, 0.0, 20.0 + o] for o in offs]), camera)  # trained heading is 0°; we face 20°
    d = ScanStrategy(width_deg=60, step_deg=5).decide(view_at, camera, model)
    assert d.yaw_deg == -20.0
    assert d.familiarity == pytest.approx(0.0, abs=1e-3)


# --------------------------------------------------------------------------- trials
def test_route_geometry_helpers():
    d = distance_to_polyline_m([0.0, 1.0, 3.0, 2.0], [1.0, -2.0, 0.0, 0.5], np.array([0.0, 2.0, 2.0]), np.array([0.0, 0.0, 2.0]))
    assert d == pytest.approx([1.0, 2.0, 1.0, 0.0])
    r = TrainingRoute.from_travel([0, 3, 3], [0, 0, 4], [0, 90, 90])
    assert r.length_m == pytest.approx(7.0)
    assert r.view_heading_deg == pytest.approx([180, 270, 270])
    # A recording whose camera faced the direction of travel: home is its last frame.
    frames = pd.DataFrame({"x": [0.0, 1.0, 2.0], "y": [0.0, 0.0, 0.0], "heading_deg": [0.0, 0.0, 0.0]})
    fwd = TrainingRoute.from_frames(frames)
    assert fwd.home_m == (2.0, 0.0) and fwd.view_heading_deg == pytest.approx([0, 0, 0])
    back = TrainingRoute.from_frames(frames.assign(heading_deg=180.0))
    assert back.home_m == (0.0, 0.0)


def test_rate_from_step_time():
    assert rate_from_step_time_hz(0.1) == pytest.approx(10.0)
    assert rate_from_step_time_hz(0.1, cpu_scale=4) == pytest.approx(2.5)
    assert rate_from_step_time_hz(0.001) == 20.0  # clipped at the default 20 Hz


def _straight(length_m=2.4, spacing_m=0.1):
    # Home at (1.2, -0.8); flown outwards along -x (heading 180°), so views face +x (home).
    n = int(round(length_m / spacing_m)) + 1
    x = 1.2 - np.arange(n) * spacing_m
    return TrainingRoute.from_travel(x, np.full(n, -0.8), np.full(n, 180.0))


def test_straight_route_homes_from_an_offset_start(lebombo_room):
    camera = Camera(60, 20, 90.0)
    route = _straight()
    model = grey_model().fit(training_views(lebombo_room, route, camera, 0.0))
    params = HomingParams(rate_hz=5.0, stop_radius_m=0.25, start_offset_m=(0.0, 0.3), heading_offset_deg=10.0,
                          z_m=0.0)
    res = run_trial(lebombo_room, model, WindowStrategy(), route, camera, params, labels={"representation": "grey"})
    row, traj = res.row, res.trajectory
    assert row["success"] and row["failure"] == ""
    assert row["final_distance_m"] <= 0.25
    # Bookkeeping checked against the trajectory itself: path length = steps × v/rate.
    assert row["path_length_m"] == pytest.approx(row["steps"] * 0.5 / 5.0)
    assert len(traj) == row["steps"] + 1
    assert traj["t"].iloc[-1] == pytest.approx(row["steps"] / 5.0)
    assert row["min_distance_m"] == pytest.approx(np.hypot(traj.x - 1.2, traj.y + 0.8).min())
    # Starting 0.3 m beside the route, the agent flies back towards it: it ends nearer than it began.
    assert row["mean_route_distance_m"] < 0.3


def test_noise_and_seeds_make_trials_differ_and_repeat(lebombo_room):
    camera = Camera(48, 16, 90.0)
    route = _straight(1.2, 0.1)
    model = grey_model().fit(training_views(lebombo_room, route, camera, 0.0))
    params = HomingParams(rate_hz=5.0, noise_deg=5.0, stop_radius_m=0.2, max_steps=8, z_m=0.0)
    a, b = run_trials(lebombo_room, model, WindowStrategy(), route, camera, params, n_trials=2, seed=7)
    again = run_trial(lebombo_room, model, WindowStrategy(), route, camera, params, seed=7, trial=0)
    assert (a.row["seed"], b.row["seed"]) == (7, 8)
    assert not np.allclose(a.trajectory[["x", "y"]], b.trajectory[["x", "y"]])
    np.testing.assert_array_equal(a.trajectory[["x", "y", "heading_deg"]], again.trajectory[["x", "y", "heading_deg"]])


def test_parallel_trials_equal_sequential_ones(lebombo_room):
    camera = Camera(48, 16, 90.0)
    route = _straight(1.2, 0.1)
    model = grey_model().fit(training_views(lebombo_room, route, camera, 0.0))
    params = HomingParams(rate_hz=5.0, noise_deg=5.0, stop_radius_m=0.2, max_steps=6, z_m=0.0)
    seq = run_trials(lebombo_room, model, WindowStrategy(), route, camera, params, n_trials=2, seed=3, jobs=1)
    par = run_trials(lebombo_room, model, WindowStrategy(), route, camera, params, n_trials=2, seed=3, jobs=2)
    for a, b in zip(seq, par):
        np.testing.assert_array_equal(a.trajectory[["x", "y", "heading_deg"]], b.trajectory[["x", "y", "heading_deg"]])
        assert a.row["seed"] == b.row["seed"]


def test_step_budget_and_leaving_the_world_end_trials_without_raising(lebombo_room):
    camera = Camera(48, 16, 90.0)
    route = _straight(1.2, 0.1)
    model = grey_model().fit(training_views(lebombo_room, route, camera, 0.0))
    r = run_trial(lebombo_room, model, WindowStrategy(), route, camera, HomingParams(max_steps=3, z_m=0.0))
    assert not r.row["success"] and r.row["failure"] == "step budget" and r.row["steps"] == 3
    far = HomingParams(start_offset_m=(0.0, 50.0), z_m=0.0)
    r = run_trial(lebombo_room, model, WindowStrategy(), route, camera, far)
    assert not r.row["success"] and r.row["failure"] == "left the world bounds" and r.row["steps"] == 0


def test_infomax_and_perfect_memory_run_through_the_same_loop(lebombo_room):
    from famcli.memory.infomax import Infomax

    camera = Camera(48, 12, 90.0)  # stored part 16×12 = 192 inputs, as the thesis's Infomax
    route = _straight(1.2, 0.2)
    views = training_views(lebombo_room, route, camera, 0.0)
    params = HomingParams(rate_hz=5.0, heading_offset_deg=20.0, max_steps=1, z_m=0.0, max_turn_rate_deg_s=np.inf)
    strategy = ScanStrategy(width_deg=60, step_deg=5)
    for memory in (perfect(), Infomax(n_novelty=200, epochs=50, random_state=0)):
        model = grey_model(memory).fit(views)
        r = run_trial(lebombo_room, model, strategy, route, camera, params)
        # Facing 20° off the trained view at its own place, both memories turn back by exactly 20°.
        assert r.trajectory["heading_deg"].iloc[1] == pytest.approx((r.trajectory["heading_deg"].iloc[0] - 20.0) % 360)
        assert r.row["encode_ms"] > 0 and r.row["score_ms"] > 0


def test_summarise_trials_by_hand():
    trials = pd.DataFrame({
        "trial": [0, 1, 0], "representation": ["raw", "raw", "hsv"], "memory": "perfect", "strategy": "window",
        "rate_hz": 5.0, "success": [True, False, True], "steps": [10, 20, 5],
        "final_distance_m": [0.2, 1.0, 0.1], "min_distance_m": [0.2, 0.5, 0.1], "path_length_m": [1.0, 2.0, 0.5],
        "mean_route_distance_m": [0.1, 0.3, 0.0], "route_flown_share": [0.9, 0.4, 1.0], "encode_ms": [1.0, 3.0, 0.5],
        "score_ms": [1.0, 1.0, 0.5], "decide_ms": [0.0, 0.0, 0.0],
    })
    t = summarise_trials(trials).set_index("representation")
    assert t.loc["raw", "route_flown_share"] == pytest.approx(0.65)
    assert not any(c.startswith("within_") for c in t.columns)  # no stop radius given: no other stop rules
    # judged by other stop rules (the run stopped at 0.2 m): within 0.5 m both raw trials (0.2, 0.5), within 0.2 m
    # only the first; a radius below the stop radius cannot be told and is left out
    by_radius = summarise_trials(trials, stop_radius_m=0.2, radii_m=(0.1, 0.2, 0.5)).set_index("representation")
    assert by_radius.loc["raw", "within_0.2m_rate"] == 0.5 and by_radius.loc["raw", "within_0.5m_rate"] == 1.0
    assert "within_0.1m_rate" not in by_radius.columns
    assert by_radius.loc["raw", "within_0.5m_ci95_low"] == pytest.approx(2 / (2 + 1.959964 ** 2), abs=1e-6)
    assert t.loc["raw", "trials"] == 2 and t.loc["raw", "success_rate"] == 0.5
    assert t.loc["raw", "final_distance_m"] == pytest.approx(0.6)
    assert t.loc["raw", "final_distance_sd_m"] == pytest.approx(np.std([0.2, 1.0], ddof=1))
    assert t.loc["raw", "step_ms"] == pytest.approx(3.0)
    assert t.loc["hsv", "success_rate"] == 1.0
    # Wilson 95 % intervals by hand (z = 1.959964), 1 of 2: p = 0.5, n = 2,
    # (p + z²/2n ∓ z·√(p(1 − p)/n + z²/4n²)) / (1 + z²/n)
    z2 = 1.959964 ** 2
    half_lo = (0.5 + z2 / 4 - 1.959964 * np.sqrt(0.25 / 2 + z2 / 16)) / (1 + z2 / 2)
    assert t.loc["raw", "success_ci95_low"] == pytest.approx(half_lo, abs=1e-6)
    assert t.loc["raw", "success_ci95_high"] == pytest.approx(1 - half_lo, abs=1e-6)
    # 1 of 1: the lower bound is n / (n + z²) = 1 / (1 + z²) = 0.2065, the upper 1
    assert (t.loc["hsv", "success_ci95_low"], t.loc["hsv", "success_ci95_high"]) == (pytest.approx(1 / (1 + z2), abs=1e-6), 1.0)


@pytest.mark.parametrize("k, n, low, high", [
    # worked by hand: p = 0.8, z² = 3.8415, centre (0.8 + z²/20)/(1 + z²/10) = 0.71674,
    # half-width z·√(0.016 + z²/400)/(1 + z²/10) = 0.22658 → 0.4902 … 0.9433
    (8, 10, 0.4902, 0.9433),
    (0, 10, 0.0, 3.8415 / 13.8415),  # k = 0: upper bound z²/(n + z²) = 0.2775
    (10, 10, 10 / 13.8415, 1.0),
])
def test_wilson_interval_worked_values(k, n, low, high):
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=1e-4) and hi == pytest.approx(high, abs=1e-4)


# --------------------------------------------------------------------------- real representations
@pytest.fixture(scope="module")
def photo_room():
    from famcli.worlds import PhotoRoom

    return PhotoRoom(seed=0)


@pytest.fixture(scope="module")
def small_textons(photo_room):
    from famcli.features.textons import TextonDictionary

    cam = Camera(64, 36, 90.0)
    views = photo_room.views(np.array([[x, y, 1.0, h] for x in (-2, 0, 2) for y in (-2, 2) for h in (0, 90, 180, 270)]), cam)
    return TextonDictionary(n_textons=20, patch_size=5, patches_per_image=300, n_init=1, random_state=0).fit(views)


def test_texton_windows_share_labels_exactly(photo_room, small_textons):
    from famcli.features.base import make_representation

    rep = make_representation("textons", dictionary=small_textons)  # all patches
    cam = Camera(64, 36, 90.0)
    img = photo_room.view(0.5, -0.3, 1.0, 40.0, cam)
    starts, _ = WindowStrategy(step_px=3).windows(cam, crop.bounds(64, "centre-third"))
    fast = rep.encode_windows(img, starts, 22)
    crops = np.stack([img[:, x0:x0 + 22] for x0 in starts])
    np.testing.assert_allclose(fast, rep.encode(crops), atol=1.5 / (32 * 18))  # ≤ one patch on a float tie


def test_hsv_windows_equal_encoding_each_crop(photo_room):
    from famcli.features.base import make_representation

    rep = make_representation("hsv")
    cam = Camera(64, 36, 90.0)
    for pose in ((0.5, -0.3, 1.0, 40.0), (-3.0, 2.0, 1.0, 200.0)):
        img = photo_room.view(*pose, cam)
        starts, _ = WindowStrategy(step_px=1).windows(cam, crop.bounds(64, "centre-third"))
        crops = np.stack([img[:, x0:x0 + 22] for x0 in starts])
        np.testing.assert_allclose(rep.encode_windows(img, starts, 22), rep.encode(crops), rtol=1e-6, atol=1e-7)
    grey = np.full((36, 64, 3), 128, np.uint8)  # nothing saturated: zeros, as the representation gives
    assert not rep.encode_windows(grey, starts, 22).any()


@pytest.mark.parametrize("size, normalise", [((16, 32), "none"), ((16, 12), "none"), ((16, 12), "zscore"),
                                             ((40, 20), "none"), ((80, 160), "none"), ((64, 36), "none"),
                                             ((32, 20), "zscore"), ((22, 30), "none")])
def test_raw_windows_are_the_crops_encodings_byte_for_byte(photo_room, size, normalise):
    """A shared resize per column remainder gives the crops' own INTER_AREA pixels: 80 px windows to 16 (5 columns
    a cell), to 64 (1.25: every 5 columns hold 4 cells) and to 32 (2.5), whole or fractional rows a cell; 80 → 22
    (40/11, not exact in binary) from the batched overlap resize. Steps of 1 and 3 columns, RGB and grey, a view and noise."""
    from famcli.features.base import make_representation

    rep = make_representation("raw", size=size, normalise=normalise)
    cam = Camera(240, 160, 90.0)
    noise = (np.random.default_rng(3).random((160, 240, 3)) * 256).astype(np.uint8)
    for img in (photo_room.view(0.5, -0.3, 1.0, 40.0, cam), noise, noise[..., 0]):
        for step in (1, 3):
            starts, _ = WindowStrategy(step_px=step).windows(cam, crop.bounds(240, "centre-third"))
            crops = np.stack([img[:, x0:x0 + 80] for x0 in starts])
            assert rep.encode_windows(img, starts, 80).tobytes() == rep.encode(crops).tobytes()


@pytest.mark.parametrize("size, normalise", [((16, 12), "none"), ((40, 20), "none"), ((16, 32), "zscore"),
                                             ((80, 160), "none"), ((64, 36), "none"), ((2, 12), "none"),
                                             ((1, 12), "none"), ((22, 30), "none")])
def test_edge_windows_are_the_crops_encodings_byte_for_byte(photo_room, size, normalise):
    """The frame's shared cells and one Sobel derivative per remainder give every window's column profile:
    inner columns the frame's, the first and last 0 (the crop's reflected border), and the same sums."""
    from famcli.features.base import make_representation

    rep = make_representation("edges", size=size, normalise=normalise)
    cam = Camera(240, 160, 90.0)
    noise = (np.random.default_rng(4).random((160, 240, 3)) * 256).astype(np.uint8)
    for img in (photo_room.view(-1.0, 0.8, 1.0, 130.0, cam), noise):
        for step in (1, 3):
            starts, _ = WindowStrategy(step_px=step).windows(cam, crop.bounds(240, "centre-third"))
            crops = np.stack([img[:, x0:x0 + 80] for x0 in starts])
            got, want = rep.encode_windows(img, starts, 80), rep.encode(crops)
            assert got.tobytes() == want.tobytes()
    if size[0] > 2:
        assert want[:, 1:-1].any()  # the windows have edges: the profiles are not all zeros
    else:
        assert not want.any()  # one or two columns: every column is a border


def test_shared_windows_apply_where_the_column_scale_is_exact():
    from famcli.features.raw import shared_window_cells

    frame = np.zeros((160, 240), np.uint8)
    starts = np.arange(0, 161, 7)
    period = {size: (c.period_px, c.period_cells) if (c := shared_window_cells(frame, starts, 80, size)) else None
              for size in ((16, 12), (64, 36), (32, 20), (80, 160), (22, 30), (48, 30), (96, 36), (16, 200))}
    assert period == {(16, 12): (5, 1), (64, 36): (5, 4), (32, 20): (5, 2), (80, 160): (1, 1), (22, 30): None,
                      (48, 30): None,  # 80/48 = 5/3
                      (96, 36): None, (16, 200): None}  # enlargements are OpenCV's other interpolation
    assert shared_window_cells(frame, np.array([161]), 80, (16, 12)) is None  # a window past the frame's edge


def test_resized_windows_are_the_crops_resized_or_none(monkeypatch):
    """resized_windows equals cv2's greyscale + INTER_AREA of each crop on both of its paths (strips, overlap),
    for colour and grey frames, one window, windows touching the edge, a one-pixel size and a height kept by
    aspect; None (the caller resizes each crop) for no size, an enlargement, no windows, a window past the edge
    or an image that is not one frame. A stretched window warns once with where it came from."""
    import famcli.infra.progress
    from famcli.camera import aspect_change
    from famcli.features.raw import resized_windows

    said = []
    monkeypatch.setattr(famcli.infra.progress, "warn", said.append)
    monkeypatch.setattr(famcli.infra.progress, "_warned", set())
    rng = np.random.default_rng(13)
    colour = rng.integers(0, 256, (30, 50, 3), dtype=np.uint8)
    for image in (colour, cv2.cvtColor(colour, cv2.COLOR_RGB2GRAY)):
        grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
        for starts, width_px, size in ((np.arange(0, 31, 3), 20, (8, 12)),  # 20/8 = 2.5: strips
                                       (np.arange(0, 31, 2), 20, (7, 11)),  # overlap weights
                                       (np.array([5]), 20, (6, 9)), (np.array([0, 30]), 20, (1, 1)),
                                       (np.array([2, 29]), 21, (7, None))):
            got = resized_windows(image, starts, width_px, size)
            out = (size[0], size[1] or round(size[0] * 30 / width_px))
            want = np.stack([cv2.resize(grey[:, x0:x0 + width_px], out, interpolation=cv2.INTER_AREA)
                             .reshape(out[1], out[0]) for x0 in starts])
            assert got is not None and got.dtype == np.uint8 and got.tobytes() == want.tobytes(), (starts, size)
    stretched = [aspect_change((20, 30), s) for s in ((8, 12), (7, 11), (6, 9), (1, 1))]
    assert stretched[0] is None and stretched[3]  # 8x12 keeps 20x30's shape, 1x1 does not
    assert said == ["representation: " + s for s in stretched if s]  # once per shape, not once per frame
    for image, starts, width_px, size in ((colour, np.arange(3), 20, None), (colour, np.arange(3), 20, (24, 30)),
                                          (colour, np.array([], int), 20, (8, 12)), (colour, np.array([31]), 20, (8, 12)),
                                          (colour, np.array([-1]), 20, (8, 12)), (colour, np.arange(3), 20, (0, 12)),
                                          (colour, np.arange(3), 20, (8, 0)), (colour[None], np.arange(3), 20, (8, 12))):
        assert resized_windows(image, starts, width_px, size) is None, (image.shape, starts, size)


def test_batched_area_resize_is_opencvs_resize_of_each_crop():
    """Every window shrunk in one batch equals cv2.resize(crop, INTER_AREA) byte for byte: random frames, window
    widths, output sizes (fractional factors either way, one whole), even and uneven starts, flat frames."""
    from famcli.features.area import area_resize_windows

    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(120):
        height, width = int(rng.integers(4, 120)), int(rng.integers(8, 200))
        width_px = int(rng.integers(2, width + 1))
        size = (int(rng.integers(1, width_px + 1)), int(rng.integers(1, height + 1)))
        frame = rng.integers(0, 256, (height, width), dtype=np.uint8)
        if rng.random() < 0.2:
            frame[:] = rng.integers(0, 256)
        starts = np.arange(0, width - width_px + 1, int(rng.integers(1, 4)))
        if rng.random() < 0.3:
            starts = np.sort(rng.choice(width - width_px + 1, min(5, width - width_px + 1), replace=False))
        got = area_resize_windows(frame, starts, width_px, size)
        if got is None:  # OpenCV's other paths: whole factors both ways (or a copy)
            assert (width_px / size[0]).is_integer() and (height / size[1]).is_integer()
            continue
        want = np.stack([cv2.resize(frame[:, x0:x0 + width_px], size, interpolation=cv2.INTER_AREA)
                         .reshape(size[1], size[0]) for x0 in starts])
        assert got.tobytes() == want.tobytes()
        checked += 1
    assert checked > 100
    frame = rng.integers(0, 256, (6, 20), dtype=np.uint8)
    for width_px, size, batched in (((8, (4, 3), False)), (9, (3, 2), False),  # whole factors both ways
                                    (8, (4, 4), True), (8, (3, 3), True), (5, (2, 3), True),  # whole one way only
                                    (8, (10, 3), False), (8, (0, 3), False), (8, (4, 0), False)):  # no shrinking
        for starts in (np.arange(3), np.array([2, 2, 5]), np.array([4, 4, 4])):  # windows twice: no even step
            got = area_resize_windows(frame, starts, width_px, size)
            assert (got is not None) == batched, (width_px, size)
            if batched:
                want = [cv2.resize(frame[:, x0:x0 + width_px], size, interpolation=cv2.INTER_AREA) for x0 in starts]
                assert got.tobytes() == np.stack(want).tobytes()


def test_batched_sobel_column_sums_are_opencvs():
    """|Gx| column sums of a stack in integers equal cv2.Sobel's per image, down to one row and one column."""
    from famcli.features.edges import _column_sums, _column_sums_batch

    rng = np.random.default_rng(12)
    for h in (1, 2, 3, 36):
        for w in (1, 2, 3, 22):
            small = rng.integers(0, 256, (3, h, w), dtype=np.uint8)
            want = np.stack([_column_sums(img) for img in small]).astype(np.float32)
            assert _column_sums_batch(small).tobytes() == want.tobytes()
    assert _column_sums_batch(np.tile(np.array([0, 0, 255, 255], np.uint8), (1, 2, 1))).tolist() == [[0, 2040, 2040, 0]]


def test_texton_windows_subsample_only_their_own_patches(small_textons):
    from famcli.features.base import make_representation

    # Left half flat black, right half noise: a sampled window wholly in the black half is pure "black texton".
    rng = np.random.default_rng(1)
    img = np.zeros((36, 96, 3), np.uint8)
    img[:, 48:] = rng.integers(0, 256, size=(36, 48, 3), dtype=np.uint8)
    rep = make_representation("textons", dictionary=small_textons, patches_per_image=100)
    black = small_textons.transform(np.zeros((1, 25), np.uint8))[0]
    h = rep.encode_windows(img, np.array([0, 10, 60]), 32)
    assert h[0, black] == 1.0 and h[1, black] == 1.0
    assert h[2, black] < 0.5
    assert np.allclose(h.sum(axis=1), 1.0) and np.allclose(h * 100, np.round(h * 100))  # counts of 100 samples
    np.testing.assert_array_equal(h, rep.encode_windows(img, np.array([0, 10, 60]), 32))  # repeats


@pytest.mark.parametrize("representation", ["raw", "textons"])
def test_photo_room_straight_route_is_homed_by_perfect_memory(photo_room, small_textons, representation):
    from famcli.homing.experiment import simulate_homing
    from famcli.model import ModelSpec

    cam = Camera(64, 36, 90.0)
    n = 17  # 4 m at 0.25 m, flown outwards along +y from home (-1, -2)
    route = TrainingRoute.from_travel(np.full(n, -1.0), -2.0 + 0.25 * np.arange(n), np.full(n, 90.0))
    params = HomingParams(stop_radius_m=0.5, noise_deg=0.0, start_offset_m=(0.2, 0.0), heading_offset_deg=10.0, z_m=1.0)
    run = simulate_homing(photo_room, route, cam, [ModelSpec(representation, "perfect", crop="centre-third")], WindowStrategy(), params,
                          rate=5.0, textons=small_textons)
    row = run.trials.iloc[0]
    assert bool(row["success"]) and row["final_distance_m"] <= 0.5
    assert row["mean_route_distance_m"] < 0.3
    assert run.rates_hz == {f"{representation}/perfect/window": 5.0}


# --------------------------------------------------------------------------- recorded world
@pytest.fixture(scope="module")
def recorded_grid(tmp_path_factory, photo_room):
    """Rotations on the spot (10° steps) at a 3×3 grid of places 1 m apart, rendered in the photo room."""
    from famcli.dataset import DatasetWriter

    cam = Camera(48, 16, 90.0)
    out = tmp_path_factory.mktemp("rec") / "grid"
    with DatasetWriter(out, name="grid", camera=cam) as w:
        for x in (-1.0, 0.0, 1.0):
            for y in (-1.0, 0.0, 1.0):
                for h in range(0, 360, 10):
                    w.add(photo_room.view(x, y, 1.0, h, cam), sequence=f"p{x:+.0f}{y:+.0f}", x=x, y=y, z=1.0,
                          heading_deg=float(h), place=f"p{x:+.0f}{y:+.0f}")
    return out


def test_recorded_world_start_outside_ends_as_failed_trial(recorded_grid):
    from famcli.dataset import Dataset
    from famcli.homing.trial import recorded_area_limit_m
    from famcli.worlds import RecordedWorld

    world = RecordedWorld(Dataset.read(recorded_grid))
    assert recorded_area_limit_m(world) == pytest.approx(1.0)  # the grid spacing
    cam = Camera(48, 16, 90.0)
    route = TrainingRoute.from_travel([1.0, 0.0, -1.0], [0.0, 0.0, 0.0], [180.0, 180.0, 180.0])
    model = grey_model().fit(training_views(world, route, cam))
    r = run_trial(world, model, WindowStrategy(), route, cam, HomingParams(start_offset_m=(0.0, 20.0)))
    assert not r.row["success"] and r.row["steps"] == 0
    assert r.row["failure"].startswith("left the recorded area")
    assert r.row["max_lookup_distance_m"] == pytest.approx(19.0)  # (-1, 20) is 19 m from the nearest place (-1, 1)
    ok = run_trial(world, model, WindowStrategy(), route, cam, HomingParams(stop_radius_m=0.3))
    assert ok.row["success"] and ok.row["max_lookup_distance_m"] <= 0.5


def test_open_loop_geometry_by_hand():
    from famcli.homing.openloop import nearest_route_point, route_homing_heading_deg

    # Home (0, 0); the route runs out along +x to (2, 0), then along +y to (2, 2).
    route = TrainingRoute.from_travel([0, 1, 2, 2, 2], [0, 0, 0, 1, 2], [0, 0, 90, 90, 90])
    # Towards home: -x on the first leg, -y on the second; at the corner the central difference
    # of (1,0)→(2,1) points back along (-1, -1)/2: 225°.
    assert route_homing_heading_deg(route) == pytest.approx([180, 180, 225, 270, 270])
    i, d = nearest_route_point(route, np.array([0.9, 2.4, 3.0]), np.array([0.2, 1.9, 0.0]))
    assert list(i) == [1, 4, 2] and d == pytest.approx([math.hypot(0.1, 0.2), math.hypot(0.4, 0.1), 1.0])
    assert route.cumulative_m[i] == pytest.approx([1.0, 4.0, 2.0])


def test_heading_ties_go_to_the_smallest_turn_then_the_lower_yaw():
    from famcli.homing.strategies import _best

    yaw = np.array([-10.0, 10.0, 0.0, 5.0, -5.0])
    # the highest familiarity wins outright, whatever its turn
    assert _best(yaw, np.array([1.0, 3.0, 2.0, 2.0, 2.0])) == 1
    # equal familiarity: the smallest turn (0° straight on)
    assert _best(yaw, np.array([1.0, 1.0, 1.0, 1.0, 1.0])) == 2
    # equal familiarity and equal turns (±5°): the lower yaw, −5°
    assert _best(yaw, np.array([0.0, 0.0, -1.0, 1.0, 1.0])) == 4
    # ±10° tied: −10°
    assert _best(yaw, np.array([2.0, 2.0, 0.0, 0.0, 0.0])) == 0


def test_turns_to_the_right_are_limited_too_and_noise_is_added():
    assert limit_turn_deg(10.0, 300.0, 15.0) == pytest.approx(355.0)  # -70° asked, -15° allowed
    assert limit_turn_deg(10.0, 300.0, np.inf) == pytest.approx(300.0)
    # ψ' = ψ + Δψ + ε with ε the generator's next N(0, σ²) draw, also for σ below 1°
    for sigma in (0.5, 4.0):
        s = step_agent(AgentState(0.0, 0.0, 100.0), 100.0, 1.0, 1.0, noise_deg=sigma, rng=np.random.default_rng(4))
        assert s.heading_deg == pytest.approx(100.0 + np.random.default_rng(4).normal(0.0, sigma))


def test_window_strategy_defaults_to_every_column_and_the_forward_view():
    from famcli.homing.strategies import make_strategy

    assert WindowStrategy().step_px == 1 and WindowStrategy().get_params() == {"name": "window", "step_px": 1}
    np.testing.assert_array_equal(WindowStrategy().view_offsets_deg(), [0.0])
    assert make_strategy("window", window_step_px=3).step_px == 3
