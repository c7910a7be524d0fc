"""Local optima under each definition Table II is shown with, and the familiar-region share, on hand-made maps."""

import numpy as np
import pytest

from famcli.analysis.translation import count_local_optima, familiar_region_fraction
from famcli.infra.errors import ParameterError


def test_strict_counts_match_hand_count_edges_in_and_out():
    # one interior peak (5 at the centre) and one edge peak (4 at the top-left corner)
    f = np.array([[4, 1, 1, 1],
                  [1, 2, 2, 1],
                  [1, 2, 5, 1],
                  [1, 1, 1, 0]], dtype=float)
    assert count_local_optima(f) == 2
    assert count_local_optima(f, boundary=False) == 1


def test_plateau_is_one_optimum_with_a_tolerance_and_none_without():
    # a flat top of two equal cells: no strict maximum; one optimum once level neighbours are allowed
    f = np.array([[0, 0, 0, 0],
                  [0, 3, 3, 0],
                  [0, 0, 0, 0]], dtype=float)
    assert count_local_optima(f) == 0
    assert count_local_optima(f, plateau_tolerance=0.01) == 1


def test_tolerance_merges_a_near_level_neighbour():
    # 3.00 and 2.99 side by side: strict counts the 3 only; 1 % of the range (3) = 0.03 makes them one group
    f = np.array([[0, 0, 0, 0],
                  [0, 3.0, 2.99, 0],
                  [0, 0, 0, 0]])
    assert count_local_optima(f) == 1
    assert count_local_optima(f, plateau_tolerance=0.01) == 1
    # a second, separate peak 1 % below a neighbour's level is still its own group
    g = np.array([[3.0, 0, 0, 2.0],
                  [0, 0, 0, 0]])
    assert count_local_optima(g, plateau_tolerance=0.01) == 2
    assert count_local_optima(g, plateau_tolerance=0.01, boundary=False) == 0


def test_nan_cells_are_ignored():
    f = np.array([[np.nan, 1.0], [0.0, np.nan]])
    assert count_local_optima(f) == 1
    assert count_local_optima(np.full((2, 2), np.nan)) == 0


def test_bad_tolerance_is_a_parameter_error():
    with pytest.raises(ParameterError):
        count_local_optima(np.zeros((2, 2)), plateau_tolerance=-1)
    with pytest.raises(ParameterError):
        count_local_optima(np.zeros(3))


def test_familiar_region_fraction_by_hand():
    # range 0..10: values ≥ 9 are 9, 9.5 and 10 → 3 of 8 places
    f = np.array([0, 1, 2, 5, 8.9, 9, 9.5, 10.0])
    assert familiar_region_fraction(f) == pytest.approx(3 / 8)
    assert familiar_region_fraction(f, level=0.5) == pytest.approx(5 / 8)  # 5, 8.9, 9, 9.5, 10
    assert familiar_region_fraction(np.array([[1.0, 1.0], [np.nan, 1.0]])) == 1.0
    with pytest.raises(ParameterError):
        familiar_region_fraction(f, level=0)
