"""Rotation metrics by hand at their edges (issue 17: mutants that survived in famcli/analysis/rotation.py)."""

from __future__ import annotations

import numpy as np
import pytest

import reference as ref
from famcli.analysis.rotation import bin_headings, check_step_deg, peak_ratio
from famcli.errors import InputError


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
    from famcli.errors import DatasetError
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
