"""TextonDictionary (k-means, sampling, files) and ``famcli train-textons``, on made-up and real images."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest

from conftest import assert_user_error
from famcli.infra.errors import InputError, OutputExistsError
from famcli.features import TextonDictionary, TextonHistogram, make_representation
from famcli.features.texton_figures import mosaic_shape_px

POLYHAVEN = ["lebombo_1k.hdr", "empty_warehouse_01_1k.hdr", "forest_slope_1k.hdr"]


def _png_size(path: Path) -> tuple[int, int]:
    """(width, height) from the PNG signature and IHDR chunk."""
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in Path(folder).iterdir())


# -- k-means -------------------------------------------------------------------------------------
def test_fit_patches_finds_the_centres_of_well_separated_clusters():
    # Three blobs of 2x2 patches around known centres; k-means must return those centres.
    rng = np.random.default_rng(0)
    centres = np.array([[0.1, 0.1, 0.1, 0.1], [0.9, 0.9, 0.1, 0.1], [0.5, 0.2, 0.8, 0.6]])
    labels = rng.integers(0, 3, 3000)
    P = centres[labels] + rng.normal(0, 0.01, (3000, 4))
    d = TextonDictionary(n_textons=3, patch_size=2, random_state=1).fit_patches(P)
    order = np.argsort(d.textons_[:, 0] * 10 + d.textons_[:, 1])
    found = d.textons_[order]
    want = centres[np.argsort(centres[:, 0] * 10 + centres[:, 1])]
    np.testing.assert_allclose(found, want, atol=0.003)
    # Lloyd's fixed point: each texton is the mean of the patches nearest to it.
    assign = d.transform(P)
    for k in range(3):
        np.testing.assert_allclose(d.textons_[k], P[assign == k].mean(0), atol=1e-5)
    assert d.algorithm_ == "KMeans" and d.n_patches_ == 3000
    mb = TextonDictionary(n_textons=3, patch_size=2, minibatch=True, random_state=1).fit_patches(P)
    assert mb.algorithm_ == "MiniBatchKMeans"
    np.testing.assert_allclose(mb.textons_[np.argsort(mb.textons_[:, 0] * 10 + mb.textons_[:, 1])], want, atol=0.01)


def test_fit_samples_patches_per_image_seeded_and_bounded():
    rng = np.random.default_rng(1)
    imgs = rng.integers(0, 256, (5, 30, 40), dtype=np.uint8)
    a = TextonDictionary(n_textons=4, patches_per_image=60, n_init=1, random_state=3).fit(imgs)
    b = TextonDictionary(n_textons=4, patches_per_image=60, n_init=1, random_state=3).fit(list(imgs))
    assert a.n_patches_ == 5 * 60 and a.n_images_ == 5
    np.testing.assert_array_equal(a.textons_, b.textons_)
    assert a.checksum() == b.checksum()
    c = TextonDictionary(n_textons=4, patches_per_image=60, n_init=1, random_state=4).fit(imgs)
    assert not np.array_equal(a.textons_, c.textons_)
    # the patches of image i are a seeded sample without replacement (seed (random_state, i))
    g = np.random.default_rng([3, 2])
    flat = np.sort(g.choice(26 * 36, size=60, replace=False, shuffle=False))
    ref = np.lib.stride_tricks.sliding_window_view(imgs[2], (5, 5)).reshape(-1, 25)[flat] / 255.0
    got = a.sample_patches(imgs[2], np.random.default_rng([3, 2]))
    np.testing.assert_allclose(got, ref, atol=1e-7)
    # max_patches keeps a sample of exactly that many patches while images stream in
    d = TextonDictionary(n_textons=4, patches_per_image=60, max_patches=70, n_init=1).fit(iter(imgs))
    assert d.n_patches_ == 70 and d.n_images_ == 5
    # colour images train a greyscale dictionary through RGB2GRAY
    rgb = np.repeat(imgs[..., None], 3, axis=-1)
    e = TextonDictionary(n_textons=4, patches_per_image=60, n_init=1, random_state=3).fit(rgb)
    np.testing.assert_array_equal(e.textons_, a.textons_)


def test_fit_bad_inputs():
    with pytest.raises(InputError, match="no images"):
        TextonDictionary().fit([])
    with pytest.raises(InputError, match="too few"):
        TextonDictionary(n_textons=50, patches_per_image=10).fit(np.zeros((2, 20, 20), np.uint8))
    with pytest.raises(InputError, match="smaller than a 5x5 patch"):
        TextonDictionary().fit([np.zeros((3, 40), np.uint8)])


# -- files ---------------------------------------------------------------------------------------
@pytest.fixture
def fitted():
    rng = np.random.default_rng(2)
    imgs = rng.integers(0, 256, (4, 32, 32), dtype=np.uint8)
    return TextonDictionary(n_textons=6, patches_per_image=100, n_init=1).fit(imgs), imgs


def test_save_load_round_trip(tmp_path, fitted):
    d, imgs = fitted
    path = d.save(tmp_path / "dict.npz")
    with np.load(path, allow_pickle=False) as npz:  # a plain .npz, no pickle inside
        header = json.loads(str(npz["header"][()]))
        np.testing.assert_array_equal(npz["textons"], d.textons_)
    assert header["format"] == "famcli-texton-dictionary" and header["checksum"] == d.checksum()
    assert header["params"]["n_textons"] == 6 and header["famcli_version"]
    e = TextonDictionary.load(path)
    np.testing.assert_array_equal(e.textons_, d.textons_)
    assert e.checksum() == d.checksum() and e.get_params() == d.get_params()
    np.testing.assert_array_equal(TextonHistogram(e).encode(imgs), TextonHistogram(d).encode(imgs))
    with pytest.raises(OutputExistsError):
        d.save(path)
    d.save(path, overwrite=True)
    assert _leftovers(tmp_path) == ["dict.npz"]
    # a checksum depends on every texton value
    e.textons_ = e.textons_.copy()
    e.textons_[0, 0] += 1e-3
    assert e.checksum() != d.checksum()


def test_load_rejects_corrupt_and_foreign_files(tmp_path, fitted):
    d, _ = fitted
    good = d.save(tmp_path / "good.npz").read_bytes()
    cases = {}
    cases["random.npz"] = np.random.default_rng(0).bytes(300)
    cases["truncated.npz"] = good[: len(good) // 2]
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, weights=np.zeros(3))
    other_format = tmp_path / "other.npz"
    np.savez(other_format, textons=d.textons_, header=np.array(json.dumps({"format": "famcli-memory"})))
    bad_shape = tmp_path / "shape.npz"
    hdr = d.header()
    np.savez(bad_shape, textons=d.textons_[:3], header=np.array(json.dumps(hdr)))
    altered = tmp_path / "altered.npz"
    np.savez(altered, textons=d.textons_ + np.float32(0.01), header=np.array(json.dumps(hdr)))
    npy = tmp_path / "array.npy"
    np.save(npy, d.textons_)
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
    expect = {
        "random.npz": "not a famcli texton dictionary",
        "truncated.npz": "not a (readable )?famcli texton dictionary",
        "foreign.npz": "it holds: weights",
        "other.npz": "is a famcli memory, not a famcli texton dictionary",
        "shape.npz": "do not match the header",
        "altered.npz": "checksum",
        "array.npy": "not an .npz",
        "missing.npz": "not found",
    }
    for name, fragment in expect.items():
        with pytest.raises(InputError, match=fragment) as info:
            TextonDictionary.load(tmp_path / name)
        assert name in str(info.value)
        with pytest.raises(InputError):
            make_representation("textons", dictionary=tmp_path / name)


# -- real images -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def real_views(shared):
    from famcli.camera import Camera, PanoramaCutter
    from famcli.sources.panorama import read_panorama

    views = []
    for name in POLYHAVEN:
        pano = read_panorama(shared(f"polyhaven-hdri/{name}"))
        views.append(PanoramaCutter(pano, Camera(160, 120, 90.0)).views(np.arange(0.0, 360.0, 60.0)))
    return np.concatenate(views)  # 18 views, 120 x 160 RGB


@pytest.fixture(scope="module")
def real_dictionary(real_views):
    return TextonDictionary(patches_per_image=600, random_state=0).fit(real_views[::2])


def test_real_dictionary_has_50_textons_of_5x5(real_dictionary, real_views):
    d = real_dictionary
    assert d.textons_.shape == (50, 25) and d.textons_.dtype == np.float32
    assert d.n_patches_ == 9 * 600 and d.algorithm_ == "KMeans"
    assert d.textons_.min() >= 0.0 and d.textons_.max() <= 1.0
    assert len(np.unique(d.textons_.round(4), axis=0)) == 50
    # k-means beats a dictionary of 50 training patches picked at random (quantisation error)
    P = np.concatenate([d.sample_patches(v, np.random.default_rng([0, i])) for i, v in enumerate(real_views[::2])])
    err_trained = d.distances(P).min(1).mean()
    rand = TextonDictionary.from_textons(P[np.random.default_rng(9).choice(len(P), 50, replace=False)], patch_size=5)
    assert err_trained < 0.8 * rand.distances(P).min(1).mean()


def test_real_histogram_matches_brute_force_and_survives_save_load(tmp_path, real_dictionary, real_views):
    d = real_dictionary
    view = real_views[1]  # not a training view
    rep = TextonHistogram(d)
    h = rep.encode(view[None])[0]
    from famcli.features.raw import gray_batch

    g = gray_batch(view[None])[0]
    win = np.lib.stride_tricks.sliding_window_view(g, (5, 5)).reshape(-1, 25) / 255.0
    dist = ((win[:, None, :] - d.textons_[None].astype(np.float64)) ** 2).sum(-1)
    ref_labels = dist.argmin(1)
    labels = rep.labels(view).ravel()
    # float32 BLAS may only flip assignments that are float64 ties to within rounding
    diff = np.flatnonzero(labels != ref_labels)
    gaps = dist[diff, labels[diff]] - dist[diff, ref_labels[diff]]
    assert len(diff) <= 5 and (gaps < 1e-5).all()
    ref_h = np.bincount(labels, minlength=50) / len(labels)
    np.testing.assert_allclose(h, ref_h, atol=1e-7)
    assert len(labels) == 116 * 156
    # save / load: identical histograms (full and subsampled) and checksum
    e = TextonDictionary.load(d.save(tmp_path / "real.npz"))
    assert e.checksum() == d.checksum()
    for n in (None, 500):
        np.testing.assert_array_equal(TextonHistogram(e, patches_per_image=n).encode(real_views),
                                      TextonHistogram(d, patches_per_image=n).encode(real_views))


# -- the command -----------------------------------------------------------------------------------
@pytest.fixture
def tiny_dataset(tmp_path):
    import cv2

    from famcli.dataset import DatasetWriter

    rng = np.random.default_rng(5)
    images = [cv2.GaussianBlur(rng.integers(0, 256, (36, 48, 3), dtype=np.uint8), (5, 5), 1.2) for _ in range(4)]
    with DatasetWriter(tmp_path / "tiny", name="tiny") as w:
        for i, img in enumerate(images):
            w.add(img, sequence="turn", t=0.5 * i, heading_deg=90.0 * i, place="p0")
    return tmp_path / "tiny", images


@pytest.mark.slow  # a whole pipeline (make test runs it; -m 'not slow' skips it)
def test_cli_train_textons_writes_dictionary_figures_and_provenance(tmp_path, cli, tiny_dataset):
    path, images = tiny_dataset
    out = tmp_path / "out"
    out.mkdir()
    r = cli("--quiet", "train-textons", path, "-o", out / "textons.npz", "--textons", "12", "--patches-per-image",
            "150", "--seed", "2")
    assert r.exit_code == 0, r.stderr
    assert _leftovers(out) == ["textons-histogram.png", "textons.npz", "textons.png", "textons.run.json"]
    d = TextonDictionary.load(out / "textons.npz")
    # the same training through the library (images decoded from the dataset's lossless PNGs)
    ref = TextonDictionary(n_textons=12, patches_per_image=150, random_state=2).fit(images)
    np.testing.assert_array_equal(d.textons_, ref.textons_)
    assert d.n_patches_ == 4 * 150 and d.patch_size == 5 and d.gray
    assert _png_size(out / "textons.png") == mosaic_shape_px(12) == (750, 200)
    assert _png_size(out / "textons-histogram.png") == (1000, 350)
    run = json.loads((out / "textons.run.json").read_text())
    assert run["dictionary"]["checksum"] == d.checksum()
    assert run["parameters"]["n_textons"] == 12 and run["parameters"]["random_state"] == 2
    assert run["inputs"]["dataset_0"]["path"] == str(path)
    # a re-run is refused without --overwrite and repeats exactly with it
    assert_user_error(cli("train-textons", path, "-o", out / "textons.npz"), "already exists")
    r2 = cli("--quiet", "train-textons", path, "-o", out / "textons.npz", "--textons", "12", "--patches-per-image",
             "150", "--seed", "2", "--overwrite")
    assert r2.exit_code == 0, r2.stderr
    np.testing.assert_array_equal(TextonDictionary.load(out / "textons.npz").textons_, d.textons_)
    assert _leftovers(out) == ["textons-histogram.png", "textons.npz", "textons.png", "textons.run.json"]


def test_cli_train_textons_figure_format_and_dpi(tmp_path, cli, tiny_dataset):
    """--figure-format svg names and writes both figures as SVG; --dpi 40 scales the 12-texton mosaic
    (7.5 × 2.0 inches) to 300 × 80 pixels and the 10 × 3.5-inch histogram to 400 × 140."""
    path, _ = tiny_dataset
    args = ["--quiet", "train-textons", path, "--textons", "12", "--patches-per-image", "50", "--n-init", "1"]
    (tmp_path / "svg").mkdir()
    r = cli(*args, "-o", tmp_path / "svg" / "t.npz", "--figure-format", "svg")
    assert r.exit_code == 0, r.stderr
    assert _leftovers(tmp_path / "svg") == ["t-histogram.svg", "t.npz", "t.run.json", "t.svg"]
    assert all((tmp_path / "svg" / n).read_text().lstrip().startswith("<?xml") for n in ("t.svg", "t-histogram.svg"))
    assert "t.svg, t-histogram.svg" in r.stdout
    (tmp_path / "dpi").mkdir()
    assert cli(*args, "-o", tmp_path / "dpi" / "t.npz", "--dpi", "40").exit_code == 0
    assert _png_size(tmp_path / "dpi" / "t.png") == (300, 80)
    assert _png_size(tmp_path / "dpi" / "t-histogram.png") == (400, 140)


def test_cli_colour_two_datasets_every_and_minibatch(tmp_path, cli, tiny_dataset):
    path, images = tiny_dataset
    r = cli("--quiet", "train-textons", path, path, "-o", tmp_path / "c.npz", "--textons", "4", "--color",
            "--patch-size", "3", "--patches-per-image", "40", "--every", "2", "--minibatch")
    assert r.exit_code == 0, r.stderr
    d = TextonDictionary.load(tmp_path / "c.npz")
    assert d.textons_.shape == (4, 27) and not d.gray
    assert d.n_images_ == 4 and d.n_patches_ == 160 and d.algorithm_ == "MiniBatchKMeans"  # frames 0, 2 twice
    assert _png_size(tmp_path / "c.png") == mosaic_shape_px(4) == (300, 125)


def test_cli_bad_inputs_leave_nothing(tmp_path, cli, tiny_dataset):
    path, _ = tiny_dataset
    out = tmp_path / "o"
    out.mkdir()
    assert_user_error(cli("train-textons", tmp_path / "nope", "-o", out / "d.npz"), "dataset not found")
    assert_user_error(cli("train-textons", path, "-o", out / "d.npz", "--textons", "500", "--patches-per-image", "20"),
                      "too few")
    assert_user_error(cli("train-textons", path, "-o", out / "d.npz", "--patch-size", "40"), "smaller than")
    assert_user_error(cli("train-textons", path, "-o", tmp_path / "missing" / "d.npz"), "does not exist")
    assert_user_error(cli("train-textons", path, "-o", out / "d.npz", "--textons", "0"), "--textons")
    assert_user_error(cli("train-textons", "-o", out / "d.npz"), "DATASET")
    # an empty dataset (a header-only frames.csv): an empty selection
    empty = tmp_path / "empty"
    (empty / "frames").mkdir(parents=True)
    (empty / "dataset.yaml").write_text("name: empty\n")
    (empty / "frames.csv").write_text("file,sequence,index,t,x,y,z,heading_deg,pitch_deg,roll_deg,place\n")
    assert_user_error(cli("train-textons", empty, "-o", out / "d.npz"), "no frames selected")
    assert _leftovers(out) == []
    # one existing output among the four is enough to refuse, and it stays untouched
    (out / "d.png").write_bytes(b"mine")
    assert_user_error(cli("train-textons", path, "-o", out / "d.npz"), "d.png already exists")
    assert _leftovers(out) == ["d.png"] and (out / "d.png").read_bytes() == b"mine"


def test_kmeans_restarts_counted_and_centres_equal_scikit_learns_own_restarts(monkeypatch):
    """One fit per restart (so a bar can count them) gives KMeans(n_init=3)'s centres bit for bit."""
    from sklearn.cluster import KMeans

    import famcli.features.textons as textons_module
    import famcli.infra.progress as progress_module
    from famcli.features.textons import TextonDictionary

    bars = []

    def recording_progress(*args, **kw):
        bar = progress_module.progress(*args, **kw)
        bars.append(bar)
        return bar

    monkeypatch.setattr(textons_module, "progress", recording_progress)
    for seed in (0, 3):
        X = np.random.default_rng(seed).random((3000, 25)).astype(np.float32)
        ours = TextonDictionary(n_textons=20, n_init=4, minibatch=False, random_state=seed).fit_patches(X)
        reference = KMeans(n_clusters=20, init="k-means++", n_init=4, max_iter=300, random_state=seed).fit(X)
        np.testing.assert_array_equal(ours.textons_, reference.cluster_centers_.astype(np.float32))
        assert ours.inertia_ == reference.inertia_ and ours.n_iter_ == reference.n_iter_
        assert bars[-1].n == bars[-1].total == 4  # one step per restart
    # The case where the best restart is not the first: seed 0's restarts differ in inertia, and the kept
    # one is the lowest of four single-restart fits drawn from one seed stream.
    X = np.random.default_rng(0).random((3000, 25)).astype(np.float32)
    stream = np.random.RandomState(0)
    inertias = [KMeans(n_clusters=20, n_init=1, random_state=stream).fit(X).inertia_ for _ in range(4)]
    kept = TextonDictionary(n_textons=20, n_init=4, minibatch=False, random_state=0).fit_patches(X).inertia_
    assert kept == min(inertias) and len(set(inertias)) == 4


def test_minibatch_progress_is_a_clock_and_changes_nothing(monkeypatch, capsys):
    """MiniBatchKMeans has no hook: the bar only reads the clock; the centres equal a plain fit's."""
    from sklearn.cluster import MiniBatchKMeans

    import famcli.infra.progress as progress_module
    from famcli.features.textons import TextonDictionary

    X = np.random.default_rng(1).random((5000, 25)).astype(np.float32)
    ours = TextonDictionary(n_textons=10, n_init=3, minibatch=True).fit_patches(X)
    reference = MiniBatchKMeans(n_clusters=10, init="k-means++", n_init=3, max_iter=300, batch_size=4096,
                                random_state=0).fit(X)
    np.testing.assert_array_equal(ours.textons_, reference.cluster_centers_.astype(np.float32))
    assert capsys.readouterr().out == ""  # nothing of the fit reaches stdout
    lines = []
    monkeypatch.setattr(progress_module, "info", lines.append)
    monkeypatch.setattr(progress_module, "PROGRESS_LINE_INTERVAL_S", 0.0)
    with progress_module.running("k-means (mini-batch)", tick_s=0.01):
        import time
        time.sleep(0.1)
    assert lines[-1].startswith("k-means (mini-batch): done in ") and lines[-1].endswith(" s")
    assert any(line.startswith("k-means (mini-batch): running, ") for line in lines[:-1])


def test_all_patch_histogram_in_threads_equals_brute_force():
    """A frame large enough for two bands of patch rows: the counts equal float64 brute force exactly."""
    from famcli.infra.blas import one_blas_thread
    from famcli.features.texton_labels import full_counts as _full_counts

    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, (210, 190), dtype=np.uint8)  # 206 × 186 = 38,316 patches: 2 bands
    win = np.lib.stride_tricks.sliding_window_view(img, (5, 5)).reshape(-1, 25).astype(np.float64) / 255.0
    d = TextonDictionary.from_textons(rng.random((12, 25)), patch_size=5)  # a seed without near-ties
    T = d.textons_.astype(np.float64)
    dist = np.stack([((win - t) ** 2).sum(axis=1) for t in T], axis=1)  # (patches, K), one texton at a time
    part = np.partition(dist, 1, axis=1)
    assert (part[:, 1] - part[:, 0]).min() > 1e-5  # no near-ties the float32 product could flip
    ref = np.bincount(dist.argmin(axis=1), minlength=12)
    rep = TextonHistogram(d)
    aug = rep._scaled_augmented()
    for threads in (1, 2, 3):
        np.testing.assert_array_equal(_full_counts(img, 5, aug, threads), ref)
    expected = (ref / len(win)).astype(np.float32)
    np.testing.assert_array_equal(rep.histogram(img), expected)
    with one_blas_thread():  # BLAS limited: one band
        np.testing.assert_array_equal(rep.histogram(img), expected)


@pytest.mark.parametrize("n_threads", [1, 2])
def test_full_patch_counts_are_the_float64_argmax_on_an_image_full_of_near_ties(n_threads):
    # Four grey levels and textons that are patches of the image: exact and near-equal best scores in
    # many patches (the float32 product cannot decide them). Every count must be the float64 argmax
    # (first on ties) of the scores [t/255, −½‖t‖²] · [patch; 1], brute force over all patches.
    from famcli.features.texton_labels import full_counts as _full_counts, tie_gap as _tie_gap

    rng = np.random.default_rng(4)
    img = (rng.integers(0, 4, (60, 70)) * 85).astype(np.uint8)
    win = np.lib.stride_tricks.sliding_window_view(img, (3, 3)).reshape(-1, 9)
    t = np.concatenate([win[rng.choice(len(win), 8, replace=False)] / 255.0, rng.random((4, 9))])
    rep = TextonHistogram(TextonDictionary.from_textons(t, patch_size=3))
    aug = rep._scaled_augmented()
    X = np.hstack([win.astype(np.float64), np.ones((len(win), 1))])
    scores = X @ aug.astype(np.float64).T
    ref = np.bincount(scores.argmax(axis=1), minlength=len(t))
    top = np.sort(scores, axis=1)
    assert (top[:, -1] - top[:, -2] <= _tie_gap(aug)).sum() > 100  # the case exercises the recount
    np.testing.assert_array_equal(_full_counts(img, 3, aug, n_threads), ref)


def test_all_patch_counts_stay_exact_when_dictionaries_and_frame_sizes_alternate():
    """Scratch buffers are kept per thread between frames: a larger, smaller, colour, then grey case in turn.

    Each count vector equals the float64 brute-force argmin of that case alone (a stale buffer of the
    previous case's K, d or chunk length would shift or mix the scores).
    """
    from famcli.features.texton_labels import full_counts as _full_counts

    rng = np.random.default_rng(7)

    def case(shape, n_textons, p, colour):
        img = rng.integers(0, 256, shape, dtype=np.uint8)
        d = p * p * (3 if colour else 1)
        textons = rng.random((n_textons, d))
        rep = TextonHistogram(TextonDictionary.from_textons(textons, patch_size=p, gray=not colour))
        win = np.lib.stride_tricks.sliding_window_view(img, (p, p, 3) if colour else (p, p))
        win = win.reshape(-1, d).astype(np.float64) / 255.0
        dist = ((win[:, None, :] - textons[None, :, :]) ** 2).sum(axis=2)
        part = np.partition(dist, 1, axis=1)
        assert (part[:, 1] - part[:, 0]).min() > 1e-6  # the float32 product decides every patch
        return img, p, rep, np.bincount(dist.argmin(axis=1), minlength=n_textons)

    cases = [case((150, 120), 12, 5, False), case((23, 31, 3), 30, 3, True), case((9, 400), 5, 5, False),
             case((150, 120), 12, 5, False)]
    for _ in range(2):
        for img, p, rep, ref in cases:
            np.testing.assert_array_equal(_full_counts(img, p, rep._scaled_augmented(), 1), ref)
            labels = rep.labels(img)
            np.testing.assert_array_equal(np.bincount(labels.ravel(), minlength=len(ref)), ref)


# -- surviving mutants of issue 17: numbers worked out by hand -----------------------------------------


def test_tie_gap_is_four_n_ulps_of_the_largest_texton_term_sum():
    from famcli.features.texton_labels import tie_gap as _tie_gap

    # rows [t/255..., −½‖t‖²] of binary fractions: Σ|terms| = 255·(0.5 + 0.25) + 3 = 194.25 and 255·0.375 + 0.5
    aug = np.array([[0.5, -0.25, -3.0], [0.125, 0.25, -0.5]], dtype=np.float32)
    assert _tie_gap(aug) == 4.0 * 3 * 2.0**-24 * 194.25
    assert _tie_gap(np.zeros((0, 3), dtype=np.float32)) == 0.0  # no textons: no gap


def test_best_textons_rescores_in_float64_exactly_the_columns_within_the_tie_gap():
    from famcli.features.texton_labels import best_textons as _best_textons

    # one value per patch and a row of ones; float64 scores: texton 0 → −1, texton 1 → 0 for every patch
    aug = np.array([[0.0, -1.0], [0.0, 0.0]], dtype=np.float32)  # Σ|terms| = 1, n = 2: gap = 8·2⁻²⁴ = 2⁻²¹
    B = np.array([[7.0, 3.0, 1.0, 2.0], [1.0, 1.0, 1.0, 1.0]], dtype=np.float32)
    # given float32 scores: column 0 is 2⁻²¹ apart (exactly the gap: rescored, texton 1), the others are
    # 5, 0.5 and 2 apart (kept: texton 0), column 3 with negative scores
    S = np.array([[2.0**-21, 5.0, 10.0, -1.0], [0.0, 0.0, 9.5, -3.0]], dtype=np.float32)
    assert _best_textons(S, B, aug).tolist() == [1, 0, 0, 0]


def test_256_equal_textons_tie_to_the_first_in_the_all_patch_counts():
    # 256 candidates per patch overflow a byte count: every patch is still a tie, won by texton 0
    d = TextonDictionary.from_textons(np.full((256, 9), 0.5), patch_size=3)
    img = np.random.default_rng(2).integers(0, 256, (12, 14), dtype=np.uint8)
    want = np.zeros(256)
    want[0] = 1.0
    np.testing.assert_array_equal(TextonHistogram(d).encode(img[None])[0], want)


def test_dictionary_defaults_unfitted_state_and_parameter_bounds():
    from famcli.infra.errors import ParameterError

    d = TextonDictionary()
    # the documented defaults: thesis K = 50 of 5 × 5 greyscale, 2000 patches per image, ...
    assert d.get_params() == {"n_textons": 50, "patch_size": 5, "gray": True, "patches_per_image": 2000, "n_init": 3,
                              "minibatch": None, "max_patches": 1_000_000, "max_iter": 300, "random_state": 0}
    assert (d.n_patches_, d.n_images_, d.inertia_, d.n_iter_, d.algorithm_, d.textons_) == (0, 0, None, None, None, None)
    everything = TextonDictionary(patches_per_image=None, max_patches=None)
    assert (everything.patches_per_image, everything.max_patches) == (None, None)
    assert TextonDictionary(patches_per_image=1).patches_per_image == 1
    bad = TextonDictionary(patches_per_image=0)  # recorded as given (scikit-learn's convention) ...
    assert bad.patches_per_image == 0
    for method, arg in (("fit", np.zeros((1, 8, 8), np.uint8)), ("fit_patches", np.zeros((10, 25), np.float32))):
        with pytest.raises(ParameterError, match="patches_per_image must be at least 1, got 0"):  # ... refused by fit
            getattr(bad, method)(arg)
    with pytest.raises(ParameterError, match="gray must be True or False"):
        TextonDictionary(gray="yes").fit(np.zeros((1, 8, 8), np.uint8))
    # one sampled patch is a histogram with a single 1
    t = TextonDictionary.from_textons(np.array([[0.0] * 4, [1.0] * 4]), patch_size=2)
    h = TextonHistogram(t, patches_per_image=1).encode(np.zeros((1, 6, 6), dtype=np.uint8))[0]
    assert h.tolist() == [1.0, 0.0]


def test_from_textons_takes_patch_shaped_textons_and_checks_their_width():
    from famcli.infra.errors import ParameterError

    rng = np.random.default_rng(8)
    T3 = rng.random((4, 3, 3))
    d = TextonDictionary.from_textons(T3, patch_size=3, random_state=5, n_init=2)
    np.testing.assert_array_equal(d.textons_, T3.reshape(4, 9).astype(np.float32))
    assert (d.random_state, d.n_init, d.algorithm_) == (5, 2, "given")
    colour = rng.random((2, 3, 3, 3))
    np.testing.assert_array_equal(TextonDictionary.from_textons(colour, patch_size=3, gray=False).textons_,
                                  colour.reshape(2, 27).astype(np.float32))
    with pytest.raises(ParameterError):
        TextonDictionary.from_textons(rng.random((4, 8)), patch_size=3)
    # patches given as (n, p, p) are assigned as their flat rows are; a wrong width is refused
    P = rng.random((6, 3, 3)).astype(np.float32)
    brute = ((P.reshape(6, 1, 9) - d.textons_[None]) ** 2).sum(-1).argmin(1)
    assert d.transform(P).tolist() == brute.tolist()
    with pytest.raises(ParameterError):
        d.transform(rng.random((6, 8)))


def test_checksum_is_sha256_of_the_sorted_meaning_json_and_the_float32_bytes():
    import hashlib

    d = TextonDictionary.from_textons(np.array([[0.25], [1.0]]), patch_size=1)
    text = b'{"gray": true, "n_textons": 2, "patch_size": 1, "scale": "0-1"}'
    t_bytes = struct.pack("<2f", 0.25, 1.0)
    assert d.checksum() == hashlib.sha256(text + t_bytes).hexdigest()


def test_new_textons_replace_the_cached_augmented_scores():
    # one dark and one bright texton; swapping them (a new array) must swap every label and histogram bin
    d = TextonDictionary.from_textons(np.array([[0.0] * 4, [1.0] * 4]), patch_size=2)
    img = np.zeros((1, 5, 5), dtype=np.uint8)  # 16 dark patches
    rep = TextonHistogram(d)
    assert rep.encode(img)[0].tolist() == [1.0, 0.0]
    assert d.transform(np.zeros((3, 4), dtype=np.float32)).tolist() == [0, 0, 0]
    d.textons_ = np.array([[1.0] * 4, [0.0] * 4], dtype=np.float32)
    assert d.transform(np.zeros((3, 4), dtype=np.float32)).tolist() == [1, 1, 1]
    assert rep.encode(img)[0].tolist() == [0.0, 1.0]


def test_bottom_k_keeps_exactly_the_k_smallest_keys():
    from famcli.features.textons import _bottom_k

    rng = np.random.default_rng(21)
    for _ in range(30):
        keys = [rng.random(n) for n in (7, 12, 5)]
        chunks = [np.arange(len(k))[:, None] + 100 * i for i, k in enumerate(keys)]  # patch = its origin
        all_keys = np.concatenate(keys)
        kept_chunks, kept_keys = _bottom_k(chunks, keys, 6)
        smallest = np.sort(np.argsort(all_keys)[:6])  # brute force, in stream order
        np.testing.assert_array_equal(np.concatenate(kept_keys), all_keys[smallest])
        np.testing.assert_array_equal(np.concatenate(kept_chunks), np.concatenate(chunks)[smallest])
    # one key more than k: the largest is dropped
    kept_chunks, kept_keys = _bottom_k([np.arange(4)[:, None], np.arange(3)[:, None]], [np.array([0.5, 0.9, 0.1, 0.3]),
                                                                                     np.array([0.2, 0.7, 0.4])], 6)
    assert np.concatenate(kept_keys).tolist() == [0.5, 0.1, 0.3, 0.2, 0.7, 0.4]


def test_fit_counts_bounds_and_records_what_it_used(tmp_path, monkeypatch):
    from famcli.features import textons

    rng = np.random.default_rng(13)
    imgs = rng.integers(0, 256, (3, 6, 7), dtype=np.uint8)  # 42 one-pixel patches each
    every = TextonDictionary(n_textons=2, patch_size=1, patches_per_image=None, max_patches=None, n_init=1).fit(imgs)
    assert (every.n_patches_, every.n_images_, every.textons_.dtype) == (126, 3, np.float32)
    bounded = TextonDictionary(n_textons=2, patch_size=1, patches_per_image=None, max_patches=20, n_init=1)
    assert bounded.fit(imgs).n_patches_ == 20
    again = TextonDictionary(n_textons=2, patch_size=1, patches_per_image=None, max_patches=20, n_init=1).fit(imgs)
    np.testing.assert_array_equal(again.textons_, bounded.textons_)  # the 20 kept patches are seeded
    # exactly K patches are enough: the textons are the patches; fit_patches alone saw no images
    two = TextonDictionary(n_textons=2, patch_size=1, n_init=1).fit_patches(np.array([[0.125], [0.875]]))
    assert sorted(two.textons_.ravel().tolist()) == [0.125, 0.875] and two.n_images_ == 0
    # max_iter reaches k-means; KMeans up to _MINIBATCH_ABOVE patches (100,000; 50 here, for speed), MiniBatchKMeans above
    one_step = TextonDictionary(n_textons=3, patch_size=1, n_init=1, max_iter=1).fit_patches(rng.random((300, 1)))
    assert one_step.n_iter_ == 1
    monkeypatch.setattr(textons, "_MINIBATCH_ABOVE", 50)
    X = rng.random((51, 1)).astype(np.float32)
    assert TextonDictionary(n_textons=1, patch_size=1, n_init=1, max_iter=3).fit_patches(X[:50]).algorithm_ == "KMeans"
    mini = [TextonDictionary(n_textons=4, patch_size=1, n_init=1, max_iter=3, random_state=3).fit_patches(X) for _ in range(2)]
    assert mini[0].algorithm_ == "MiniBatchKMeans" and mini[0].n_iter_ <= 3
    np.testing.assert_array_equal(mini[0].textons_, mini[1].textons_)  # seeded by random_state
    # what the fit found survives a save and load; a dictionary of given textons has 0 patches
    back = TextonDictionary.load(one_step.save(tmp_path / "d.npz"))
    assert (back.inertia_, back.n_iter_, back.n_patches_) == (one_step.inertia_, 1, 300)
    given = TextonDictionary.load(TextonDictionary.from_textons(np.array([[0.5]]), patch_size=1).save(tmp_path / "g.npz"))
    assert (given.n_patches_, given.n_images_) == (0, 0)


def test_patches_are_channel_last_an_image_of_one_patch_counts_and_grey_is_not_colour():
    rng = np.random.default_rng(17)
    img = rng.integers(0, 256, (4, 5, 3), dtype=np.uint8)
    colour = TextonDictionary(patch_size=2, gray=False, patches_per_image=None)
    got = colour.sample_patches(img, np.random.default_rng(0))
    want = np.array([img[y:y + 2, x:x + 2, :].ravel() for y in range(3) for x in range(4)]) / 255.0  # (dy, dx, c)
    assert got.dtype == np.float32
    np.testing.assert_allclose(got, want, atol=1e-7)
    three = colour.sample_patches(img, np.random.default_rng(0), n=3)
    assert three.dtype == np.float32 and len(three) == 3
    assert all(any(np.allclose(row, w, atol=1e-7) for w in want) for row in three)
    # an image exactly one patch large: one patch, all the histogram on its texton
    d = TextonDictionary.from_textons(np.array([[0.0] * 9, [1.0] * 9]), patch_size=3)
    assert TextonHistogram(d).encode(np.full((1, 3, 3), 250, dtype=np.uint8))[0].tolist() == [0.0, 1.0]
    assert len(d.sample_patches(np.zeros((3, 3), dtype=np.uint8), np.random.default_rng(0), n=1)) == 1
    # a 5 × 3 grey image (its last axis happens to be 3) is not an RGB image for colour textons
    rgb = TextonDictionary.from_textons(np.zeros((2, 12)), patch_size=2, gray=False)
    with pytest.raises(InputError):
        TextonHistogram(rgb).encode([np.zeros((5, 3), dtype=np.uint8)])
    assert rgb.header()["layout"] == "row-major (dy, dx, channel RGB)"
    assert d.header()["layout"] == "row-major (dy, dx)"


def test_as_many_sampled_patches_as_there_are_is_the_all_patch_histogram():
    rng = np.random.default_rng(19)
    d = TextonDictionary.from_textons(rng.random((5, 4)), patch_size=2)
    img = rng.integers(0, 256, (6, 9), dtype=np.uint8)  # 5 × 8 = 40 patches; a window 4 wide has 5 × 3 = 15
    full = TextonHistogram(d).encode(img[None])
    np.testing.assert_array_equal(TextonHistogram(d, patches_per_image=40).encode(img[None]), full)
    starts = np.array([0, 2, 5])
    crops = np.stack([img[:, x:x + 4] for x in starts])
    np.testing.assert_array_equal(TextonHistogram(d, patches_per_image=15).encode_windows(img, starts, 4),
                                  TextonHistogram(d).encode(crops))


def test_texton_mosaic_clips_to_bytes_and_keeps_small_cells_one_pixel_per_value():
    from famcli.features.texton_figures import texton_mosaic

    # two 2 × 2 textons beyond the 0–1 scale: clipped to 0 and 255, not wrapped
    d = TextonDictionary.from_textons(np.array([[-0.5, 0.0, 1.0, 1.5], [0.2, 0.2, 0.2, 0.2]]), patch_size=2)
    m = texton_mosaic(d, cell_px=1, gap_px=1)  # cell_px < p: one pixel per value (enlarged by 1)
    assert m.dtype == np.uint8 and m.shape == (1 * (2 + 1) + 1, 2 * (2 + 1) + 1)  # 4 × 7
    want = np.full((4, 7), 255, dtype=np.uint8)  # white gaps
    want[1:3, 1:3] = [[0, 0], [255, 255]]
    want[1:3, 4:6] = 51  # 0.2 · 255
    np.testing.assert_array_equal(m, want)


def test_load_refuses_float64_textons_of_the_right_shape(tmp_path):
    d = TextonDictionary.from_textons(np.array([[0.25, 0.5, 0.75, 1.0], [0.0, 0.0, 0.0, 0.0]]), patch_size=2)
    wide = tmp_path / "float64.npz"
    np.savez(wide, textons=d.textons_.astype(np.float64), header=np.array(json.dumps(d.header())))
    with pytest.raises(InputError, match=r"float64"):
        TextonDictionary.load(wide)
