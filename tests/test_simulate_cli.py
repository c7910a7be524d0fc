"""``famcli simulate homing`` and ``famcli simulate route`` through the real entry point."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from conftest import assert_user_error
from famcli.camera import Camera



def homing_args(out, *extra, world="photo-room", route="straight", reps="raw,hsv"):
    return ["--quiet", "simulate", "homing", world, "--route", route, "-o", out, "--size", "48x24",
            "--route-length-m", "3", "--route-spacing-m", "0.25", "--home", "-2,0", "--representations", reps, *extra]


def leftovers(folder):
    return sorted(p.name for p in folder.iterdir())


def test_homing_writes_consistent_outputs(cli, tmp_path):
    out = tmp_path / "run"
    r = cli(*homing_args(out, "--trials", "2", "--noise-deg", "3", "--rate", "4", "--speed", "0.5"))
    assert r.exit_code == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["trajectories.csv", "trials.csv", "table.csv", "table.md", "route.csv", "run.json", "homing.png"])
    trials = pd.read_csv(out / "trials.csv")
    traj = pd.read_csv(out / "trajectories.csv")
    route = pd.read_csv(out / "route.csv")
    assert list(traj.columns) == ["trial", "representation", "memory", "strategy", "step", "t", "x", "y",
                                  "heading_deg", "familiarity"]
    assert len(trials) == 4 and set(trials["seed"]) == {0, 1}
    # The generated straight route: home at (-2, 0), 3 m along +x, views facing home (180°).
    assert route["x"].iloc[0] == pytest.approx(-2.0) and route["x"].iloc[-1] == pytest.approx(1.0)
    assert np.allclose(route["view_heading_deg"], 180.0)
    for _, t in trials.iterrows():
        tr = traj[(traj.trial == t.trial) & (traj.representation == t.representation)]
        assert len(tr) == t.steps + 1
        # 0.5 m/s at 4 Hz: every step is 0.125 m, so path length = steps × 0.125 (to the CSV's 6 digits).
        assert t.path_length_m == pytest.approx(t.steps * 0.125, rel=1e-5)
        assert tr["t"].iloc[-1] == pytest.approx(t.steps / 4.0, rel=1e-5)
        d_home = np.hypot(tr.x - route.x.iloc[0], tr.y - route.y.iloc[0])
        assert t.final_distance_m == pytest.approx(d_home.iloc[-1], abs=1e-5)
        assert t.min_distance_m == pytest.approx(d_home.min(), abs=1e-5)
        assert t.success == (d_home.iloc[-1] <= 0.5)
        # The start is the route's far end.
        assert (tr.x.iloc[0], tr.y.iloc[0]) == pytest.approx((1.0, 0.0), abs=1e-6)
    table = pd.read_csv(out / "table.csv").set_index("representation")
    for rep, g in trials.groupby("representation"):
        assert table.loc[rep, "success_rate"] == pytest.approx(g.success.mean())
        assert table.loc[rep, "final_distance_m"] == pytest.approx(g.final_distance_m.mean(), rel=1e-3)
    md = (out / "table.md").read_text().splitlines()
    assert md[0].startswith("| representation | memory | strategy |") and len(md) == 2 + 2
    run = json.loads((out / "run.json").read_text())
    assert run["rates_hz"] == {"raw/perfect/window": 4.0, "hsv/perfect/window": 4.0}
    assert run["parameters"]["homing"]["noise_deg"] == 3.0
    assert run["parameters"]["route_length_m"] == pytest.approx(3.0)


def _scan_args(out, *extra):
    return homing_args(out, "--strategy", "scan", "--scan-width-deg", "80", "--scan-step-deg", "10",
                       "--heading-offset-deg", "30", "--rate", "4", "--speed", "0.5", "--max-steps", "3", *extra,
                       reps="raw")


def test_scan_turns_back_by_the_heading_offset_on_the_first_step(cli, tmp_path):
    """Start at the far end (1, 0) facing 180° + 30°: the −30° candidate of the fan (±40° by 10°) is the
    stored view itself (familiarity 0), so with no turn limit the first step flies due −x, 0.125 m."""
    out = tmp_path / "free"
    r = cli(*_scan_args(out, "--max-turn-rate-deg-s", "100000"))
    assert r.exit_code == 0, r.stderr
    traj = pd.read_csv(out / "trajectories.csv")
    assert traj.heading_deg.iloc[0] == pytest.approx(210.0)
    first = traj.iloc[1]
    assert first.heading_deg == pytest.approx(180.0, abs=1e-9) and first.familiarity == 0.0
    assert (first.x, first.y) == pytest.approx((0.875, 0.0), abs=1e-6)


def test_turn_rate_limit_and_step_budget_by_hand(cli, tmp_path):
    """40°/s at 4 Hz allows 10° per step: the first step turns 210° → 200° (towards the exact match at
    180°) and flies 0.125 m along 200°. Three steps of 0.125 m cannot cover 3 m − 0.5 m: the budget
    must end the trial."""
    out = tmp_path / "limited"
    r = cli(*_scan_args(out, "--max-turn-rate-deg-s", "40"))
    assert r.exit_code == 0, r.stderr
    traj = pd.read_csv(out / "trajectories.csv")
    t = pd.read_csv(out / "trials.csv").iloc[0]
    assert traj.heading_deg.iloc[1] == pytest.approx(200.0, abs=1e-9) and traj.familiarity.iloc[1] == 0.0
    h = np.radians(200.0)
    assert (traj.x.iloc[1], traj.y.iloc[1]) == pytest.approx((1 + 0.125 * math.cos(h), 0.125 * math.sin(h)), abs=1e-6)
    # every step: at most 10° of turn, then 0.125 m along the new heading, 0.25 s later
    turn = np.abs((np.diff(traj.heading_deg) + 180) % 360 - 180)
    assert np.all(turn <= 10 + 1e-6)
    hr = np.radians(traj.heading_deg.to_numpy()[1:])
    np.testing.assert_allclose(np.diff(traj.x), 0.125 * np.cos(hr), atol=2e-6)
    np.testing.assert_allclose(np.diff(traj.y), 0.125 * np.sin(hr), atol=2e-6)
    np.testing.assert_allclose(traj.t, 0.25 * np.arange(4), atol=1e-9)
    assert not t.success and t.failure == "step budget" and t.steps == 3
    assert t.path_length_m == pytest.approx(3 * 0.5 / 4)  # speed × steps / rate
    assert t.final_distance_m == pytest.approx(math.hypot(traj.x.iloc[-1] + 2, traj.y.iloc[-1]), abs=1e-5)
    assert t.final_distance_m >= 3 - 0.375 - 1e-6


def test_rate_auto_uses_the_measured_step_time_and_cpu_scale(cli, tmp_path):
    out = tmp_path / "auto"
    r = cli(*homing_args(out, "--rate", "auto", "--cpu-scale", "200", "--max-steps", "3", reps="raw"))
    assert r.exit_code == 0, r.stderr
    run = json.loads((out / "run.json").read_text())
    step_s = run["step_time_s"]["raw/perfect/window"]
    expect = float(np.clip(1.0 / (step_s * 200), 0.1, 20.0))
    assert run["rates_hz"]["raw/perfect/window"] == pytest.approx(expect)
    traj = pd.read_csv(out / "trajectories.csv")
    assert traj["t"].iloc[-1] == pytest.approx(3 / expect, rel=1e-5)


def test_rate_per_representation_sets_each_models_time_step(cli, tmp_path):
    out = tmp_path / "per-rep"
    r = cli(*homing_args(out, "--rate", "raw=4,hsv=2.5", "--max-steps", "3"))
    assert r.exit_code == 0, r.stderr
    run = json.loads((out / "run.json").read_text())
    assert run["rates_hz"] == {"raw/perfect/window": 4.0, "hsv/perfect/window": 2.5}
    traj = pd.read_csv(out / "trajectories.csv")
    # three steps of 1/rate seconds each, per representation
    last = traj.groupby("representation")["t"].max()
    assert last["raw"] == pytest.approx(3 / 4) and last["hsv"] == pytest.approx(3 / 2.5)
    # a rate for each flown representation is needed; one not flown is ignored
    assert_user_error(cli(*homing_args(tmp_path / "bad", "--rate", "raw=4,textons=1")), "--rate", "no rate for hsv")
    r = cli(*homing_args(tmp_path / "thesis", "--rate", "thesis", "--max-steps", "2"))
    assert r.exit_code == 0, r.stderr
    run = json.loads((tmp_path / "thesis" / "run.json").read_text())
    assert run["rates_hz"] == {"raw/perfect/window": 5.0, "hsv/perfect/window": 20.0}
    assert not (tmp_path / "bad").exists()


def test_scan_strategy_with_both_memories(cli, tmp_path):
    out = tmp_path / "scan"
    r = cli(*homing_args(out, "--strategy", "scan", "--scan-width-deg", "40", "--scan-step-deg", "10",
                         "--memory", "both", "--infomax-epochs", "20", "--max-steps", "4", "--infomax-init", "baddeley",
                         "--infomax-standardise", "none", reps="hsv"))
    assert r.exit_code == 0, r.stderr
    trials = pd.read_csv(out / "trials.csv")
    assert sorted(trials["memory"]) == ["infomax", "perfect"] and set(trials["strategy"]) == {"scan"}
    run = json.loads((out / "run.json").read_text())
    assert run["parameters"]["strategy"] == {"name": "scan", "width_deg": 40.0, "step_deg": 10.0}
    infomax = run["parameters"]["models"]["hsv/infomax/scan"]
    assert (infomax["memory"]["init"], infomax["memory"]["standardize"]) == ("baddeley", False)
    assert (infomax["spec"]["memory_params"]["init"], infomax["spec"]["memory_params"]["standardize"]) == ("baddeley", False)
    assert run["parameters"]["models"]["hsv/infomax/scan"]["crop"] == [1 / 3, 2 / 3]  # the centre third
    # of a 48-pixel view: ⌈16 − ½⌉ = 16 columns on either side, 16 kept (famcli.features.crop's rule)
    assert run["parameters"]["models"]["hsv/infomax/scan"]["stored_part_px"] == [16, 24]
    # 3 m at 0.25 m spacing: 13 stored views.
    assert run["parameters"]["models"]["hsv/infomax/scan"]["stored_views"] == 13


@pytest.mark.parametrize("args, fragment", [
    (dict(world="nowhere-world"), "unknown world"),
    (dict(route="zigzag"), "zigzag"),
    (dict(reps="raw,colours"), "colours"),
])
def test_bad_world_route_representation(cli, tmp_path, args, fragment):
    out = tmp_path / "bad"
    assert_user_error(cli(*homing_args(out, **args)), fragment)
    assert leftovers(tmp_path) == []


def test_bad_rate_and_a_route_outside_the_world(cli, tmp_path):
    out = tmp_path / "bad"
    assert_user_error(cli(*homing_args(out, "--rate", "fast")), "--rate")
    assert_user_error(cli(*homing_args(out, "--crop", "0.5,0.2")), "--crop", "0.5,0.2")
    assert_user_error(cli(*homing_args(out, "--start-offset", "abc")), "--start-offset")
    assert_user_error(cli(*homing_args(out, "--textons", tmp_path / "none.npz", reps="textons")), "none.npz")
    assert leftovers(tmp_path) == []
    r = cli("--quiet", "simulate", "homing", "photo-room", "--route", "straight", "-o", out, "--home", "40,0",
            "--representations", "raw")
    assert_user_error(r, "home 40,0 is outside the world")  # the room is 10 m wide
    assert leftovers(tmp_path) == []


def test_existing_output_is_refused_and_untouched(cli, tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert_user_error(cli(*homing_args(out)), "already exists")
    assert leftovers(out) == ["keep.txt"] and leftovers(tmp_path) == ["run"]


# --------------------------------------------------------------------------- open loop
@pytest.fixture(scope="module")
def traversals(tmp_path_factory):
    """Two rendered traversals of one straight route in the photo room (camera facing the travel direction).

    ``a``: 21 frames 0.1 m apart along +x from (-1, 0.5); ``b``: the same places shifted 0.05 m along
    the route, the camera yawed 10° to the left.
    """
    from famcli.dataset import DatasetWriter
    from famcli.worlds import PhotoRoom

    room = PhotoRoom(seed=0)
    cam = Camera(48, 24, 90.0)
    root = tmp_path_factory.mktemp("trav")
    for name, dx, yaw in (("a", 0.0, 0.0), ("b", 0.05, 10.0)):
        with DatasetWriter(root / name, name=name, camera=cam) as w:
            for i in range(21):
                x = -1.0 + 0.1 * i + dx
                w.add(room.view(x, 0.5, 1.0, yaw, cam), sequence="route", t=0.2 * i, x=x, y=0.5, z=1.0,
                      heading_deg=yaw)
    return root


def test_open_loop_on_the_unstored_frames(cli, tmp_path, traversals):
    out = tmp_path / "ol"
    r = cli("--quiet", "simulate", "route", traversals / "a", "-o", out, "--representations", "raw", "--every", "2")
    assert r.exit_code == 0, r.stderr
    e = pd.read_csv(out / "errors.csv")
    assert list(e["frame"]) == list(range(1, 21, 2))  # the odd frames were not stored
    # Camera along travel, so home is the last frame (x = 1.0) and the true heading everywhere is 0°.
    assert np.allclose(e["true_heading_deg"] % 360, 0.0)
    # Nearest stored frame of frame k (x = -1 + 0.1 k) is k - 1 or k + 1 (a tie at 0.1 m): distance from home.
    assert np.all(np.isin(np.round(e["distance_m"], 6), np.round(2.0 - 0.1 * np.arange(0, 21, 2), 6)))
    assert np.allclose(e["offset_m"], 0.1)
    assert e["abs_error_deg"].max() <= 5.0
    t = pd.read_csv(out / "table.csv")
    assert t["frames"].iloc[0] == 10
    assert t["median_abs_error_deg"].iloc[0] == pytest.approx(e["abs_error_deg"].median(), abs=1e-3)
    assert (out / "heading_error.png").stat().st_size > 1000


def test_open_loop_with_a_second_yawed_traversal(cli, tmp_path, traversals):
    out = tmp_path / "ol2"
    r = cli("--quiet", "simulate", "route", traversals / "a", "--test", traversals / "b", "-o", out,
            "--representations", "raw")
    assert r.exit_code == 0, r.stderr
    e = pd.read_csv(out / "errors.csv")
    assert len(e) == 21
    # The frames face 10° left of the route. The stored centre third (columns 16..31 of 48, f = 24 px)
    # reappears 10° to the right: its centre column 23.5 + 24·tan 10° = 27.7, so the window starting
    # at column 20 (centre 27.5, yaw −atan(4/24) = −9.46°) wins and the estimate is 10° − 9.46° = 0.54°.
    assert np.allclose(e["frame_heading_deg"], 10.0)
    expect_deg = 10.0 - math.degrees(math.atan(4 / 24))
    assert e["estimated_heading_deg"].median() == pytest.approx(expect_deg, abs=1e-4)
    assert (np.abs(e["estimated_heading_deg"] - expect_deg) < 1e-4).sum() >= 11  # most frames decide so
    np.testing.assert_allclose(e["error_deg"], e["estimated_heading_deg"] - e["true_heading_deg"], atol=1e-4)


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    """A recorded world: rotations (15° steps) at a 3×3 grid of places 1 m apart in the photo room."""
    from famcli.dataset import DatasetWriter
    from famcli.worlds import PhotoRoom

    room = PhotoRoom(seed=0)
    cam = Camera(48, 24, 90.0)
    out = tmp_path_factory.mktemp("grid") / "grid"
    with DatasetWriter(out, name="grid", camera=cam) as w:
        for x in (-1.0, 0.0, 1.0):
            for y in (-1.0, 0.0, 1.0):
                for h in range(0, 360, 15):
                    w.add(room.view(x, y, 1.0, h, cam), sequence=f"{x}{y}", x=x, y=y, z=1.0, heading_deg=float(h),
                          place=f"p{x:+.0f}{y:+.0f}")
    return out


def test_homing_in_a_recorded_world_reports_lookups_and_leaving(cli, tmp_path, grid):
    out = tmp_path / "rec"
    r = cli("--quiet", "simulate", "homing", grid, "--route", "straight", "-o", out, "--home", "-1,0",
            "--route-length-m", "2", "--route-spacing-m", "1", "--representations", "raw", "--trials", "2",
            "--start-offset", "0,15")
    assert r.exit_code == 0, r.stderr  # a failed trial is a result, not an error
    trials = pd.read_csv(out / "trials.csv")
    assert not trials["success"].any()
    assert all(f.startswith("left the recorded area") for f in trials["failure"])
    # Start (1, 15): the nearest place is (1, 1), 14 m away.
    assert np.allclose(trials["max_lookup_distance_m"], 14.0)
    run = json.loads((out / "run.json").read_text())
    assert run["largest_lookup_distance_m"] == pytest.approx(14.0)
    assert run["recorded_area_limit_m"] == pytest.approx(1.0)


def test_route_from_a_dataset_with_poses(cli, tmp_path, traversals):
    out = tmp_path / "dsroute"
    r = cli("--quiet", "simulate", "homing", "photo-room", "--route", traversals / "a", "-o", out,
            "--representations", "raw", "--size", "48x24", "--stop-radius-m", "0.3")
    assert r.exit_code == 0, r.stderr
    route = pd.read_csv(out / "route.csv")
    # The recording looked along its travel (+x), so home is its last frame and training views face +x.
    assert (route.x.iloc[0], route.x.iloc[-1]) == pytest.approx((1.0, -1.0))
    assert np.allclose(route.view_heading_deg, 0.0)
    t = pd.read_csv(out / "trials.csv").iloc[0]
    assert t.success and t.final_distance_m <= 0.3
    # The start is the stored far end, facing like its stored view: the centre window matches exactly
    # (familiarity 0), so the first step goes straight on, 0.5 m/s / 5 Hz = 0.1 m along +x.
    traj = pd.read_csv(out / "trajectories.csv")
    first = traj.iloc[1]
    assert first.heading_deg == pytest.approx(0.0, abs=1e-9) and first.familiarity == 0.0
    assert (first.x, first.y) == pytest.approx((-0.9, 0.5), abs=1e-6)
    assert t.path_length_m == pytest.approx(0.1 * t.steps, rel=1e-5)


def test_open_loop_bad_inputs(cli, tmp_path, traversals):
    assert_user_error(cli("simulate", "route", tmp_path / "missing", "-o", tmp_path / "x"), "not found")
    # A dataset without poses.
    from famcli.dataset import DatasetWriter

    nopose = tmp_path / "nopose"
    with DatasetWriter(nopose, name="nopose") as w:
        for i in range(3):
            w.add(np.full((8, 12, 3), 40 * i, np.uint8), sequence="s")
    assert_user_error(cli("simulate", "route", nopose, "-o", tmp_path / "x"), "poses")
    assert leftovers(tmp_path) == ["nopose"]


def test_homing_in_a_real_panorama_room(cli, tmp_path, shared_datasets, monkeypatch):
    monkeypatch.setenv("FAMCLI_DATASETS_PATH", str(shared_datasets))  # the catalog finds the Poly Haven copy here
    out = tmp_path / "pano"
    r = cli("--quiet", "simulate", "homing", "panorama-room:lebombo", "--route", "straight", "-o", out,
            "--route-length-m", "2", "--home", "1.2,-1", "--route-heading-deg", "180", "--representations", "raw",
            "--size", "48x24", "--stop-radius-m", "0.3")
    assert r.exit_code == 0, r.stderr
    run = json.loads((out / "run.json").read_text())
    assert run["parameters"]["world"]["name"] == "panorama-room"
    # Flown at the panorama's capture height (the lebombo manifest: 1.5 m above the floor).
    assert run["parameters"]["homing"]["z_m"] == pytest.approx(1.5)
    t = pd.read_csv(out / "trials.csv").iloc[0]
    assert t.success and t.final_distance_m <= 0.3


def test_route_from_a_csv(cli, tmp_path):
    from famcli.routes import make_route

    csv = tmp_path / "route.csv"
    make_route("half-circle", length_m=3.0, spacing_m=0.25, start_m=(-1.0, -2.0), heading_deg=0.0).to_csv(csv)
    out = tmp_path / "csvrun"
    r = cli("--quiet", "simulate", "homing", "photo-room", "--route", csv, "-o", out, "--representations", "raw",
            "--size", "48x24", "--max-steps", "2")
    assert r.exit_code == 0, r.stderr
    route = pd.read_csv(out / "route.csv")
    # Home is the CSV's first point; a half circle of length 3 m has radius 3/π and ends 2R away, facing back.
    assert (route.x.iloc[0], route.y.iloc[0]) == pytest.approx((-1.0, -2.0))
    assert math.hypot(route.x.iloc[-1] + 1.0, route.y.iloc[-1] + 2.0) == pytest.approx(2 * 3.0 / math.pi, abs=1e-3)
    assert route.distance_m.iloc[-1] == pytest.approx(3.0, abs=0.01)


def test_panorama_file_with_room_box_and_capture_height(cli, tmp_path):
    import cv2

    pano = tmp_path / "pano.png"
    rng = np.random.default_rng(3)
    cv2.imwrite(str(pano), cv2.resize(rng.integers(0, 256, (12, 24, 3), dtype=np.uint8), (96, 48),
                                      interpolation=cv2.INTER_NEAREST))
    args = ("--route", "straight", "--route-length-m", "1", "--home", "0,0", "--representations", "raw",
            "--size", "24x12", "--max-steps", "2")
    # A plain image file has no catalog room box: the CLI can now give one.
    assert_user_error(cli("simulate", "homing", f"panorama-room:{pano}", "-o", tmp_path / "x", *args), "no room box")
    out = tmp_path / "run"
    r = cli("--quiet", "simulate", "homing", f"panorama-room:{pano}", "-o", out, *args,
            "--room-box", "-3,3,-2,2,-1,1.5", "--capture-height", "1.2")
    assert r.exit_code == 0, r.stderr
    world = json.loads((out / "run.json").read_text())["parameters"]["world"]
    # The box is given around the capture point; the world's origin is the floor below it (z + 1.2 m).
    assert world["room_box_m"] == pytest.approx([-3, 3, -2, 2, 0.2, 2.7])
    assert world["capture_m"] == pytest.approx([0, 0, 1.2])
    assert json.loads((out / "run.json").read_text())["parameters"]["homing"]["z_m"] == pytest.approx(1.2)
    assert_user_error(cli("simulate", "homing", f"panorama-room:{pano}", "-o", tmp_path / "y", *args,
                          "--room-box", "-3,3,-2,2"), "--room-box", "needs 6")
    assert_user_error(cli("simulate", "homing", "photo-room", "-o", tmp_path / "z", *args, "--capture-height", "1"),
                      "--capture-height", "panorama-room")
    assert leftovers(tmp_path) == ["pano.png", "run"]


def test_homing_in_a_one_place_world_needs_a_route(cli, tmp_path):
    from famcli.dataset import DatasetWriter

    one = tmp_path / "one"
    with DatasetWriter(one, name="one") as w:
        for i in range(4):
            w.add(np.full((12, 24, 3), 50 * i, np.uint8), sequence="s", x=1.0, y=2.0, heading_deg=90.0 * i, place="p")
    res = cli("simulate", "homing", one, "--route", "straight", "-o", tmp_path / "out", "--representations", "raw",
              "--size", "24x12")
    assert_user_error(res, "single recorded place (1, 2) m", "homing needs a route over several places")
    assert leftovers(tmp_path) == ["one"]


def test_homing_run_to_frame_equals_trials_csv(cli, tmp_path):
    """Issue 16, item 8: the library's HomingRun.to_frame() (built here from the library, as a notebook would)
    is the trials.csv the CLI writes for the same run; path length = steps × speed / rate by hand."""
    from famcli.homing.experiment import resolve_route, simulate_homing
    from famcli.homing.strategies import make_strategy
    from famcli.homing.trial import HomingParams
    from famcli.model import ModelSpec
    from famcli.worlds import load_world
    from famcli.worlds.base import camera_height_m

    out = tmp_path / "run"
    assert cli(*homing_args(out, "--rate", "4", reps="raw")).exit_code == 0
    world = load_world("photo-room")
    route, _ = resolve_route("straight", world, 3.0, 0.25, (-2.0, 0.0), 0.0, 15.0, 0)
    params = HomingParams(speed_m_s=0.5, z_m=camera_height_m(world))
    run = simulate_homing(world, route, Camera(48, 24, 90.0), [ModelSpec("raw", representation_params={"size": None})],
                          make_strategy("window"), params, rate=4.0)
    frame = run.to_frame()
    written = pd.read_csv(out / "trials.csv", dtype={"failure": str})
    written["failure"] = written["failure"].fillna("")  # an empty CSV cell is the empty reason
    assert list(frame.columns) == list(written.columns)
    timing = [c for c in frame.columns if c.endswith("_ms")]  # measured times differ between runs
    pd.testing.assert_frame_equal(frame.drop(columns=timing), written.drop(columns=timing), check_dtype=False, rtol=1e-5)
    assert frame.loc[0, "path_length_m"] == pytest.approx(frame.loc[0, "steps"] * 0.5 / 4.0)


def test_homing_with_the_mushroom_body(cli, tmp_path):
    """--memory mb flies with the mushroom body; its parameters are in run.json and its name in every trial row."""
    out = tmp_path / "mb"
    r = cli("--quiet", "simulate", "homing", "photo-room", "--route", "straight", "-o", out, "--route-length-m", "1",
            "--home=-2,0", "--representations", "raw", "--size", "48x24", "--max-steps", "3", "--trials", "2",
            "--memory", "mb", "--mb-kcs", "2000", "--mb-coding", "top-k")
    assert r.exit_code == 0, r.stderr
    trials = pd.read_csv(out / "trials.csv")
    assert trials["memory"].tolist() == ["mb", "mb"] and (trials["steps"] >= 1).all()
    text = (out / "run.json").read_text()
    assert '"n_kcs": 2000' in text and '"coding": "top-k"' in text
