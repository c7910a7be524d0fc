"""``famcli build-memory`` and ``famcli score`` on datasets made from the real panoramas and BoB databases."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pandas as pd
import pytest
from conftest import assert_user_error

from famcli.dataset import DatasetWriter, read_image
from famcli.memory import Infomax, PerfectMemory, load_memory, save_memory
from famcli.sources.panorama import read_panorama

PANOS = ("polyhaven-hdri/lebombo_1k.hdr", "polyhaven-hdri/studio_small_03_1k.hdr")


@pytest.fixture(scope="module")
def arena(tmp_path_factory, shared):
    """Rotation at two real places: 64×36 views every 20° cut from two Poly Haven panoramas."""
    from conftest import run_cli

    out = tmp_path_factory.mktemp("arena") / "arena"
    r = run_cli("--quiet", "extract", "panorama", *[shared(p) for p in PANOS], "-o", out, "--step", "20",
                "--size", "64x36")
    assert r.exit_code == 0, r.stderr
    return out


def _gray_vectors(root, files, crop_cols=None, size=None):
    """Raw vectors worked out directly with OpenCV: grey, optional column band, INTER_AREA, /255."""
    out = []
    for f in files:
        g = cv2.cvtColor(cv2.imread(str(root / f), cv2.IMREAD_COLOR), cv2.COLOR_BGR2GRAY)
        if crop_cols is not None:
            g = g[:, crop_cols[0] : crop_cols[1]]
        if size is not None:
            g = cv2.resize(g, size, interpolation=cv2.INTER_AREA)
        out.append(g.astype(np.float64).ravel() / 255.0)
    return np.array(out)


def test_perfect_raw_memory_and_scores_match_direct_computation(arena, tmp_path, cli):
    frames = pd.read_csv(arena / "frames.csv", keep_default_na=False)
    place = frames["place"].iloc[0]
    mem_path = tmp_path / "m.npz"
    r = cli("--quiet", "build-memory", arena, "-o", mem_path, "--representation", "raw", "--raw-size", "64x36",
            "--place", place, "--every", "2")
    assert r.exit_code == 0, r.stderr
    stored_files = frames[frames["place"] == place]["file"].tolist()[::2]
    mem = load_memory(mem_path)
    assert isinstance(mem, PerfectMemory) and mem.representation == {"name": "raw", "size": [64, 36]}
    V = _gray_vectors(arena, stored_files)
    np.testing.assert_allclose(mem.vectors_, V, atol=1e-6)
    assert mem.metadata["stored_frames"]["file"] == stored_files

    out = tmp_path / "scores.csv"
    r = cli("--quiet", "score", mem_path, arena, "-o", out)
    assert r.exit_code == 0, r.stderr
    s = pd.read_csv(out, keep_default_na=False)
    assert list(s.columns[:6]) == ["file", "sequence", "index", "place", "heading_deg", "familiarity"]
    assert s["file"].tolist() == frames["file"].tolist()
    Q = _gray_vectors(arena, frames["file"])
    D = ((Q[:, None, :] - V[None, :, :]) ** 2).sum(axis=2)  # brute force, float64
    np.testing.assert_allclose(s["familiarity"], -D.min(axis=1), rtol=1e-6, atol=1e-6)
    assert s["nearest_file"].tolist() == [stored_files[i] for i in D.argmin(axis=1)]
    own = s["file"].isin(stored_files)
    assert (s.loc[own, "familiarity"] == 0).all() and (s.loc[own, "nearest_file"] == s.loc[own, "file"]).all()
    # The other place is less familiar on average than the trained place.
    assert s.loc[s["place"] != place, "familiarity"].mean() < s.loc[s["place"] == place, "familiarity"].mean()


def test_infomax_memory_with_centre_third_crop(arena, tmp_path, cli):
    frames = pd.read_csv(arena / "frames.csv", keep_default_na=False)
    seq = frames["sequence"].iloc[0]
    mem_path = tmp_path / "im.npz"
    # no --raw-size: Infomax gets the thesis's 16x12 (192 inputs), as --help says
    r = cli("--quiet", "build-memory", arena, "-o", mem_path, "--representation", "raw",
            "--memory", "infomax", "--sequence", seq, "--crop", "centre-third", "--infomax-units", "40",
            "--infomax-epochs", "30", "--learning-rate", "0.01", "--seed", "3")
    assert r.exit_code == 0, r.stderr
    mem = load_memory(mem_path)
    assert mem.representation == {"name": "raw", "size": [16, 12]} and mem.n_features_in_ == 192
    assert isinstance(mem, Infomax) and mem.get_params()["n_novelty"] == 40 and mem.random_state == 3
    train = frames[frames["sequence"] == seq]["file"].tolist()
    # Centre third of 64 columns: columns 21..42 (nearest column edges of 64/3 and 128/3).
    X = _gray_vectors(arena, train, crop_cols=(21, 43), size=(16, 12))
    ref = Infomax(n_novelty=40, epochs=30, learning_rate=0.01, random_state=3).fit(X)
    np.testing.assert_allclose(mem.weights_, ref.weights_, rtol=1e-6, atol=1e-8)

    out = tmp_path / "scores.csv"
    assert cli("--quiet", "score", mem_path, arena, "-o", out).exit_code == 0
    s = pd.read_csv(out, keep_default_na=False)
    Q = _gray_vectors(arena, frames["file"], crop_cols=(21, 43), size=(16, 12))
    H = ((Q - ref.offset_) / ref.scale_) @ ref.weights_.T
    np.testing.assert_allclose(s["familiarity"], -np.abs(H).sum(axis=1), rtol=1e-5)
    assert "nearest_file" not in s.columns
    # Trained views are more familiar than the other place's on average (d = −Σ|h|).
    assert s.loc[s["sequence"] == seq, "familiarity"].mean() > s.loc[s["sequence"] != seq, "familiarity"].mean()


def _write_panoramas(root, images, headings):
    with DatasetWriter(root, name=root.name, source="test", licence="CC0") as w:
        for i, (img, hd) in enumerate(zip(images, headings)):
            w.add(img, sequence="panos", t=float(i), x=0.0, y=0.0, z=0.0, heading_deg=hd, place="p")


def test_score_rotations_recovers_known_turns_of_real_panoramas(tmp_path, shared, cli):
    names = ("lebombo_1k", "studio_small_03_1k", "empty_warehouse_01_1k")
    panos = [cv2.resize(read_panorama(shared(f"polyhaven-hdri/{n}.hdr")), (180, 90), interpolation=cv2.INTER_AREA)
             for n in names]
    _write_panoramas(tmp_path / "route", panos, [0.0, 0.0, 0.0])
    # Views at the same places, turned by k columns of 2°: np.roll(pano, k) is a turn of +2k° (CCW).
    turns = [(0, 5), (1, -30), (2, 44), (1, 0)]
    _write_panoramas(tmp_path / "test", [np.roll(panos[i], k, axis=1) for i, k in turns], [2.0 * k for _, k in turns])
    mem = tmp_path / "route.npz"
    assert cli("--quiet", "build-memory", tmp_path / "route", "-o", mem, "--representation", "raw",
               "--size", "180x90").exit_code == 0
    out = tmp_path / "rot.csv"
    r = cli("--quiet", "score", mem, tmp_path / "test", "-o", out, "--rotations")
    assert r.exit_code == 0, r.stderr
    s = pd.read_csv(out, keep_default_na=False)
    assert s["nearest_stored"].tolist() == [i for i, _ in turns]
    assert s["best_shift_px"].tolist() == [(-k) % 180 for _, k in turns]
    np.testing.assert_allclose(s["best_heading_offset_deg"], [2.0 * k for _, k in turns])
    np.testing.assert_allclose(s["familiarity"], 0.0, atol=1e-9)  # exact copies after the roll


def test_score_rotations_on_real_bob_databases_equals_roll_loop(tmp_path, shared, cli):
    route, grid = tmp_path / "route", tmp_path / "grid"
    for src, dst in (("example_route", route), ("example_grid", grid)):
        assert cli("--quiet", "datasets", "import-bob", shared(f"bob-example-databases/{src}"), "-o", dst).exit_code == 0
    mem = tmp_path / "route.npz"
    assert cli("--quiet", "build-memory", route, "-o", mem, "--representation", "raw", "--size", "90x19").exit_code == 0
    out = tmp_path / "rot.csv"
    r = cli("--quiet", "score", mem, grid, "-o", out, "--rotations")
    assert r.exit_code == 0, r.stderr
    s = pd.read_csv(out, keep_default_na=False)
    rf = pd.read_csv(route / "frames.csv", keep_default_na=False)["file"]
    V = _gray_vectors(route, rf, size=(90, 19)).reshape(-1, 19, 90)
    gf = pd.read_csv(grid / "frames.csv", keep_default_na=False)["file"]
    Q = _gray_vectors(grid, gf, size=(90, 19)).reshape(-1, 19, 90)
    for a, q in enumerate(Q):
        D = np.array([[((np.roll(q, k, axis=1) - v) ** 2).sum() for k in range(90)] for v in V])
        i, k = np.unravel_index(np.argmin(D), D.shape)
        assert (s["nearest_stored"][a], s["best_shift_px"][a]) == (i, k)
        assert s["familiarity"][a] == pytest.approx(-D[i, k], rel=1e-6)
        assert s["best_heading_offset_deg"][a] == pytest.approx(((-k * 4.0) + 180) % 360 - 180)


def test_score_rotations_of_an_infomax_memory_on_real_bob_databases_equals_roll_loop(tmp_path, shared, cli):
    route, grid = tmp_path / "route", tmp_path / "grid"
    for src, dst in (("example_route", route), ("example_grid", grid)):
        assert cli("--quiet", "datasets", "import-bob", shared(f"bob-example-databases/{src}"), "-o", dst).exit_code == 0
    mem = tmp_path / "route.npz"
    assert cli("--quiet", "build-memory", route, "-o", mem, "--representation", "raw", "--size", "45x10",
               "--memory", "infomax", "--infomax-units", "20", "--infomax-epochs", "3").exit_code == 0
    out = tmp_path / "rot.csv"
    r = cli("--quiet", "score", mem, grid, "-o", out, "--rotations")
    assert r.exit_code == 0, r.stderr
    s = pd.read_csv(out, keep_default_na=False)
    assert "nearest_stored" not in s.columns
    memory = load_memory(mem)
    gf = pd.read_csv(grid / "frames.csv", keep_default_na=False)["file"]
    Q = _gray_vectors(grid, gf, size=(45, 10)).reshape(-1, 10, 45)
    for a, q in enumerate(Q):
        # eq. 2 of every rotation, one np.roll and one score_samples (float64) per shift
        F = np.array([memory.score_samples(np.roll(q, k, axis=1).reshape(1, -1))[0] for k in range(45)])
        k = int(np.argmax(F))
        assert s["best_shift_px"][a] == k and s["familiarity"][a] == pytest.approx(F[k], rel=1e-5)
        assert s["best_heading_offset_deg"][a] == pytest.approx(((-k * 8.0) + 180) % 360 - 180)
    r = cli("score", mem, grid, "-o", tmp_path / "mad.csv", "--rotations", "--metric", "mad")
    assert_user_error(r, "--metric mad", "infomax memory")
    assert not (tmp_path / "mad.csv").exists()


# -- bad input: one Error line, nothing left behind ----------------------------------------------
def _only(tmp_path, *names):
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names)


def test_build_memory_empty_selection(arena, tmp_path, cli):
    r = cli("build-memory", arena, "-o", tmp_path / "m.npz", "--representation", "raw", "--sequence", "nowhere")
    assert_user_error(r, "no sequence 'nowhere'", "lebombo_1k")
    _only(tmp_path)


def test_build_memory_textons_without_dictionary(arena, tmp_path, cli):
    r = cli("build-memory", arena, "-o", tmp_path / "m.npz", "--representation", "textons")
    assert_user_error(r, "--textons")
    _only(tmp_path)


def test_build_memory_infomax_divergence_names_learning_rate(arena, tmp_path, cli):
    r = cli("build-memory", arena, "-o", tmp_path / "m.npz", "--representation", "raw", "--raw-size", "16x12",
            "--memory", "infomax", "--learning-rate", "100", "--infomax-epochs", "5", "--infomax-units", "20")
    assert_user_error(r, "diverged", "--learning-rate (now 100)")
    _only(tmp_path)


def test_build_memory_bad_crop_and_existing_output(arena, tmp_path, cli):
    assert_user_error(cli("build-memory", arena, "-o", tmp_path / "m.npz", "--representation", "raw",
                          "--crop", "0.7,0.2"), "crop")
    _only(tmp_path)
    (tmp_path / "m.npz").write_bytes(b"keep")
    assert_user_error(cli("build-memory", arena, "-o", tmp_path / "m.npz", "--representation", "raw"), "already exists")
    assert (tmp_path / "m.npz").read_bytes() == b"keep"


def test_score_corrupt_and_foreign_memory(arena, tmp_path, cli):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"\x00" * 64)
    assert_user_error(cli("score", bad, arena, "-o", tmp_path / "s.csv"), "bad.npz", "not a famcli memory")
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, weights=np.ones(3))
    assert_user_error(cli("score", foreign, arena, "-o", tmp_path / "s.csv"), "foreign.npz is not a famcli memory")
    _only(tmp_path, "bad.npz", "foreign.npz")


def test_score_memory_of_other_size(arena, tmp_path, cli):
    mem = tmp_path / "m.npz"
    save_memory(PerfectMemory(representation={"name": "raw", "size": [16, 12]}).fit(np.zeros((3, 100))), mem)
    r = cli("score", mem, arena, "-o", tmp_path / "s.csv")
    assert_user_error(r, "gives vectors of 192 values, but the stored ones have 100")
    _only(tmp_path, "m.npz")


def test_score_memory_of_other_dictionary(arena, tmp_path, cli):
    from famcli.features.textons import TextonDictionary

    imgs = [read_image(p) for p in sorted((arena / "frames").iterdir())[:6]]
    d1 = TextonDictionary(n_textons=4, patches_per_image=200, n_init=1, random_state=0).fit(imgs)
    d2 = TextonDictionary(n_textons=4, patches_per_image=200, n_init=1, random_state=1).fit(imgs)
    d1.save(tmp_path / "d1.npz")
    d2.save(tmp_path / "d2.npz")
    mem = tmp_path / "m.npz"
    r = cli("--quiet", "build-memory", arena, "-o", mem, "--representation", "textons", "--textons", tmp_path / "d1.npz",
            "--patches-per-image", "300")
    assert r.exit_code == 0, r.stderr
    made = {p.name for p in tmp_path.iterdir()}
    assert_user_error(cli("score", mem, arena, "-o", tmp_path / "s.csv"), "texton dictionary")
    assert_user_error(cli("score", mem, arena, "-o", tmp_path / "s.csv", "--textons", tmp_path / "d2.npz"),
                      "not the one", "d2.npz")
    assert {p.name for p in tmp_path.iterdir()} == made
    # The right dictionary scores; its histograms sum to 1, so every SSD is at most 2.
    assert cli("--quiet", "score", mem, arena, "-o", tmp_path / "s.csv", "--textons", tmp_path / "d1.npz").exit_code == 0
    s = pd.read_csv(tmp_path / "s.csv")
    assert (s["familiarity"] <= 0).all() and (s["familiarity"] >= -2).all()


def test_score_rotations_refuses_non_raw_and_cropped(arena, tmp_path, cli):
    mem = tmp_path / "m.npz"
    assert cli("--quiet", "build-memory", arena, "-o", mem, "--representation", "raw", "--crop", "centre-third").exit_code == 0
    assert_user_error(cli("score", mem, arena, "-o", tmp_path / "s.csv", "--rotations"), "whole panoramas")
    mem2 = tmp_path / "i.npz"
    assert cli("--quiet", "build-memory", arena, "-o", mem2, "--representation", "hsv", "--memory", "infomax",
               "--infomax-epochs", "2", "--infomax-units", "5").exit_code == 0
    assert_user_error(cli("score", mem2, arena, "-o", tmp_path / "s.csv", "--rotations"), "raw pixels", "hsv")
    _only(tmp_path, "m.npz", "i.npz")


def test_old_option_spellings_build_the_same_memory(arena, tmp_path, cli):
    new, old = tmp_path / "new.npz", tmp_path / "old.npz"
    r = cli("build-memory", arena, "-o", new, "--representation", "raw", "--raw-size", "8x6", "--memory", "infomax",
            "--infomax-units", "6", "--infomax-epochs", "3", "--seed", "1")
    assert r.exit_code == 0 and "deprecated" not in r.stderr, r.stderr
    r = cli("build-memory", arena, "-o", old, "--representation", "raw", "--size", "8x6", "--kind", "infomax",
            "--novelty", "6", "--epochs", "3", "--seed", "1")
    assert r.exit_code == 0, r.stderr
    warnings = [line for line in r.stderr.splitlines() if "deprecated" in line]
    assert warnings == ["Warning: --size is deprecated; use --raw-size", "Warning: --kind is deprecated; use --memory",
                        "Warning: --novelty is deprecated; use --infomax-units",
                        "Warning: --epochs is deprecated; use --infomax-epochs"]
    a, b = load_memory(new), load_memory(old)
    assert a.get_params() == b.get_params() and a.get_params()["n_novelty"] == 6 and a.representation == b.representation
    np.testing.assert_array_equal(a.weights_, b.weights_)
    # the old --size was the edges size too
    edges = tmp_path / "edges.npz"
    assert cli("--quiet", "build-memory", arena, "-o", edges, "--representation", "edges", "--size", "32x18").exit_code == 0
    assert load_memory(edges).representation["size"] == [32, 18]
    assert_user_error(cli("build-memory", arena, "-o", tmp_path / "x.npz", "--representation", "edges",
                          "--raw-size", "32x18"), "--raw-size applies to --representation raw")


def test_mushroom_body_memory_on_real_panoramas(arena, tmp_path, cli):
    """build-memory --memory mb records the options and the paper's raw size; with depression 1 every trained
    view silences the output (familiarity 0, the most there is) and the other place's views do not."""
    from famcli.memory import MushroomBody

    frames = pd.read_csv(arena / "frames.csv", keep_default_na=False)
    place = frames["place"].iloc[0]
    out = tmp_path / "mb.npz"
    r = cli("--quiet", "build-memory", arena, "-o", out, "--representation", "raw", "--memory", "mb", "--place", place,
            "--mb-kcs", "4000", "--mb-inputs-per-kc", "8", "--mb-active-fraction", "0.02", "--mb-coding", "top-k",
            "--seed", "3")
    assert r.exit_code == 0, r.stderr
    mem = load_memory(out)
    assert isinstance(mem, MushroomBody) and mem.representation["size"] == [36, 10]
    assert mem.get_params() == {"n_kcs": 4000, "inputs_per_kc": 8, "active_fraction": 0.02, "coding": "top-k",
                                "depression": 1.0, "random_state": 3}
    assert mem.n_samples_seen_ == (frames["place"] == place).sum() == 18  # 360° every 20°
    r = cli("--quiet", "score", out, arena, "-o", tmp_path / "scores.csv")
    assert r.exit_code == 0, r.stderr
    scores = pd.read_csv(tmp_path / "scores.csv", keep_default_na=False)
    trained = scores["place"] == place
    assert (scores.loc[trained, "familiarity"] == 0).all()
    assert (scores.loc[~trained, "familiarity"] < 0).all()
    # the same vectors, encoded independently (grey, INTER_AREA to 36x10, /255), score the same to float32 rounding
    ind = mem.score_samples(_gray_vectors(arena, scores["file"], size=(36, 10)).astype(np.float32))
    assert (ind[trained.to_numpy()] == 0).all() and np.corrcoef(ind, scores["familiarity"])[0, 1] > 0.99


def test_mushroom_body_rotation_scan_peaks_at_the_trained_heading(arena, tmp_path, cli):
    out = tmp_path / "rot"
    r = cli("--quiet", "analyze", "rotation", arena, "-o", out, "--representations", "raw", "--memory", "mb",
            "--mb-kcs", "3000", "--step", "20")
    assert r.exit_code == 0, r.stderr
    curves = pd.read_csv(out / "curves.csv", keep_default_na=False)
    curves = curves[curves["smoothing_span_deg"] == 0]
    for _, curve in curves.groupby("place"):
        # the trained view silences the output: familiarity 0, the most there is. Under the threshold coding set
        # from that one view, views that reach the threshold less often are as quiet (docs/memories.md says why).
        assert curve.loc[curve["trained"], "familiarity"].tolist() == [0.0] == [curve["familiarity"].max()]
        assert curve["familiarity"].min() < 0
    run = json.loads((out / "run.json").read_text())
    assert json.dumps(run).count('"n_kcs": 3000') >= 1


def test_mushroom_body_export_is_refused_with_the_reason(arena, tmp_path, cli):
    mem = tmp_path / "mb.npz"
    assert cli("--quiet", "build-memory", arena, "-o", mem, "--representation", "raw", "--memory", "mb",
               "--mb-kcs", "500").exit_code == 0
    before = mem.read_bytes()
    r = cli("export", "c", mem, "-o", tmp_path / "c")
    assert_user_error(r, "famcli export c covers perfect and infomax memories, not mb:",
                      "not written yet; score and simulate it in Python")
    assert not (tmp_path / "c").exists() and mem.read_bytes() == before


@pytest.mark.parametrize("args, words", [
    (["--mb-inputs-per-kc", "400"], ["--mb-inputs-per-kc 400 is more than the 360 values of a vector",
                                     "choose at most 360"]),
    (["--mb-active-fraction", "0"], ["Invalid value for '--mb-active-fraction'"]),
    (["--mb-depression", "1.5"], ["Invalid value for '--mb-depression'"]),
    (["--mb-coding", "winners"], ["Invalid value for '--mb-coding'"]),
], ids=["inputs-over-length", "fraction-zero", "depression-over-one", "coding-unknown"])
def test_mushroom_body_bad_options(arena, tmp_path, cli, args, words):
    r = cli("build-memory", arena, "-o", tmp_path / "mb.npz", "--representation", "raw", "--memory", "mb", *args)
    assert_user_error(r, *words)
    assert not (tmp_path / "mb.npz").exists()
