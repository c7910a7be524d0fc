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
