"""Rotation metrics against hand-worked curves and the thesis's definitions (§IV-A, eq. 5)."""

from __future__ import annotations

import numpy as np
import pytest

from famcli.analysis.rotation import (
    basin_of_attraction,
    bin_headings,
    circular_correlation,
    circular_moving_average,
    climb_to_maximum,
    moving_average_weights,
    peak_ratio,
)
from famcli.infra.errors import InputError

STEP = 5.0
H = np.arange(72) * STEP


def test_cosine_curve_has_full_basin():
    f = np.cos(np.radians(H - 180.0))  # one peak at 180°, one trough at 0°
    b = basin_of_attraction(f, 36)
    assert b.fraction == 1.0
    assert b.peak_index == 36
    # both walks end at the trough (0°): the descent met itself
    assert b.left_index == 0 and b.right_index == 0


def test_side_lobes_give_exact_basin():
    # a main peak at 180° over a base that dips to minima at 150° and 220°, then
    # side lobes rise again towards 100° and 280°: BoA = (220 − 150) / 360.
    f = np.zeros(72)
    for k, h in enumerate(H):
        if 150 <= h <= 180:
            f[k] = 10 - (180 - h) / 3.0     # 10 at 180°, 0 at 150°
        elif 180 < h <= 220:
            f[k] = 10 - (h - 180) / 4.0     # 0 at 220°
        elif 100 <= h < 150:
            f[k] = (150 - h) / 10.0         # rises from 0 at 150° to 5 at 100°
        elif 220 < h <= 280:
            f[k] = (h - 220) / 10.0         # rises from 0 at 220° to 6 at 280°
        elif h < 100:
            f[k] = 5 - (100 - h) / 100.0    # falls gently below 100° (strictly)
        else:
            f[k] = 6 - (h - 280) / 100.0
    b = basin_of_attraction(f, 36)
    assert H[b.left_index] == 150 and H[b.right_index] == 220
    assert b.fraction == pytest.approx(70 / 360)
    assert b.percent == pytest.approx(19.444444, rel=1e-6)


def test_plateau_at_the_bottom_is_walked_through():
    # peak at index 10 of 20 samples (18° step); minima floors: 7,6,5 equal to the left,
    # 13,14 equal to the right, then strict rises at 4 and 15.
    f = np.array([3, 3, 3, 3, 2, 1, 1, 1, 2, 4, 9, 5, 3, 1, 1, 2, 3, 3, 3, 3], dtype=float)
    b = basin_of_attraction(f, 10)
    assert b.peak_index == 10
    assert b.left_index == 5 and b.right_index == 14
    assert b.fraction == pytest.approx((10 - 5 + 14 - 10) / 20)


def test_plateau_on_the_slope_continues_the_descent():
    # the right flank has a shelf (5, 5, 5) before falling further: ties continue.
    f = np.array([0, 1, 2, 3, 9, 5, 5, 5, 2, 1, 0.5, 4, 4, 4, 4, 4], dtype=float)
    b = basin_of_attraction(f, 4)
    assert b.right_index == 10  # rises strictly after index 10
    # to the left: 4 → 3 → 2 → 1 → 0 (index 0), then index 15 (=4) rises: stop at 0
    assert b.left_index == 0
    assert b.fraction == pytest.approx((4 + 6) / 16)


def test_climb_from_a_trained_heading_that_is_not_the_maximum():
    # trained index 3 sits on the left flank of the peak at 6; the climb reaches 6.
    f = np.array([0, 1, 2, 3, 4, 5, 8, 2, 1, 3, 4, 2], dtype=float)
    assert climb_to_maximum(f, 3) == 6
    b = basin_of_attraction(f, 3)
    assert b.peak_index == 6
    # descent: left 6→0 (0 then index 11 = 2 rises), right 6→8 (then 3 rises)
    assert b.left_index == 0 and b.right_index == 8
    assert b.fraction == pytest.approx((6 + 2) / 12)
    # starting to the right of the side peak climbs to the side peak at 10 instead
    assert climb_to_maximum(f, 9) == 10


def test_climb_crosses_a_plateau_towards_a_rise():
    f = np.array([0, 1, 1, 1, 5, 2, 0, 0], dtype=float)
    assert climb_to_maximum(f, 1) == 4
    # both sides rise equally from a trough: the tie goes towards larger indices
    g = np.array([0, 3, 1, 3, 0, -1], dtype=float)
    assert climb_to_maximum(g, 2) == 3


def test_constant_curve_is_a_full_basin_and_nan_ratios():
    f = np.full(72, 2.5)
    assert basin_of_attraction(f, 36).fraction == 1.0
    assert np.isnan(peak_ratio(f))
    assert np.isnan(circular_correlation(f))


def test_peak_ratio_hand_computed():
    f = np.array([0.0, 1.0, 2.0, 10.0, 2.0])
    # (max − mean) / (max − min) = (10 − 3) / 10
    assert peak_ratio(f) == pytest.approx(0.7)
    assert peak_ratio(3 * f - 7) == pytest.approx(0.7)  # invariant to positive affine maps
    # cosine: mean 0, max 1, min −1 → 0.5
    assert peak_ratio(np.cos(np.radians(H))) == pytest.approx(0.5)
    both = peak_ratio(np.stack([f, f[::-1] * 2]))
    np.testing.assert_allclose(both, [0.7, 0.7])


def test_circular_correlation_hand_computed():
    # cos on n samples: corr(cos θ, cos(θ + Δ)) = cos Δ exactly for a full period
    f = np.cos(np.radians(H))
    assert circular_correlation(f) == pytest.approx(np.cos(np.radians(STEP)), abs=1e-12)
    # alternating ±1: every neighbour pair is opposite → r = −1
    assert circular_correlation(np.array([1.0, -1.0] * 5)) == pytest.approx(-1.0)
    # [0, 0, 1]: x = (0,0,1), y = (0,1,0); means 1/3; cov = −1/3·… → r = −0.5
    assert circular_correlation(np.array([0.0, 0.0, 1.0])) == pytest.approx(-0.5)
    # the wrap matters: [1, 2, 3, 4] vs [2, 3, 4, 1], by the Pearson formula
    # deviations a = (−1.5, −.5, .5, 1.5), b = (−.5, .5, 1.5, −1.5): a·b = −1, |a|² = |b|² = 5
    assert circular_correlation(np.array([1.0, 2, 3, 4])) == pytest.approx(-0.2)


def test_moving_average_weights():
    np.testing.assert_allclose(moving_average_weights(15, 5), [1 / 3] * 3)
    np.testing.assert_allclose(moving_average_weights(10, 5), [0.25, 0.5, 0.25])  # centred 2×2
    np.testing.assert_allclose(moving_average_weights(0, 5), [1.0])
    np.testing.assert_allclose(moving_average_weights(5, 5), [1.0])
    assert moving_average_weights(40, 5).sum() == pytest.approx(1.0)
    with pytest.raises(InputError):
        moving_average_weights(-5, 5)


def test_moving_average_on_a_circle():
    f = np.zeros(12)
    f[0] = 12.0
    # a 3-sample window spreads the spike over 11, 0, 1 (wrapping)
    s3 = circular_moving_average(f, 15, 5)
    expect = np.zeros(12); expect[[11, 0, 1]] = 4.0
    np.testing.assert_allclose(s3, expect)
    # span 20° at 5° → even window of 4 → weights 1/8, 1/4, 1/4, 1/4, 1/8 over 5 samples
    s4 = circular_moving_average(f, 20, 5)
    expect = np.zeros(12); expect[[10, 2]] = 1.5; expect[[11, 0, 1]] = 3.0
    np.testing.assert_allclose(s4, expect)
    # the mean is preserved and a sine stays a sine scaled by the window's response
    g = np.sin(np.radians(H))
    s = circular_moving_average(g, 15, STEP)
    np.testing.assert_allclose(s, g * (1 + 2 * np.cos(np.radians(STEP))) / 3, atol=1e-12)
    assert s.mean() == pytest.approx(g.mean(), abs=1e-12)
    # several curves at once, along the last axis
    both = circular_moving_average(np.stack([f, 2 * f]), 15, 5)
    np.testing.assert_allclose(both[1], 2 * both[0])
    with pytest.raises(InputError):
        circular_moving_average(f, 100, 5)


def test_smoothing_removes_a_spike_and_widens_the_basin():
    f = np.cos(np.radians(H - 180.0))
    f[10] += 0.1  # a spike on the flank makes a local optimum at 50°
    assert basin_of_attraction(f, 36).fraction < 1.0
    assert basin_of_attraction(circular_moving_average(f, 15, STEP), 36).fraction == 1.0


def test_bin_headings_nearest_wins_and_gaps():
    h = np.array([0.4, 359.0, 4.0, 6.5, 11.0, 20.0, 181.0, np.nan])
    b = bin_headings(h, 90.0)  # grid 0, 90, 180, 270
    np.testing.assert_array_equal(b.headings_deg, [0, 90, 180, 270])
    # bin 0: 0.4 (0.4 away) beats 359 (1 away), 4, 6.5, 11, 20; bin 180: 181
    assert b.frame.tolist() == [0, -1, 6, -1]
    np.testing.assert_allclose(b.offset_deg[[0, 2]], [0.4, 1.0])
    assert b.gaps_deg == [90.0, 270.0]
    assert not b.complete
    full = bin_headings(np.arange(0, 360, 3.0), 5.0)  # a video: 3° steps
    assert full.complete
    # every chosen frame lies within half a step of its grid heading
    assert np.all(np.abs(full.offset_deg) <= 2.5)
    with pytest.raises(InputError):
        bin_headings(h, 7.0)  # does not divide 360
