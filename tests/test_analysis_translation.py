"""Translation metrics: local optima on grids and scattered places, steepest-ascent arrows, grid detection."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial import Delaunay

from famcli.analysis.translation import (
    centre_place,
    delaunay_neighbours,
    detect_grid,
    grid_neighbours,
    local_optima_grid,
    local_optima_scattered,
    steepest_ascent_vectors,
)


def test_local_optima_on_a_constructed_grid():
    # two hills: the global maximum at (row 1, col 1) and a lower one at (3, 4);
    # a plateau of two equal 7s at (0, 4) and (0, 5) is no strict optimum.
    f = np.array([
        [1, 2, 1, 0, 7, 7],
        [2, 9, 3, 0, 1, 1],
        [1, 3, 2, 1, 2, 1],
        [0, 1, 1, 2, 5, 2],
        [0, 0, 0, 1, 2, 1],
    ], dtype=float)
    opt = local_optima_grid(f)
    assert sorted(zip(*np.nonzero(opt))) == [(1, 1), (3, 4)]


def test_local_optima_grid_diagonal_neighbours_count():
    # the centre is higher than its 4-neighbours but not than a diagonal one
    f = np.array([[0, 0, 6], [0, 5, 0], [0, 0, 0]], dtype=float)
    opt = local_optima_grid(f)
    assert opt.tolist() == [[False, False, True], [False, False, False], [False, False, False]]


def test_local_optima_grid_ignores_nan_cells():
    f = np.array([[np.nan, 1, 2], [np.nan, 4, np.nan], [3, np.nan, 0]], dtype=float)
    opt = local_optima_grid(f)
    # 4 beats 1, 2, 3, 0 (its finite neighbours); 3's finite neighbour is 4 → not;
    # NaN cells are never optima
    assert opt.tolist() == [[False, False, False], [False, True, False], [False, False, False]]
    isolated = np.array([[5, np.nan, np.nan], [np.nan, np.nan, np.nan], [np.nan, np.nan, 1]])
    assert local_optima_grid(isolated).sum() == 2  # no finite neighbour: each counts


def test_brute_force_grid_optima_match():
    rng = np.random.default_rng(3)
    f = rng.integers(0, 6, size=(7, 7)).astype(float)  # many ties
    f[rng.random((7, 7)) < 0.1] = np.nan
    expect = np.zeros_like(f, dtype=bool)
    for r, c in itertools.product(range(7), range(7)):
        if np.isnan(f[r, c]):
            continue
        nbrs = [f[r + dr, c + dc] for dr in (-1, 0, 1) for dc in (-1, 0, 1)
                if (dr or dc) and 0 <= r + dr < 7 and 0 <= c + dc < 7 and not np.isnan(f[r + dr, c + dc])]
        expect[r, c] = all(f[r, c] > v for v in nbrs)
    np.testing.assert_array_equal(local_optima_grid(f), expect)


def test_scattered_square_with_centre():
    pts = np.array([[0, 0], [1, 0], [0, 1], [1, 1], [0.5, 0.5]], dtype=float)
    indptr, indices = delaunay_neighbours(pts)
    nb = {i: set(indices[indptr[i]:indptr[i + 1]].tolist()) for i in range(5)}
    assert nb[4] == {0, 1, 2, 3}
    assert nb[0] == {1, 2, 4} and nb[3] == {1, 2, 4}  # the diagonal is cut by the centre
    # a centre peak: one optimum
    assert local_optima_scattered(pts, np.array([1, 2, 3, 4, 5.0])).tolist() == [False] * 4 + [True]
    # opposite corners 0 and 3 are not neighbours: both high corners are optima
    assert local_optima_scattered(pts, np.array([6, 2, 3, 7, 5.0])).tolist() == [True, False, False, True, False]
    # NaN is never an optimum and does not block its neighbours; corners 1 and 2
    # are not neighbours (the other diagonal), so both are optima
    f = np.array([np.nan, 2, 3, 1, 0.0])
    assert local_optima_scattered(pts, f).tolist() == [False, True, True, False, False]


def test_scattered_optima_match_brute_force_delaunay():
    rng = np.random.default_rng(7)
    pts = rng.uniform(0, 5, size=(40, 2))
    f = rng.normal(size=40)
    tri = Delaunay(pts)
    nbrs = {i: set() for i in range(40)}
    for simplex in tri.simplices:
        for a, b in itertools.combinations(simplex, 2):
            nbrs[a].add(b); nbrs[b].add(a)
    expect = np.array([all(f[i] > f[j] for j in nbrs[i]) for i in range(40)])
    np.testing.assert_array_equal(local_optima_scattered(pts, f), expect)
    # the global maximum always counts
    assert local_optima_scattered(pts, f)[np.argmax(f)]


def test_collinear_places_use_the_line_order():
    pts = np.array([[0, 0], [2, 0], [1, 0], [3, 0]], dtype=float)
    f = np.array([1, 4, 2, 3.0])  # along x: 1, 2, 4, 3 → the optimum is x = 2
    assert local_optima_scattered(pts, f).tolist() == [False, True, False, False]


def test_steepest_ascent_on_a_grid():
    # 3×3 grid, 1 m spacing; x = column, y = row
    xs, ys = np.meshgrid([0.0, 1.0, 2.0], [0.0, 1.0, 2.0])
    pts = np.column_stack([xs.ravel(), ys.ravel()])
    f = np.array([0, 1, 0, 1, 2, 3.5, 0, 1, 0], dtype=float)
    nb = grid_neighbours(np.array([0, 1, 2] * 3), np.repeat([0, 1, 2], 3))
    v = steepest_ascent_vectors(pts, f, nb)
    # from (0,0) [f=0]: to (1,0) slope 1, (0,1) slope 1, (1,1) slope 2/√2 = 1.41 → diagonal
    np.testing.assert_allclose(v[0], [1, 1])
    # from the centre (f=2): to (2,1) slope 1.5 → +x
    np.testing.assert_allclose(v[4], [1, 0])
    # (2,1) is the maximum: no arrow
    np.testing.assert_allclose(v[5], [0, 0])
    # from (1,0) [f=1]: to (2,1) rise 2.5 over √2 = 1.77 beats (1,1) rise 1 → diagonal
    np.testing.assert_allclose(v[1], [1, 1])


def test_detect_grid_and_centre():
    xs, ys = np.meshgrid(np.arange(7) * 0.5, np.arange(7) * 0.5)
    pts = np.column_stack([xs.ravel(), ys.ravel()])
    g = detect_grid(pts)
    assert g.is_grid and len(g.xs_m) == 7 and len(g.ys_m) == 7
    assert g.spacing_m == pytest.approx((0.5, 0.5))
    np.testing.assert_array_equal(g.ix, np.tile(np.arange(7), 7))
    assert centre_place(pts) == 24  # (1.5, 1.5) of a 7×7 grid
    # a grid with one node missing is still a grid
    assert detect_grid(np.delete(pts, 10, axis=0)).is_grid
    # irregular points are scattered
    rng = np.random.default_rng(0)
    assert not detect_grid(rng.uniform(0, 3, size=(20, 2))).is_grid
