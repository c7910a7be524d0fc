"""Routes: the thesis's route kinds, their lengths and turn statistics, fitting, reversal, CSV files."""

from __future__ import annotations

import math

import numpy as np
import pytest

from famcli.infra.errors import InputError, OutputExistsError
from famcli.routes import ROUTE_KINDS, Route, make_route


def test_straight_route_hand_case():
    r = make_route("straight", length_m=20.0, spacing_m=0.1, start_m=(1.0, 2.0), heading_deg=90.0)
    assert len(r) == 201
    np.testing.assert_allclose(r.x_m, 1.0, atol=1e-12)
    np.testing.assert_allclose(r.y_m, 2.0 + np.arange(201) * 0.1, atol=1e-9)
    np.testing.assert_allclose(r.distance_m, np.arange(201) * 0.1, atol=1e-9)
    assert np.all(r.heading_deg == 90.0) and r.length_m == pytest.approx(20.0)
    # A length that is not a whole number of spacings still ends exactly at length_m.
    r = make_route("straight", length_m=1.05, spacing_m=0.1)
    assert r.distance_m[-1] == pytest.approx(1.05) and r.x_m[-1] == pytest.approx(1.05) and len(r) == 12


@pytest.mark.parametrize("kind", ROUTE_KINDS)
def test_every_kind_has_its_length_and_spacing(kind):
    r = make_route(kind, length_m=20.0, spacing_m=0.1, seed=5)
    assert r.length_m == pytest.approx(20.0)
    steps = np.hypot(np.diff(r.x_m), np.diff(r.y_m))
    # Chords are at most the spacing (shorter only where a step cuts a corner or the arc).
    assert steps.max() <= 0.1 + 1e-9 and steps.min() > 0.1 * math.cos(math.radians(45))
    assert steps.sum() == pytest.approx(20.0, rel=2e-3)
    # Headings are the direction of travel: each step goes where the heading points (within a turn).
    step_heading = np.degrees(np.arctan2(np.diff(r.y_m), np.diff(r.x_m)))
    diff = (step_heading - r.heading_deg[:-1] + 180) % 360 - 180
    assert np.median(np.abs(diff)) < 1.0


def test_turns_have_the_thesis_sigma():
    # Thesis Fig. 18: turn angles from a normal distribution with sigma = 15 degrees.
    r = make_route("turns", length_m=4000.0, spacing_m=0.5, turn_every_m=2.0, turn_sigma_deg=15.0, seed=1)
    turns = r.turn_angles_deg()
    turns = turns[np.abs(turns) > 1e-9]
    assert len(turns) == 4000 / 2 - 1
    # Sample s.d. of 1999 draws: 15 +- 15 / sqrt(2 * 1999) = 0.24 (1 s.d.).
    assert np.std(turns, ddof=1) == pytest.approx(15.0, abs=1.0)
    assert abs(np.mean(turns)) < 1.5
    # Turns happen every 2 m: at distances 2, 4, 6, ...
    where = r.distance_m[1:][np.abs(r.turn_angles_deg()) > 1e-9]
    np.testing.assert_allclose(where[:5], [2.0, 4.0, 6.0, 8.0, 10.0], atol=1e-9)


def test_routes_are_deterministic_per_seed():
    a, b, c = (make_route("turns", seed=s) for s in (7, 7, 8))
    np.testing.assert_array_equal(a.x_m, b.x_m)
    np.testing.assert_array_equal(a.heading_deg, b.heading_deg)
    assert np.abs(a.x_m - c.x_m).max() > 0.1


def test_alternating_route_turns_by_a_constant_angle_alternately():
    r = make_route("alternating", length_m=20.0, turn_every_m=2.0, turn_deg=10.0, heading_deg=30.0)
    turns = r.turn_angles_deg()
    turns = turns[np.abs(turns) > 1e-9]
    np.testing.assert_allclose(turns, 10.0 * (-1.0) ** np.arange(len(turns)), atol=1e-9)  # +10, -10, +10, ...
    assert len(turns) == 9
    # Around a mean direction of 30 degrees: headings 25 and 35, the end point along 30 degrees.
    assert set(np.round(r.heading_deg, 9)) == {25.0, 35.0}
    end_dir = math.degrees(math.atan2(r.y_m[-1], r.x_m[-1]))
    assert end_dir == pytest.approx(30.0, abs=0.1)
    # Ten 2 m segments at +-5 degrees from the mean: 20 cos(5 deg) along it.
    assert math.hypot(r.x_m[-1], r.y_m[-1]) == pytest.approx(20.0 * math.cos(math.radians(5.0)), rel=1e-9)


@pytest.mark.parametrize("left", [True, False])
def test_half_circle(left):
    length = 20.0
    r = make_route("half-circle", length_m=length, spacing_m=0.1, heading_deg=0.0, turn_left=left)
    radius = length / math.pi
    sign = 1 if left else -1
    centre = (0.0, sign * radius)
    np.testing.assert_allclose(np.hypot(r.x_m - centre[0], r.y_m - centre[1]), radius, atol=1e-9)
    assert (r.x_m[-1], r.y_m[-1]) == pytest.approx((0.0, sign * 2 * radius), abs=1e-9)
    assert r.heading_deg[-1] == pytest.approx(180.0)
    # Constant turn rate: 180 degrees over 200 steps.
    np.testing.assert_allclose(r.turn_angles_deg(), sign * 180.0 / 200, atol=1e-9)


def test_reversed_route_walks_back_facing_home():
    r = make_route("turns", length_m=10.0, seed=2, start_m=(1.0, -1.0))
    b = r.reversed()
    np.testing.assert_array_equal(b.x_m, r.x_m[::-1])
    np.testing.assert_allclose(b.distance_m, r.length_m - r.distance_m[::-1])
    assert b.distance_m[0] == 0.0 and b.length_m == pytest.approx(r.length_m)
    diff = (b.heading_deg - r.heading_deg[::-1] + 180) % 360 - 180
    np.testing.assert_allclose(np.abs(diff), 180.0, atol=1e-9)
    bb = b.reversed()
    np.testing.assert_allclose(bb.heading_deg, r.heading_deg, atol=1e-9)
    assert bb.params.get("reversed") is False
    assert b.poses(z_m=1.2)[0].tolist() == pytest.approx([r.x_m[-1], r.y_m[-1], 1.2, b.heading_deg[0]])


def test_fitting_into_bounds():
    bounds = (-5.0, 5.0, -5.0, 5.0)
    inside = make_route("straight", length_m=6.0, start_m=(-3.0, 0.0), bounds=bounds)
    assert inside.params["fit"]["scale"] == 1.0 and inside.params["fit"]["shift_m"] == [0.0, 0.0]
    shifted = make_route("straight", length_m=6.0, start_m=(0.0, 0.0), bounds=bounds, margin_m=0.5)
    # The smallest shift: the end (6, 0) moves to the margin at x = 4.5.
    assert shifted.params["fit"]["shift_m"] == pytest.approx([-1.5, 0.0])
    assert shifted.x_m[-1] == pytest.approx(4.5) and shifted.length_m == pytest.approx(6.0)
    for kind in ROUTE_KINDS:
        r = make_route(kind, length_m=20.0, start_m=(4.0, 0.0), bounds=bounds, margin_m=0.5, seed=3)
        assert r.x_m.min() >= -4.5 - 1e-9 and r.x_m.max() <= 4.5 + 1e-9
        assert r.y_m.min() >= -4.5 - 1e-9 and r.y_m.max() <= 4.5 + 1e-9
        s = r.params["fit"]["scale"]
        assert 0 < s < 1 and r.length_m == pytest.approx(20.0 * s)
        # Scaling keeps the turns: the same turn angles as the unscaled route.
        free = make_route(kind, length_m=20.0, start_m=(4.0, 0.0), seed=3)
        big = lambda t: t[np.abs(t) > 1e-9]
        if kind != "half-circle":
            np.testing.assert_allclose(big(r.turn_angles_deg()), big(free.turn_angles_deg()), atol=1e-9)
    with pytest.raises(InputError, match="outside the bounds"):
        make_route("straight", length_m=6.0, bounds=bounds, fit="error")
    with pytest.raises(InputError, match="outside the bounds"):
        make_route("straight", length_m=20.0, bounds=bounds, fit="shift")


def test_distance_to_route():
    r = make_route("straight", length_m=20.0)
    assert r.distance_to(5.0, 3.0) == pytest.approx(3.0)
    assert r.distance_to(-4.0, 3.0) == pytest.approx(5.0)  # nearest is the start point
    np.testing.assert_allclose(r.distance_to(np.array([25.0, 10.0]), np.array([0.0, -2.0])), [5.0, 2.0])
    # Against a brute force on a densely resampled turning route.
    t = make_route("turns", length_m=10.0, seed=4, spacing_m=0.5)
    dense_s = np.linspace(0, 1, 2001)
    seg = np.stack([t.x_m, t.y_m], axis=1)
    dense = np.concatenate([seg[i] + dense_s[:, None] * (seg[i + 1] - seg[i]) for i in range(len(seg) - 1)])
    rng = np.random.default_rng(0)
    px, py = rng.uniform(-2, 12, 50), rng.uniform(-6, 6, 50)
    brute = np.hypot(px[:, None] - dense[None, :, 0], py[:, None] - dense[None, :, 1]).min(axis=1)
    np.testing.assert_allclose(t.distance_to(px, py), brute, atol=2e-3)
    k, d = t.nearest(t.x_m[7] + 0.01, t.y_m[7])
    assert k == 7 and d == pytest.approx(0.01)


def test_route_csv_round_trip(tmp_path):
    r = make_route("half-circle", length_m=5.0, spacing_m=0.25, start_m=(1.0, 2.0))
    path = tmp_path / "route.csv"
    r.to_csv(path)
    back = Route.from_csv(path)
    np.testing.assert_allclose(back.x_m, r.x_m, atol=1e-6)
    np.testing.assert_allclose(back.heading_deg, r.heading_deg, atol=1e-6)
    assert back.kind == "half-circle" and back.params["radius_m"] == pytest.approx(5.0 / math.pi)
    assert path.read_text().splitlines()[1] == "distance_m,x_m,y_m,heading_deg"
    before = path.read_bytes()
    with pytest.raises(OutputExistsError):
        r.reversed().to_csv(path)
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["route.csv"]
    r.reversed().to_csv(path, overwrite=True)
    assert Route.from_csv(path).x_m[0] == pytest.approx(r.x_m[-1])


def test_route_csv_without_heading_and_distance(tmp_path):
    path = tmp_path / "r.csv"
    path.write_text("x,y\n0,0\n3,4\n3,5\n")
    r = Route.from_csv(path)
    np.testing.assert_allclose(r.distance_m, [0.0, 5.0, 6.0])
    np.testing.assert_allclose(r.heading_deg, [math.degrees(math.atan2(4, 3)), 90.0, 90.0])


def test_route_csv_bad_inputs(tmp_path):
    with pytest.raises(InputError, match="route file not found"):
        Route.from_csv(tmp_path / "none.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(InputError, match="needs columns x_m, y_m"):
        Route.from_csv(bad)
    bad.write_text("x_m,y_m\n1,2\n1,zz\n")
    with pytest.raises(InputError, match="row 2, column 'y_m': 'zz' is not a number"):
        Route.from_csv(bad)
    bad.write_text("x_m,y_m\n1,2\n")
    with pytest.raises(InputError, match="at least 2 points"):
        Route.from_csv(bad)
    with pytest.raises(InputError, match="unknown route kind 'spiral'"):
        make_route("spiral")
    with pytest.raises(InputError, match="spacing_m must be positive"):
        make_route("straight", spacing_m=0.0)
