"""Homing metrics on hand-worked flights (a straight flight home, one stopped by its budget, one that leaves
the route) and the two heading-noise models (per step, per unit time)."""

from __future__ import annotations

import math

import numpy as np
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
