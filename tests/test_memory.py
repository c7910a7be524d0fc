"""Memories: perfect memory (eq. 1), Infomax (eqs. 2–4, thesis ch. 5), rotation scans, .npz files."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest
import reference as ref
from scipy import signal
from sklearn.metrics import roc_auc_score

from famcli.infra.errors import InputError, ParameterError
from famcli.memory import (
    Infomax,
    PerfectMemory,
    RotationScanner,
    best_rotation,
    check_compatible,
    load_memory,
    rotational_scan,
    save_memory,
)
import famcli.memory.infomax as infomax_module
from famcli.memory.infomax import infomax_init_weights, infomax_update
from famcli.memory.rotation import roll_indices, shift_to_heading_offset_deg


# -- perfect memory ------------------------------------------------------------------------------
def _brute_ssd(X, V):
    D = np.zeros((len(X), len(V)))
    for a in range(len(X)):
        for b in range(len(V)):
            D[a, b] = sum((float(X[a, j]) - float(V[b, j])) ** 2 for j in range(X.shape[1]))
    return D


def test_perfect_memory_equals_brute_force_double_loop():
    rng = np.random.default_rng(3)
    V = rng.random((13, 7)).astype(np.float32)
    X = rng.random((5, 7)).astype(np.float32)
    D = _brute_ssd(X, V)
    mem = PerfectMemory().fit(V)
    np.testing.assert_allclose(mem.ssd(X), D, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(mem.score_samples(X), -D.min(axis=1), rtol=1e-5, atol=1e-6)
    idx, score = mem.nearest(X)
    np.testing.assert_array_equal(idx, D.argmin(axis=1))


def test_perfect_memory_nearest_finds_noisy_copies_and_exact_zero():
    rng = np.random.default_rng(0)
    V = rng.random((200, 64)).astype(np.float32) * 255  # large magnitudes: centring must keep precision
    order = rng.permutation(200)[:40]
    X = V[order] + rng.normal(0, 0.5, (40, 64)).astype(np.float32)
    idx, score = PerfectMemory().fit(V).nearest(X)
    np.testing.assert_array_equal(idx, order)
    # A stored vector itself: SSD exactly 0 (the winner is recomputed in float64).
    np.testing.assert_array_equal(PerfectMemory().fit(V).score_samples(V[:10]), 0.0)
    np.testing.assert_allclose(score, -_brute_ssd(X, V[order]).diagonal(), rtol=1e-12)


def test_perfect_memory_partial_fit_appends_in_order():
    rng = np.random.default_rng(1)
    A, B = rng.random((4, 5)), rng.random((3, 5))
    mem = PerfectMemory().fit(A).partial_fit(B)
    assert mem.n_stored == 7
    np.testing.assert_allclose(mem.vectors_, np.vstack([A, B]).astype(np.float32))
    idx, _ = mem.nearest(B[2:3])
    assert idx[0] == 6


def test_perfect_memory_streamed_in_chunks_equals_one_fit():
    rng = np.random.default_rng(6)
    X, Q = rng.random((300, 12)), rng.random((20, 12))
    streamed = PerfectMemory().fit(X[:50])
    for a in range(50, 300, 37):  # buffers grow past their first capacity several times
        streamed.partial_fit(X[a : a + 37])
    whole = PerfectMemory().fit(X)
    np.testing.assert_array_equal(streamed.vectors_, X.astype(np.float32))
    np.testing.assert_array_equal(streamed.nearest(Q)[0], whole.nearest(Q)[0])
    np.testing.assert_allclose(streamed.score_samples(Q), -_brute_ssd(Q, X.astype(np.float32)).min(axis=1), rtol=1e-9)


def test_perfect_memory_chunks_agree(monkeypatch):
    import famcli.memory.perfect as perfect

    rng = np.random.default_rng(5)
    V, X = rng.random((50, 9)), rng.random((37, 9))
    full = PerfectMemory().fit(V).nearest(X)
    monkeypatch.setattr(perfect, "_BLOCK_ELEMENTS", 120)  # 2 queries per chunk
    chunked = PerfectMemory().fit(V).nearest(X)
    np.testing.assert_array_equal(full[0], chunked[0])
    np.testing.assert_allclose(full[1], chunked[1])


def test_perfect_memory_refuses_other_length_and_empty():
    mem = PerfectMemory().fit(np.zeros((3, 4)))
    with pytest.raises(InputError, match="length 5.*length 4"):
        mem.score_samples(np.zeros((2, 5)))
    with pytest.raises(InputError, match="empty"):
        PerfectMemory().fit(np.zeros((0, 4)))


# -- Infomax -------------------------------------------------------------------------------------
def _eq4_loops(W, x, eta):
    """Eq. 4 transcribed with explicit loops over i, j, k."""
    M, N = W.shape
    h = [sum(W[i, j] * x[j] for j in range(N)) for i in range(M)]
    y = [np.tanh(v) for v in h]
    new = np.empty_like(W)
    for i in range(M):
        for j in range(N):
            s = sum(h[k] * W[k, j] for k in range(M))
            new[i, j] = W[i, j] + eta / M * (W[i, j] - (y[i] + h[i]) * s)
    return new


def test_infomax_update_step_equals_eq4_transcription():
    rng = np.random.default_rng(2)
    W = rng.uniform(-0.5, 0.5, (2, 3))
    x = rng.normal(size=3)
    np.testing.assert_allclose(infomax_update(W, x, 0.3), _eq4_loops(W, x, 0.3), rtol=1e-12)


@pytest.mark.parametrize("order", ["sample", "cycle"])
def test_infomax_training_loop_equals_repeated_eq4(order):
    rng = np.random.default_rng(4)
    X = rng.normal(size=(3, 3))
    mem = Infomax(n_novelty=2, epochs=4, learning_rate=0.2, standardize=False, order=order, random_state=7).fit(X)
    W = infomax_init_weights(2, 3, 7)
    steps = [(i, e) for i in range(3) for e in range(4)] if order == "sample" else [(i, e) for e in range(4) for i in range(3)]
    for i, _ in steps:
        W = _eq4_loops(W, X[i], 0.2)
    np.testing.assert_allclose(mem.weights_, W, rtol=1e-10, atol=1e-12)
    # Familiarity, eq. 2: d(x) = −Σ_i |Σ_j w_ij x_j|.
    expected = [-sum(abs(sum(W[i, j] * X[a, j] for j in range(3))) for i in range(2)) for a in range(3)]
    np.testing.assert_allclose(mem.score_samples(X), expected, rtol=1e-10)


def test_infomax_initialisation_normalises_unit_sums():
    W = infomax_init_weights(200, 192, 0)
    s = W.sum(axis=1)
    assert abs(s.mean()) < 1e-12
    assert s.std(ddof=1) == pytest.approx(1.0, rel=1e-12)
    # Still a shifted and scaled uniform: the spread of the weights is that of U(−0.5, 0.5)/sd(s).
    raw = np.random.default_rng(0).uniform(-0.5, 0.5, (200, 192))
    np.testing.assert_allclose(W, (raw - raw.sum(1).mean() / 192) / raw.sum(1).std(ddof=1))


def test_infomax_baddeley_initialisation_z_scores_each_unit():
    M, N = 200, 192
    W = infomax_init_weights(M, N, 0, init="baddeley")
    # Each unit's N weights: mean 0 and population s.d. 1 (MATLAB std(w, 1, 2)), from the thesis's draw.
    np.testing.assert_allclose(W.mean(axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(W.std(axis=1), 1.0, rtol=1e-12)
    raw = np.random.default_rng(0).uniform(-0.5, 0.5, (M, N))
    np.testing.assert_allclose(W, (raw - raw.mean(1, keepdims=True)) / raw.std(1, keepdims=True))
    # The thesis's weights are √N times smaller: the sum of N U(−0.5, 0.5) has s.d. √(N/12), each weight
    # 1/√12, so after dividing by the sums' s.d. a weight has s.d. 1/√N (here 0.0722); the s.d. of 200
    # sums is itself known to about 1/√(2·200) = 5 %, hence the tolerance.
    thesis = infomax_init_weights(M, N, 0)
    assert thesis.std() == pytest.approx(1 / np.sqrt(N), rel=0.1)
    assert W.std() / thesis.std() == pytest.approx(np.sqrt(N), rel=0.1)
    with pytest.raises(ParameterError, match="unknown Infomax initialisation 'xavier'"):
        infomax_init_weights(3, 4, 0, init="xavier")
    with pytest.raises(ParameterError, match="init"):
        Infomax(init="xavier").fit(np.ones((2, 3)))


@pytest.mark.parametrize("init,standardize", [("thesis", False), ("baddeley", True), ("baddeley", False)])
def test_infomax_init_and_standardisation_follow_the_eq4_reference_loop(init, standardize):
    rng = np.random.default_rng(11)
    T, X = rng.random((3, 12)) * 2, rng.random((4, 12)) * 2
    mem = Infomax(n_novelty=5, epochs=6, learning_rate=1e-3, init=init, standardize=standardize, random_state=3)
    got = mem.fit(T).score_samples(X)
    expect = ref.infomax_scores(T, X, n_units=5, epochs=6, learning_rate=1e-3, seed=3, init=init, standardize=standardize)
    np.testing.assert_allclose(got, expect, rtol=1e-10)
    assert (mem.offset_, mem.scale_) == ((pytest.approx(T.mean()), pytest.approx(T.std())) if standardize else (0.0, 1.0))


def test_infomax_standardisation_is_learned_at_fit_and_kept_by_partial_fit():
    rng = np.random.default_rng(0)
    X = rng.random((5, 8)) * 4 + 3
    mem = Infomax(n_novelty=4, epochs=2, random_state=1).fit(X)
    assert mem.offset_ == pytest.approx(X.mean())
    assert mem.scale_ == pytest.approx(X.std())
    mem.partial_fit(X * 10)
    assert mem.offset_ == pytest.approx(X.mean()) and mem.n_samples_seen_ == 10


def test_infomax_thesis_ch5_random_vectors():
    # Thesis ch. 5: 100 vectors of N = 500 values from N(0, 1), the first 50 trained, M = 200.
    # With eq. 4 exactly as written (step η/M) the thesis's η = 1e-3 moves the weights too little
    # for the contrast of its Fig. 5-2 (AUC ≈ 0.6 after 10 epochs; docs/memories.md); η = 2e-2
    # reproduces both panels: a weak trend after 1 epoch, clear separation after 10.
    X = np.random.default_rng(0).normal(size=(100, 500))
    truth = np.r_[np.ones(50), np.zeros(50)]
    auc = {}
    for epochs in (1, 10):
        mem = Infomax(n_novelty=200, epochs=epochs, learning_rate=2e-2, random_state=0).fit(X[:50])
        auc[epochs] = roc_auc_score(truth, mem.score_samples(X))
    assert auc[10] >= 0.95
    assert 0.5 < auc[1] < 0.9  # "a trend is already visible, [but] hard to discriminate"


def test_infomax_thesis_ch5_skyline_middle_window_most_familiar():
    # Low-pass filtered white noise (cutoff 0.1 rad/s at 1 sample/s), 1000 wide; the middle 500-wide
    # window trained; every 500-wide window scored.
    b, a = signal.butter(4, 0.1 / np.pi)
    sky = signal.filtfilt(b, a, np.random.default_rng(1).normal(size=1000))
    windows = np.lib.stride_tricks.sliding_window_view(sky, 500)
    mem = Infomax(n_novelty=200, epochs=500, learning_rate=1e-2, random_state=0).fit(windows[250:251])
    scores = mem.score_samples(windows)
    assert int(np.argmax(scores)) == 250
    assert scores[250] - np.median(scores) > 50 * (scores[250] - np.delete(scores, 250).max()) > 0


def test_infomax_divergence_names_learning_rate():
    X = np.random.default_rng(0).normal(size=(5, 50))
    mem = Infomax(n_novelty=20, epochs=5, learning_rate=50.0)
    with pytest.raises(ParameterError, match=r"diverged at epoch \d+.*learning_rate \(now 50\)") as err:
        mem.fit(X)
    assert err.value.param == "learning_rate" and "--" not in str(err.value)
    assert not hasattr(mem, "weights_")


def test_infomax_bad_params_and_lengths():
    with pytest.raises(ParameterError, match="epochs must be at least 1, got 0") as err:
        Infomax(epochs=0).fit(np.ones((2, 3)))
    assert err.value.param == "epochs"
    mem = Infomax(n_novelty=3, epochs=1).fit(np.random.default_rng(0).random((2, 6)))
    with pytest.raises(InputError, match="length 5.*length 6"):
        mem.score_samples(np.zeros((1, 5)))


# -- files ---------------------------------------------------------------------------------------
REP = {"name": "raw", "size": [16, 12]}


@pytest.mark.parametrize("kind", ["perfect", "infomax"])
def test_save_load_round_trip_scores_identically(tmp_path, kind):
    rng = np.random.default_rng(0)
    X, Q = rng.random((30, 192)).astype(np.float32), rng.random((10, 192)).astype(np.float32)
    mem = PerfectMemory(representation=REP) if kind == "perfect" else Infomax(20, 5, representation=REP)
    mem.metadata = {"crop": "centre-third"}
    mem.fit(X)
    path = save_memory(mem, tmp_path / "m.npz")
    back = load_memory(path)
    assert type(back) is type(mem) and back.representation == REP and back.metadata == {"crop": "centre-third"}
    np.testing.assert_array_equal(back.score_samples(Q), mem.score_samples(Q))
    if kind == "infomax":
        assert back.get_params() == mem.get_params()
    with np.load(path, allow_pickle=False) as z:  # the header is plain JSON
        assert json.loads(bytes(z["header"]))["kind"] == kind
    np.testing.assert_array_equal(type(mem).load(path).score_samples(Q), mem.score_samples(Q))
    other = Infomax if kind == "perfect" else PerfectMemory
    with pytest.raises(InputError, match=f"holds a {kind} memory"):
        other.load(path)
    from famcli.infra.errors import OutputExistsError

    with pytest.raises(OutputExistsError):
        save_memory(mem, path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.npz"]


def test_load_refuses_corrupt_and_foreign_files(tmp_path):
    bad = tmp_path / "corrupt.npz"
    bad.write_bytes(b"PK\x03\x04 this is not a zip")
    with pytest.raises(InputError, match="corrupt.npz is not a famcli memory: not an .npz"):
        load_memory(bad)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, a=np.arange(3))
    with pytest.raises(InputError, match="not a famcli memory.*holds: a"):
        load_memory(foreign)
    other = tmp_path / "other.npz"
    np.savez(other, header=np.frombuffer(json.dumps({"format": "famcli-textons"}).encode(), np.uint8))
    with pytest.raises(InputError, match="format 'famcli-textons'"):
        load_memory(other)
    pickled = tmp_path / "pickled.npz"
    np.savez(pickled, header=np.array([{"format": "famcli-memory"}], dtype=object))
    with pytest.raises(InputError, match="pickled.npz"):
        load_memory(pickled)
    # A truncated real memory.
    good = save_memory(PerfectMemory(REP).fit(np.ones((2, 3))), tmp_path / "good.npz")
    cut = tmp_path / "cut.npz"
    cut.write_bytes(good.read_bytes()[:100])
    with pytest.raises(InputError, match="cut.npz"):
        load_memory(cut)
    with pytest.raises(InputError, match="not found"):
        load_memory(tmp_path / "missing.npz")
    assert zipfile.is_zipfile(good)


def test_check_compatible_names_both_representations():
    mem = PerfectMemory(representation={"name": "textons", "n_textons": 50, "dictionary_sha256": "abc"}).fit(np.ones((2, 50)))
    check_compatible(mem, {"name": "textons", "n_textons": 50, "dictionary_sha256": "abc"}, 50)
    with pytest.raises(InputError, match=r"textons\(dictionary_sha256=abc.*hsv\("):
        check_compatible(mem, {"name": "hsv", "bins": 25}, 50)
    with pytest.raises(InputError, match="dictionary_sha256=def"):
        check_compatible(mem, {"name": "textons", "n_textons": 50, "dictionary_sha256": "def"}, 50)
    with pytest.raises(InputError, match="length 50.*length 49"):
        check_compatible(mem, None, 49)


# -- rotation scans ------------------------------------------------------------------------------
def _roll_loop(view, stored, metric):
    out = np.empty((len(stored), view.shape[1]))
    for i, s in enumerate(stored):
        for k in range(view.shape[1]):
            d = np.roll(view, k, axis=1) - s
            out[i, k] = (d**2).sum() if metric == "ssd" else np.abs(d).mean()
    return out


@pytest.mark.parametrize("metric", ["ssd", "mad"])
@pytest.mark.parametrize("width", [36, 37])  # even and odd widths (rfft/irfft lengths)
def test_rotational_scan_equals_roll_loop(metric, width):
    rng = np.random.default_rng(width)
    stored = rng.random((6, 5, width))
    view = rng.random((5, width))
    np.testing.assert_allclose(rotational_scan(view, stored, metric), _roll_loop(view, stored, metric), rtol=1e-9, atol=1e-9)
    scanner32 = RotationScanner(stored)  # float32 spectra
    np.testing.assert_allclose(scanner32.scan(view, metric), _roll_loop(view, stored, metric), rtol=1e-4, atol=1e-3)


def test_best_rotation_recovers_index_shift_and_heading_sign():
    rng = np.random.default_rng(9)
    stored = rng.random((20, 8, 90))
    # The camera turned 20° counter-clockwise (5 columns of 4°): np.roll(stored, +5) (docs/architecture.md §3:
    # headings grow towards smaller columns, so what was 20° left of centre is now at the centre).
    view = np.roll(stored[13], 5, axis=1) + rng.normal(0, 0.01, (8, 90))
    i, k, off = best_rotation(view, stored)
    assert (i, k) == (13, 85) and off == pytest.approx(20.0)
    assert shift_to_heading_offset_deg(0, 90) == 0.0
    assert shift_to_heading_offset_deg(45, 90) == -180.0


def _sad_reference(view_u8, stored_u8):
    """Integer sums of absolute differences in int64, one np.roll of the view per shift."""
    stored = stored_u8.astype(np.int64)
    view = view_u8.astype(np.int64)
    return np.stack([np.abs(np.roll(view, k, axis=1) - stored).sum(axis=(1, 2)) for k in range(view.shape[1])], axis=1)


def test_roll_indices_gather_every_rotation():
    view = np.arange(4 * 7).reshape(4, 7)
    idx = roll_indices(4, 7)
    assert idx.shape == (7, 28)
    for k in range(7):
        np.testing.assert_array_equal(view.ravel()[idx[k]], np.roll(view, k, axis=1).ravel())


# 130 stored panoramas of 90×17: 18 M byte differences, above the threshold where the blocks are
# split over threads; 130 is not a multiple of the block of 16, so the last block is short.
@pytest.mark.parametrize("n, w, h, threads", [(5, 12, 3, 1), (130, 90, 17, 2), (130, 90, 17, 1)])
def test_mad_scan_of_8bit_panoramas_is_exact_in_integers(n, w, h, threads):
    rng = np.random.default_rng(n + w)
    stored = rng.integers(0, 256, (n, h, w), dtype=np.uint8)
    view = rng.integers(0, 256, (h, w), dtype=np.uint8)
    view[0, :3] = stored[n // 2, 0, -3:]  # not only random pixels
    sad = _sad_reference(view, stored)
    # Raw pixels as famcli encodes them (k / 255 in float32) are kept as uint8 levels.
    scaled = RotationScanner(stored.astype(np.float32) / np.float32(255.0), n_threads=threads)
    assert scaled.is_8bit
    np.testing.assert_array_equal(scaled.sad_levels(view), sad)
    D = scaled.scan(view.astype(np.float32) / np.float32(255.0), "mad")
    np.testing.assert_array_equal(D, sad / (255.0 * h * w))
    i, k = np.unravel_index(int(np.argmin(sad)), sad.shape)
    assert scaled.best(view.astype(np.float32) / np.float32(255.0), "mad")[:2] == (i, k)
    # uint8 images and integer-valued floats: levels on a 0–255 scale.
    for as_given in (stored, stored.astype(np.float64)):
        scanner = RotationScanner(as_given, n_threads=threads)
        assert scanner.is_8bit
        np.testing.assert_array_equal(scanner.scan(view, "mad"), sad / (h * w))


def test_mad_scan_of_other_values_matches_float_reference_and_refuses_levels():
    rng = np.random.default_rng(3)
    stored = rng.integers(0, 256, (4, 3, 10)).astype(np.float64) / 255.0
    stored[1, 2, 5] += 0.3 / 255.0  # a third of a level off: not 8-bit
    view = rng.integers(0, 256, (3, 10)) / 255.0
    scanner = RotationScanner(stored, dtype=np.float64)
    assert not scanner.is_8bit
    np.testing.assert_allclose(scanner.scan(view, "mad"), _roll_loop(view, stored, "mad"), rtol=1e-12, atol=1e-15)
    with pytest.raises(InputError, match="not 8-bit"):
        scanner.sad_levels(np.zeros((3, 10), np.uint8))
    # 8-bit stored panoramas against a view between levels: the float path, same numbers.
    eight = RotationScanner(np.rint(stored * 255.0) / 255.0, dtype=np.float64)
    assert eight.is_8bit
    off = view + 0.4 / 255.0
    np.testing.assert_allclose(eight.scan(off, "mad"), _roll_loop(off, np.rint(stored * 255.0) / 255.0, "mad"),
                               rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("path", ["dft-matrices", "fft"])
@pytest.mark.parametrize("w, h", [(16, 12), (15, 4), (1, 3), (70, 2)])  # even, odd, one-column, wide
def test_infomax_rotation_scores_equal_roll_and_score_samples(w, h, path, monkeypatch):
    # Both scan paths at every width: the matrix DFTs (small views) and the FFTs (wide ones).
    monkeypatch.setattr(infomax_module, "MATRIX_DFT_MAX_WIDTH_PX", 10**6 if path == "dft-matrices" else 0)
    rng = np.random.default_rng(w)
    mem = Infomax(n_novelty=30, epochs=3, random_state=1).fit(rng.random((6, h * w)))
    views = rng.random((5, h * w))
    def rolled(vs):  # every np.roll of every view, scored by score_samples in one call
        return mem.score_samples(np.stack([np.roll(v.reshape(h, w), k, axis=1).ravel() for v in vs
                                           for k in range(w)])).reshape(len(vs), w)

    ref = rolled(views)
    np.testing.assert_allclose(mem.score_rotations(views, w), ref, rtol=1e-5)
    # New weights (partial_fit) are scanned with new spectra, not the ones kept from before.
    mem.partial_fit(views[:2])
    ref2 = rolled(views[:2])
    assert np.abs(ref2 - ref[:2]).max() > 1e-3
    np.testing.assert_allclose(mem.score_rotations(views[:2], w), ref2, rtol=1e-5)
    bad = next(k for k in range(2, h * w + 2) if (h * w) % k)
    with pytest.raises(ParameterError, match=f"width_px {bad} does not divide"):
        mem.score_rotations(views, bad)


def test_rotation_scanner_refuses_other_size():
    scanner = RotationScanner(np.zeros((2, 4, 10)))
    with pytest.raises(InputError, match="cannot be scanned.*10x4"):
        scanner.scan(np.zeros((4, 11)))
    with pytest.raises(InputError, match="metric 'l1'"):
        scanner.scan(np.zeros((4, 10)), "l1")


@pytest.mark.parametrize("stored_block", [5, 8192])  # stored views in many blocks, and in one
def test_perfect_memory_nearest_equals_brute_force_argmin_across_stored_blocks(stored_block, monkeypatch):
    import famcli.memory.perfect as perfect_module

    monkeypatch.setattr(perfect_module, "_STORED_BLOCK", stored_block)
    rng = np.random.default_rng(7)
    stored = rng.integers(0, 8, (23, 6)).astype(np.float32)
    stored[17] = stored[3]  # an exact duplicate in a later block: the first one wins the tie
    views = np.vstack([rng.integers(0, 8, (9, 6)), stored[3], stored[20]]).astype(np.float32)
    d = ((views[:, None, :].astype(np.float64) - stored[None].astype(np.float64)) ** 2).sum(-1)
    index, score = PerfectMemory().fit(stored).nearest(views)
    np.testing.assert_array_equal(index, d.argmin(axis=1))
    np.testing.assert_array_equal(score, -d.min(axis=1))
    assert index[-2] == 3 and index[-1] == 20


def _roll_scores(mem, view, h, w, shifts):
    return [mem.score_samples(np.roll(view.reshape(h, w), k, axis=1).reshape(1, -1))[0] for k in shifts]


def test_infomax_rotation_scores_after_another_width_and_for_one_column():
    # 48 values read as 3 × 16, then as 4 × 12 panoramas: the kept row spectra must follow the
    # width (4 units: the spectra's unit axis equals the new row count)
    rng = np.random.default_rng(21)
    mem = Infomax(n_novelty=4, epochs=2, random_state=0).fit(rng.random((5, 48)))
    views = rng.random((3, 48))
    for w in (16, 12, 16):
        h = 48 // w
        ref = np.array([_roll_scores(mem, v, h, w, range(w)) for v in views])
        np.testing.assert_allclose(mem.score_rotations(views, w), ref, rtol=1e-5, err_msg=f"width {w}")
    # a panorama one column wide has one rotation: the view itself
    np.testing.assert_allclose(mem.score_rotations(views, 1)[:, 0], mem.score_samples(views), rtol=1e-5)


def test_infomax_rotation_scores_of_more_views_than_one_block():
    # 1100 units × 2048 columns: one view per block of unit inputs, so three views are three blocks
    rng = np.random.default_rng(22)
    mem = Infomax(n_novelty=1100, epochs=1, random_state=0).fit(rng.random((2, 2048)))
    views = rng.random((3, 2048))
    got = mem.score_rotations(views, 2048)
    shifts = [0, 1, 1000, 2047]
    ref = np.array([_roll_scores(mem, v, 1, 2048, shifts) for v in views])
    np.testing.assert_allclose(got[:, shifts], ref, rtol=1e-5)


# -- issue 17: tests that bite the surviving mutants of famcli.memory.rotation -------------------------------
def test_levels_accepts_8bit_values_only():
    from famcli.memory.rotation import _levels

    u8 = np.array([[0, 7, 255]], np.uint8)
    for scale in (None, 1.0):
        q, s = _levels(u8, scale)
        assert q is u8 and s == 1.0
    assert _levels(u8, 255.0) is None  # uint8 levels are not on a 0–1 scale
    # not numbers, complex, or empty: no levels
    assert _levels(np.array([[True, False]])) is None
    assert _levels(np.array([[1 + 0j, 0j]])) is None
    assert _levels(np.zeros((0, 3))) is None
    # one value k/255: the level k on the 0–1 scale
    q, s = _levels(np.array([[7 / 255]]))
    assert q.tolist() == [[7]] and s == 255.0
    # largest value 2 (> 1): a 0–255 scale, levels 0, 1, 2
    q, s = _levels(np.array([[0.0, 1.0, 2.0]]))
    assert q.tolist() == [[0, 1, 2]] and s == 1.0
    # outside 0..255: no levels
    for values in ([0.0, 300.0], [0.0, 256.0], [-1.0, 3.0]):
        assert _levels(np.array([values])) is None
    # exactly the tolerance (10⁻³ of a level) off is still that level
    q, s = _levels(np.array([[0.001, 3.0]]), 1.0)
    assert q.tolist() == [[0, 3]] and s == 1.0


def test_heading_offset_of_unsigned_shifts():
    # a shift of 3 of 12 columns (30° each): −90°, whatever the integer type
    np.testing.assert_array_equal(shift_to_heading_offset_deg(np.array([3, 6], np.uint8), 12), [-90.0, -180.0])


def test_rotation_scanner_defaults_and_8bit_limit():
    with pytest.raises(InputError, match="no stored panoramas"):
        RotationScanner(np.zeros((0, 4, 8)))
    assert RotationScanner(np.zeros((1, 2, 8))).stored.dtype == np.float32  # the documented default
    # int32 sums need 255·h·w < 2³¹ (8 421 504 pixels): 8.4 M pixels are kept as levels, 12 M are not
    assert RotationScanner(np.zeros((1, 1000, 8400), np.uint8)).is_8bit
    assert not RotationScanner(np.zeros((1, 1000, 12000), np.uint8)).is_8bit


def test_ssd_scan_is_never_negative():
    # a stored panorama scanned against itself: float32 rounding of |v|² + |s|² − 2C goes below 0 unclipped
    stored = (np.random.default_rng(0).random((3, 8, 32)) * 0.37).astype(np.float32)
    D = RotationScanner(stored).scan(stored[1], "ssd")
    assert D.min() >= 0.0 and D[1, 0] < 1e-5


def test_mad_scan_of_a_float_view_against_uint8_panoramas():
    # uint8 stored panoramas (levels 0..255) and a view of values k/255: on the stored 0–255 scale
    # those are not levels, so the float path compares them as they are (brute force)
    rng = np.random.default_rng(4)
    stored = rng.integers(0, 256, (3, 4, 10), dtype=np.uint8)
    view = rng.integers(0, 256, (4, 10)) / 255.0
    np.testing.assert_allclose(RotationScanner(stored, dtype=np.float64).scan(view, "mad"),
                               _roll_loop(view, stored.astype(np.float64), "mad"), rtol=1e-12)


def test_sad_levels_threads_when_fewer_than_two_blocks():
    # 17 stored panoramas (1 1/16 blocks of 16) of 360×10: 22 M byte differences, split over 2 threads
    rng = np.random.default_rng(17)
    stored = rng.integers(0, 256, (17, 10, 360), dtype=np.uint8)
    view = rng.integers(0, 256, (10, 360), dtype=np.uint8)
    sad = RotationScanner(stored, n_threads=2).sad_levels(view)
    assert sad.dtype == np.int64
    np.testing.assert_array_equal(sad, _sad_reference(view, stored))


def test_mad_float_scan_of_more_panoramas_than_two_blocks():
    # 64×256 float64 panoramas: 128 KiB each, blocks of 2 within 256 KiB; 5 panoramas are 3 blocks
    rng = np.random.default_rng(5)
    stored = rng.random((5, 64, 256))
    view = rng.random((64, 256))
    D = RotationScanner(stored, dtype=np.float64).scan(view, "mad")
    np.testing.assert_allclose(D, _roll_loop(view, stored, "mad"), rtol=1e-12)


def test_rotational_scan_and_best_rotation_take_a_scanner_and_the_metric():
    # view 0; stored 0 constant 2 (SSD 16, MAD 2 at every shift), stored 1 one pixel of 5 (SSD 25, MAD 1.25)
    stored = np.array([[[2.0, 2.0, 2.0, 2.0]], [[0.0, 0.0, 0.0, 5.0]]])
    view = np.zeros((1, 4))
    scanner = RotationScanner(stored, dtype=np.float64)
    np.testing.assert_allclose(rotational_scan(view, scanner, "mad"), [[2.0] * 4, [1.25] * 4])
    assert best_rotation(view, stored, "mad")[0] == 1
    assert best_rotation(view, stored, "ssd")[0] == 0
    assert best_rotation(view, scanner, "ssd")[0] == 0


# -- issue 17: tests that bite the surviving mutants of famcli.memory.infomax --------------------------------
def test_infomax_single_unit_initialisation_only_removes_the_mean():
    # M = 1: the s.d. of one sum is undefined, so the thesis's weights are the U(−0.5, 0.5) draw (seed 0,
    # the default) minus the mean weight; the draw's own scale is kept
    raw = np.random.default_rng(0).uniform(-0.5, 0.5, (1, 5))
    np.testing.assert_allclose(infomax_init_weights(1, 5), raw - raw.sum() / 5, rtol=1e-12)
    # Baddeley with one input: the centred weight is 0 and stays 0 (s.d. 0 is not divided by)
    np.testing.assert_array_equal(infomax_init_weights(3, 1, 0, init="baddeley"), np.zeros((3, 1)))


def test_infomax_parameter_limits():
    assert Infomax().random_state == 0  # documented default seed
    X = np.random.default_rng(1).random((2, 4))
    one = Infomax(n_novelty=1, epochs=1).fit(X)  # one novelty unit is allowed
    assert one.weights_.shape == (1, 4)
    for lr in (0.0, -1e-3, float("inf")):
        with pytest.raises(ParameterError) as err:
            Infomax(learning_rate=lr).fit(X)
        assert err.value.param == "learning_rate"
    # constant training vectors: offset their value, scale 1 (s.d. 0 is not divided by)
    const = Infomax(n_novelty=2, epochs=1).fit(np.full((2, 3), 3.0))
    assert (const.offset_, const.scale_) == (3.0, 1.0)


def test_infomax_rotation_scores_with_a_scale_of_two():
    # vectors (0, 4) and (4, 0): mean 2, s.d. 2 — the float32 scan must divide by the scale 2 too
    mem = Infomax(n_novelty=3, epochs=2).fit(np.array([[0.0, 4.0], [4.0, 0.0]]))
    assert mem.scale_ == 2.0
    views = np.array([[1.0, 3.0], [5.0, -2.0]])
    ref = np.array([_roll_scores(mem, v, 1, 2, range(2)) for v in views])
    np.testing.assert_allclose(mem.score_rotations(views, 2), ref, rtol=1e-5)


def test_infomax_fft_rotation_scores_follow_the_width():
    # 2 × 130 then 1 × 260 (both wider than the DFT-matrix limit of 64): the FFT path's cached spectra follow
    rng = np.random.default_rng(23)
    mem = Infomax(n_novelty=3, epochs=1).fit(rng.random((2, 260)))
    views = rng.random((2, 260))
    for w in (130, 260, 130):
        h = 260 // w
        shifts = [0, 1, w // 2, w - 1]
        ref = np.array([_roll_scores(mem, v, h, w, shifts) for v in views])
        np.testing.assert_allclose(mem.score_rotations(views, w)[:, shifts], ref, rtol=1e-5, err_msg=f"width {w}")


def test_infomax_dft_rotation_scores_in_blocks_of_one_view(monkeypatch):
    rng = np.random.default_rng(24)
    mem = Infomax(n_novelty=4, epochs=1).fit(rng.random((2, 24)))
    monkeypatch.setattr(infomax_module, "_DFT_BLOCK_VALUES", 8 * 4)  # w·M values: one view per block
    views = rng.random((5, 24))
    ref = np.array([_roll_scores(mem, v, 3, 8, range(8)) for v in views])
    np.testing.assert_allclose(mem.score_rotations(views, 8), ref, rtol=1e-5)


def test_infomax_from_arrays_refuses_weights_that_are_not_a_matrix():
    arrays = {"weights": np.zeros(3), "standardization": np.array([0.0, 1.0]), "n_samples_seen": np.array(1)}
    with pytest.raises(ValueError, match="do not match n_novelty=3"):
        Infomax._from_arrays({"n_novelty": 3}, arrays, None)


# -- issue 17: tests that bite the surviving mutants of famcli.memory.perfect and .base ----------------------
def test_perfect_memory_ssd_is_never_negative():
    # 50 vectors near 100: the centred float32 product leaves |x|² + |v|² − 2x·v around −1e-5 for x = v
    X = (np.random.default_rng(0).random((50, 40)) * 3 + 100).astype(np.float32)
    D = PerfectMemory().fit(X).ssd(X)
    X64 = X.astype(np.float64)
    ref = ((X64[:, None, :] - X64[None, :, :]) ** 2).sum(axis=2)
    assert D.min() >= 0.0
    np.testing.assert_allclose(D, ref, atol=1e-3)


def _rewrite_header(src, dst, **changes):
    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(bytes(arrays["header"]))
    header.update(changes)
    arrays["header"] = np.frombuffer(json.dumps(header).encode(), np.uint8)
    np.savez(dst, **arrays)
    return dst


def test_memory_basics_by_hand(tmp_path):
    from sklearn.utils import get_tags

    from famcli.memory.base import check_vectors, describe_representation, make_memory

    assert PerfectMemory().metadata == {}
    assert type(make_memory("perfect")) is PerfectMemory and type(make_memory("infomax")) is Infomax
    tags = get_tags(PerfectMemory())
    assert tags.requires_fit is True and tags.target_tags.required is False and tags.estimator_type is None
    with pytest.raises(ParameterError, match="X: dtype='numeric' is not compatible with arrays of bytes/strings"):
        check_vectors(np.array([["a", "b"]]))
    with pytest.raises(ParameterError, match="Input X contains NaN"):
        check_vectors(np.array([[1.0, np.nan]]))
    with pytest.raises(ParameterError, match="Expected 2D array, got 1D array"):
        check_vectors(np.ones(3))
    assert check_vectors(np.ones(3), one_vector_is_a_row=True).shape == (1, 3)
    assert check_vectors(np.array([[1, 2]], dtype=object)).dtype == np.float64  # numbers in an object array
    assert describe_representation({"size": [2, 2]}) == "?(size=[2, 2])"
    # the article before the kind in the length error
    with pytest.raises(ParameterError, match="scored by a perfect memory"):
        PerfectMemory().fit(np.ones((2, 3))).score_samples(np.ones((1, 4)))
    with pytest.raises(ParameterError, match="scored by an infomax memory"):
        Infomax(n_novelty=2, epochs=1).fit(np.ones((2, 3))).score_samples(np.ones((1, 4)))
    # one feature is a valid memory; zero features in the header are refused; a missing array is named
    one = save_memory(PerfectMemory().fit(np.arange(3.0)[:, None]), tmp_path / "one.npz")
    np.testing.assert_array_equal(load_memory(one).vectors_, [[0.0], [1.0], [2.0]])
    with pytest.raises(InputError, match="n_features.*a positive whole number"):
        load_memory(_rewrite_header(one, tmp_path / "zero.npz", n_features=0))
    with np.load(one, allow_pickle=False) as z:
        np.savez(tmp_path / "novec.npz", header=z["header"])
    with pytest.raises(InputError, match="damaged perfect memory: array 'vectors' is missing"):
        load_memory(tmp_path / "novec.npz")
    # save does not overwrite by default
    before = one.read_bytes()
    from famcli.infra.errors import OutputExistsError

    with pytest.raises(OutputExistsError):
        PerfectMemory().fit(np.ones((2, 3))).save(one)
    assert one.read_bytes() == before


def test_check_compatible_ignores_an_empty_record():
    from famcli.memory.base import check_compatible

    m = PerfectMemory(REP).fit(np.ones((2, 3)))
    check_compatible(m, {})  # the views' representation unrecorded: nothing to compare
    m.representation = {}
    check_compatible(m, {"name": "hsv"})  # the memory's unrecorded: nothing to compare


@pytest.mark.parametrize("X", [
    np.arange(6.0).reshape(2, 3), np.arange(6, dtype=np.float32).reshape(3, 2), np.arange(6).reshape(2, 3),
    np.arange(6, dtype=np.uint8).reshape(6, 1), np.zeros((0, 4)), np.arange(12.0).reshape(3, 4)[:, ::2],
    np.array([[1e308, 1e308]]),  # finite values whose sum overflows
], ids=["f64", "f32", "int", "u8-one-feature", "no-rows", "strided", "sum-overflows"])
def test_check_vectors_returns_what_check_array_returns(X):
    """The fast path (no scikit-learn import) gives check_array's own answer: the same values, dtype and shape."""
    from sklearn.utils import check_array

    from famcli.memory.base import check_vectors

    with np.errstate(over="ignore"):
        want = check_array(X, dtype="numeric", ensure_min_samples=0)
    got = check_vectors(X)
    assert got.dtype == want.dtype and got.shape == want.shape
    np.testing.assert_array_equal(got, want)
    assert check_vectors(X[0], one_vector_is_a_row=True).shape == (1, X.shape[1]) if len(X) else True


@pytest.mark.parametrize("X, words", [
    (np.array([[1.0, np.inf]]), "Input X contains infinity"), (np.array([[np.nan]], np.float32), "contains NaN"),
    (np.zeros((2, 0)), "0 feature"), (np.zeros((1, 2, 2)), "Found array with dim 3"),
    (np.array([[1 + 2j]]), "Complex data not supported"),
], ids=["inf", "nan-f32", "no-features", "3-d", "complex"])
def test_check_vectors_refuses_what_check_array_refuses(X, words):
    from famcli.memory.base import check_vectors

    with pytest.raises(ParameterError, match=words):
        check_vectors(X)


def test_scoring_imports_neither_scikit_learn_nor_scipy(tmp_path):
    """Every command scores memories: that costs no scikit-learn or scipy import (1.2 s at each start)."""
    import subprocess
    import sys

    code = ("import sys, numpy as np\n"
            "from famcli.memory import PerfectMemory\n"
            "X = np.random.default_rng(0).random((5, 8))\n"
            "PerfectMemory().fit(X).score_samples(X[0])\n"
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'sklearn', 'scipy'}))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
