"""``famcli analyze rotation | translation`` end to end on views cut from real panoramas, and bad input."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

import reference as ref
from analysis_data import ROTATION_PANORAMAS, write_rotation_dataset, write_translation_dataset
from conftest import assert_user_error
from famcli.analysis.rotation import basin_of_attraction, circular_correlation, peak_ratio
from famcli.camera import Camera
from famcli.dataset import Dataset, DatasetWriter
from famcli.features.base import make_representation, representation_names

N_HEADINGS = 72
TRAINED_BIN = 36  # 180° at 5° steps


@pytest.fixture(scope="module")
def panoramas(shared):
    return [shared(f"polyhaven-hdri/{name}") for name in ROTATION_PANORAMAS]


@pytest.fixture(scope="module")
def rot_dataset(panoramas, tmp_path_factory):
    return write_rotation_dataset(tmp_path_factory.mktemp("rot") / "rot", panoramas)


@pytest.fixture(scope="module")
def gappy_dataset(panoramas, tmp_path_factory):
    # place p02's turn stops at 295°: 300..355° are missing (300° of 360°)
    return write_rotation_dataset(tmp_path_factory.mktemp("gap") / "gap", panoramas, drop={"p02": (300, 355)})


@pytest.fixture(scope="module")
def textons_npz(rot_dataset, tmp_path_factory):
    from famcli.features.textons import TextonDictionary

    ds = Dataset.read(rot_dataset)
    images = np.concatenate([im for _, im in ds.iter_images(range(0, len(ds), 12))])
    path = tmp_path_factory.mktemp("tx") / "textons.npz"
    TextonDictionary(patches_per_image=300, n_init=1, random_state=1).fit(images).save(path)
    return path


@pytest.fixture(scope="module")
def rot_run(rot_dataset, textons_npz, tmp_path_factory):
    from conftest import run_cli

    out = tmp_path_factory.mktemp("rotout") / "out"
    res = run_cli("analyze", "rotation", rot_dataset, "-o", out, "--representations", "raw,textons,hsv",
                  "--textons", textons_npz, "--smoothing-spans", "0,10,15,30,70")
    assert res.exit_code == 0, res.stderr
    return out


@pytest.fixture(scope="module")
def rot_reference_curves(rot_dataset, textons_npz):
    """Per representation, per place: −SSD (eq. 1) curves computed here from the frames."""
    reps = {"raw": make_representation("raw", size=(64, 36)),
            "textons": make_representation("textons", dictionary=textons_npz),
            "hsv": make_representation("hsv")}
    return {name: _independent_curves(rot_dataset, rep) for name, rep in reps.items()}


@pytest.fixture(scope="module")
def tr_dataset(shared, tmp_path_factory):
    return write_translation_dataset(tmp_path_factory.mktemp("tr") / "tr", shared("polyhaven-hdri/lebombo_1k.hdr"))


def _independent_curves(dataset_path: Path, rep) -> dict[str, np.ndarray]:
    """−SSD (thesis eq. 1) against the 180° frame, per place, in float64 straight from the frames."""
    ds = Dataset.read(dataset_path)
    out = {}
    for place in ds.places():
        sel = ds.frames[ds.frames["place"] == place].sort_values("heading_deg")
        imgs = np.stack([ds.read_image(int(i)) for i in sel.index])
        out[place] = ref.neg_ssd(rep.encode(imgs), rep.encode(imgs[TRAINED_BIN:TRAINED_BIN + 1]))
    return out


def _png_ok(path: Path, size: tuple[int, int], red: bool = True) -> None:
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert (img.shape[1], img.shape[0]) == size
    assert img.std() > 5
    colours = np.unique(img.reshape(-1, 3).astype(np.int64) @ np.array([65536, 256, 1]))
    assert len(colours) > 20
    # the thesis's colours are drawn: some strongly red pixels (±2σ / BoA bounds / optima)
    if red:
        b, g, r = img[..., 0].astype(int), img[..., 1].astype(int), img[..., 2].astype(int)
        assert np.count_nonzero((r > 200) & (g < 80) & (b < 80)) > 20


# --------------------------------------------------------------------------- rotation end to end

def _check_table_against_reference(table: pd.DataFrame, summary: dict, curves_by_rep: dict) -> None:
    """Every per-place metric and every table cell against tests/reference.py (no famcli metric code)."""
    table = table.set_index("metric")
    for rep, curves in curves_by_rep.items():
        boas, prs, ccs = [], [], []
        for place, F in curves.items():
            got = summary["per_place"][rep][place]
            frac, left, right, peak = ref.boa_walk(F, TRAINED_BIN)
            assert got["boa_pct"] == pytest.approx(100 * frac), (rep, place)
            assert (got["boa_left_deg"], got["boa_right_deg"], got["peak_deg"]) == (5 * left, 5 * right, 5 * peak)
            assert got["peak_ratio"] == pytest.approx(ref.peak_ratio(F), rel=1e-4)
            assert got["correlation"] == pytest.approx(ref.neighbour_correlation(F), rel=1e-4)
            boas.append(100 * frac); prs.append(ref.peak_ratio(F)); ccs.append(ref.neighbour_correlation(F))
        col = table[rep]
        assert col["BoA average [%]"] == pytest.approx(ref.mean(boas))
        assert col["BoA std. dev. [%]"] == pytest.approx(ref.sample_sd(boas))  # MATLAB std: n − 1
        assert col["Peak ratio average"] == pytest.approx(ref.mean(prs), rel=1e-4)
        assert col["Peak ratio std. dev."] == pytest.approx(ref.sample_sd(prs), rel=1e-3)
        assert col["Correlation coefficient average"] == pytest.approx(ref.mean(ccs), rel=1e-4)
        assert col["Correlation coefficient std. dev."] == pytest.approx(ref.sample_sd(ccs), rel=1e-3)
        assert col["Places"] == len(curves)
        assert summary["table"][rep]["boa_std_pct"] == pytest.approx(ref.sample_sd(boas))


def test_rotation_table_matches_independent_perfect_memory_curves(rot_run, rot_dataset, rot_reference_curves):
    table = pd.read_csv(rot_run / "table.csv")
    assert list(table.columns) == ["metric", "raw", "textons", "hsv"]
    assert table["metric"].tolist() == [
        "BoA average [%]", "BoA std. dev. [%]", "Peak ratio average", "Peak ratio std. dev.",
        "Correlation coefficient average", "Correlation coefficient std. dev.", "Places"]
    summary = json.loads((rot_run / "summary.json").read_text())
    assert summary["places_analysed"] == ["p00", "p01", "p02"] and summary["places_skipped"] == {}
    _check_table_against_reference(table, summary, rot_reference_curves)
    # the fixture tells the statistics apart (by more than the tolerances above): mean ≠ median,
    # n − 1 ≠ n, so either slip would show
    for rep, curves in rot_reference_curves.items():
        ccs = [ref.neighbour_correlation(F) for F in curves.values()]
        prs = [ref.peak_ratio(F) for F in curves.values()]
        assert abs(ref.mean(ccs) - float(np.median(ccs))) > 2e-4 * abs(ref.mean(ccs)), rep
        assert abs(ref.sample_sd(prs) - float(np.std(prs))) > 2e-3 * ref.sample_sd(prs), rep
        for place in curves:  # the trained heading itself is the peak
            assert summary["per_place"][rep][place]["peak_deg"] == 180.0


def test_rotation_curves_csv_and_smoothing_sweep(rot_run, rot_reference_curves):
    c = pd.read_csv(rot_run / "curves.csv")
    assert len(c) == 3 * 3 * 5 * N_HEADINGS  # places × representations × spans × headings
    assert set(c["smoothing_span_deg"]) == {0, 10, 15, 30, 70}
    summary = json.loads((rot_run / "summary.json").read_text())
    differs = 0
    for rep, curves in rot_reference_curves.items():
        for place, F in curves.items():
            for span in (0, 10, 15, 30, 70):
                sub = c[(c.representation == rep) & (c.smoothing_span_deg == span) & (c.place == place)]
                sub = sub.sort_values("heading_deg")
                np.testing.assert_allclose(sub["heading_deg"], np.arange(72) * 5.0)
                assert sub["trained"].tolist() == [h == 180 for h in sub["heading_deg"]]
                smooth = ref.moving_average(F, span, 5.0)
                np.testing.assert_allclose(sub["familiarity"], smooth, rtol=1e-4, atol=1e-4 * np.abs(F).max())
                # the sweep's BoA is the walk on the smoothed curve (not on the unsmoothed one)
                expect = 100 * ref.boa_walk(smooth, TRAINED_BIN)[0]
                assert summary["per_place"][rep][place]["boa_pct_by_span"][f"{span:g}"] == pytest.approx(expect)
                differs += expect != pytest.approx(100 * ref.boa_walk(F, TRAINED_BIN)[0])
        for span in (0, 10, 15, 30, 70):
            by_place = [100 * ref.boa_walk(ref.moving_average(F, span, 5.0), TRAINED_BIN)[0] for F in curves.values()]
            assert summary["boa_mean_pct_by_span_deg"][rep][f"{span:g}"] == pytest.approx(ref.mean(by_place))
    assert differs >= 10  # smoothing widens the basins: using the unsmoothed curve would show
    assert summary["thesis_table_iii_cyberzoo"]["raw"]["boa_mean_pct"] == 9.13


def test_rotation_figures_and_run_json(rot_run, rot_dataset, textons_npz):
    _png_ok(rot_run / "fig16-mean-curves.png", (700, 720))
    _png_ok(rot_run / "fig06-single-place.png", (700, 660))
    _png_ok(rot_run / "fig11-smoothed-curves.png", (700, 660), red=False)
    img = cv2.imread(str(rot_run / "fig10-boa-vs-smoothing.png"))
    assert img.shape[:2] == (350, 600) and img.std() > 5
    run = json.loads((rot_run / "run.json").read_text())
    assert run["inputs"]["dataset"]["path"] == str(rot_dataset)
    assert len(run["inputs"]["dataset"]["sha256"]) == 64
    assert len(run["inputs"]["textons"]["sha256"]) == 64
    assert run["parameters"]["representations"]["raw"]["size"] == [64, 36]
    assert run["parameters"]["step_deg"] == 5.0 and run["parameters"]["memory"] == "perfect"
    assert run["timings_s"]["total"] > 0
    md = (rot_run / "table.md").read_text()
    assert "| BoA average [%] |" in md and "9.13" in md


def test_rotation_skips_a_short_turn_and_strict_refuses(gappy_dataset, tmp_path, cli):
    out = tmp_path / "out"
    res = cli("analyze", "rotation", gappy_dataset, "-o", out, "--representations", "raw")
    assert res.exit_code == 0, res.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["places_analysed"] == ["p00", "p01"]
    assert "300° of 360°" in summary["places_skipped"]["p02"]
    assert "p02" in res.stderr
    assert pd.read_csv(out / "table.csv").set_index("metric")["raw"]["Places"] == 2
    strict = tmp_path / "strict"
    res = cli("analyze", "rotation", gappy_dataset, "-o", strict, "--representations", "raw", "--strict")
    assert_user_error(res, "p02", "300° of 360°")
    assert not strict.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".strict")]


def test_rotation_trained_heading_option(rot_dataset, tmp_path, cli):
    out = tmp_path / "out"
    res = cli("analyze", "rotation", rot_dataset, "-o", out, "--representations", "hsv", "--trained-heading", "92")
    assert res.exit_code == 0, res.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["trained_heading_deg"] == 90.0  # the grid heading nearest 92°
    c = pd.read_csv(out / "curves.csv")
    assert c[c.trained]["heading_deg"].unique().tolist() == [90.0]
    assert all(s["per_place"]["hsv"][p]["peak_deg"] == 90.0 for p in s["places_analysed"])


def test_rotation_parallel_places_give_the_same_table(rot_dataset, tmp_path, cli):
    a, b = tmp_path / "a", tmp_path / "b"
    assert cli("analyze", "rotation", rot_dataset, "-o", a, "--representations", "raw").exit_code == 0
    assert cli("analyze", "rotation", rot_dataset, "-o", b, "--representations", "raw", "--jobs", "2").exit_code == 0
    assert (a / "table.csv").read_text() == (b / "table.csv").read_text()


def test_rotation_trains_textons_when_none_given(rot_dataset, tmp_path, cli):
    out = tmp_path / "out"
    res = cli("analyze", "rotation", rot_dataset, "-o", out, "--representations", "textons", "--seed", "3",
              "--patches-per-image", "400")
    assert res.exit_code == 0, res.stderr
    assert "trained a texton dictionary" in res.stderr and "seed 3" in res.stderr
    run = json.loads((out / "run.json").read_text())
    assert run["notes"]["textons"]["seed"] == 3
    assert run["notes"]["textons"]["dictionary"] == "fallback"
    assert run["parameters"]["representations"]["textons"]["patches_per_image"] == 400


# --------------------------------------------------------------------------- rotation bad input

def _no_leftovers(folder: Path, name: str) -> None:
    assert not (folder / name).exists()
    assert not [p for p in folder.iterdir() if p.name.startswith(f".{name}")]


def test_rotation_dataset_without_places_or_headings(tmp_path, cli):
    img = np.full((36, 64, 3), 100, np.uint8)
    img[:, :32] = 30
    noplace = tmp_path / "noplace"
    with DatasetWriter(noplace) as w:
        for h in range(0, 360, 5):
            w.add(img, sequence="s", heading_deg=h)
    res = cli("analyze", "rotation", noplace, "-o", tmp_path / "out", "--representations", "raw")
    assert_user_error(res, "no frame has a place", "place and heading_deg")
    _no_leftovers(tmp_path, "out")
    nohead = tmp_path / "nohead"
    with DatasetWriter(nohead) as w:
        for k in range(10):
            w.add(img, sequence="s", place="a")
    res = cli("analyze", "rotation", nohead, "-o", tmp_path / "out", "--representations", "raw")
    assert_user_error(res, "no frame has a heading", "place and heading_deg")
    _no_leftovers(tmp_path, "out")


def test_rotation_no_usable_place(panoramas, tmp_path, cli):
    ds = write_rotation_dataset(tmp_path / "short", panoramas[:1], drop={"p00": (0, 90)})
    res = cli("analyze", "rotation", ds, "-o", tmp_path / "out", "--representations", "raw")
    assert_user_error(res, "no place has a complete turn", "p00", "265° of 360°")
    _no_leftovers(tmp_path, "out")


def test_unknown_representation_lists_known(rot_dataset, tmp_path, cli):
    for command in ("rotation", "translation"):
        res = cli("analyze", command, rot_dataset, "-o", tmp_path / "out", "--representations", "raw,sift")
        assert_user_error(res, "'sift'", ", ".join(representation_names()))
        _no_leftovers(tmp_path, "out")


def test_existing_output_needs_overwrite(rot_dataset, tmp_path, cli):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    res = cli("analyze", "rotation", rot_dataset, "-o", out, "--representations", "hsv")
    assert_user_error(res, "already exists", "--overwrite")
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    res = cli("analyze", "rotation", rot_dataset, "-o", out, "--representations", "hsv", "--overwrite")
    assert res.exit_code == 0, res.stderr
    assert (out / "table.csv").is_file() and not (out / "keep.txt").exists()


def test_bad_options(rot_dataset, tmp_path, cli):
    res = cli("analyze", "rotation", rot_dataset, "-o", tmp_path / "o1", "--representations", "textons",
              "--textons", tmp_path / "missing.npz")
    assert_user_error(res, "missing.npz")
    res = cli("analyze", "rotation", rot_dataset, "-o", tmp_path / "o2", "--step", "7")
    assert_user_error(res, "7°", "divide 360°")
    res = cli("analyze", "rotation", rot_dataset, "-o", tmp_path / "o3", "--smoothing-spans", "0,ten")
    assert_user_error(res, "--smoothing-spans")
    res = cli("analyze", "rotation", tmp_path / "nowhere", "-o", tmp_path / "o4")
    assert_user_error(res, "nowhere")
    for name in ("o1", "o2", "o3", "o4"):
        _no_leftovers(tmp_path, name)


# --------------------------------------------------------------------------- translation

def test_translation_map_and_optima(tr_dataset, tmp_path, cli):
    out = tmp_path / "out"
    res = cli("analyze", "translation", tr_dataset, "-o", out, "--representations", "raw,hsv")
    assert res.exit_code == 0, res.stderr
    m = pd.read_csv(out / "map.csv")
    assert len(m) == 49 * 2
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reference"] == "g33"  # the centre of the 7×7 grid
    assert summary["layout"]["grid"] and summary["layout"]["nx"] == 7
    assert summary["heading_deg"] == pytest.approx(90.0)
    # independent: −SSD of raw 64×36 vectors against the centre view, on the 7×7 grid
    ds = Dataset.read(tr_dataset)
    X = make_representation("raw", size=(64, 36)).encode(np.stack([ds.read_image(i) for i in range(49)]))
    F = ref.neg_ssd(X, X[24])
    raw = m[m.representation == "raw"].set_index("place").loc[ds.frames["place"]]
    np.testing.assert_allclose(raw["familiarity"], F, rtol=1e-4, atol=1e-3)
    ix = np.round((ds.frames["x"].to_numpy() + 1.5) / 0.5).astype(int)
    iy = np.round((ds.frames["y"].to_numpy() + 1.5) / 0.5).astype(int)
    expect = sum(ref.local_optima(F, ref.grid_neighbour_lists(ix, iy)))
    assert summary["local_optima"]["raw"] == expect
    assert raw["local_optimum"].sum() == expect and bool(raw.loc["g33", "local_optimum"])
    table = pd.read_csv(out / "table.csv")
    assert table["metric"].tolist() == ["Number of local optima"]
    assert table["raw"].tolist() == [expect]
    # arrows: the steepest slope over the 8-neighbourhood, by the reference loop
    nbrs = ref.grid_neighbour_lists(ix, iy)
    expect_arrows = ref.steepest_ascent(ds.frames[["x", "y"]].to_numpy(float), F, nbrs)
    np.testing.assert_allclose(raw[["ascent_dx_m", "ascent_dy_m"]].to_numpy(), expect_arrows, atol=1e-9)
    assert raw["local_optimum"].tolist() == ref.local_optima(F, nbrs)
    _png_ok(out / "fig17-familiarity-maps.png", (840, 400))
    run = json.loads((out / "run.json").read_text())
    assert len(run["inputs"]["dataset"]["sha256"]) == 64


def _grey(level: int) -> np.ndarray:
    return np.full((36, 64, 3), level, np.uint8)


def test_translation_arrows_follow_slope_not_rise(tmp_path, cli):
    """Uniform grey views: raw −SSD is −64·36·((v − v_ref)/255)², so the map is known by hand.

    The grid is 1 m along x and 1 m along y; the reference (centre, grey 128) is the diagonal
    neighbour of the corner (0, 0). From (0, 0) the rise to the centre is 2500 units (grey 78:
    50² → 0) over √2 m = 1768 per metre; the rise to (1, 0) (grey 106: 50² → 22²) is only 2016 but
    over 1 m: the steepest ascent is (1, 0) although the diagonal rises more.
    """
    greys = {(0, 0): 78, (1, 0): 106, (2, 0): 60, (0, 1): 60, (1, 1): 128, (2, 1): 100,
             (0, 2): 30, (1, 2): 90, (2, 2): 120}
    ds = tmp_path / "grey"
    with DatasetWriter(ds, camera=Camera(64, 36, 90.0)) as w:
        for (cx, cy), g in greys.items():
            w.add(_grey(g), sequence="grid", x=float(cx), y=float(cy), z=1.0, heading_deg=0.0, place=f"c{cx}{cy}")
    out = tmp_path / "out"
    res = cli("analyze", "translation", ds, "-o", out, "--representations", "raw")
    assert res.exit_code == 0, res.stderr
    m = pd.read_csv(out / "map.csv").set_index("place")
    unit = 64 * 36 / 255**2
    for (cx, cy), g in greys.items():
        assert m.loc[f"c{cx}{cy}", "familiarity"] == pytest.approx(-unit * (g - 128) ** 2, rel=1e-5, abs=1e-9)
    corner = m.loc["c00"]
    assert (corner.ascent_dx_m, corner.ascent_dy_m) == (1.0, 0.0)  # slope wins; the rise would pick (1, 1)
    # the whole field against the reference loop
    cells = list(greys)
    F = [-unit * (greys[c] - 128) ** 2 for c in cells]
    nbrs = ref.grid_neighbour_lists([c[0] for c in cells], [c[1] for c in cells])
    arrows = ref.steepest_ascent(np.array(cells, float), F, nbrs)
    got = m.loc[[f"c{cx}{cy}" for cx, cy in cells], ["ascent_dx_m", "ascent_dy_m"]].to_numpy()
    np.testing.assert_allclose(got, arrows, atol=1e-12)
    assert m.loc[[f"c{cx}{cy}" for cx, cy in cells], "local_optimum"].tolist() == ref.local_optima(F, nbrs)
    assert json.loads((out / "summary.json").read_text())["local_optima"]["raw"] == 1  # only the centre


def test_translation_scattered_places(panoramas, tmp_path, cli):
    # rotation places lie on a line: scattered (not a 2-D grid); one view each at 90°
    ds = write_rotation_dataset(tmp_path / "line", panoramas, step_deg=90.0)
    out = tmp_path / "out"
    res = cli("analyze", "translation", ds, "-o", out, "--representations", "raw", "--heading", "90",
              "--reference", "p00")
    assert res.exit_code == 0, res.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["layout"]["grid"] is False and s["places"] == 3 and s["reference"] == "p00"
    m = pd.read_csv(out / "map.csv").set_index("place")
    f = m["familiarity"]
    # neighbours along the line: p00–p01–p02
    expect = [f["p00"] > f["p01"], f["p01"] > max(f["p00"], f["p02"]), f["p02"] > f["p01"]]
    assert m["local_optimum"].tolist() == expect


def test_translation_bad_reference_lists_places(tr_dataset, tmp_path, cli):
    res = cli("analyze", "translation", tr_dataset, "-o", tmp_path / "out", "--representations", "raw",
              "--reference", "g99")
    assert_user_error(res, "'g99'", "g00, g01")
    _no_leftovers(tmp_path, "out")


def test_translation_needs_positions_and_one_heading(rot_dataset, tmp_path, cli):
    img = np.full((36, 64, 3), 90, np.uint8)
    nopos = tmp_path / "nopos"
    with DatasetWriter(nopos) as w:
        for k in range(4):
            w.add(img, sequence="s", heading_deg=0, place=f"p{k}")
    res = cli("analyze", "translation", nopos, "-o", tmp_path / "out", "--representations", "raw")
    assert_user_error(res, "no frame has a position", "x and y")
    _no_leftovers(tmp_path, "out")
    # the rotation dataset faces every heading: --heading is needed
    res = cli("analyze", "translation", rot_dataset, "-o", tmp_path / "out", "--representations", "raw")
    assert_user_error(res, "several headings", "choose one")
    _no_leftovers(tmp_path, "out")


def test_rotation_with_infomax_memory(rot_dataset, tmp_path, cli):
    out = tmp_path / "out"
    res = cli("analyze", "rotation", rot_dataset, "-o", out, "--representations", "raw", "--raw-size", "16x12",
              "--memory", "infomax", "--seed", "4")
    assert res.exit_code == 0, res.stderr
    ds = Dataset.read(rot_dataset)
    rep = make_representation("raw", size=(16, 12))  # the thesis's Infomax input: 192 values
    c = pd.read_csv(out / "curves.csv")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["memory"] == "infomax"
    for place in ds.places():
        sel = ds.frames[ds.frames["place"] == place].sort_values("heading_deg")
        X = rep.encode(np.stack([ds.read_image(int(i)) for i in sel.index]))
        # the thesis's eq. 4 loop (M = 200, 500 epochs, η = 1e-3), written out in tests/reference.py
        F = ref.infomax_scores(X[TRAINED_BIN:TRAINED_BIN + 1], X, seed=4)
        got = c[(c.place == place) & (c.smoothing_span_deg == 0)].sort_values("heading_deg")["familiarity"]
        np.testing.assert_allclose(got, F, rtol=1e-5, atol=1e-6)
        assert summary["per_place"]["raw"][place]["boa_pct"] == pytest.approx(100 * ref.boa_walk(F, TRAINED_BIN)[0])


# --------------------------------------------------------------------------- results as DataFrames (issue 16, item 8)

def test_rotation_metrics_to_frame_equals_places_csv(rot_run, rot_reference_curves):
    """A notebook's metrics (from the run's own curves.csv) as a DataFrame equal the places.csv the CLI wrote,
    and every BoA, bound, peak ratio and correlation in it equals tests/reference.py on independent curves."""
    from famcli.analysis.rotation import rotation_metrics
    from famcli.report import read_rotation_curves

    written = pd.read_csv(rot_run / "places.csv")
    frame = rotation_metrics(read_rotation_curves(rot_run), [0, 10, 15, 30, 70]).to_frame()
    assert list(frame.columns) == list(written.columns) == [
        "place", "representation", "boa_pct", "boa_left_deg", "boa_right_deg", "peak_deg", "peak_ratio", "correlation",
        "boa_pct_span_0_deg", "boa_pct_span_10_deg", "boa_pct_span_15_deg", "boa_pct_span_30_deg", "boa_pct_span_70_deg"]
    pd.testing.assert_frame_equal(frame, written, check_dtype=False, rtol=1e-6)
    assert len(frame) == 3 * 3
    for row in frame.itertuples():
        F = rot_reference_curves[row.representation][row.place]
        frac, left, right, peak = ref.boa_walk(F, TRAINED_BIN)
        assert row.boa_pct == pytest.approx(100 * frac) and row.boa_pct_span_0_deg == row.boa_pct
        assert (row.boa_left_deg, row.boa_right_deg, row.peak_deg) == (5 * left, 5 * right, 5 * peak)
        assert row.peak_ratio == pytest.approx(ref.peak_ratio(F), rel=1e-4)
        assert row.correlation == pytest.approx(ref.neighbour_correlation(F), rel=1e-4)
        smoothed = ref.moving_average(F, 30, 5)
        assert row.boa_pct_span_30_deg == pytest.approx(100 * ref.boa_walk(smoothed, TRAINED_BIN)[0])


def test_translation_result_to_frame_equals_map_csv(tr_dataset, tmp_path, cli):
    from famcli.analysis import build_models
    from famcli.analysis.translation import translation_maps

    out = tmp_path / "out"
    assert cli("analyze", "translation", tr_dataset, "-o", out, "--representations", "raw").exit_code == 0
    ds = Dataset.read(tr_dataset)
    models, _ = build_models(["raw"], ds)
    result = translation_maps(ds, models)
    written = pd.read_csv(out / "map.csv")
    pd.testing.assert_frame_equal(result.to_frame(ds), written, check_dtype=False, rtol=1e-6)
    bare = result.to_frame()  # without the dataset: the same, less the file names
    assert list(bare.columns) == [c for c in written.columns if c != "file"]
    # familiarity by hand: −SSD of raw 64×36 vectors against the centre place g33 (index 24)
    X = make_representation("raw", size=(64, 36)).encode(np.stack([ds.read_image(i) for i in range(49)]))
    by_place = bare.set_index("place").loc[ds.frames["place"]]
    np.testing.assert_allclose(by_place["familiarity"], ref.neg_ssd(X, X[24]), rtol=1e-4, atol=1e-3)
    assert by_place["reference"].sum() == 1 and bool(by_place.loc["g33", "reference"])


# --------------------------------------------------------------------------- figures (issue 16, item 7)

def _grey_grid(root: Path) -> Path:
    with DatasetWriter(root, camera=Camera(64, 36, 90.0)) as w:
        for cx in range(3):
            for cy in range(3):
                w.add(_grey(40 + 20 * (cx + 3 * cy)), sequence="grid", x=float(cx), y=float(cy), z=1.0,
                      heading_deg=0.0, place=f"c{cx}{cy}")
    return root


def test_figure_format_and_dpi(tmp_path, cli):
    """--figure-format writes SVG or PDF files (names end in the format, no PNG left); --dpi sets the pixels:
    the map is 4.2 × 4.0 inches per representation, so 50 dpi gives 210 × 200 pixels."""
    ds = _grey_grid(tmp_path / "grey")
    for fmt, magic in (("svg", b"<?xml"), ("pdf", b"%PDF-")):
        out = tmp_path / fmt
        res = cli("analyze", "translation", ds, "-o", out, "--representations", "raw", "--figure-format", fmt)
        assert res.exit_code == 0, res.stderr
        assert not list(out.glob("*.png"))
        assert (out / f"fig17-familiarity-maps.{fmt}").read_bytes().startswith(magic)
    svg = (tmp_path / "svg" / "fig17-familiarity-maps.svg").read_text()
    assert "<svg" in svg and "local optimum" in svg.replace("_", " ")  # text drawn as text (svg.fonttype none) or paths
    out = tmp_path / "dpi"
    assert cli("analyze", "translation", ds, "-o", out, "--representations", "raw", "--dpi", "50").exit_code == 0
    img = cv2.imread(str(out / "fig17-familiarity-maps.png"))
    assert (img.shape[1], img.shape[0]) == (210, 200)
    assert_user_error(cli("analyze", "translation", ds, "-o", tmp_path / "bad", "--figure-format", "jpg"),
                      "--figure-format", "jpg")


def test_plot_functions_draw_into_given_axes():
    """A notebook passes its own axes: the curve drawn is the data given, and the figure returned is the axes'."""
    from matplotlib.figure import Figure

    from famcli.report.figures import plot_boa_vs_smoothing, plot_mean_curves

    fig = Figure()
    ax = fig.subplots()
    assert plot_boa_vs_smoothing([0, 10, 30], {"raw": [40.0, 55.0, 50.0]}, ax=ax) is fig
    np.testing.assert_array_equal(ax.lines[0].get_xydata(), [[0, 40.0], [10, 55.0], [30, 50.0]])
    # Fig. 16 scales the mean over places to 0..1: places (0, 2) and (2, 4) at two headings → mean (1, 3) → (0, 1)
    fig2 = Figure()
    axes = fig2.subplots(2, 1)
    curves = {"raw": np.array([[0.0, 2.0], [2.0, 4.0]]), "hsv": np.array([[1.0, 1.0], [1.0, 1.0]])}
    assert plot_mean_curves(np.array([0.0, 180.0]), curves, ax=axes) is fig2
    average = [l for l in axes[0].lines if l.get_label() == "average"][0]
    np.testing.assert_allclose(average.get_ydata(), [0.0, 1.0, 0.0])  # the circle closed at 360°
    with pytest.raises(ValueError, match="2 panel"):
        plot_mean_curves(np.array([0.0, 180.0]), curves, ax=axes[0])
