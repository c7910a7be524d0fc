"""Homing metrics on hand-worked flights (a straight flight home, one stopped by its budget, one that leaves
the route) and the two heading-noise models (per step, per unit time); then the contracts the first mutation
run of famcli/homing/ pointed at (docs/mutants/homing.*.md): the scan fan, ``simulate_homing``'s bookkeeping
(models, trials, rates, timings), routes from any dtype and from recordings, a trial's start, record and
time accounting, the step-time measurement and the summary table, each checked against a hand-worked value."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from famcli.camera import Camera
from famcli.infra.errors import ParameterError
from famcli.homing.agent import AgentState, step_agent
from famcli.homing.strategies import Decision
from famcli.homing.trial import (
    HomingParams, TrainingRoute, nearest_on_polyline_m, reached_within, route_flown_share, run_trial,
)
from famcli.model import FamiliarityModel


class FlatWorld:
    """A world that renders one grey image at every pose (the flights below do not look)."""

    is_recorded = False
    name = "flat"

    def bounds(self):
        return (-100.0, 100.0, -100.0, 100.0)

    def views(self, poses, camera):
        return np.full((len(poses), camera.height, camera.width, 3), 128, np.uint8)


class Straight:
    """A strategy that never turns: the flight is the agent's kinematics alone."""

    name = "straight"

    def decide(self, look, camera, model):
        look([0.0])
        return Decision(0.0, 0.0, np.zeros(1), np.zeros(1))


def _model():
    from famcli.features.raw import RawPixels
    from famcli.memory.perfect import PerfectMemory

    return FamiliarityModel(RawPixels(size=(4, 4)), PerfectMemory()).fit(np.zeros((2, 8, 8, 3), np.uint8))


def _route_10m():
    # home (0, 0), flown outwards along +x to (10, 0): the views face home (180°)
    x = np.linspace(0.0, 10.0, 41)
    return TrainingRoute.from_travel(x, np.zeros_like(x), np.zeros_like(x))


def _fly(params, route=None):
    route = route or _route_10m()
    return run_trial(FlatWorld(), _model(), Straight(), route, Camera(12, 8, 90.0), params)


def test_a_straight_flight_home_by_hand():
    # 0.5 m/s at 2 Hz: 0.25 m a step from (10, 0) towards home; within 0.5 m after (10 − 0.5) / 0.25 = 38 steps
    r = _fly(HomingParams(speed_m_s=0.5, rate_hz=2.0, stop_radius_m=0.5, z_m=0.0)).row
    assert r["success"] and r["failure"] == "" and r["steps"] == 38
    assert r["final_distance_m"] == pytest.approx(0.5) and r["min_distance_m"] == pytest.approx(0.5)
    assert r["path_length_m"] == pytest.approx(9.5)
    assert r["mean_route_distance_m"] == pytest.approx(0.0, abs=1e-9)
    assert r["route_flown_share"] == pytest.approx(1 - 0.5 / 10)


def test_a_flight_that_arrives_on_its_last_budgeted_step_succeeds():
    # the 38th step is the one that arrives: a budget of exactly 38 steps is a success, 37 a budget failure
    last = _fly(HomingParams(speed_m_s=0.5, rate_hz=2.0, stop_radius_m=0.5, max_steps=38, z_m=0.0)).row
    assert last["success"] and last["steps"] == 38 and last["failure"] == ""
    short = _fly(HomingParams(speed_m_s=0.5, rate_hz=2.0, stop_radius_m=0.5, max_steps=37, z_m=0.0)).row
    assert not short["success"] and short["failure"] == "step budget" and short["steps"] == 37
    assert short["final_distance_m"] == pytest.approx(0.75)
    assert short["route_flown_share"] == pytest.approx(1 - 0.75 / 10)


def test_a_flight_that_leaves_the_route_by_hand():
    # turned 90° at the start (heading 270°, along −y), it flies away from the route: 8 steps of 0.25 m
    r = _fly(HomingParams(speed_m_s=0.5, rate_hz=2.0, stop_radius_m=0.5, max_steps=8, heading_offset_deg=90.0,
                          max_turn_rate_deg_s=np.inf, z_m=0.0)).row
    # its points (10, −0.25 k), k = 0…8, are 0.25 k from the route's far end: mean 1.0 m
    assert r["mean_route_distance_m"] == pytest.approx(1.0)
    assert r["route_flown_share"] == pytest.approx(0.0)  # nothing of the route was flown
    assert r["min_distance_m"] == pytest.approx(10.0) and r["final_distance_m"] == pytest.approx(math.hypot(10, 2))


def test_share_of_the_route_counts_only_points_near_it():
    route = _route_10m()
    # a point beside the route's middle, 1 m off: halfway; 3 m off (outside the 2 m corridor): nothing
    assert route_flown_share([10.0, 5.0], [0.0, 1.0], route) == pytest.approx(0.5)
    assert route_flown_share([10.0, 5.0], [3.0, 3.0], route) == 0.0
    d, arc = nearest_on_polyline_m([5.0, -1.0, 12.0], [1.0, 0.0, 0.0], [0.0, 10.0], [0.0, 0.0])
    np.testing.assert_allclose(d, [1.0, 1.0, 2.0])
    np.testing.assert_allclose(arc, [5.0, 0.0, 10.0])
    # an L-shaped polyline: arc lengths add up across the corner
    d, arc = nearest_on_polyline_m([4.5], [3.0], [0.0, 4.0, 4.0], [0.0, 0.0, 6.0])
    np.testing.assert_allclose(d, [0.5]) and np.testing.assert_allclose(arc, [4.0 + 3.0])


def test_reached_within_other_radii():
    d = np.array([0.3, 0.9, 1.5, 4.0])
    np.testing.assert_array_equal(reached_within(d, 1.0, 0.5), [1, 1, 0, 0])
    np.testing.assert_array_equal(reached_within(d, 2.0, 0.5), [1, 1, 1, 0])
    # below the stop radius the trials that stopped cannot be told
    np.testing.assert_array_equal(reached_within(d, 0.2, 0.5), [np.nan, 0, 0, 0])


def _random_walk_sd(params: HomingParams, seconds: float, n: int = 3000) -> float:
    """Spread of the heading after ``seconds`` of flying straight (no correction), over n seeded walks."""
    rng = np.random.default_rng(11)
    steps = int(round(seconds * params.rate_hz))
    sigma = params.step_noise_deg()
    total = rng.normal(0.0, sigma, size=(n, steps)).sum(axis=1) if sigma > 0 else np.zeros(n)
    return float(total.std())


def test_noise_per_unit_time_is_the_same_drift_at_any_rate():
    # 3 °/√s: after 4 s the heading has spread by 3·√4 = 6°, at 1 Hz as at 20 Hz
    for rate in (1.0, 5.0, 20.0):
        p = HomingParams(rate_hz=rate, noise_deg_per_sqrt_s=3.0)
        assert p.step_noise_deg() == pytest.approx(3.0 / math.sqrt(rate))
        assert _random_walk_sd(p, 4.0) == pytest.approx(6.0, rel=0.05)
    # per step (Baddeley), a faster loop drifts more: 5° × √(4 s · 20 Hz) = 44.7° against 5° × √4 = 10° at 1 Hz
    assert _random_walk_sd(HomingParams(rate_hz=20.0, noise_deg=5.0), 4.0) == pytest.approx(5 * math.sqrt(80), rel=0.05)
    assert _random_walk_sd(HomingParams(rate_hz=1.0, noise_deg=5.0), 4.0) == pytest.approx(10.0, rel=0.05)


def test_a_trial_draws_its_noise_per_unit_time():
    # the trial's headings are the seeded draws of σ·√Δt each step, replayed here by hand with the same generator
    params = HomingParams(speed_m_s=0.5, rate_hz=4.0, stop_radius_m=0.5, max_steps=6, noise_deg_per_sqrt_s=2.0,
                          max_turn_rate_deg_s=np.inf, z_m=0.0)
    traj = run_trial(FlatWorld(), _model(), Straight(), _route_10m(), Camera(12, 8, 90.0), params, seed=5).trajectory
    rng = np.random.default_rng(5)
    s = AgentState(10.0, 0.0, 180.0)
    headings = [s.heading_deg]
    for _ in range(6):
        s = step_agent(s, s.heading_deg, 0.5, 0.25, np.inf, 2.0 * math.sqrt(0.25), rng)
        headings.append(s.heading_deg)
    np.testing.assert_allclose(traj["heading_deg"], headings)


@pytest.mark.parametrize("kwargs", [{"noise_deg": 1.0, "noise_deg_per_sqrt_s": 1.0}, {"noise_deg_per_sqrt_s": -1.0},
                                    {"noise_deg": float("nan")}])
def test_noise_models_refuse_bad_values(kwargs):
    with pytest.raises(ParameterError):
        HomingParams(**kwargs)


# --------------------------------------------------------------------------- strategies: the scan fan and its ties
class TableModel:
    """A model whose familiarity of each view is the view's first pixel (the look below writes it)."""

    def score(self, views):
        return np.asarray(views, dtype=float)[:, 0, 0, 0]


def test_scan_fan_is_every_multiple_of_the_step_within_half_the_width():
    from famcli.homing.strategies import ScanStrategy, make_strategy

    # |k·step| <= width / 2, both ends included: 90° in 5° steps is -45 … 45 (19 headings), the documented defaults
    np.testing.assert_array_equal(ScanStrategy().offsets_deg(), np.arange(-45.0, 46.0, 5.0))
    np.testing.assert_array_equal(make_strategy("scan").offsets_deg(), np.arange(-45.0, 46.0, 5.0))
    assert ScanStrategy().get_params() == {"name": "scan", "width_deg": 90.0, "step_deg": 5.0}  # run.json's record
    assert make_strategy("scan").get_params() == ScanStrategy().get_params()
    assert make_strategy("window").step_px == 1
    np.testing.assert_array_equal(ScanStrategy(10.0, 5.0).offsets_deg(), [-5.0, 0.0, 5.0])
    np.testing.assert_array_equal(ScanStrategy(14.0, 5.0).offsets_deg(), [-5.0, 0.0, 5.0])  # 7 < 10: not ±10
    np.testing.assert_array_equal(ScanStrategy(2.0, 0.5).offsets_deg(), [-1.0, -0.5, 0.0, 0.5, 1.0])
    np.testing.assert_array_equal(ScanStrategy(0.0, 5.0).offsets_deg(), [0.0])  # a fan of one: straight on
    np.testing.assert_array_equal(ScanStrategy(0.5, 5.0).offsets_deg(), [0.0])
    for bad in ({"width_deg": -1.0}, {"step_deg": 0.0}, {"step_deg": -2.0}, {"width_deg": float("nan")}):
        with pytest.raises(ParameterError):
            ScanStrategy(**bad)


def test_scan_decision_reports_every_heading_it_scored():
    from famcli.homing.strategies import ScanStrategy

    # familiarity of heading offset o: -|o - 10| (the most familiar heading is 10° to the left)
    look = lambda offsets: np.array([np.full((1, 1, 3), -abs(o - 10.0)) for o in offsets])
    d = ScanStrategy(40.0, 5.0).decide(look, None, TableModel())
    np.testing.assert_array_equal(d.candidates_yaw_deg, np.arange(-20.0, 21.0, 5.0))
    np.testing.assert_array_equal(d.candidates_familiarity, [-30, -25, -20, -15, -10, -5, 0, -5, -10])
    assert (d.yaw_deg, d.familiarity) == (10.0, 0.0)


# --------------------------------------------------------------------------- the experiment's bookkeeping
class PoseWorld:
    """A world whose view changes with the pose (a grey ramp shifted by x and heading); records every pose rendered.

    ``sleep_first_s`` makes the first ``views`` call (the training views) take at least that long.
    """

    is_recorded = False
    name = "pose"

    def __init__(self, sleep_first_s: float = 0.0):
        self.calls: list[np.ndarray] = []
        self.sleep_first_s = sleep_first_s

    def bounds(self):
        return (-100.0, 100.0, -100.0, 100.0)

    def views(self, poses, camera):
        import time

        poses = np.asarray(poses, dtype=float)
        if not self.calls and self.sleep_first_s:
            time.sleep(self.sleep_first_s)
        self.calls.append(poses)
        col = np.arange(camera.width)[None, None, :]
        shift = (10 * poses[:, 0] + poses[:, 3])[:, None, None]
        grey = (7 * col + shift + 3 * np.arange(camera.height)[None, :, None]).astype(int) % 256
        return np.repeat(grey[..., None], 3, axis=-1).astype(np.uint8)


class StraightOn(Straight):
    """Never turns; looks straight ahead (one view per decision)."""

    def view_offsets_deg(self):
        return np.array([0.0])


def _route_2m():
    # home (0, 0), flown outwards along +x to (2, 0); homing from (2, 0) at 0.1 m a step (0.5 m/s, 5 Hz) is
    # within 0.45 m of home after 16 steps (0.4 m), not after 15 (0.5 m)
    x = np.linspace(0.0, 2.0, 9)
    return TrainingRoute.from_travel(x, np.zeros_like(x), np.zeros_like(x))


def _specs():
    from famcli.model import ModelSpec

    return [ModelSpec("raw", "perfect", representation_params={"size": (4, 8)}, crop="centre-third"),
            ModelSpec("raw", "infomax", representation_params={"size": (4, 8)}, crop="centre-third",
                      memory_params={"n_novelty": 4, "epochs": 2})]


def test_simulate_homing_keeps_every_model_and_trial():
    from famcli.homing.experiment import simulate_homing

    world, route, cam = PoseWorld(), _route_2m(), Camera(12, 8, 90.0)
    params = HomingParams(speed_m_s=0.5, stop_radius_m=0.45, z_m=0.7)
    run = simulate_homing(world, route, cam, _specs(), StraightOn(), params, n_trials=2, seed=5)
    # the training views: the 9 route points at the flight's height, facing home
    np.testing.assert_array_equal(world.calls[0], np.stack([route.x_m, route.y_m, np.full(9, 0.7),
                                                            route.view_heading_deg], axis=1))
    keys = ["raw/perfect/straight", "raw/infomax/straight"]
    assert run.route is route
    assert run.rates_hz == {k: 5.0 for k in keys}  # the default rate, 5 Hz
    assert list(run.step_times_s) == keys and all(t > 0 for t in run.step_times_s.values())
    t = run.trials
    assert list(t["memory"]) == ["perfect", "perfect", "infomax", "infomax"]
    assert list(t["representation"]) == ["raw"] * 4 and list(t["strategy"]) == ["straight"] * 4
    assert list(t["trial"]) == [0, 1, 0, 1] and list(t["seed"]) == [5, 6, 5, 6]
    assert list(t["steps"]) == [16] * 4 and t["success"].all()
    tr = run.trajectories
    assert len(tr) == 4 * 17 and list(tr.index) == list(range(4 * 17))  # one table, rows numbered once
    assert list(tr["memory"]) == ["perfect"] * 34 + ["infomax"] * 34
    np.testing.assert_allclose(tr["x"].iloc[:17], 2.0 - 0.1 * np.arange(17), atol=1e-12)
    assert run.to_frame().equals(t) and run.to_frame() is not t
    # the table: one row per model, the success rate at the stop radius and at every reported radius above it
    tab = run.table.set_index("memory")
    assert list(tab.index) == ["perfect", "infomax"] and list(tab["trials"]) == [2, 2]
    for r in ("0.5", "1", "2"):
        assert list(tab[f"within_{r}m_rate"]) == [1.0, 1.0]
    # the stored part: the centre third of 12 columns (4) by the full height (8)
    for k in keys:
        assert run.models[k]["stored_part_px"] == [4, 8] and run.models[k]["stored_views"] == 9
        assert run.models[k]["spec"]["memory"] == k.split("/")[1]


def test_simulate_homing_defaults_one_trial_seed_0_at_5_hz():
    from famcli.homing.experiment import simulate_homing

    run = simulate_homing(PoseWorld(), _route_2m(), Camera(12, 8, 90.0), _specs()[:1], StraightOn(),
                          HomingParams(speed_m_s=0.5, rate_hz=2.0, stop_radius_m=0.45))
    assert len(run.trials) == 1 and run.trials["seed"].tolist() == [0] and run.trials["rate_hz"].tolist() == [5.0]
    assert run.trials["steps"].tolist() == [16]


def test_auto_rate_is_one_over_the_scaled_step_time_clipped(monkeypatch):
    from famcli.homing import experiment

    seen = []

    def step_time(world, model, strategy, route, camera, z_m=1.0):
        seen.append(z_m)
        return step_s

    monkeypatch.setattr(experiment, "measure_step_time_s", step_time)
    world, route, cam, spec = PoseWorld(), _route_2m(), Camera(12, 8, 90.0), _specs()[:1]
    params = HomingParams(speed_m_s=0.5, stop_radius_m=0.45, max_steps=2, z_m=0.3)
    key = "raw/perfect/straight"

    def rate(**kw):
        return experiment.simulate_homing(world, route, cam, spec, StraightOn(), params, rate="auto", **kw).rates_hz[key]

    step_s = 0.2
    assert rate() == pytest.approx(5.0)  # 1 / 0.2 s
    assert rate(cpu_scale=4.0) == pytest.approx(1.25)  # a processor 4 times slower
    assert rate(max_rate_hz=2.0) == 2.0
    step_s = 0.001
    assert rate() == 20.0  # 1000 Hz, clipped at the default 20 Hz
    step_s = 100.0
    assert rate() == 0.1  # 0.01 Hz, clipped at 0.1 Hz
    run = experiment.simulate_homing(world, route, cam, spec, StraightOn(), params, rate="auto")
    assert run.step_times_s == {key: 100.0} and run.rates_hz == {key: 0.1}  # run.json's step_time_s and rates_hz
    assert seen == [0.3] * 6  # measured at the flight's height
    run = experiment.simulate_homing(world, route, cam, spec, StraightOn(), params, rate={"raw": 3.0})
    assert run.rates_hz == {key: 3.0} and run.trials["rate_hz"].tolist() == [3.0]


def test_simulate_homing_times_each_phase(monkeypatch):
    import time

    from famcli.homing import experiment

    # each phase made to take at least a known time: rendering the training views 0.03 s, encoding and
    # learning 0.03 s each per model, measuring the step time 0.1 s per model
    def slow(f, s):
        def wrapped(*a, **kw):
            time.sleep(s)
            return f(*a, **kw)
        return wrapped

    def build(spec, textons=None):
        model = experiment.build_model.__wrapped__(spec, textons=textons)
        model.encode = slow(model.encode, 0.03)
        model.memory.fit = slow(model.memory.fit, 0.03)
        return model

    build.__wrapped__ = experiment.build_model
    monkeypatch.setattr(experiment, "build_model", build)
    monkeypatch.setattr(experiment, "measure_step_time_s", slow(lambda *a, **kw: 0.2, 0.1))
    params = HomingParams(speed_m_s=0.5, stop_radius_m=0.45, max_steps=2, z_m=0.0)
    t0 = time.perf_counter()
    run = experiment.simulate_homing(PoseWorld(sleep_first_s=0.03), _route_2m(), Camera(12, 8, 90.0), _specs(),
                                     StraightOn(), params)
    wall = time.perf_counter() - t0
    t = run.timings_s
    assert set(t) == {"render_training_views", "train", "homing"}
    assert t["render_training_views"] >= 0.03
    assert t["train"] >= 2 * (0.03 + 0.03)  # both models' encoding and learning
    assert t["homing"] >= 2 * 0.1  # both models' step-time measurement (and their trials)
    assert sum(t.values()) <= wall  # three disjoint parts of the call


def test_rates_are_positive_finite_hz_or_auto():
    from famcli.homing.experiment import check_rates

    assert check_rates("auto", ["raw", "hsv", "raw"]) == {"raw": "auto", "hsv": "auto"}
    assert check_rates("5", ["raw"]) == {"raw": 5.0} and check_rates(0.5, ["raw"]) == {"raw": 0.5}
    assert check_rates({"raw": "auto", "hsv": 20, "edges": 1}, ["hsv", "raw"]) == {"hsv": 20.0, "raw": "auto"}
    for bad, words in (("fast", "rate 'fast' is not a number of Hz or 'auto'"),
                       (0.0, "rate 0.0 must be a positive, finite number of Hz"), (-1.0, "rate -1.0 must be"),
                       (float("inf"), "rate inf must be"), (float("nan"), "rate nan must be"),
                       ({"raw": 0}, "rate of raw 0 must be"), ({"hsv": 5}, "rate gives no rate for raw")):
        with pytest.raises(ParameterError) as e:
            check_rates(bad, ["raw"])
        assert words in str(e.value), str(e.value)


def test_training_views_all_empty_or_all_alike_are_refused():
    from famcli.homing.experiment import check_training_views
    from famcli.infra.errors import InputError

    same = np.ones((2, 5), np.float32)
    with pytest.raises(InputError) as e:
        check_training_views(same, "hsv", 2)
    assert "every hsv vector of the 2 training views of the route is the same" in str(e.value)
    assert "the tie rule's, not familiarity's" in str(e.value)
    with pytest.raises(InputError) as e:
        check_training_views(np.zeros((3, 5)), "edges", 3)
    assert "every edges vector of the 3 training views of the route is empty (all zeros)" in str(e.value)
    check_training_views(np.ones((1, 5)), "raw", 1)  # one view cannot be "all alike"
    check_training_views(np.array([[1.0, 2.0], [1.0, 2.0], [1.0, 3.0]]), "raw", 3)  # the last differs


def test_a_world_that_looks_alike_everywhere_is_refused_before_any_trial():
    from famcli.homing.experiment import simulate_homing
    from famcli.infra.errors import InputError

    with pytest.raises(InputError) as e:
        simulate_homing(FlatWorld(), _route_2m(), Camera(12, 8, 90.0), _specs()[:1], StraightOn(), HomingParams())
    assert "every raw vector of the 9 training views of the route is the same" in str(e.value)


def test_texton_models_share_the_given_dictionary_or_the_fallback_one(monkeypatch):
    from famcli.features import crop
    from famcli.homing import experiment
    from famcli.model import ModelSpec, fallback_textons

    images = PoseWorld().views(np.array([[0.1 * i, 0.0, 1.0, 30.0 * i] for i in range(6)]), Camera(24, 12, 90.0))
    textons_spec = ModelSpec("textons", "perfect", crop="centre-third")
    raw_spec = ModelSpec("raw", "perfect", representation_params={"size": (4, 8)})
    given = object()
    assert experiment.shared_textons([raw_spec], images) is None  # nothing needs a dictionary
    assert experiment.shared_textons([raw_spec, textons_spec], images, textons=given) is given
    own = experiment.shared_textons([raw_spec, textons_spec], images)  # the fallback: the stored parts, seed 0
    np.testing.assert_array_equal(own.textons_, fallback_textons(crop.apply(images, "centre-third"), seed=0).textons_)
    seeded = experiment.shared_textons([textons_spec], images, seed=3)
    np.testing.assert_array_equal(seeded.textons_,
                                  fallback_textons(crop.apply(images, "centre-third"), seed=3).textons_)
    assert not np.array_equal(seeded.textons_, own.textons_)
    # simulate_homing builds every texton model with that dictionary: learned from its own training views
    used = []
    build = experiment.build_model

    def spy(spec, textons=None):
        used.append(textons)
        return build(spec, textons=textons)

    monkeypatch.setattr(experiment, "build_model", spy)
    world, cam = PoseWorld(), Camera(24, 12, 90.0)
    params = HomingParams(speed_m_s=0.5, stop_radius_m=0.45, max_steps=1)
    experiment.simulate_homing(world, _route_2m(), cam, [textons_spec], StraightOn(), params, seed=3)
    training = world.calls[0]
    want = fallback_textons(crop.apply(PoseWorld().views(training, cam), "centre-third"), seed=3)
    np.testing.assert_array_equal(used[0].textons_, want.textons_)
    experiment.simulate_homing(PoseWorld(), _route_2m(), cam, [textons_spec], StraightOn(), params, textons=seeded)
    assert used[1] is seeded


def test_a_generated_route_takes_the_documented_defaults():
    from famcli.homing.experiment import resolve_route

    world = PoseWorld()  # bounds x, y in [-100, 100]: home 20 % into x (-60, 0), length min(20 m, 0.6 × 200 m)
    route, source = resolve_route("turns", world)
    assert source["home_m"] == [-60.0, 0.0] and source["length_m"] == 20.0
    assert (source["spacing_m"], source["heading_deg"], source["turn_sigma_deg"], source["seed"]) == (0.25, 0.0, 15.0, 0)
    np.testing.assert_allclose(np.hypot(np.diff(route.x_m), np.diff(route.y_m)), 0.25, rtol=1e-9)
    assert route.home_m == pytest.approx((-60.0, 0.0)) and route.y_m[1] == pytest.approx(0.0, abs=1e-12)
    assert route.x_m[1] == pytest.approx(-59.75)  # the first step along +x (heading 0°)
    same, _ = resolve_route("turns", world, spacing_m=0.25, heading_deg=0.0, turn_sigma_deg=15.0, seed=0)
    np.testing.assert_array_equal(route.x_m, same.x_m) and np.testing.assert_array_equal(route.y_m, same.y_m)
    other, _ = resolve_route("turns", world, seed=1)
    assert not np.allclose(route.y_m, other.y_m)  # the seed draws the turns


def test_open_loop_route_analysis_takes_the_documented_defaults(tmp_path):
    from famcli.dataset import Dataset, DatasetWriter
    from famcli.homing.openloop import route_analysis
    from famcli.model import ModelSpec

    class TexturedWorld(PoseWorld):  # a random texture instead of a ramp: texton dictionaries differ by seed
        texture = np.random.default_rng(0).integers(0, 256, (12, 256))

        def views(self, poses, camera):
            cols = ((40 * np.asarray(poses, float)[:, :1]).astype(int) + np.arange(camera.width)) % 256  # (n, w)
            grey = np.stack([self.texture[:camera.height, c] for c in cols])
            return np.repeat(grey[..., None], 3, axis=-1).astype(np.uint8)

    cam = Camera(24, 12, 90.0)
    world = TexturedWorld()
    root = tmp_path / "walk"
    poses = np.array([[0.25 * i, 0.0, 1.0, 180.0] for i in range(7)])  # a walk along +x, the camera facing back
    with DatasetWriter(root, name="walk", camera=cam) as w:
        for (x, y, _, h), img in zip(poses, world.views(poses, cam)):
            w.add(img, sequence="walk", x=float(x), y=float(y), heading_deg=float(h))
    ds = Dataset.read(root)
    errors, table, info = route_analysis(ds, specs=[ModelSpec("raw", "perfect", representation_params={"size": (4, 6)})])
    # every 2nd frame stored, starting with the first (0, 2, 4, 6); the others (1, 3, 5) walked; windows 1 px apart
    assert (info["train_frames"], info["test_frames"]) == (4, 3) and errors["frame"].tolist() == [1, 3, 5]
    assert info["strategy"] == {"name": "window", "step_px": 1}
    assert table["frames"].tolist() == [3]
    tex = [ModelSpec("textons", "perfect", crop="centre-third")]
    seeded = route_analysis(ds, specs=tex, seed=0)[0]
    pd.testing.assert_frame_equal(route_analysis(ds, specs=tex)[0], seeded)  # the fallback dictionary's seed: 0
    assert not route_analysis(ds, specs=tex, seed=1)[0]["familiarity"].equals(seeded["familiarity"])


# --------------------------------------------------------------------------- routes: coordinates, ends, direction
def test_a_route_is_float64_whatever_the_dtype_it_is_given():
    from famcli.angles import wrap_deg
    from famcli.homing.trial import training_views

    # integer coordinates: the training views are still rendered at the height asked for, not a truncated one
    world = PoseWorld()
    r = TrainingRoute([0, 1, 2], [0, 0, 1], [0, 90, 180])
    training_views(world, r, Camera(12, 8, 90.0), z_m=0.7)
    np.testing.assert_array_equal(world.calls[0][:, 2], [0.7, 0.7, 0.7])
    training_views(world, r, Camera(12, 8, 90.0))
    np.testing.assert_array_equal(world.calls[1][:, 2], [1.0, 1.0, 1.0])  # the default height, 1 m
    # float32 coordinates and headings: the route is their float64 values, and its length the float64 sum
    x32, y32 = np.float32([0.0, 0.1, 0.35, 0.9]), np.float32([0.0, 0.3, 0.1, 0.7])
    h32 = np.float32([-0.1, 10.3, 200.7, 359.95])
    r = TrainingRoute(x32, y32, h32)
    x, y, h = (a.astype(np.float64) for a in (x32, y32, h32))
    assert r.length_m == np.hypot(np.diff(x), np.diff(y)).sum()
    np.testing.assert_array_equal(r.view_heading_deg, np.mod(h, 360.0))
    t = TrainingRoute.from_travel(x32, y32, h32)
    np.testing.assert_array_equal(t.view_heading_deg, wrap_deg(h + 180.0))


def test_a_route_needs_one_length_of_1d_arrays():
    with pytest.raises(ParameterError):
        TrainingRoute([0.0, 1.0, 2.0], [0.0, 1.0], [0.0, 0.0, 0.0])
    with pytest.raises(ParameterError):
        TrainingRoute(np.zeros((2, 2)), np.ones((2, 2)), np.zeros((2, 2)))
    with pytest.raises(ParameterError):
        TrainingRoute([0.0], [0.0], [0.0])


def _frames(x, y, h, **extra):
    return pd.DataFrame({"x": np.asarray(x, float), "y": np.asarray(y, float), "heading_deg": np.asarray(h, float),
                         **extra})


def test_home_of_a_recording_is_the_end_its_camera_faced():
    fr = TrainingRoute.from_frames
    # two frames make a route; a NaN in a column the route does not read keeps the frame
    r = fr(_frames([0, 1], [0, 0], [180, 180], z=[np.nan, 1.0]))
    assert r.home_m == (0.0, 0.0) and len(r.x_m) == 2
    # walking +y facing +y: the camera looked where it went, so home is the last frame
    r = fr(_frames([0, 0, 0], [0, 1, 2], [90, 90, 90]))
    assert r.home_m == (0.0, 2.0)
    # forward recording: every array is reversed (home first), headings with it
    r = fr(_frames([0, 1, 2], [0, 0.5, 2], [10, 20, 30]))
    np.testing.assert_array_equal(r.x_m, [2, 1, 0]) and np.testing.assert_array_equal(r.y_m, [2, 0.5, 0])
    np.testing.assert_array_equal(r.view_heading_deg, [30, 20, 10])
    # frames that never move: no direction of travel, taken as looking forward (home last)
    assert fr(_frames([1, 1, 1], [2, 2, 2], [0, 90, 180])).view_heading_deg[0] == 180.0
    # one step forward facing +x, one back still facing +x: mean cosine exactly 0, not "mostly forward"
    assert fr(_frames([0, 1, 0.5], [0, 0, 0], [0, 0, 0])).home_m == (0.0, 0.0)
    # turning on the spot does not count as travel: 4 still frames facing +x, then 2 steps along -x facing +x
    r = fr(_frames([0, 0, 0, 0, 0, -1, -2], [0] * 7, [0] * 7))
    assert r.home_m == (0.0, 0.0)
    # nor does a jitter of 1e-9 m (the threshold itself): 4 such jitters "towards" the camera, 2 real steps away
    r = fr(_frames([0, 1e-9, 0, 1e-9, 0, -1, -2], [0] * 7, [0, 180, 0, 180, 0, 0, 0]))
    assert r.home_m == (0.0, 0.0)


def test_nearest_point_of_a_segment_away_from_the_origin():
    # the segment (2, 1) -> (6, 1); the point (3, 2) is 1 m above its point (3, 1), 1 m along it
    d, arc = nearest_on_polyline_m([3.0], [2.0], [2.0, 6.0], [1.0, 1.0])
    np.testing.assert_allclose(d, [1.0]) and np.testing.assert_allclose(arc, [1.0])
    # a diagonal segment (1, 1) -> (4, 5) (5 m long): (4, 1) projects to 9/25 of it, 1.8 m along, 2.4 m off
    d, arc = nearest_on_polyline_m([4.0], [1.0], [1.0, 4.0], [1.0, 5.0])
    np.testing.assert_allclose(d, [2.4]) and np.testing.assert_allclose(arc, [1.8])


def test_share_of_the_route_at_the_corridor_edge_and_on_short_routes():
    route = _route_10m()
    assert route_flown_share([5.0], [2.0], route) == pytest.approx(0.5)  # exactly 2 m off: inside the corridor
    assert route_flown_share([5.0], [2.0 + 1e-9], route) == 0.0
    one = TrainingRoute.from_travel([0.0, 1.0], [0.0, 0.0], [0.0, 0.0])  # a 1 m route
    assert route_flown_share([0.25], [0.0], one) == pytest.approx(0.75)
    still = TrainingRoute([0.0, 0.0], [0.0, 0.0], [0.0, 0.0])  # no length: nothing to fly
    assert route_flown_share([0.0], [0.0], still) == 0.0
    # a flight that never left the far end flew none of it: 0, also where the route's length and the
    # arc length to its end round differently (here the arc is 5.6e-17 m longer)
    x, y = [2.760163343893618, 2.974982686219806], [1.432074060367671, 1.7128878399023102]
    r = TrainingRoute(x, y, [0.0, 0.0])
    assert route_flown_share([x[1]], [y[1]], r) == 0.0


def test_step_noise_and_budget_limits():
    assert HomingParams(rate_hz=4.0, noise_deg_per_sqrt_s=0.5).step_noise_deg() == pytest.approx(0.25)
    # 2 × 500 km at 1 m a step is 1,000,000 steps: the largest derived budget; one step more is refused
    assert HomingParams(speed_m_s=1.0, rate_hz=1.0).steps_for(500_000.0) == 1_000_000
    with pytest.raises(ParameterError):
        HomingParams(speed_m_s=1.0, rate_hz=1.0).steps_for(500_000.5)


class GridWorld(PoseWorld):
    """A recorded world: views anywhere, answered by the nearest of its places (``lookup``)."""

    is_recorded = True

    def __init__(self, places):
        super().__init__()
        self.place_xy_m = np.asarray(places, dtype=float)

    def lookup(self, x, y, heading_deg):
        d = np.hypot(self.place_xy_m[:, 0] - x, self.place_xy_m[:, 1] - y)
        return int(d.argmin()), float(d.min()), 0.0


def test_recorded_area_limit_is_the_median_nearest_place_distance():
    from famcli.homing.trial import recorded_area_limit_m

    assert recorded_area_limit_m(GridWorld([[0, 0], [0.5, 0]])) == 0.5  # two places: their distance
    assert recorded_area_limit_m(GridWorld([[3, 4]])) == 1.0  # one place: 1 m
    # along a line at 0, 1, 4, 7, 11: nearest-place distances 1, 1, 3, 3, 4, median 3
    assert recorded_area_limit_m(GridWorld([[0, 0], [1, 0], [4, 0], [7, 0], [11, 0]])) == 3.0
    # (0, 0), (2, 0), (2, 3): 2, 2, 3, median 2
    assert recorded_area_limit_m(GridWorld([[0, 0], [2, 0], [2, 3]])) == 2.0
    assert recorded_area_limit_m(PoseWorld()) is None


def test_the_world_bounds_include_their_edges():
    from famcli.homing.trial import _outside

    b = (0.0, 10.0, -1.0, 1.0)
    for x, y in ((0.0, 0.0), (10.0, 0.0), (5.0, -1.0), (5.0, 1.0)):
        assert not _outside(b, x, y), (x, y)
    for x, y in ((-1e-9, 0.0), (10.0 + 1e-9, 0.0), (5.0, -1.0 - 1e-9), (5.0, 1.0 + 1e-9)):
        assert _outside(b, x, y), (x, y)
    assert not _outside(None, 1e9, 1e9)


# --------------------------------------------------------------------------- one trial: its start, its record
class Numbered(Straight):
    """Never turns; reports the familiarity -k at its k-th decision."""

    def __init__(self):
        self.k = 0

    def decide(self, look, camera, model):
        look([0.0])
        self.k += 1
        return Decision(0.0, -float(self.k), np.zeros(1), np.zeros(1))


def test_a_trial_starts_at_the_far_end_moved_and_turned_by_its_offsets():
    # a route home (0, 0) -> (1, 2) -> (3, 3) whose far-end view faces 200°
    route = TrainingRoute([0.0, 1.0, 3.0], [0.0, 2.0, 3.0], [250.0, 230.0, 200.0])
    params = HomingParams(speed_m_s=0.5, rate_hz=2.0, stop_radius_m=0.5, max_steps=2, start_offset_m=(1.0, -2.0),
                          heading_offset_deg=-30.0, z_m=0.0)
    r = run_trial(FlatWorld(), _model(), Numbered(), route, Camera(12, 8, 90.0), params)
    traj = r.trajectory
    assert (traj["x"].iloc[0], traj["y"].iloc[0], traj["heading_deg"].iloc[0]) == (4.0, 1.0, 170.0)
    assert traj["t"].tolist() == [0.0, 0.5, 1.0] and traj["step"].tolist() == [0, 1, 2]
    # familiarity: none before the first decision, then each decision's own
    assert np.isnan(traj["familiarity"].iloc[0]) and traj["familiarity"].iloc[1:].tolist() == [-1.0, -2.0]
    assert list(traj.columns) == ["trial", "representation", "memory", "strategy", "step", "t", "x", "y",
                                  "heading_deg", "familiarity"]
    # a world without recorded places has no lookup distance; the trial and seed defaults are 0
    assert np.isnan(r.row["max_lookup_distance_m"]) and (r.row["trial"], r.row["seed"]) == (0, 0)
    labelled = run_trial(FlatWorld(), _model(), Numbered(), route, Camera(12, 8, 90.0), params, seed=4, trial=3,
                         labels={"representation": "raw", "memory": "perfect"})
    assert (labelled.row["trial"], labelled.row["seed"]) == (3, 4)
    assert (labelled.row["representation"], labelled.row["memory"], labelled.row["strategy"]) == ("raw", "perfect",
                                                                                                   "straight")
    assert labelled.trajectory["trial"].tolist() == [3] * 3 and labelled.trajectory["memory"].tolist() == ["perfect"] * 3


def test_the_default_seed_draws_the_noise_of_seed_0():
    params = HomingParams(speed_m_s=0.5, rate_hz=2.0, noise_deg=3.0, max_steps=3, max_turn_rate_deg_s=np.inf, z_m=0.0)
    traj = _fly(params).trajectory
    rng = np.random.default_rng(0)
    s, headings = AgentState(10.0, 0.0, 180.0), [180.0]
    for _ in range(3):
        s = step_agent(s, s.heading_deg, 0.5, 0.5, np.inf, 3.0, rng)
        headings.append(s.heading_deg)
    np.testing.assert_allclose(traj["heading_deg"], headings)


def test_a_recorded_world_ends_a_trial_farther_than_max_lookup_from_its_places():
    # places every metre along the route (0..10 m); the flight 0.5 m beside it, 0.25 m a step
    world = GridWorld([[float(i), 0.0] for i in range(11)])
    base = dict(speed_m_s=0.5, rate_hz=2.0, stop_radius_m=0.5, start_offset_m=(0.0, 0.5), z_m=0.0)
    r = run_trial(world, _model(), Straight(), _route_10m(), Camera(12, 8, 90.0), HomingParams(max_lookup_m=0.5, **base))
    # the start (10, 0.5) is exactly 0.5 m from a place (allowed); (9.75, 0.5) is 0.56 m from the nearest
    assert not r.row["success"] and r.row["steps"] == 1
    assert r.row["failure"] == "left the recorded area (0.56 m from the nearest recorded place)"
    assert r.row["max_lookup_distance_m"] == pytest.approx(math.hypot(0.25, 0.5))
    # without max_lookup_m the limit is the places' spacing, 1 m: never exceeded (at most 0.71 m), home reached
    r = run_trial(world, _model(), Straight(), _route_10m(), Camera(12, 8, 90.0), HomingParams(**base))
    assert r.row["success"] and r.row["max_lookup_distance_m"] == pytest.approx(math.hypot(0.5, 0.5))


def test_a_trial_accounts_its_time_per_step(monkeypatch):
    import time

    from famcli.features.raw import RawPixels
    from famcli.homing.strategies import WindowStrategy
    from famcli.memory.perfect import PerfectMemory

    pause = 0.005

    def slow(f):
        def wrapped(*a, **kw):
            time.sleep(pause)
            return f(*a, **kw)
        return wrapped

    class SlowWorld(PoseWorld):
        def views(self, poses, camera):
            time.sleep(pause)
            return super().views(poses, camera)

    class SlowWindow(WindowStrategy):
        def decide(self, look, camera, model):  # deciding itself (beyond looking, encoding, scoring) takes a pause
            time.sleep(pause)
            return super().decide(look, camera, model)

    cam = Camera(12, 8, 90.0)
    model = FamiliarityModel(RawPixels(size=(4, 8)), PerfectMemory(), crop="centre-third")
    model.fit(PoseWorld().views(np.array([[0.25 * i, 0.0, 0.0, 180.0] for i in range(5)]), cam))
    model.representation.encode_windows = slow(model.representation.encode_windows)
    model.memory.score_samples = slow(model.memory.score_samples)
    for steps in (3, 1):
        params = HomingParams(speed_m_s=0.5, rate_hz=2.0, max_steps=steps, z_m=0.0)
        t0 = time.perf_counter()
        row = run_trial(SlowWorld(), model, SlowWindow(), _route_10m(), cam, params).row
        wall = time.perf_counter() - t0
        assert row["steps"] == steps
        # encode and score: the model's own timers, per step
        assert row["encode_ms"] * steps / 1000 == pytest.approx(model.timings_s["encode"], rel=1e-12)
        assert row["score_ms"] * steps / 1000 == pytest.approx(model.timings_s["score"], rel=1e-12)
        for part in ("render_ms", "encode_ms", "score_ms", "decide_ms"):
            assert row[part] >= 1000 * pause, part  # each part of every step took at least one pause
        # the four parts are disjoint pieces of the trial's time
        assert sum(row[p] for p in ("render_ms", "encode_ms", "score_ms", "decide_ms")) * steps / 1000 <= wall


def test_trials_are_numbered_seeded_and_labelled_in_order():
    import joblib

    from famcli.homing.trial import run_trials

    params = HomingParams(speed_m_s=0.5, rate_hz=2.0, noise_deg=2.0, max_steps=2, z_m=0.0)
    labels = {"representation": "raw", "memory": "perfect"}
    args = (FlatWorld(), _model(), Straight(), _route_10m(), Camera(12, 8, 90.0), params)
    one = run_trials(*args)  # defaults: one trial, seed 0
    assert [(r.row["trial"], r.row["seed"]) for r in one] == [(0, 0)]
    with joblib.parallel_config(backend="threading"):  # the parallel path on threads: the same rows
        for jobs in (1, 2):
            rows = [r.row for r in run_trials(*args, n_trials=3, seed=5, jobs=jobs, labels=labels)]
            assert [(r["trial"], r["seed"]) for r in rows] == [(0, 5), (1, 6), (2, 7)]
            assert all((r["representation"], r["memory"], r["strategy"]) == ("raw", "perfect", "straight") for r in rows)


class CountingFan(StraightOn):
    """A decision that looks at a fan of 3 headings and takes 10 ms; counts its calls."""

    def __init__(self):
        self.calls = 0

    def view_offsets_deg(self):
        return np.array([-10.0, 0.0, 25.0])

    def decide(self, look, camera, model):
        import time

        self.calls += 1
        look(self.view_offsets_deg())
        time.sleep(0.01)
        return Decision(0.0, 0.0, np.zeros(1), np.zeros(1))


def test_step_time_is_measured_at_the_far_end_after_one_warm_up():
    from famcli.homing.trial import measure_step_time_s

    route = TrainingRoute([0.0, 1.0, 3.0], [0.0, 2.0, 5.0], [250.0, 230.0, 200.0])
    world, fan = PoseWorld(), CountingFan()
    t = measure_step_time_s(world, _model(), fan, route, Camera(12, 8, 90.0))
    # the views of the fan at the far end (3, 5), facing 200° + each offset, at the default 1 m height
    np.testing.assert_array_equal(world.calls[0], [[3.0, 5.0, 1.0, 190.0], [3.0, 5.0, 1.0, 200.0],
                                                   [3.0, 5.0, 1.0, 225.0]])
    assert len(world.calls) == 1 and fan.calls == 1 + 5  # one warm-up, five timed (the default)
    assert 0.01 <= t < 0.5  # the median of 10 ms decisions
    fan = CountingFan()
    measure_step_time_s(world, _model(), fan, route, Camera(12, 8, 90.0), z_m=0.4, repeats=2)
    assert fan.calls == 3 and world.calls[1][0, 2] == 0.4


def test_rates_clip_and_wilson_intervals_by_hand():
    from famcli.homing.trial import rate_from_step_time_hz, reached_within, wilson_interval

    assert rate_from_step_time_hz(100.0) == 0.1  # 0.01 Hz: clipped at the default 0.1 Hz
    assert rate_from_step_time_hz(2.0) == 0.5
    assert wilson_interval(0, 0) == (0.0, 1.0)  # no trials: nothing known
    # 1 of 2 at 50 % confidence: z = 0.6744897501960817, (p + z²/2n ± z·√(p(1−p)/n + z²/4n²)) / (1 + z²/n)
    z = 0.6744897501960817
    lo = (0.5 + z * z / 4 - z * math.sqrt(0.125 + z * z / 16)) / (1 + z * z / 2)
    assert wilson_interval(1, 2, confidence=0.5) == pytest.approx((lo, 1 - lo), abs=1e-9)
    # a trial whose closest approach is the stop radius itself stopped there: closer radii cannot be told
    np.testing.assert_array_equal(reached_within([0.5, 0.6], 0.2, 0.5), [np.nan, 0.0])


def test_summary_table_by_hand_in_its_documented_columns():
    from famcli.homing.trial import summarise_trials

    # two raw trials and one hsv trial, in a table whose index is not 0, 1, 2 (a selection of a larger one)
    trials = pd.DataFrame({
        "trial": [0, 1, 0], "representation": ["raw", "raw", "hsv"], "memory": "perfect", "strategy": "window",
        "rate_hz": [5.0, 5.0, 20.0], "success": [True, False, True], "steps": [10, 20, 5],
        "final_distance_m": [0.2, 1.0, 0.1], "min_distance_m": [0.2, 0.5, 0.1], "path_length_m": [1.0, 2.0, 0.5],
        "mean_route_distance_m": [0.1, 0.3, 0.0], "route_flown_share": [0.9, 0.4, 1.0],
        "encode_ms": [1.0, 3.0, 0.5], "score_ms": [1.0, 1.0, 0.5], "decide_ms": [0.5, 1.5, 0.25],
    }, index=[7, 3, 9])
    t = summarise_trials(trials, stop_radius_m=0.2, radii_m=(0.2, 0.5, 1.0))
    # table.csv's columns as docs/homing.md lists them: the model, trials, success rate and its interval, rate,
    # the distances' means (final with its s.d.), steps, step_ms; then the other stop radii
    assert list(t.columns) == [
        "representation", "memory", "strategy", "trials", "success_rate", "success_ci95_low", "success_ci95_high",
        "rate_hz", "final_distance_m", "final_distance_sd_m", "min_distance_m", "path_length_m",
        "mean_route_distance_m", "route_flown_share", "steps", "step_ms",
        *(f"within_{r}m_{c}" for r in ("0.2", "0.5", "1") for c in ("rate", "ci95_low", "ci95_high"))]
    t = t.set_index("representation")
    raw, hsv = t.loc["raw"], t.loc["hsv"]
    assert (raw["rate_hz"], raw["min_distance_m"], raw["path_length_m"], raw["steps"]) == (5.0, 0.35, 1.5, 15.0)
    assert raw["mean_route_distance_m"] == pytest.approx(0.2) and raw["final_distance_sd_m"] == pytest.approx(0.8 / math.sqrt(2))
    assert raw["step_ms"] == pytest.approx((1 + 3) / 2 + 1 + (0.5 + 1.5) / 2)  # encode + score + decide
    assert (hsv["rate_hz"], hsv["final_distance_sd_m"], hsv["step_ms"]) == (20.0, 0.0, 1.25)  # one trial: s.d. 0
    # within 0.2 m: the raw trials' closest approaches 0.2 and 0.5 give 1 of 2; within 0.5 and 1 m both
    z2 = 1.959964 ** 2
    half_lo = (0.5 + z2 / 4 - 1.959964 * np.sqrt(0.25 / 2 + z2 / 16)) / (1 + z2 / 2)
    assert (raw["within_0.2m_rate"], raw["within_0.5m_rate"], raw["within_1m_rate"]) == (0.5, 1.0, 1.0)
    assert raw["within_0.2m_ci95_high"] == pytest.approx(1 - half_lo, abs=1e-6)
    assert (raw["within_1m_ci95_low"], raw["within_1m_ci95_high"]) == (pytest.approx(2 / (2 + z2), abs=1e-6), 1.0)
    assert (hsv["within_0.2m_rate"], hsv["within_0.2m_ci95_high"]) == (1.0, 1.0)
