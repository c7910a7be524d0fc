"""Property-based tests (Hypothesis) of the invariants that define the science core (issue 17).

Each property holds for every input by the thesis's definitions; where famcli's value is checked,
it is checked against the plain loops of tests/reference.py. Example counts are bounded
(:data:`PROFILE`) and the search is derandomised, so the file is fast and every run the same.
"""

from __future__ import annotations

import math
import os

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import reference as ref
from famcli.analysis.rotation import (
    PlaceCurves, RotationCurves, basin_of_attraction, circular_correlation, circular_moving_average, peak_ratio,
    rotation_metrics,
)
from famcli.analysis.translation import (
    delaunay_neighbours, grid_neighbours, local_optima_grid, local_optima_scattered, steepest_ascent_vectors,
)
from famcli.camera import Camera, PanoramaCutter, cut_view
from famcli.memory.infomax import Infomax
from famcli.memory.perfect import PerfectMemory
from famcli.memory.rotation import RotationScanner, best_rotation, rotational_scan

# Under `make mutants` (FAMCLI_MUTANTS set) a failure only has to be found, not shrunk: shrinking
# costs minutes per mutant and changes no verdict.
_PHASES = (Phase.explicit, Phase.reuse, Phase.generate) if os.environ.get("FAMCLI_MUTANTS") else tuple(Phase)
PROFILE = settings(max_examples=50, deadline=None, derandomize=True, database=None, phases=_PHASES,
                   suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

#: heading grids that divide 360° (step in degrees)
STEPS_DEG = st.sampled_from([5.0, 10.0, 15.0, 20.0, 30.0, 45.0, 60.0, 90.0, 120.0])


def curves(min_size=3, max_size=72, unique=False, lo=-1000, hi=1000):
    """Integer-valued curves (exact sums, real ties) as float arrays."""
    return hnp.arrays(np.float64, st.integers(min_size, max_size),
                      elements=st.integers(lo, hi).map(float), unique=unique)


def non_constant(f) -> bool:
    return bool(np.ptp(f) > 0)


# --------------------------------------------------------------------------- basin of attraction

@PROFILE
@given(f=curves(unique=True), data=st.data())
def test_boa_is_invariant_to_mirroring_about_the_trained_heading(f, data):
    # Distinct values: with equal rises on both sides the climb's tie rule (towards larger
    # headings) is the one asymmetric choice, and mirroring would legitimately change it.
    n = f.size
    t = data.draw(st.integers(0, n - 1))
    mirrored = f[(2 * t - np.arange(n)) % n]
    a, b = basin_of_attraction(f, t), basin_of_attraction(mirrored, t)
    assert a.fraction == b.fraction
    # the mirror swaps the two bounds
    assert (2 * t - a.left_index) % n == b.right_index and (2 * t - a.right_index) % n == b.left_index


@PROFILE
@given(f=curves(), c=st.integers(-10**6, 10**6), data=st.data())
def test_boa_is_invariant_to_adding_a_constant(f, c, data):
    t = data.draw(st.integers(0, f.size - 1))
    assert basin_of_attraction(f + c, t) == basin_of_attraction(f, t)


@PROFILE
@given(f=curves(unique=True), data=st.data())
def test_boa_equals_the_reference_walk(f, data):
    t = data.draw(st.integers(0, f.size - 1))
    b = basin_of_attraction(f, t)
    assert (b.fraction, b.left_index, b.right_index, b.peak_index) == ref.boa_walk(f, t)


@PROFILE
@given(f=curves(lo=-5, hi=5))
def test_boa_with_ties_equals_the_reference_walk_from_the_peak(f):
    # Many ties (values in −5..5): from the maximum no climbing is needed, and ties continue the walk.
    t = int(np.argmax(f))
    b = basin_of_attraction(f, t)
    assert (b.fraction, b.left_index, b.right_index, b.peak_index) == ref.boa_walk(f, t)


@PROFILE
@given(f=curves(unique=True), data=st.data())
def test_boa_is_invariant_to_rotating_the_curve(f, data):
    n = f.size
    t, k = data.draw(st.integers(0, n - 1)), data.draw(st.integers(0, n - 1))
    a, b = basin_of_attraction(f, t), basin_of_attraction(np.roll(f, k), (t + k) % n)
    assert a.fraction == b.fraction and (a.peak_index + k) % n == b.peak_index


# --------------------------------------------------------------------------- peak ratio, correlation, smoothing

@PROFILE
@given(f=curves(min_size=2).filter(non_constant))
def test_peak_ratio_is_in_0_1_and_equals_eq5(f):
    pr = peak_ratio(f)
    assert 0 < pr <= 1
    assert pr == pytest.approx(ref.peak_ratio(f), rel=1e-12)


@PROFILE
@given(f=curves(min_size=2).filter(non_constant), scale=st.floats(1e-3, 1e3), shift=st.integers(-10**6, 10**6))
def test_peak_ratio_ignores_positive_scale_and_shift(f, scale, shift):
    assert peak_ratio(f * scale + shift) == pytest.approx(peak_ratio(f), rel=1e-9)


@PROFILE
@given(f=curves(min_size=3).filter(non_constant), data=st.data())
def test_circular_correlation_of_a_shifted_curve_equals_the_unshifted(f, data):
    k = data.draw(st.integers(0, f.size - 1))
    r = circular_correlation(f)
    assume(math.isfinite(r))  # a curve whose neighbours are constant (e.g. n = 2 flips) has no r
    assert circular_correlation(np.roll(f, k)) == pytest.approx(r, rel=1e-9, abs=1e-12)
    assert r == pytest.approx(ref.neighbour_correlation(f), rel=1e-9, abs=1e-12)


@PROFILE
@given(c=st.floats(-1e6, 1e6), step=STEPS_DEG, data=st.data())
def test_smoothing_a_constant_gives_the_constant(c, step, data):
    n = int(round(360 / step))
    # an even window of w samples takes w + 1 taps (half weight at the ends); it must fit the turn
    span = data.draw(st.floats(0, 360).filter(lambda s: (w := round(s / step)) + (w > 1 and w % 2 == 0) <= n))
    out = circular_moving_average(np.full(n, c), span, step)
    np.testing.assert_allclose(out, c, rtol=1e-12, atol=1e-9)


@PROFILE
@given(step=STEPS_DEG, data=st.data())
def test_smoothing_equals_the_reference_moving_average(step, data):
    n = int(round(360 / step))
    f = data.draw(hnp.arrays(np.float64, n, elements=st.integers(-1000, 1000).map(float)))
    w = data.draw(st.integers(0, n).filter(lambda w: w + (w > 1 and w % 2 == 0) <= n))
    span = w * step
    np.testing.assert_allclose(circular_moving_average(f, span, step), ref.moving_average(f, span, step),
                               rtol=1e-12, atol=1e-9)
    # a batch of curves is smoothed curve by curve
    batch = np.stack([f, f[::-1]])
    np.testing.assert_allclose(circular_moving_average(batch, span, step)[1], ref.moving_average(f[::-1], span, step),
                               rtol=1e-12, atol=1e-9)


# --------------------------------------------------------------------------- the table of a rotation analysis

@PROFILE
@given(n_places=st.integers(2, 5), data=st.data())
def test_rotation_table_is_mean_and_sample_sd_of_the_reference_metrics(n_places, data):
    step = 30.0
    n = 12
    spans = [0.0, 30.0, 60.0, 90.0]
    F = [data.draw(hnp.arrays(np.float64, n, elements=st.integers(-1000, 1000).map(float), unique=True))
         for _ in range(n_places)]
    # the reference climb does not look across plateaus: keep the smoothed curves free of equal neighbours
    for f in F:
        for span in spans:
            g = ref.moving_average(f, span, step)
            assume(np.all(g != np.roll(g, 1)))
    places = [PlaceCurves(f"p{k}", np.arange(n), 6, {"raw": f}) for k, f in enumerate(F)]
    rc = RotationCurves(np.arange(n) * step, step, 180.0, ["raw"], places, {})
    m = rotation_metrics(rc, spans)
    boas = [100 * ref.boa_walk(f, 6)[0] for f in F]
    prs = [ref.peak_ratio(f) for f in F]
    ccs = [ref.neighbour_correlation(f) for f in F]
    t = m["table"]["raw"]
    assert t["boa_mean_pct"] == pytest.approx(ref.mean(boas)) and t["boa_std_pct"] == pytest.approx(ref.sample_sd(boas))
    assert t["peak_ratio_mean"] == pytest.approx(ref.mean(prs)) and t["peak_ratio_std"] == pytest.approx(ref.sample_sd(prs))
    assert t["correlation_mean"] == pytest.approx(ref.mean(ccs))
    assert t["correlation_std"] == pytest.approx(ref.sample_sd(ccs))
    assert t["n_places"] == n_places
    for span in spans:
        by_place = [100 * ref.boa_walk(ref.moving_average(f, span, step), 6)[0] for f in F]
        assert m["smoothing"]["raw"][f"{span:g}"] == pytest.approx(ref.mean(by_place))
        assert m["smoothing_std"]["raw"][f"{span:g}"] == pytest.approx(ref.sample_sd(by_place))
        for k, f in enumerate(F):
            assert m["per_place"]["raw"][f"p{k}"]["boa_pct_by_span"][f"{span:g}"] == pytest.approx(by_place[k])
    for k, f in enumerate(F):
        frac, left, right, peak = ref.boa_walk(f, 6)
        row = m["per_place"]["raw"][f"p{k}"]
        assert (row["boa_left_deg"], row["boa_right_deg"], row["peak_deg"]) == (left * step, right * step, peak * step)


# --------------------------------------------------------------------------- translation

@PROFILE
@given(nx=st.integers(2, 6), ny=st.integers(2, 6), sx=st.floats(0.1, 5), sy=st.floats(0.1, 5), data=st.data())
def test_grid_arrows_and_optima_equal_the_reference(nx, ny, sx, sy, data):
    # unequal x and y spacings: diagonal and straight neighbours lie at three different distances
    F = data.draw(hnp.arrays(np.float64, nx * ny, elements=st.integers(-50, 50).map(float)))
    iy, ix = np.divmod(np.arange(nx * ny), nx)
    pts = np.stack([ix * sx, iy * sy], axis=1)
    nbrs = ref.grid_neighbour_lists(ix, iy)
    np.testing.assert_allclose(steepest_ascent_vectors(pts, F, grid_neighbours(ix, iy)),
                               ref.steepest_ascent(pts, F, nbrs), atol=1e-12)
    assert local_optima_grid(F.reshape(ny, nx)).ravel().tolist() == ref.local_optima(F, nbrs)


@PROFILE
@given(n=st.integers(4, 25), seed=st.integers(0, 2**31), data=st.data())
def test_scattered_arrows_and_optima_equal_the_reference(n, seed, data):
    pts = np.random.default_rng(seed).uniform(0, 10, size=(n, 2))
    F = data.draw(hnp.arrays(np.float64, n, elements=st.integers(-50, 50).map(float)))
    indptr, indices = delaunay_neighbours(pts)
    nbrs = [indices[indptr[i]:indptr[i + 1]].tolist() for i in range(n)]
    from scipy.spatial import Delaunay

    tri = Delaunay(pts)  # the neighbours are the triangulation's edges
    edges = {tuple(sorted((int(a), int(b)))) for s in tri.simplices for a in s for b in s if a != b}
    assert {tuple(sorted((i, j))) for i in range(n) for j in nbrs[i]} == edges
    np.testing.assert_allclose(steepest_ascent_vectors(pts, F, (indptr, indices)),
                               ref.steepest_ascent(pts, F, nbrs), atol=1e-12)
    assert local_optima_scattered(pts, F, (indptr, indices)).tolist() == ref.local_optima(F, nbrs)


# --------------------------------------------------------------------------- camera and rotation scan

def _panorama(seed: int, width: int) -> np.ndarray:
    """A smooth random greyscale panorama (float32 in [0, 1]) that wraps around horizontally."""
    rng = np.random.default_rng(seed)
    h = width // 2
    noise = rng.uniform(0, 1, size=(h, width)).astype(np.float32)
    tiled = np.concatenate([noise, noise, noise], axis=1)  # blur across the seam
    blurred = cv2.GaussianBlur(tiled, (0, 0), sigmaX=2.0)[:, width:2 * width]
    return (blurred - blurred.min()) / np.ptp(blurred)


@PROFILE
@given(seed=st.integers(0, 2**31), width=st.sampled_from([72, 120, 180, 360]), data=st.data())
def test_a_view_cut_at_theta_and_rolled_by_the_best_shift_returns_to_theta(seed, width, data):
    pano = _panorama(seed, width)
    j = data.draw(st.integers(0, width - 1))
    theta = j * 360.0 / width
    camera = Camera(32, 24, 90.0)
    # heading θ counter-clockwise is the panorama rolled by θ·w/360 columns (docs/architecture.md §3)
    turned = np.roll(pano, j, axis=1)
    np.testing.assert_allclose(cut_view(turned, camera, 0.0), cut_view(pano, camera, theta), atol=2e-3)
    np.testing.assert_allclose(PanoramaCutter(pano, camera).view(theta), cut_view(pano, camera, theta), atol=2e-3)
    # the FFT scan finds the roll that undoes the turn, and reads it as the heading offset θ
    index, shift, offset_deg = best_rotation(turned, pano[None])
    assert index == 0
    np.testing.assert_array_equal(np.roll(turned, shift, axis=1), pano)
    assert offset_deg == pytest.approx((theta + 180.0) % 360.0 - 180.0, abs=1e-9)
    np.testing.assert_allclose(cut_view(np.roll(turned, shift, axis=1), camera, theta),
                               cut_view(pano, camera, theta), atol=1e-6)


@PROFILE
@given(n=st.integers(1, 4), h=st.integers(1, 5), w=st.integers(2, 24), seed=st.integers(0, 2**31))
def test_rotation_scan_ssd_and_mad_equal_per_shift_references(n, h, w, seed):
    rng = np.random.default_rng(seed)
    stored = rng.uniform(0, 1, size=(n, h, w))
    view = rng.uniform(0, 1, size=(h, w))
    ssd = np.array([[((np.roll(view, k, axis=1) - s) ** 2).sum() for k in range(w)] for s in stored])
    mad = np.array([[np.abs(np.roll(view, k, axis=1) - s).mean() for k in range(w)] for s in stored])
    np.testing.assert_allclose(rotational_scan(view, stored, "ssd"), ssd, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(rotational_scan(view, stored, "mad"), mad, rtol=1e-12, atol=1e-12)
    fast = RotationScanner(stored)  # float32 spectra
    np.testing.assert_allclose(fast.scan(view, "ssd"), ssd, rtol=1e-4, atol=1e-4 * h * w)
    i, k, _, d = RotationScanner(stored, dtype=np.float64).best(view, "mad")
    assert d == pytest.approx(mad.min(), rel=1e-12) and mad[i, k] == pytest.approx(mad.min(), rel=1e-12)


# --------------------------------------------------------------------------- memories

DTYPES = st.sampled_from([np.uint8, np.int16, np.int32, np.float32, np.float64])


def _vectors(dtype, shape):
    if np.issubdtype(dtype, np.integer):
        info = np.iinfo(dtype)
        elements = st.integers(max(info.min, -1000), min(info.max, 1000))
    else:
        elements = st.floats(-100, 100, width=np.finfo(dtype).bits)
    return hnp.arrays(dtype, shape, elements=elements)


@PROFILE
@given(dtype=DTYPES, n_stored=st.integers(1, 12), n_query=st.integers(1, 8), d=st.integers(1, 40), data=st.data())
def test_perfect_memory_is_minus_the_brute_force_min_ssd(dtype, n_stored, n_query, d, data):
    V = data.draw(_vectors(dtype, (n_stored, d)))
    X = data.draw(_vectors(dtype, (n_query, d)))
    mem = PerfectMemory().fit(V)
    stored32 = V.astype(np.float32)  # the memory stores float32 (exact for these integers)
    expect = ref.perfect_memory_score(X, stored32)
    scale = 1e-5 * (1.0 + (X.astype(np.float64) ** 2).sum(1) + (stored32.astype(np.float64) ** 2).sum(1).max())
    got = mem.score_samples(X)
    assert got.dtype == np.float64 and got.shape == (n_query,)
    assert np.all(np.abs(got - expect) <= scale)
    assert np.all(got <= 0)
    # storing in two parts is storing once
    if n_stored > 1:
        half = PerfectMemory().fit(V[: n_stored // 2]).partial_fit(V[n_stored // 2:])
        np.testing.assert_array_equal(half.score_samples(X), got)
    # every pair: the memory's SSD matrix against the brute force
    brute = np.array([[((x.astype(np.float64) - v) ** 2).sum() for v in stored32.astype(np.float64)] for x in X])
    assert np.all(np.abs(mem.ssd(X) - brute) <= scale[:, None])


@PROFILE
@given(m=st.integers(2, 6), n_inputs=st.integers(1, 8), n_train=st.integers(1, 3), epochs=st.integers(1, 4),
       seed=st.integers(0, 2**16), order=st.sampled_from(["sample", "cycle"]), data=st.data())
def test_infomax_training_equals_the_eq4_loop(m, n_inputs, n_train, epochs, seed, order, data):
    T = data.draw(hnp.arrays(np.float64, (n_train, n_inputs), elements=st.floats(-3, 3)))
    X = data.draw(hnp.arrays(np.float64, (3, n_inputs), elements=st.floats(-3, 3)))
    got = Infomax(n_novelty=m, epochs=epochs, learning_rate=1e-2, order=order, random_state=seed).fit(T).score_samples(X)
    expect = ref.infomax_scores(T, X, n_units=m, epochs=epochs, learning_rate=1e-2, seed=seed, order=order)
    np.testing.assert_allclose(got, expect, rtol=1e-9, atol=1e-9)


# --------------------------------------------------------------------------- crop

def _ceil_div(num: int, den: int) -> int:
    return -((-num) // den)


@PROFILE
@given(width=st.integers(1, 4000), q=st.integers(1, 1000), data=st.data())
def test_a_crop_keeps_the_columns_of_its_one_rule_at_every_width(width, q, data):
    from famcli.infra.errors import ParameterError
    from famcli.features import crop as crop_rule

    p0 = data.draw(st.integers(0, q - 1))
    p1 = data.draw(st.integers(p0 + 1, q))
    # each edge to the nearest column boundary from its own border, halves outwards, in integers:
    # c0 = ⌈p0·w/q − ½⌉, c1 = w − ⌈(q − p1)·w/q − ½⌉
    c0 = _ceil_div(2 * p0 * width - q, 2 * q)
    c1 = width - _ceil_div(2 * (q - p1) * width - q, 2 * q)
    fractions = (p0 / q, p1 / q)
    if c1 <= c0:
        with pytest.raises(ParameterError):
            crop_rule.bounds(width, fractions)
        return
    assert crop_rule.bounds(width, fractions) == (c0, c1)
    assert 0 <= c0 < c1 <= width
    assert abs((c1 - c0) - (p1 - p0) * width / q) <= 1  # each edge moves at most half a column
    # a mirror-symmetric crop keeps mirror-symmetric columns
    m0, m1 = crop_rule.bounds(width, (p0 / q, 1 - p0 / q)) if 2 * p0 < q and c0 < width - c0 else (0, width)
    assert m0 == width - m1
    images = np.arange(2 * 3 * width).reshape(2, 3, width)
    np.testing.assert_array_equal(crop_rule.apply(images, fractions), images[:, :, c0:c1])
