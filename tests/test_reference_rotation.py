"""Rotation metrics by hand at their edges (issue 17: mutants that survived in famcli/analysis/rotation.py)."""

from __future__ import annotations

import numpy as np
import pytest

import reference as ref
from famcli.analysis.rotation import bin_headings, check_step_deg, peak_ratio
from famcli.infra.errors import InputError


def test_peak_ratio_of_small_spans():
    # [0, 0, 1]: (1 − 1/3) / 1 = 2/3; scaled by ½ the ratio stays 2/3 (spans ≤ 1 are not special)
    assert peak_ratio([0, 0, 1]) == pytest.approx(2 / 3)
    assert peak_ratio([0.0, 0.0, 0.5]) == pytest.approx(2 / 3)
    assert peak_ratio([0.0, 0.0, 1e-3]) == pytest.approx(ref.peak_ratio([0.0, 0.0, 1e-3]))
    assert isinstance(peak_ratio([0.0, 1.0, 3.0]), float)
    assert np.isnan(peak_ratio([2.0, 2.0, 2.0]))
    batch = peak_ratio(np.array([[0.0, 0.0, 1.0], [1.0, 1.0, 1.0]]))
    assert batch.shape == (2,) and batch[0] == pytest.approx(2 / 3) and np.isnan(batch[1])


@pytest.mark.parametrize("step, n", [(0.5, 720), (5.0, 72), (120.0, 3), (180.0, 2), (1.0, 360)])
def test_check_step_deg_counts_the_grid(step, n):
    assert check_step_deg(step) == n


@pytest.mark.parametrize("step", [0.0, -5.0, 7.0, 360.0, 200.0])
def test_check_step_deg_refuses(step):
    with pytest.raises(InputError):
        check_step_deg(step)


def test_bin_headings_nearest_frame_wins_in_a_later_bin():
    # bin 0 holds frame 0; bin 1 (5°) gets frames 1 (3°, 2° off) and 2 (5.5°, 0.5° off): frame 2 wins
    bins = bin_headings(np.array([0.0, 3.0, 5.5, 11.0, 9.0]), 5.0)
    assert bins.frame[:3].tolist() == [0, 2, 3]  # 10°: frame 3 (11°) and 4 (9°) tie at 1°: the earlier
    assert bins.offset_deg[1] == pytest.approx(0.5) and bins.offset_deg[2] == pytest.approx(1.0)
    assert bins.frame.dtype == np.int64 and len(bins.gaps_deg) == 72 - 3


# -- rotation_curves on a dataset: the library path of `famcli analyze rotation` ------------------

@pytest.fixture
def three_places(tmp_path):
    """Place a: a full turn at 90° steps (plus a frame at 178°, nearer 180° than the one at 184°);
    place b: half a turn; place c: one frame. Random 8 × 6 RGB frames."""
    import cv2

    from famcli.camera import Camera
    from famcli.dataset import Dataset, DatasetWriter

    rng = np.random.default_rng(11)
    frames = {}
    rows = [("a", 0.0), ("a", 90.0), ("a", 184.0), ("a", 178.0), ("a", 270.0), ("b", 0.0), ("b", 90.0), ("c", 10.0)]
    with DatasetWriter(tmp_path / "ds", camera=Camera(8, 6, 90.0)) as w:
        for k, (place, heading) in enumerate(rows):
            img = rng.integers(0, 256, (6, 8, 3), dtype=np.uint8)
            frames[(place, heading)] = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY).ravel() / 255.0
            w.add(img, sequence="turns", place=place, heading_deg=heading, x=0.0, y=float(k))
    return Dataset.read(tmp_path / "ds"), frames


def test_rotation_curves_are_minus_ssd_against_the_trained_view(three_places):
    from famcli.analysis.rotation import rotation_curves
    from famcli.infra.errors import DatasetError
    from famcli.model import ModelSpec, build_model

    ds, frames = three_places
    model = build_model(ModelSpec("raw", "perfect", representation_params={"size": (8, 6)}))
    rc = rotation_curves(ds, {"raw": model}, trained_heading_deg=170.0, step_deg=90.0, progress_desc=None)
    assert [p.place for p in rc.places] == ["a"] and rc.representations == ["raw"]
    np.testing.assert_array_equal(rc.headings_deg, [0.0, 90.0, 180.0, 270.0])
    assert rc.step_deg == 90.0 and rc.trained_heading_deg == 180.0  # 170° falls in the 180° bin
    views = np.array([frames[("a", h)] for h in (0.0, 90.0, 178.0, 270.0)])  # 178° is nearer 180° than 184°
    want = ref.neg_ssd(views, views[2])
    np.testing.assert_allclose(rc.places[0].curves["raw"], want, rtol=1e-5, atol=1e-6)
    assert rc.places[0].trained_bin == 2 and rc.places[0].curves["raw"][2] == 0.0
    assert set(rc.skipped) == {"b", "c"}
    assert "covers 180° of 360° at a 90° step" in rc.skipped["b"] and "180, 270°" in rc.skipped["b"]
    assert rc.skipped["c"] == "1 frame(s) with a heading: not a rotation sequence"
    np.testing.assert_array_equal(rc.curve_array("raw"), rc.places[0].curves["raw"][None])
    # trained heading 0° (and 350°, which rounds to it) give the curve against the first view
    for trained in (0.0, 350.0):
        rc0 = rotation_curves(ds, {"raw": model}, trained_heading_deg=trained, step_deg=90.0, progress_desc=None,
                              n_jobs=2, chunk_size=1)
        np.testing.assert_allclose(rc0.places[0].curves["raw"], ref.neg_ssd(views, views[0]), rtol=1e-5, atol=1e-6)
    with pytest.raises(DatasetError, match="place 'b' cannot be analysed"):
        rotation_curves(ds, {"raw": model}, step_deg=90.0, strict=True, progress_desc=None)
    with pytest.raises(DatasetError, match="no place has a complete turn"):
        rotation_curves(ds, {"raw": model}, step_deg=5.0, progress_desc=None)


def test_rotation_curves_defaults_are_a_5_degree_grid_trained_at_180(tmp_path):
    from famcli.analysis.rotation import rotation_curves
    from famcli.camera import Camera
    from famcli.dataset import Dataset, DatasetWriter
    from famcli.model import ModelSpec, build_model

    rng = np.random.default_rng(2)
    with DatasetWriter(tmp_path / "turn", camera=Camera(4, 3, 90.0)) as w:
        for k in range(72):
            w.add(rng.integers(0, 256, (3, 4, 3), dtype=np.uint8), sequence="t", place="a", heading_deg=5.0 * k)
    model = build_model(ModelSpec("raw", "perfect", representation_params={"size": (4, 3)}))
    rc = rotation_curves(Dataset.read(tmp_path / "turn"), {"raw": model}, progress_desc=None)
    np.testing.assert_array_equal(rc.headings_deg, np.arange(72) * 5.0)
    assert rc.trained_heading_deg == 180.0 and rc.places[0].trained_bin == 36
    assert rc.places[0].curves["raw"][36] == 0.0 and (rc.places[0].curves["raw"] < 0).sum() == 71


# -- issue 17, second pass: the survivors of the full mutmut run on 1a4361e ------------------------

# Twelve samples 30° apart, peak 10 at index 6 (180°). Each flank has a bump of 1 over the lowest value
# before it (index 2 on the left, 9 on the right), then falls to a floor and rises by much more.
# Range 15, so a tie tolerance of 0.1 is 1.5: it swallows both bumps (1 ≤ 1.5) but not the rises (9, 3).
BUMPY = np.array([4, -5, 1, 0, 2, 5, 10, 6, 3, 4, 1, 4], dtype=float)


def test_tie_tolerance_swallows_a_bump_on_each_flank():
    from famcli.analysis.rotation import BoA, basin_of_attraction

    # T = 0: the walks stop before the bumps, at index 3 (left, 3 steps) and 8 (right, 2 steps)
    assert basin_of_attraction(BUMPY, 6) == BoA(5 / 12, 3, 8, 6)
    # T = 0.1 · (10 − (−5)) = 1.5: left reaches the floor −5 at index 1 (5 steps), right the 1 at index 10 (4)
    assert basin_of_attraction(BUMPY, 6, tie_tolerance=0.1) == BoA(9 / 12, 1, 10, 6)
    # the tolerance scales with the range: shifting the curve changes nothing
    assert basin_of_attraction(BUMPY + 100.0, 6, tie_tolerance=0.1) == BoA(9 / 12, 1, 10, 6)


def test_a_tolerant_walk_that_goes_all_the_way_round_ends_at_the_minimum():
    from famcli.analysis.rotation import BoA, basin_of_attraction

    # peak at 0, tolerance = the whole range: both walks go round; the lowest sample (index 1) bounds both
    assert basin_of_attraction([1.0, 0.0, 0.5, 0.5], 0, tie_tolerance=1.0) == BoA(1.0, 1, 1, 0)


def test_basin_of_small_and_integer_curves():
    from famcli.analysis.rotation import BoA, basin_of_attraction

    # two samples are a curve: peak 1, each walk reaches index 0 in one step: 2 of 2 steps, full
    assert basin_of_attraction([0.0, 1.0], 1) == BoA(1.0, 0, 0, 1)
    # an unsigned integer curve is compared as numbers (uint8 differences would wrap round below 0):
    # peak 9 at index 4, falls to 1 at index 2 (left) and 6 (right), rises beyond: 4 of 8 steps
    u8 = np.array([5, 3, 1, 4, 9, 2, 1, 6], dtype=np.uint8)
    assert basin_of_attraction(u8, 4) == BoA(4 / 8, 2, 6, 4)
    with pytest.raises(InputError):
        basin_of_attraction([3.0], 0)  # one sample is not a curve
    with pytest.raises(InputError):
        basin_of_attraction(np.zeros((2, 4)), 0)  # nor is a 2-D array


@pytest.mark.parametrize("bad", [-0.1, float("inf"), float("nan")])
def test_check_tie_tolerance_refuses(bad):
    from famcli.analysis.rotation import check_tie_tolerance

    with pytest.raises(InputError):
        check_tie_tolerance(bad)


def test_metrics_of_low_precision_and_boolean_curves_are_computed_in_double():
    from famcli.analysis.rotation import circular_correlation, circular_moving_average

    # float32 scores analysed in float64: the float32 values, exactly, through the references' formulas
    f32 = np.array([0.1, 0.7, 0.3, 0.9, 0.2, 0.55, 0.05], dtype=np.float32)
    values = [float(v) for v in f32]
    assert peak_ratio(f32) == pytest.approx(ref.peak_ratio(values), rel=1e-13, abs=0)
    assert circular_correlation(f32) == pytest.approx(ref.neighbour_correlation(values), rel=1e-13, abs=0)
    assert isinstance(circular_correlation(f32), float)
    # a 0/1 curve given as booleans: (1 − 1/3) / (1 − 0)
    assert peak_ratio(np.array([False, True, False])) == pytest.approx(2 / 3)
    # an integer curve is smoothed in floats: a 3-sample window spreads 12 into 4, 4, 4
    spike = np.zeros(12, dtype=np.int64)
    spike[0] = 12
    want = np.zeros(12)
    want[[11, 0, 1]] = 4.0
    np.testing.assert_array_equal(circular_moving_average(spike, 15, 5), want)
    smoothed32 = circular_moving_average(f32, 90.0, 360.0 / 7)  # w = round(90 / 51.43) = 2: weights ¼ ½ ¼
    np.testing.assert_allclose(smoothed32, ref.moving_average(values, 90.0, 360.0 / 7), rtol=1e-14, atol=0)


def test_check_smoothing_span_by_method():
    from famcli.analysis.rotation import check_smoothing_span

    check_smoothing_span(7.5, 72, 5.0, "circular")  # degrees need not be whole
    with pytest.raises(InputError):
        check_smoothing_span(400.0, 72, 5.0, "circular")  # 80 samples + 1 > 72
    check_smoothing_span(400, 72, 5.0, "matlab")  # MATLAB reduces a span ≥ n to n
    # a window exactly the turn fits: 3 headings of 120°, span 360° → 3 equal weights
    check_smoothing_span(360.0, 3, 120.0, "circular")


def test_smooth_curves_matlab_span_wider_than_the_turn():
    from famcli.analysis.rotation import smooth_curves

    # span 400 samples on 4 → 4 → even, so 3; the ends keep their value, inside each is a mean of 3
    got = smooth_curves(np.array([3.0, 8.0, 2.0, 1.0]), 400, 90.0, "matlab")
    np.testing.assert_allclose(got, [3.0, 13 / 3, 11 / 3, 1.0], rtol=1e-15)


def test_bin_headings_default_grid_is_5_degrees():
    bins = bin_headings(np.arange(0.0, 360.0, 1.5))
    np.testing.assert_array_equal(bins.headings_deg, np.arange(72) * 5.0)
    # 5° · k: the frame at 1.5° · j nearest it, j = round(10 k / 3) (0.5 away at most)
    assert bins.frame.tolist() == [int(np.rint(10 * k / 3)) for k in range(72)]


def _curves(*curves, step=30.0, trained_bin=6):
    from famcli.analysis.rotation import PlaceCurves, RotationCurves

    n = len(curves[0])
    places = [PlaceCurves(f"p{k}", np.arange(n), trained_bin, {"raw": np.asarray(c, dtype=float)})
              for k, c in enumerate(curves)]
    return RotationCurves(np.arange(n) * step, step, trained_bin * step, ["raw"], places, {})


def test_rotation_metrics_tolerance_offsets_and_keys():
    from famcli.analysis.rotation import rotation_metrics

    # p1 rises from the trained bin to its peak at index 7 (210°, +30°); with T = 0.1 (tol 0.7) its walks
    # go through the 0, 0 floor: right 7 → 0 (5 steps), left 7 → 11 (8 steps): 13 ≥ 12, full
    up = [0, 1, 2, 3, 4, 5, 6, 7, 3, 2, 1, 0]
    m = rotation_metrics(_curves(BUMPY, up), [0], tie_tolerance=0.1)
    rows = m["per_place"]["raw"]
    assert rows["p0"]["boa_pct"] == pytest.approx(75.0) and rows["p0"]["boa_pct_by_span"]["0"] == pytest.approx(75.0)
    assert (rows["p0"]["boa_left_deg"], rows["p0"]["boa_right_deg"]) == (30.0, 300.0)
    assert rows["p1"]["boa_pct"] == 100.0 and rows["p1"]["peak_deg"] == 210.0
    assert (rows["p1"]["boa_left_deg"], rows["p1"]["boa_right_deg"]) == (330.0, 0.0)
    assert rows["p0"]["peak_offset_deg_by_span"] == {"0": 0.0} and rows["p1"]["peak_offset_deg_by_span"] == {"0": 30.0}
    # absolute offsets 0 and 30: mean 15, sample s.d. √((15² + 15²) / 1)
    assert m["peak_offset"] == {"raw": {"0": pytest.approx(15.0)}}
    assert m["peak_offset_std"] == {"raw": {"0": pytest.approx(ref.sample_sd([0.0, 30.0]))}}
    assert m["spans"] == [0.0] and m["span_unit"] == "deg" and m["smoothing_method"] == "circular"
    assert m["tie_tolerance"] == 0.1
    # MATLAB reading, span in samples wider than the turn (the circular reading would refuse 360°):
    # [3, 8, 2, 1] → [3, 13/3, 11/3, 1]; from 180° (11/3) the climb reaches 13/3 at 90°: offset −90°
    mm = rotation_metrics(_curves([3, 8, 2, 1], step=90.0, trained_bin=2), [360], smoothing="matlab")
    row = mm["per_place"]["raw"]["p0"]
    assert row["boa_pct_by_span"] == {"360": 100.0} and row["peak_offset_deg_by_span"] == {"360": -90.0}
    assert mm["span_unit"] == "samples" and mm["smoothing_method"] == "matlab" and mm["tie_tolerance"] == 0.0


def test_rotation_metrics_of_one_constant_curve_warn_nothing():
    import warnings

    from famcli.analysis.rotation import rotation_metrics

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "mean of empty slice", no "degrees of freedom <= 0"
        m = rotation_metrics(_curves(np.full(12, 2.0)), [0, 60])
    t = m["table"]["raw"]
    assert t["boa_mean_pct"] == 100.0 and np.isnan(t["boa_std_pct"])  # one place: no s.d.
    assert np.isnan(t["peak_ratio_mean"]) and np.isnan(t["peak_ratio_std"])  # no peak: NaN, left out
    assert m["smoothing"]["raw"] == {"0": 100.0, "60": 100.0}
    assert np.isnan(m["smoothing_std"]["raw"]["60"])


def _write_turns(path, rows, size=(2, 2)):
    """A dataset of tiny random frames; ``rows`` = [(place, heading), ...] in order."""
    from famcli.camera import Camera
    from famcli.dataset import Dataset, DatasetWriter

    rng = np.random.default_rng(5)
    w_, h_ = size
    with DatasetWriter(path, camera=Camera(w_, h_, 90.0)) as w:
        for place, heading in rows:
            w.add(rng.integers(0, 256, (h_, w_, 3), dtype=np.uint8), sequence="t", place=place, heading_deg=heading)
    return Dataset.read(path)


def test_check_turns_reasons_and_bins(tmp_path):
    from famcli.analysis.rotation import check_turns

    rows = [("one", 0.0)]
    rows += [("six", 30.0 * k) for k in range(6)]        # 0…150°: gaps 180…330°, six of them
    rows += [("seven", 30.0 * k) for k in range(5)]      # 0…120°: seven gaps
    rows += [("full", 30.0 * k + 1.0) for k in range(12)]  # every bin, 1° past its grid heading
    ds = _write_turns(tmp_path / "ds", rows)
    usable, skipped = check_turns(ds, 30.0)  # not strict: the skipped places are reported, not raised
    assert [p for p, _ in usable] == ["full"]
    bins = usable[0][1]
    np.testing.assert_array_equal(bins.headings_deg, np.arange(12) * 30.0)
    assert bins.frame.tolist() == list(range(12, 24))  # positions in the dataset, after 1 + 6 + 5 frames
    np.testing.assert_allclose(bins.offset_deg, np.ones(12), rtol=0, atol=1e-9)
    assert bins.gaps_deg == []
    assert skipped == {
        "one": "1 frame(s) with a heading: not a rotation sequence",
        "six": "the turn covers 180° of 360° at a 30° step: no frame near heading(s) 180, 210, 240, 270, 300, 330°",
        "seven": "the turn covers 150° of 360° at a 30° step: no frame near heading(s) 150, 180, 210, 240, 270, 300 …°",
    }


def test_check_turns_lists_five_reasons(tmp_path):
    from famcli.analysis.rotation import check_turns
    from famcli.infra.errors import DatasetError

    ds = _write_turns(tmp_path / "ds", [(f"q{k}", 0.0) for k in range(6)])
    reason = "1 frame(s) with a heading: not a rotation sequence"
    with pytest.raises(DatasetError) as e:
        check_turns(ds, 30.0)
    assert f"({'; '.join(f'q{k}: {reason}' for k in range(5))})" in str(e.value)
    assert "q5" not in str(e.value)


def test_defaults_on_a_turn_at_1_5_degrees(tmp_path):
    from famcli.analysis.rotation import check_turns, infer_step_deg, rotation_curves
    from famcli.model import ModelSpec, build_model

    ds = _write_turns(tmp_path / "ds", [("a", 1.5 * k) for k in range(240)])
    # the default analysis grid is 5° (72 bins), and a 1.5° spacing is analysed at the 5° minimum
    usable, _ = check_turns(ds)
    assert usable[0][1].headings_deg.size == 72
    assert infer_step_deg(ds) == 5.0
    # at its own 1.5° step, 240 bins; the default trained heading 180° is bin 120 (181° would round to 121)
    model = build_model(ModelSpec("raw", "perfect", representation_params={"size": (2, 2)}))
    rc = rotation_curves(ds, {"raw": model}, step_deg=1.5, progress_desc=None)
    np.testing.assert_array_equal(rc.headings_deg, np.arange(240) * 1.5)
    assert rc.trained_heading_deg == 180.0 and rc.places[0].trained_bin == 120
    assert rc.places[0].curves["raw"][120] == 0.0


def test_rotation_curves_record_frames_and_time(three_places):
    import time

    from famcli.analysis.rotation import rotation_curves
    from famcli.model import ModelSpec, build_model

    ds, _ = three_places
    model = build_model(ModelSpec("raw", "perfect", representation_params={"size": (8, 6)}))
    t0 = time.perf_counter()
    rc = rotation_curves(ds, {"raw": model}, step_deg=90.0, progress_desc=None)
    elapsed = time.perf_counter() - t0
    # place a's rows 0 (0°), 1 (90°), 3 (178°, nearer 180° than row 2's 184°), 4 (270°)
    assert rc.places[0].frames.tolist() == [0, 1, 3, 4]
    assert 0.0 <= rc.timings_s["curves"] <= elapsed


def test_build_models_seed_defaults_to_0():
    from famcli.analysis import build_models
    from famcli.model import ModelSpec

    models, _ = build_models(["raw", "hsv"])
    assert [m.spec.seed for m in models.values()] == [0, 0]  # ModelSpec's documented default
    assert ModelSpec("raw").seed == 0


def test_bin_headings_of_float32_headings_wrap_in_double():
    # −0.1° in float32 (−0.10000000149…°): wrapped to 359.9° and back exactly in float64; float32 arithmetic
    # would round 360 − 0.1 to 359.899994° and report an offset 6e-6° off
    h = np.array([-0.1, 90.0], dtype=np.float32)
    bins = bin_headings(h, 90.0)
    assert bins.frame.tolist() == [0, 1, -1, -1]
    assert bins.offset_deg[0] == pytest.approx(float(np.float32(-0.1)), rel=0, abs=1e-12)
