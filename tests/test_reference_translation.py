"""Translation maps by hand: grid detection, neighbourhoods and arrows on cases small enough to work
out on paper (issue 17: mutants that survived in famcli/analysis/translation.py)."""

from __future__ import annotations

import numpy as np
import pytest

import reference as ref
from famcli.analysis.translation import (
    centre_place, delaunay_neighbours, detect_grid, grid_neighbours, local_optima_grid, local_optima_scattered,
    steepest_ascent_vectors,
)


def _lists(csr):
    indptr, indices = csr
    return [sorted(indices[indptr[i]:indptr[i + 1]].tolist()) for i in range(len(indptr) - 1)]


def test_a_rectangular_grid_with_its_own_spacings():
    # 3 columns 2 m apart, 2 rows 0.5 m apart, the node (0, 0.5) missing: x = 0 occurs once
    pts = np.array([[0, 0], [2, 0], [4, 0], [2, 0.5], [4, 0.5]], dtype=float)
    g = detect_grid(pts)
    assert g.is_grid is True
    np.testing.assert_allclose(g.xs_m, [0, 2, 4])
    np.testing.assert_allclose(g.ys_m, [0, 0.5])
    assert g.ix.tolist() == [0, 1, 2, 1, 2] and g.iy.tolist() == [0, 0, 0, 1, 1]
    assert g.spacing_m == pytest.approx((2.0, 0.5))


def test_two_by_two_grid_spacing():
    g = detect_grid(np.array([[0, 0], [3, 0], [0, 1], [3, 1]], dtype=float))
    assert g.is_grid and g.spacing_m == pytest.approx((3.0, 1.0))


@pytest.mark.parametrize("pts, why", [
    ([[0, 0], [1, 0], [2.5, 0], [0, 1], [1, 1], [2.5, 1]], "x steps 1 and 1.5: not uniform to 5 %"),
    ([[0, 0], [2, 2], [4, 4]], "3×3 nodes for 3 places"),
    ([[0, 0], [2, 2], [4, 4], [0, 4]], "3×3 nodes for 4 places: more than twice as many"),
    ([[0, 0], [1, 0], [2, 0]], "one row only"),
    ([[0, 0], [0, 0], [1, 0], [0, 1], [1, 1]], "two places on one node"),
    ([[0, 0], [1, 0], [2.5, 0], [0, 1]], "x irregular, y regular"),
])
def test_scattered_layouts(pts, why):
    p = np.array(pts, dtype=float)
    g = detect_grid(p)
    assert g.is_grid is False, why
    np.testing.assert_array_equal(g.xs_m, np.unique(p[:, 0]))
    np.testing.assert_array_equal(g.ys_m, np.unique(p[:, 1]))
    assert g.ix.tolist() == [0] * len(p) and g.iy.tolist() == [0] * len(p)
    assert g.ix.dtype.kind == "i" and g.iy.dtype.kind == "i"


def test_a_lattice_with_missing_nodes_is_a_grid():
    # 6 of 9 nodes: 9 ≤ 2 × 6
    g = detect_grid(np.array([[0, 0], [2, 0], [4, 0], [0, 2], [2, 2], [0, 4]], dtype=float))
    assert g.is_grid and g.ix.tolist() == [0, 1, 2, 0, 1, 0] and g.iy.tolist() == [0, 0, 0, 1, 1, 2]


def test_grid_tolerances():
    # two places 1 mm apart are one level (the tolerance is 1 mm, inclusive)
    g = detect_grid(np.array([[0, 0], [0.001, 1], [1, 0], [1, 1]], dtype=float))
    assert g.is_grid and len(g.xs_m) == 2
    # spacing within 5 % of the mean step (2, 2.15: mean 2.075, 3.6 % off) is still a grid
    g = detect_grid(np.array([[0, 0], [2, 0], [4.15, 0], [0, 1], [2, 1], [4.15, 1]], dtype=float))
    assert g.is_grid and g.spacing_m[0] == pytest.approx(2.075)
    # the diagonal pair: 2×2 nodes for 2 places is exactly twice as many: still a grid
    assert detect_grid(np.array([[0, 0], [1, 1]], dtype=float)).is_grid


def test_grid_neighbours_are_the_8_neighbourhood_in_csr():
    # an L of three cells and one far away
    ix, iy = np.array([0, 1, 0, 5]), np.array([0, 0, 1, 5])
    indptr, indices = grid_neighbours(ix, iy)
    assert indptr.tolist() == [0, 2, 4, 6, 6] and indptr.dtype == np.int64 and indices.dtype == np.int64
    assert _lists((indptr, indices)) == [[1, 2], [0, 2], [0, 1], []]
    # cells without any neighbour: an empty CSR of the right length
    indptr, indices = grid_neighbours(np.array([0, 3, 6]), np.array([0, 0, 0]))
    assert indptr.tolist() == [0, 0, 0, 0] and indices.size == 0


def test_delaunay_neighbours_small_cases():
    # a triangle: everyone neighbours everyone
    assert _lists(delaunay_neighbours(np.array([[0, 0], [1, 0], [0, 1]], dtype=float))) == [[1, 2], [0, 2], [0, 1]]
    # two places neighbour each other; one place has none
    assert _lists(delaunay_neighbours(np.array([[0, 0], [5, 5]], dtype=float))) == [[1], [0]]
    indptr, indices = delaunay_neighbours(np.array([[1.0, 2.0]]))
    assert indptr.tolist() == [0, 0] and indices.size == 0
    # collinear places (no triangulation): neighbours along the line, in line order
    pts = np.array([[3, 6], [0, 0], [2, 4], [1, 2], [4, 8]], dtype=float)  # on y = 2x, shuffled
    assert _lists(delaunay_neighbours(pts)) == [[2, 4], [3], [0, 3], [1, 2], [0]]


def test_arrows_and_optima_with_nan_places():
    xs, ys = np.meshgrid([0.0, 1.0, 2.0], [0.0, 1.0])
    pts = np.column_stack([xs.ravel(), ys.ravel()])
    f = np.array([0.0, np.nan, 5.0, 1.0, 2.0, 3.0])
    nb = grid_neighbours(np.tile([0, 1, 2], 2), np.repeat([0, 1], 3))
    v = steepest_ascent_vectors(pts, f, nb)
    # (0,0): the NaN neighbour is ignored; (1,1) rises 2 over √2 (1.41/m), (0,1) rises 1 over 1 m
    np.testing.assert_allclose(v[0], [1, 1])
    np.testing.assert_allclose(v[1], [0, 0])  # NaN place: no arrow
    np.testing.assert_allclose(v[2], [0, 0])  # the maximum
    np.testing.assert_allclose(v[4], [1, -1])  # (1,1) → (2,0): 3 over √2 = 2.12 beats 1 over 1 m
    grid = f.reshape(2, 3)
    assert local_optima_grid(grid).ravel().tolist() == [False, False, True, False, False, False]
    assert local_optima_scattered(pts, f, nb).tolist() == [False, False, True, False, False, False]
    # coincident places (distance 0) give no arrow between them
    same = steepest_ascent_vectors(np.array([[0.0, 0.0], [0.0, 0.0]]), np.array([0.0, 1.0]),
                                   (np.array([0, 1, 2]), np.array([1, 0])))
    np.testing.assert_allclose(same, 0.0)


def test_scattered_optima_against_the_reference():
    pts = np.array([[0, 0], [4, 0], [0, 4], [4, 4], [2, 2], [6, 2]], dtype=float)
    f = np.array([3.0, 1.0, 2.0, 0.0, 2.5, 1.5])
    csr = delaunay_neighbours(pts)
    nbrs = [list(l) for l in _lists(csr)]
    assert local_optima_scattered(pts, f, csr).tolist() == ref.local_optima(f, nbrs)
    assert local_optima_scattered(pts, f).tolist() == ref.local_optima(f, nbrs)
    assert local_optima_scattered(pts, f)[0] and sum(ref.local_optima(f, nbrs)) >= 1
    np.testing.assert_allclose(steepest_ascent_vectors(pts, f), ref.steepest_ascent(pts, f, nbrs))


def test_centre_place_is_nearest_the_bounding_box_centre():
    pts = np.array([[100, 0], [110, 0], [100, 2], [104, 1.2], [106, 0.9]], dtype=float)  # box centre (105, 1)
    assert centre_place(pts) == 4  # (106, 0.9) is 1.005 m away, (104, 1.2) 1.02 m
    assert centre_place(np.array([[2, 0], [0, 0]], dtype=float)) == 0  # a tie: the first


def test_negative_maps_have_optima_on_the_border():
    # −SSD maps are ≤ 0: the border is compared with the neighbours that exist, never with a pad value
    f = np.array([[-1, -2, -5], [-3, -4, -6]])  # integers are accepted too
    assert local_optima_grid(f).tolist() == [[True, False, False], [False, False, False]]
    assert local_optima_grid(f.astype(float) - 100).tolist() == [[True, False, False], [False, False, False]]


def test_given_neighbours_are_used_and_isolated_places_count():
    # 0 — 2 neighbour each other, 1 has no neighbour: it is an optimum of its own
    pts = np.array([[0, 0], [1, 0], [2, 0]], dtype=float)
    csr = (np.array([0, 1, 1, 2]), np.array([2, 0]))
    f = np.array([1.0, 0.0, 2.0])
    assert local_optima_scattered(pts, f, csr).tolist() == [False, True, True]
    assert local_optima_scattered(np.array([[3.0, 4.0]]), np.array([-7.0])).tolist() == [True]
    # one directed pair: 0 sees 1 (higher) and points at it; 1 sees nobody
    v = steepest_ascent_vectors(pts[:2], np.array([0.0, 1.0]), (np.array([0, 1, 1]), np.array([1])))
    np.testing.assert_allclose(v, [[1, 0], [0, 0]])


def _tiny_dataset(path, rows):
    from famcli.camera import Camera
    from famcli.dataset import Dataset, DatasetWriter

    with DatasetWriter(path, camera=Camera(8, 6, 90.0)) as w:
        for k, (x, y, h) in enumerate(rows):
            w.add(np.full((6, 8, 3), 10 * k, np.uint8), sequence="s", x=x, y=y, z=1.0, heading_deg=h, place=f"p{k}")
    return Dataset.read(path)


def test_translation_views_takes_the_circular_mean_heading(tmp_path):
    from famcli.analysis.translation import translation_views

    # headings 358°, 2°, 4°, 0°: differences from 358° are 0, 4, 6, 2 → mean 3 → 1°; a frame without a
    # position (facing 180°) is not a view and does not count
    ds = _tiny_dataset(tmp_path / "a", [(0, 0, 358.0), (1, 0, 2.0), (0, 1, 4.0), (1, 1, 0.0), (np.nan, 0, 180.0)])
    places, frames, pts, heads, heading, missing = translation_views(ds)
    assert heading == pytest.approx(1.0)
    assert places == ["p0", "p1", "p2", "p3"] and frames.tolist() == [0, 1, 2, 3] and missing == []
    np.testing.assert_allclose(pts, [[0, 0], [1, 0], [0, 1], [1, 1]])
    # a spread of exactly the tolerance is still one heading
    ds = _tiny_dataset(tmp_path / "b", [(0, 0, 0.0), (1, 0, 10.0)])
    assert translation_views(ds)[4] == pytest.approx(5.0)
    # the spread is measured from the first view's heading: 0°, 10°, 20° spans 20° > 10°
    from famcli.infra.errors import InputError

    ds = _tiny_dataset(tmp_path / "d", [(0, 0, 10.0), (1, 0, 0.0), (2, 0, 20.0)])
    assert translation_views(ds)[4] == pytest.approx(10.0)
    ds = _tiny_dataset(tmp_path / "e", [(0, 0, 0.0), (1, 0, 10.0), (2, 0, 20.0)])
    with pytest.raises(InputError, match="several headings"):
        translation_views(ds)
    # with --heading given, the frame nearest it within the tolerance; farther places are missing
    ds = _tiny_dataset(tmp_path / "c", [(0, 0, 90.0), (1, 0, 95.0), (2, 0, 130.0)])
    places, frames, _, heads, heading, missing = translation_views(ds, heading_deg=92.0)
    assert places == ["p0", "p1"] and missing == ["p2"] and heading == 92.0


def test_translation_views_needs_x_and_y(tmp_path):
    from famcli.analysis.translation import translation_views
    from famcli.infra.errors import DatasetError

    ds = _tiny_dataset(tmp_path / "nox", [(np.nan, 0, 0.0), (np.nan, 1, 0.0)])
    with pytest.raises(DatasetError, match="no frame has a position .*x and y filled"):
        translation_views(ds)


def test_translation_result_grid_and_optima_count():
    from famcli.analysis.translation import GridLayout, TranslationResult

    layout = GridLayout(True, np.array([0.0, 1.0]), np.array([0.0, 1.0, 2.0]), np.array([0, 1, 1]), np.array([0, 0, 2]))
    result = TranslationResult(["a", "b", "c"], np.zeros((3, 2)), np.arange(3), np.zeros(3), 0.0, "a", layout,
                               optima={"raw": np.array([True, False, True])})
    g = result.grid(np.array([1.0, 2.0, 3.0]))
    assert g.shape == (3, 2) and g[0, 0] == 1 and g[0, 1] == 2 and g[2, 1] == 3 and np.isnan(g[1]).all()
    assert result.n_optima("raw") == 2


# -- translation_maps on a dataset: the library path of `famcli analyze translation` --------------

def _places_dataset(root, points, rng):
    import cv2

    from famcli.camera import Camera
    from famcli.dataset import Dataset, DatasetWriter

    grey = []
    with DatasetWriter(root, camera=Camera(8, 6, 90.0)) as w:
        for k, (x, y) in enumerate(points):
            img = rng.integers(0, 256, (6, 8, 3), dtype=np.uint8)
            grey.append(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY).ravel() / 255.0)
            w.add(img, sequence="grid", place=f"p{k}", x=float(x), y=float(y), heading_deg=0.0)
    return Dataset.read(root), np.array(grey)


@pytest.mark.parametrize("layout", ["grid", "scattered"])
def test_translation_maps_equal_the_references(tmp_path, layout):
    from famcli.analysis.translation import translation_maps
    from famcli.infra.errors import ParameterError
    from famcli.model import ModelSpec, build_model

    if layout == "grid":   # 3 × 2 nodes, 0.5 m by 0.3 m: the centre of the box is between p1 and p4
        points = [(0.0, 0.0), (0.5, 0.0), (1.0, 0.0), (0.0, 0.3), (0.5, 0.3), (1.0, 0.3)]
        neighbours = ref.grid_neighbour_lists([0, 1, 2, 0, 1, 2], [0, 0, 0, 1, 1, 1])
        centre = 1
    else:                  # a triangle around a middle place (Delaunay: every outer pair and the middle)
        points = [(0.0, 0.0), (2.0, 0.1), (0.9, 1.7), (1.0, 0.6)]
        neighbours = [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]
        centre = 3
    ds, grey = _places_dataset(tmp_path / layout, points, np.random.default_rng(5))
    model = build_model(ModelSpec("raw", "perfect", representation_params={"size": (8, 6)}))
    res = translation_maps(ds, {"raw": model})
    assert res.layout.is_grid == (layout == "grid") and res.reference == f"p{centre}"
    F = ref.neg_ssd(grey, grey[centre])
    np.testing.assert_allclose(res.familiarity["raw"], F, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(res.optima["raw"], ref.local_optima(F, neighbours))
    np.testing.assert_allclose(res.arrows["raw"], ref.steepest_ascent(points, F, neighbours), atol=1e-12)
    np.testing.assert_allclose(res.points_xy, points)
    assert res.frames.tolist() == list(range(len(points))) and res.places == [f"p{k}" for k in range(len(points))]
    assert res.heading_deg == 0.0 and np.all(res.headings_deg == 0.0)
    # another reference by name: the maps against that place's view
    other = translation_maps(ds, {"raw": model}, reference="p0")
    np.testing.assert_allclose(other.familiarity["raw"], ref.neg_ssd(grey, grey[0]), rtol=1e-5, atol=1e-6)
    assert other.reference == "p0" and other.familiarity["raw"][0] == 0.0
    with pytest.raises(ParameterError, match="'p9' is not a place with a view") as err:
        translation_maps(ds, {"raw": model}, reference="p9")
    assert err.value.param == "reference" and "p0, p1" in str(err.value)


def test_grid_spacing_tolerance_is_inclusive():
    # x levels 0, 0.75, 2 (steps 0.75 and 1.25: each 0.25 off their mean 1) with a tolerance of 0.25 m:
    # uniform within the tolerance, so a grid; one step further off (0, 0.7, 2) is scattered
    ys = [0.0, 1.0]
    g = detect_grid(np.array([[x, y] for x in (0.0, 0.75, 2.0) for y in ys]), tol_m=0.25)
    assert g.is_grid and g.xs_m.tolist() == [0.0, 0.75, 2.0]
    assert not detect_grid(np.array([[x, y] for x in (0.0, 0.7, 2.0) for y in ys]), tol_m=0.25).is_grid


def test_translation_maps_take_the_views_at_the_asked_heading(tmp_path):
    import cv2

    from famcli.analysis.translation import translation_maps
    from famcli.camera import Camera
    from famcli.dataset import Dataset, DatasetWriter
    from famcli.model import ModelSpec, build_model

    # four places on a line, each with a view at 0° and one near 90° (90°, 95.5°, 84°, 100.5°)
    rng = np.random.default_rng(9)
    near = {}
    with DatasetWriter(tmp_path / "ds", camera=Camera(8, 6, 90.0)) as w:
        for k, turned in enumerate((90.0, 95.5, 84.0, 100.5)):
            for heading in (0.0, turned):
                img = rng.integers(0, 256, (6, 8, 3), dtype=np.uint8)
                w.add(img, sequence="s", place=f"p{k}", x=float(k), y=0.0, heading_deg=heading)
                if heading:
                    near[k] = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY).ravel() / 255.0
    ds = Dataset.read(tmp_path / "ds")
    model = build_model(ModelSpec("raw", "perfect", representation_params={"size": (8, 6)}))
    grey = np.array([near[k] for k in range(3)])
    res = translation_maps(ds, {"raw": model}, heading_deg=90.0)   # ± 10° by default: not p3 (10.5° off)
    assert res.places == ["p0", "p1", "p2"] and res.frames.tolist() == [1, 3, 5] and res.heading_deg == 90.0
    np.testing.assert_allclose(res.familiarity["raw"], ref.neg_ssd(grey, grey[1]), rtol=1e-5, atol=1e-6)
    # ± 6°: p2's view (6° off) is the edge, kept; ± 5.9°: p2 has none at that heading
    assert translation_maps(ds, {"raw": model}, heading_deg=90.0, heading_tolerance_deg=6.0).places == ["p0", "p1", "p2"]
    assert translation_maps(ds, {"raw": model}, heading_deg=90.0, heading_tolerance_deg=5.9).places == ["p0", "p1"]


def test_grid_and_centre_of_places_given_as_small_integers():
    # positions as uint8 (grid cells): differences and the box's min + max must not wrap around at 256
    pts = np.array([[x, y] for y in (10, 60) for x in (100, 150, 200)], dtype=np.uint8)
    g = detect_grid(pts)
    assert g.is_grid and g.ix.tolist() == [0, 1, 2, 0, 1, 2] and g.iy.tolist() == [0, 0, 0, 1, 1, 1]
    assert centre_place(pts) == 1  # box centre (150, 35): places 1 and 4 are 25 away, the first wins


# -- issue 17, second pass: the survivors of the full mutmut run on 1a4361e ------------------------

def test_local_optima_grid_border_of_a_negative_map():
    # outside the map is nothing, not 0: the corner −1 beats its three neighbours −2, −3, −4
    got = local_optima_grid(np.array([[-1.0, -2.0], [-3.0, -4.0]]))
    assert got.tolist() == [[True, False], [False, False]]


def test_neighbours_index_as_documented_when_there_are_none():
    f = np.array([5.0, 6.0])
    # one point: no neighbour; indices[indptr[0]:indptr[1]] is an empty index into the values
    indptr, indices = delaunay_neighbours(np.array([[1.0, 2.0]]))
    assert f[indices[indptr[0]:indptr[1]]].tolist() == []
    # two cells far apart on a grid: neither has a neighbour
    indptr, indices = grid_neighbours(np.array([0, 5]), np.array([0, 5]))
    assert indptr.tolist() == [0, 0, 0] and f[indices].tolist() == []


def test_collinear_neighbours_follow_the_line_not_the_input_order():
    # on the vertical line x = 5, in the input order y = 0, 1, −1: along the line −1 (2), 0 (0), 1 (1)
    pts = np.array([[5.0, 0.0], [5.0, 1.0], [5.0, -1.0]])
    assert _lists(delaunay_neighbours(pts)) == [[1, 2], [0], [0]]


def test_steepest_ascent_of_an_unsigned_integer_map():
    # uint8 familiarity is compared as numbers: a fall from 5 to 3 is no rise (a uint8 difference wraps to 254)
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    chain = (np.array([0, 1, 3, 4]), np.array([1, 0, 2, 1]))
    v = steepest_ascent_vectors(pts, np.array([5, 3, 9], dtype=np.uint8), chain)
    # 0: only 1 (lower) → none; 1: 0 rises 2, 2 rises 6 → +x; 2 is the top
    np.testing.assert_allclose(v, [[0, 0], [1, 0], [0, 0]])


def _named_dataset(path, rows):
    """rows = [(place, x, y, heading)]; tiny uniform frames."""
    from famcli.camera import Camera
    from famcli.dataset import Dataset, DatasetWriter

    with DatasetWriter(path, camera=Camera(4, 3, 90.0)) as w:
        for k, (place, x, y, h) in enumerate(rows):
            w.add(np.full((3, 4, 3), 5 * k, np.uint8), sequence="s", x=x, y=y, z=1.0, heading_deg=h, place=place)
    return Dataset.read(path)


def test_translation_views_place_keys(tmp_path):
    from famcli.analysis.translation import translation_views

    # a frame with no place name is no place; a place without a position (first) is skipped, not the end
    ds = _named_dataset(tmp_path / "a", [("nopos", np.nan, 0.0, 0.0), ("", 3.0, 3.0, 0.0),
                                         ("a", 0.0, 0.0, 0.0), ("b", 1.0, 0.0, 0.0)])
    places, frames, pts, _, _, missing = translation_views(ds)
    assert places == ["a", "b"] and frames.tolist() == [2, 3] and missing == []
    # no place names at all: places are positions to the millimetre
    ds = _named_dataset(tmp_path / "b", [("", 0.0, 0.0, 0.0), ("", 1.25, 0.5, 0.0)])
    assert translation_views(ds)[0] == ["x0.000_y0.000", "x1.250_y0.500"]


def test_translation_views_heading_choice(tmp_path):
    from famcli.analysis.translation import translation_views

    # given heading 90°: place "far" (first) faces 180° and is missing; place "a" has a frame without a
    # heading (never chosen) before its 92° frame
    ds = _named_dataset(tmp_path / "a", [("far", 0.0, 1.0, 180.0), ("a", 0.0, 0.0, np.nan), ("a", 0.0, 0.0, 92.0),
                                         ("b", 1.0, 0.0, 85.0)])
    places, frames, _, heads, heading, missing = translation_views(ds, heading_deg=90.0)
    assert places == ["a", "b"] and frames.tolist() == [2, 3] and missing == ["far"]
    np.testing.assert_array_equal(heads, [92.0, 85.0])


def test_translation_views_heading_spread_message_and_default_tolerance(tmp_path):
    from famcli.analysis.translation import translation_views
    from famcli.infra.errors import InputError

    # nine headings 20° apart: the message lists the first eight
    ds = _named_dataset(tmp_path / "a", [(f"p{k}", float(k), 0.0, 20.0 * k) for k in range(9)])
    with pytest.raises(InputError) as err:
        translation_views(ds)
    assert "frames face several headings (0, 20, 40, 60, 80, 100, 120, 140°…)" in str(err.value)
    # the default tolerance is 10°: a spread of 10.5° is two headings
    ds = _named_dataset(tmp_path / "b", [("a", 0.0, 0.0, 0.0), ("b", 1.0, 0.0, 10.5)])
    with pytest.raises(InputError, match="several headings"):
        translation_views(ds)


@pytest.mark.parametrize("n_places, shown", [(30, ""), (31, " …")])
def test_translation_maps_lists_thirty_places_for_an_unknown_reference(tmp_path, n_places, shown):
    from famcli.analysis.translation import translation_maps
    from famcli.infra.errors import ParameterError
    from famcli.model import ModelSpec, build_model

    ds = _named_dataset(tmp_path / "a", [(f"p{k}", float(k), 0.0, 0.0) for k in range(n_places)])
    model = build_model(ModelSpec("raw", "perfect", representation_params={"size": (4, 3)}))
    with pytest.raises(ParameterError) as err:
        translation_maps(ds, {"raw": model}, reference="nowhere")
    assert f"(places: {', '.join(f'p{k}' for k in range(30))}{shown})" in str(err.value)


def test_translation_maps_time_themselves(tmp_path):
    import time

    from famcli.analysis.translation import translation_maps
    from famcli.model import ModelSpec, build_model

    ds = _named_dataset(tmp_path / "a", [("a", 0.0, 0.0, 0.0), ("b", 1.0, 0.0, 0.0), ("c", 0.3, 0.8, 0.0)])
    model = build_model(ModelSpec("raw", "perfect", representation_params={"size": (4, 3)}))
    t0 = time.perf_counter()
    res = translation_maps(ds, {"raw": model})
    elapsed = time.perf_counter() - t0
    assert 0.0 <= res.timings_s["maps"] <= elapsed
