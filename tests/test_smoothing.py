"""Smoothing as the thesis computed it (MATLAB ``smooth``), peak offsets and the tie tolerance (issue 11)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from conftest import assert_user_error, run_cli
from famcli.analysis.rotation import (PlaceCurves, RotationCurves, basin_of_attraction, matlab_smooth,
                                      rotation_metrics, smooth_curves)
from famcli.infra.errors import ParameterError


def _documented_rule(y: np.ndarray, span: int) -> np.ndarray:
    """MathWorks's text, one sample at a time: span ≤ n, odd (even − 1), window shrinking symmetrically at the ends."""
    n = len(y)
    span = min(span, n)
    if span % 2 == 0:
        span -= 1
    out = np.empty(n)
    for i in range(n):
        half = max(span, 1) // 2
        while i - half < 0 or i + half > n - 1:
            half -= 1
        out[i] = sum(y[i - half : i + half + 1]) / (2 * half + 1)
    return out


def test_matlab_smooth_documented_example():
    # MathWorks's smooth documentation: smooth([3 8 2 1 5 5], 5) = 3, 4.3333, 3.8, 4.2, 3.6667, 5
    np.testing.assert_allclose(matlab_smooth([3, 8, 2, 1, 5, 5], 5), [3, 13 / 3, 3.8, 4.2, 11 / 3, 5], rtol=1e-12)
    assert np.round(matlab_smooth([3, 8, 2, 1, 5, 5], 5), 4).tolist() == [3.0, 4.3333, 3.8, 4.2, 3.6667, 5.0]


def test_matlab_smooth_matches_the_documented_rule_for_random_inputs():
    rng = np.random.default_rng(11)
    for n in (1, 2, 5, 6, 72):
        for span in (0, 1, 2, 3, 4, 5, 6, 7, 10, 29, 30, 31, 70, 71, 72, 73, 200):
            y = rng.normal(size=n)
            np.testing.assert_allclose(matlab_smooth(y, span), _documented_rule(y, span), rtol=1e-12, atol=1e-12)
    # an even span is the odd span below it; a span ≥ n is n (then odd)
    y = rng.normal(size=9)
    np.testing.assert_array_equal(matlab_smooth(y, 6), matlab_smooth(y, 5))
    np.testing.assert_array_equal(matlab_smooth(y, 50), matlab_smooth(y, 9))
    assert matlab_smooth(y, 9)[4] == pytest.approx(y.mean())
    # curves stacked on the first axis are smoothed one by one
    Y = rng.normal(size=(3, 72))
    np.testing.assert_allclose(matlab_smooth(Y, 30), np.stack([_documented_rule(r, 30) for r in Y]), rtol=1e-12)


def test_matlab_smooth_ends_are_not_circular():
    y = np.zeros(72)
    y[0] = 1.0  # a spike at 0°: the circular average spreads it to 355°, MATLAB's does not
    assert matlab_smooth(y, 3)[71] == 0.0
    assert smooth_curves(y, 15, 5.0, "circular")[71] == pytest.approx(1 / 3)
    assert smooth_curves(y, 3, 5.0, "matlab")[1] == pytest.approx(1 / 3)


@pytest.mark.parametrize("span", [2.5, -1, float("nan")])
def test_matlab_span_must_be_a_whole_number_of_samples(span):
    with pytest.raises(ParameterError, match="whole number of samples"):
        matlab_smooth(np.arange(5.0), span)
    with pytest.raises(ParameterError):
        smooth_curves(np.arange(5.0), span, 5.0, "matlab")


# --------------------------------------------------------------------------- tie tolerance

#: index 0 is the peak; walking right 8, 6, 4, then 4.0001 (a near-tie), 2, then up; walking left 9, 6, 1, then up
NEAR_TIE = np.array([10, 8, 6, 4, 4.0001, 2, 5, 7, 3, 1, 6, 9], dtype=float)


def test_tie_tolerance_by_hand():
    # T = 0 (the thesis): the walk right stops at 4 (index 3), left at 1 (index 9): 6 of 12 steps
    b = basin_of_attraction(NEAR_TIE, 0)
    assert (b.left_index, b.right_index, b.percent) == (9, 3, 50.0)
    # range 10 − 1 = 9; T = 1e-4 → tol 9e-4 ≥ the 1e-4 rise: the walk goes on to 2 (index 5), then 5 − 2 = 3 > tol
    b = basin_of_attraction(NEAR_TIE, 0, tie_tolerance=1e-4)
    assert (b.left_index, b.right_index, b.percent) == (9, 5, pytest.approx(100 * 8 / 12))
    # T = 1e-5 → tol 9e-5 < 1e-4: the near-tie still ends the basin
    assert basin_of_attraction(NEAR_TIE, 0, tie_tolerance=1e-5).percent == 50.0
    # T = 0.4 → tol 3.6: right passes 5 (3 above the low 2) and stops before 7 (5 above); the bound is the low, index 5;
    # left passes 3 (2 above the low 1) and stops before 7: the bound is index 9
    b = basin_of_attraction(NEAR_TIE, 0, tie_tolerance=0.4)
    assert (b.left_index, b.right_index, b.percent) == (9, 5, pytest.approx(100 * 8 / 12))


@pytest.mark.parametrize("bad", [-0.1, float("inf"), float("nan")])
def test_tie_tolerance_must_be_finite_and_not_negative(bad):
    with pytest.raises(ParameterError, match="tie tolerance"):
        basin_of_attraction(NEAR_TIE, 0, tie_tolerance=bad)


# --------------------------------------------------------------------------- peak offset

def test_peak_offset_of_the_climbed_peak():
    # 8 headings of 45°, trained at 180° (bin 4): place a climbs to 315° (+135°), place b to 135° (−45°)
    a = np.array([0, 1, 2, 3, 4, 5, 6, 7], dtype=float)
    b = np.array([0, 1, 2, 9, 8, 0, 0, 0], dtype=float)
    places = [PlaceCurves("a", np.arange(8), 4, {"raw": a}), PlaceCurves("b", np.arange(8), 4, {"raw": b})]
    curves = RotationCurves(np.arange(8) * 45.0, 45.0, 180.0, ["raw"], places, {})
    m = rotation_metrics(curves, (0,), smoothing="matlab")
    assert m["per_place"]["raw"]["a"]["peak_offset_deg_by_span"]["0"] == 135.0
    assert m["per_place"]["raw"]["b"]["peak_offset_deg_by_span"]["0"] == -45.0
    assert m["peak_offset"]["raw"]["0"] == 90.0
    assert m["peak_offset_std"]["raw"]["0"] == pytest.approx(np.std([135, 45], ddof=1))
    assert (m["span_unit"], m["smoothing_method"]) == ("samples", "matlab")


# --------------------------------------------------------------------------- the command

@pytest.fixture(scope="module")
def matlab_run(shared, tmp_path_factory):
    from analysis_data import ROTATION_PANORAMAS, write_rotation_dataset

    ds = write_rotation_dataset(tmp_path_factory.mktemp("rot") / "rot",
                                [shared(f"polyhaven-hdri/{name}") for name in ROTATION_PANORAMAS])
    out = tmp_path_factory.mktemp("matlab") / "out"
    res = run_cli("analyze", "rotation", ds, "-o", out, "--representations", "raw,hsv",
                  "--smoothing", "matlab", "--smoothing-spans", "0,30,70")
    assert res.exit_code == 0, res.stderr
    return out


def test_matlab_boas_match_an_independent_recomputation_from_curves_csv(matlab_run):
    c = pd.read_csv(matlab_run / "curves.csv")
    assert set(c["smoothing_span_samples"]) == {0, 30, 70} and set(c["smoothing"]) == {"matlab"}
    summary = json.loads((matlab_run / "summary.json").read_text())
    assert summary["smoothing"] == "matlab" and summary["smoothing_spans_samples"] == [0, 30, 70]
    for rep in ("raw", "hsv"):
        boas = {30: [], 70: []}
        for place, sub in c[(c.representation == rep) & (c.smoothing_span_samples == 0)].groupby("place"):
            sub = sub.sort_values("heading_deg")  # the 0…355° array as MATLAB sees it
            f, trained = sub["familiarity"].to_numpy(), int(np.flatnonzero(sub["trained"].to_numpy())[0])
            for span in (30, 70):
                expected = _documented_rule(f, span)
                got = c[(c.representation == rep) & (c.smoothing_span_samples == span) & (c.place == place)]
                np.testing.assert_allclose(got.sort_values("heading_deg")["familiarity"], expected, rtol=1e-6)
                pct = basin_of_attraction(expected, trained).percent
                assert summary["per_place"][rep][place]["boa_pct_by_span"][str(span)] == pytest.approx(pct)
                boas[span].append(pct)
        for span in (30, 70):
            assert summary["boa_mean_pct_by_span_samples"][rep][str(span)] == pytest.approx(np.mean(boas[span]))
    table = pd.read_csv(matlab_run / "smoothing.csv")
    assert list(table.columns) == ["representation", "span [samples of 5°] (matlab)", "BoA average [%]",
                                   "BoA std. dev. [%]", "Peak offset average [deg]", "Peak offset std. dev. [deg]"]
    for rep in ("raw", "hsv"):
        row = table[(table.representation == rep) & (table.iloc[:, 1] == 30)].iloc[0]
        assert row["BoA average [%]"] == pytest.approx(summary["boa_mean_pct_by_span_samples"][rep]["30"])
        offsets = [abs(summary["per_place"][rep][p]["peak_offset_deg_by_span"]["30"]) for p in summary["per_place"][rep]]
        assert row["Peak offset average [deg]"] == pytest.approx(np.mean(offsets))
    assert "span in samples of 5°" in (matlab_run / "smoothing.md").read_text()


@pytest.mark.parametrize("args, words", [
    (["--smoothing", "matlab", "--smoothing-spans", "0,2.5"], ["--smoothing-spans", "whole number of samples"]),
    (["--smoothing", "matlab", "--smoothing-spans", "0,-3"], ["--smoothing-spans", "must be >= 0"]),
    (["--tie-tolerance", "inf"], ["--tie-tolerance", "not a finite number"]),
    (["--tie-tolerance", "-0.1"], ["--tie-tolerance"]),
])
def test_bad_smoothing_options_are_refused(tmp_path, cli, args, words):
    res = cli("analyze", "rotation", tmp_path / "nothing", "-o", tmp_path / "out", *args)
    assert_user_error(res, *words)
    assert not (tmp_path / "out").exists()


def test_both_readings_recomputed_from_the_runs_curves_csv(matlab_run, tmp_path):
    from famcli.report import write_smoothing_readings

    summary = json.loads((matlab_run / "summary.json").read_text())
    got = write_smoothing_readings(matlab_run, tmp_path / "fig10.png", spans=(0, 30, 70))
    for rep in ("raw", "hsv"):
        assert got["matlab"][rep] == pytest.approx(summary["boa_mean_pct_by_span_samples"][rep])
    # the circular reading's span 0 is no smoothing: the table's BoA
    for rep in ("raw", "hsv"):
        assert got["circular"][rep]["0"] == pytest.approx(summary["table"][rep]["boa_mean_pct"])
    assert (tmp_path / "fig10.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_fig11_shows_no_smoothing_the_best_span_and_an_over_smoothed_70():
    from famcli.report import _fig11_spans

    spans = [0, 10, 30, 70, 90]
    assert _fig11_spans(spans, {"0": 10, "10": 20, "30": 70, "70": 30, "90": 25}) == [0, 30, 70]
    # when 70 is itself the best, the over-smoothed curve is the widest span
    assert _fig11_spans(spans, {"0": 10, "10": 20, "30": 40, "70": 60, "90": 50}) == [0, 70, 90]


def test_reproduce_paragraph_names_the_reading_that_rises_and_falls():
    from famcli.reproduction.report import _smoothing_paragraph

    rise_fall = {"raw": {"0": 10.0, "30": 70.0, "70": 28.0}}
    rising = {"raw": {"0": 10.0, "30": 30.0, "70": 60.0}}
    text = _smoothing_paragraph({"matlab": rise_fall, "circular": rising})
    assert "raw 10.0 % → 70.0 % at 30 samples → 28.0 % at 70 samples" in text
    assert "raw 10.0 % → 60.0 % at 70° → 60.0 % at 70°" in text
    assert "Only the span counted in samples" in text and "150°" in text
    text = _smoothing_paragraph({"matlab": rising, "circular": rising})
    assert "does not single out one reading" in text


def test_a_sweep_still_rising_past_70_does_not_rise_and_fall():
    from famcli.reproduction.report import _smoothing_paragraph

    rise_fall = {"raw": {"0": 10.0, "30": 70.0, "70": 28.0, "90": 20.0}}
    best_at_90 = {"raw": {"0": 10.0, "30": 50.0, "70": 60.0, "90": 80.0}}  # falls nowhere before 90
    assert "Only the span counted in samples" in _smoothing_paragraph({"matlab": rise_fall, "circular": best_at_90})
