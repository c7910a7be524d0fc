"""The mushroom-body memory (famcli/memory/mushroom_body.py) against a hand-worked network and a plain reference."""

from __future__ import annotations

import numpy as np
import pytest

from famcli.infra.errors import InputError, ParameterError
from famcli.memory import MushroomBody, load_memory, save_memory

#: The hand-worked network: 3 KCs over 4 inputs, KC0 = x0 + x1, KC1 = x1 + x2, KC2 = x2 + x3.
HAND_WIRING = np.array([[0, 1], [1, 2], [2, 3]], dtype=np.int32)


@pytest.fixture
def hand_wired(monkeypatch):
    monkeypatch.setattr(MushroomBody, "_wire", lambda self, n: HAND_WIRING.copy())

    def make(**params):
        return MushroomBody(n_kcs=3, inputs_per_kc=2, active_fraction=1 / 3, **params)

    return make


def test_hand_worked_top_k(hand_wired):
    # training view t = [3, 1, 0, 0]: a = [4, 1, 0], KC0 fires (k = 1), so w = [0, 1, 1]
    mb = hand_wired(coding="top-k").fit(np.array([[3.0, 1, 0, 0]]))
    np.testing.assert_array_equal(mb.weights_, [0, 1, 1])
    queries = np.array([
        [0.0, 0, 2, 1],  # a = [0, 2, 3]: KC2 fires, o = w2 = 1
        [2.0, 2, 0, 0],  # a = [4, 2, 0]: KC0 fires, o = 0
        [0.0, 1, 0, 1],  # a = [1, 1, 1]: a three-way tie goes to the lowest KC, KC0: o = 0
        [0.0, 0, 1, 1],  # a = [0, 1, 2]: KC2, o = 1
    ])
    np.testing.assert_array_equal(mb.score_samples(queries), [-1, 0, 0, -1])


def test_hand_worked_threshold(hand_wired):
    # t's activations [4, 1, 0]; N = 3, m = round(3 / 3) = 1: θ is the value below the largest, 1
    mb = hand_wired(coding="threshold").fit(np.array([[3.0, 1, 0, 0]]))
    assert mb.threshold_ == 1.0
    np.testing.assert_array_equal(mb.weights_, [0, 1, 1])
    # [0, 2, 3] > 1: KC1 and KC2, o = 2; [4, 2, 0]: KC0 and KC1, o = 1; [1, 1, 1]: none, o = 0
    np.testing.assert_array_equal(mb.score_samples(np.array([[0.0, 0, 2, 1], [2.0, 2, 0, 0], [0.0, 1, 0, 1]])),
                                  [-2, -1, 0])


def test_hand_worked_depression_and_partial_fit(hand_wired):
    # depression 0.5: each training view halves the weights of the KCs it activates (top-1 here)
    mb = hand_wired(coding="top-k", depression=0.5).fit(np.array([[3.0, 1, 0, 0], [2.0, 2, 0, 0]]))
    np.testing.assert_array_equal(mb.weights_, [0.25, 1, 1])  # KC0 twice
    mb.partial_fit(np.array([[0.0, 0, 1, 1]]))  # KC2 once more
    np.testing.assert_array_equal(mb.weights_, [0.25, 1, 0.5])
    assert mb.n_samples_seen_ == 3
    np.testing.assert_array_equal(mb.score_samples(np.array([[1.0, 0, 0, 0], [0.0, 0, 0, 9]])), [-0.25, -0.5])


def _reference_familiarity(mb: MushroomBody, train: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """The model written out plainly: a dense 0/1 connectivity matrix, a full sort for θ, a stable sort for the
    top k, and one weight update per training view in order."""
    n_kcs, d = mb.n_kcs, train.shape[1]
    C = np.zeros((n_kcs, d))
    for k, inputs in enumerate(mb.wiring_):
        C[k, inputs] = 1.0
    k_active = max(1, round(mb.active_fraction * n_kcs))

    def active(A):
        if mb.coding == "threshold":
            return A > theta
        rows = np.zeros(A.shape, dtype=bool)
        for i, a in enumerate(A):
            order = np.lexsort((np.arange(n_kcs), -a))  # largest first, ties to the lower KC index
            rows[i, order[:k_active]] = True
        return rows

    theta = np.nan
    if mb.coding == "threshold":
        values = np.sort((train @ C.T).ravel())
        m = max(1, round(mb.active_fraction * values.size))
        theta = values[values.size - m - 1]
    w = np.ones(n_kcs)
    for view in train:
        w[active((view @ C.T)[None])[0]] *= 1 - mb.depression
    return -(active(queries @ C.T) @ w)


@pytest.mark.parametrize("coding", ["threshold", "top-k"])
@pytest.mark.parametrize("depression", [1.0, 0.3])
def test_equals_a_plain_reference_on_random_views(coding, depression):
    # pixel levels: every sum is exact in any order, so the activations, θ and the codes must be equal
    rng = np.random.default_rng(7)
    train = rng.integers(0, 256, (12, 60)).astype(np.float64)
    queries = np.concatenate([train[:3], rng.integers(0, 256, (9, 60)).astype(np.float64)])
    mb = MushroomBody(n_kcs=700, inputs_per_kc=6, active_fraction=0.05, coding=coding, depression=depression,
                      random_state=3).fit(train)
    got, want = mb.score_samples(queries), _reference_familiarity(mb, train, queries)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)
    if depression == 1:  # a trained view's active KCs are all silenced: familiarity 0, the most there is
        assert (got[:3] == 0).all() and (got[3:] < 0).all()


@pytest.mark.parametrize("n_kcs, fraction", [(90, 0.07), (100, 0.05)], ids=["m-over-blocks", "m-one-block"])
def test_threshold_from_blocks_equals_the_full_sort(monkeypatch, n_kcs, fraction):
    # the threshold keeps only the m + 1 largest activations across blocks; tiny blocks must give the full sort's
    # (the second case: m = 200, exactly one block of two views of 100 KCs)
    import famcli.memory.mushroom_body as mbmod

    rng = np.random.default_rng(1)
    X = rng.random((40, 30))
    whole = MushroomBody(n_kcs=n_kcs, inputs_per_kc=4, active_fraction=fraction).fit(X)
    monkeypatch.setattr(mbmod, "_BLOCK_VALUES", 200)  # two views a block (90 KCs: two views too)
    blocked = MushroomBody(n_kcs=n_kcs, inputs_per_kc=4, active_fraction=fraction).fit(X)
    values = np.sort(mbmod.kc_activations(X, whole.wiring_).ravel())
    m = round(fraction * values.size)
    assert whole.threshold_ == blocked.threshold_ == values[values.size - m - 1]
    assert ((mbmod.kc_activations(X, whole.wiring_) > whole.threshold_).sum() == m)  # no ties in random data
    np.testing.assert_array_equal(whole.weights_, blocked.weights_)


def test_the_wiring_is_distinct_in_range_seeded_and_uniform():
    X = np.zeros((1, 360))
    mb = MushroomBody(random_state=5).fit(X)
    W = mb.wiring_
    assert W.shape == (20000, 10) and W.dtype == np.int32
    assert (np.diff(W, axis=1) > 0).all() and W.min() >= 0 and W.max() < 360  # ascending, so distinct
    np.testing.assert_array_equal(MushroomBody(random_state=5).fit(X).wiring_, W)
    assert (MushroomBody(random_state=6).fit(X).wiring_ != W).any()
    uses = np.bincount(W.ravel(), minlength=360)  # 200,000 draws over 360 inputs: 555.6 each on average
    chi2 = ((uses - uses.mean()) ** 2 / uses.mean()).sum()
    assert chi2 < 360 + 5 * np.sqrt(2 * 360)  # χ² with 359 degrees of freedom, five s.d. above its mean


@pytest.mark.parametrize("n, k", [(5, 2), (4, 3), (6, 1)])
def test_every_set_of_inputs_is_equally_likely(n, k):
    """Not only each input: each of the C(n, k) sets is drawn equally often (χ² over the sets), and k = n
    wires every input."""
    from itertools import combinations

    from famcli.memory.mushroom_body import draw_wiring

    W = draw_wiring(60000, k, n, np.random.default_rng(11))
    sets = list(combinations(range(n), k))
    counts = np.array([np.all(W == s, axis=1).sum() for s in sets])
    assert counts.sum() == len(W)  # every row is one of the sets: distinct and ascending
    expected = len(W) / len(sets)
    chi2 = ((counts - expected) ** 2 / expected).sum()
    dof = len(sets) - 1
    assert chi2 < dof + 5 * np.sqrt(2 * dof)
    np.testing.assert_array_equal(draw_wiring(3, n, n, np.random.default_rng(0)), np.tile(np.arange(n), (3, 1)))


def test_rotation_scan_equals_scoring_each_rolled_view():
    rng = np.random.default_rng(2)
    h, w = 4, 9
    train = rng.random((5, h * w))
    mb = MushroomBody(n_kcs=300, inputs_per_kc=5, active_fraction=0.05, coding="top-k").fit(train)
    F = mb.score_rotations(train[:3], w)
    want = [[mb.score_samples(np.roll(v.reshape(h, w), k, axis=1).ravel())[0] for k in range(w)] for v in train[:3]]
    np.testing.assert_array_equal(F, want)
    assert (F[:, 0] == F.max(axis=1)).all()  # each trained view is most familiar unrotated
    with pytest.raises(ParameterError, match="width_px 7 does not divide the 36 values"):
        mb.score_rotations(train[:1], 7)


@pytest.mark.parametrize("coding", ["threshold", "top-k"])
def test_file_round_trip(tmp_path, coding):
    X = np.random.default_rng(4).random((6, 40))
    mb = MushroomBody(n_kcs=200, inputs_per_kc=3, active_fraction=0.05, coding=coding, depression=0.5,
                      random_state=9).fit(X)
    again = load_memory(save_memory(mb, tmp_path / "mb.npz"))
    assert type(again) is MushroomBody and again.get_params() == mb.get_params()
    assert again.wiring_.dtype == np.int32 and again.representation is None
    np.testing.assert_array_equal(again.score_samples(X), mb.score_samples(X))
    np.testing.assert_array_equal(again.weights_, mb.weights_)
    assert again.threshold_ == mb.threshold_ if coding == "threshold" else np.isnan(again.threshold_)


def test_damaged_files_are_refused(tmp_path):
    X = np.random.default_rng(4).random((6, 40))
    mb = MushroomBody(n_kcs=200, inputs_per_kc=3, active_fraction=0.05, depression=0.5, random_state=9).fit(X)
    path = save_memory(mb, tmp_path / "mb.npz")

    def rewritten(name, **arrays):
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        data.update(arrays)
        np.savez(tmp_path / name, **data)
        return tmp_path / name

    bad_wiring = mb.wiring_.copy()
    bad_wiring[0, 0] = 40
    with pytest.raises(InputError, match="damaged mb memory: the wiring names inputs outside the 40 values"):
        load_memory(rewritten("w.npz", wiring=bad_wiring))
    with pytest.raises(InputError, match=r"damaged mb memory: weights of shape \(200,\) are not 200 numbers in"):
        load_memory(rewritten("g.npz", weights=np.full(200, 2.0)))
    with pytest.raises(InputError, match="stored array 'threshold' holds NaN or infinite values"):
        load_memory(rewritten("t.npz", threshold=np.array(np.nan)))
    with pytest.raises(InputError, match="damaged mb memory: wiring of shape \\(200, 2\\)"):
        load_memory(rewritten("s.npz", wiring=mb.wiring_[:, :2]))
    with np.load(path, allow_pickle=False) as z:
        np.savez(tmp_path / "nothr.npz", **{k: z[k] for k in z.files if k != "threshold"})
    with pytest.raises(InputError, match="damaged mb memory: array 'threshold' is missing"):
        load_memory(tmp_path / "nothr.npz")


@pytest.mark.parametrize("params, words", [
    (dict(n_kcs=0), "n_kcs must be at least 1"),
    (dict(inputs_per_kc=2.5), "inputs_per_kc must be a whole number"),
    (dict(active_fraction=0.0), r"active_fraction must be a fraction in \(0, 1\]"),
    (dict(depression=1.5), r"depression must be a fraction in \(0, 1\]"),
    (dict(coding="k-winners"), "unknown sparse coding 'k-winners' \\(known: threshold, top-k\\)"),
    (dict(inputs_per_kc=41), "inputs_per_kc 41 is more than the 40 values of a vector: choose at most 40"),
    (dict(random_state=1.5), "random_state must be a whole number or None, got 1.5"),
    (dict(active_fraction=True), r"active_fraction must be a fraction in \(0, 1\], got True"),
])
def test_bad_parameters_are_refused_by_fit(params, words):
    with pytest.raises(ParameterError, match=words):
        MushroomBody(**params).fit(np.ones((2, 40)))


def test_top_k_ties_go_to_the_lower_kc_index():
    from famcli.memory.mushroom_body import sparse_code

    A = np.array([[1.0, 3, 3, 3, 0], [5.0, 3, 3, 3, 0], [1.0, 2, 3, 4, 5], [2.0, 2, 2, 2, 2]])
    got = sparse_code(A, "top-k", 2, np.nan)
    np.testing.assert_array_equal(got, [[0, 1, 1, 0, 0], [1, 1, 0, 0, 0], [0, 0, 0, 1, 1], [1, 1, 0, 0, 0]])
    np.testing.assert_array_equal(sparse_code(A, "threshold", 2, 2.5), A > 2.5)


def test_the_homing_figure_has_a_panel_per_memory_flown():
    """The thesis's memories first, then the mushroom body, then a plugin's (by name): one titled panel each."""
    import matplotlib

    matplotlib.use("Agg")
    import pandas as pd

    from famcli.report.homing_figures import plot_homing_paths

    rows = [dict(trial=0, strategy="window", representation="raw", memory=m, x=float(k), y=0.0)
            for m in ("zz-plugin", "mb", "perfect") for k in range(3)]
    fig = plot_homing_paths([0.0, 1.0], [0.0, 0.0], pd.DataFrame(rows))
    assert [ax.get_title() for ax in fig.axes] == ["perfect memory", "mushroom body", "zz-plugin"]


def test_a_one_view_memory_with_every_input_wired_round_trips(tmp_path):
    """The edge cases a file may hold: one learned view, KCs that sum every input, a representation record."""
    X = np.random.default_rng(8).random((1, 4))
    mb = MushroomBody(n_kcs=5, inputs_per_kc=4, active_fraction=0.4, coding="top-k",
                      representation={"name": "raw", "size": [2, 2]}).fit(X)
    again = load_memory(save_memory(mb, tmp_path / "one.npz"))
    assert again.representation == {"name": "raw", "size": [2, 2]} and again.n_samples_seen_ == 1
    np.testing.assert_array_equal(again.score_samples(X), [0.0])
    assert np.isnan(mb.threshold_)  # top-k has no threshold


@pytest.mark.parametrize("arrays, words", [
    (lambda mb: {"wiring": np.where(mb.wiring_ == mb.wiring_[0, 0], -1, mb.wiring_)}, "names inputs outside"),
    (lambda mb: {"weights": np.full(199, 0.5)}, r"weights of shape \(199,\) are not 200 numbers"),
    (lambda mb: {"weights": np.full(200, -0.5)}, r"weights of shape \(200,\) are not 200 numbers in \[0, 1\]"),
], ids=["negative-input", "weights-short", "weights-negative"])
def test_more_damaged_files_are_refused(tmp_path, arrays, words):
    X = np.random.default_rng(4).random((6, 40))
    mb = MushroomBody(n_kcs=200, inputs_per_kc=3, active_fraction=0.05).fit(X)
    path = save_memory(mb, tmp_path / "mb.npz")
    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    np.savez(tmp_path / "bad.npz", **{**data, **arrays(mb)})
    with pytest.raises(InputError, match=words):
        load_memory(tmp_path / "bad.npz")


def test_the_memory_estimate_is_the_wiring_the_weights_and_four_blocks(monkeypatch):
    """fit refuses a mushroom body whose estimate (int32 wiring, float64 weights, four float64 blocks of
    activations) exceeds the memory available, and builds one that fits exactly."""
    import famcli.infra.limits as limits
    import famcli.memory.mushroom_body as mbmod

    n_kcs, per = 3000, 7
    need = 4 * n_kcs * per + 8 * n_kcs + 4 * 8 * max(mbmod._BLOCK_VALUES, n_kcs)
    X = np.random.default_rng(0).random((3, 50))
    monkeypatch.setattr(limits, "memory_limit", lambda: limits.MemoryLimit(need, "the test's limit"))
    assert MushroomBody(n_kcs=n_kcs, inputs_per_kc=per).fit(X).wiring_.shape == (n_kcs, per)
    monkeypatch.setattr(limits, "memory_limit", lambda: limits.MemoryLimit(need - 1, "the test's limit"))
    with pytest.raises(ParameterError, match="a mushroom body of 3,000 Kenyon cells needs about .*the test's limit"
                                             r"\): choose fewer KCs") as info:
        MushroomBody(n_kcs=n_kcs, inputs_per_kc=per).fit(X)
    assert info.value.param == "n_kcs"


def test_a_new_wiring_is_not_scored_with_the_old_ones_matrix():
    rng = np.random.default_rng(3)
    mb = MushroomBody(n_kcs=300, inputs_per_kc=4, active_fraction=0.05, random_state=1)
    a, b = rng.random((4, 30)), rng.random((4, 30))
    mb.fit(a).score_samples(b)  # makes the matrix of the first wiring
    mb.set_params(random_state=2).fit(a)  # another wiring
    np.testing.assert_array_equal(mb.score_samples(b), MushroomBody(n_kcs=300, inputs_per_kc=4, active_fraction=0.05,
                                                                    random_state=2).fit(a).score_samples(b))


def test_kc_sums_are_float64_whatever_the_input():
    from famcli.memory.mushroom_body import kc_activations, kc_matrix

    X = np.array([[2.0 ** 24, 1.0, 0.0]], dtype=np.float32)  # 2^24 + 1 has no float32
    wiring = np.array([[0, 1]], dtype=np.int32)  # the last input is wired to no KC: the matrix is still 1 × 3
    assert kc_matrix(wiring, 3).shape == (1, 3)
    assert kc_activations(X, wiring).tolist() == [[2.0 ** 24 + 1]]


def test_every_kc_fires_at_fraction_one_and_width_one_scans_are_views(tmp_path):
    X = np.random.default_rng(5).random((3, 6))
    mb = MushroomBody(n_kcs=40, inputs_per_kc=2, active_fraction=1.0).fit(X[:1])  # threshold below every sum
    np.testing.assert_array_equal(mb.weights_, np.zeros(40))
    mb = MushroomBody(n_kcs=40, inputs_per_kc=2, active_fraction=0.1, coding="top-k").fit(X[:1])
    np.testing.assert_array_equal(mb.score_rotations(X, 1)[:, 0], mb.score_samples(X))


def test_rotation_scans_in_blocks_of_one_view(monkeypatch):
    import famcli.memory.mushroom_body as mbmod

    rng = np.random.default_rng(2)
    train = rng.random((5, 36))
    mb = MushroomBody(n_kcs=300, inputs_per_kc=5, active_fraction=0.05, coding="top-k").fit(train)
    monkeypatch.setattr(mbmod, "_BLOCK_VALUES", 300 * 9)  # one view a block
    blocked = mb.score_rotations(train, 9)
    want = [[mb.score_samples(np.roll(v.reshape(4, 9), k, axis=1).ravel())[0] for k in range(9)] for v in train]
    np.testing.assert_array_equal(blocked, want)


def test_threshold_scores_in_blocks_of_kcs_equal_the_reference(monkeypatch):
    import famcli.memory.mushroom_body as mb_module

    monkeypatch.setattr(mb_module, "_SCORE_BLOCK_KCS", 7)  # 700 KCs: a hundred blocks, the last one short
    rng = np.random.default_rng(8)
    train = rng.integers(0, 256, (6, 40)).astype(np.float64)
    queries = np.concatenate([train[:2], rng.integers(0, 256, (7, 40)).astype(np.float64)])
    mb = MushroomBody(n_kcs=700, inputs_per_kc=5, active_fraction=0.05, depression=0.4, random_state=2).fit(train)
    assert (mb.weights_ > 0).sum() > 7 * 2  # several blocks of KCs still count
    np.testing.assert_allclose(mb.score_samples(queries), _reference_familiarity(mb, train, queries), rtol=1e-12)


def test_threshold_scores_follow_the_weights_and_the_wiring():
    """The live KCs' blocks are made again after partial_fit (weights changed in place) and after a refit
    with another wiring whose weights are equal to the old ones."""
    rng = np.random.default_rng(4)
    train = rng.random((4, 20))
    queries = rng.random((5, 20))
    params = dict(n_kcs=300, inputs_per_kc=4, active_fraction=0.05)
    mb = MushroomBody(**params).fit(train[:2])
    before = mb.score_samples(queries)
    mb.partial_fit(train[2:])
    fresh = MushroomBody(**params).fit(train[:2]).partial_fit(train[2:])
    np.testing.assert_array_equal(mb.score_samples(queries), fresh.score_samples(queries))
    assert (mb.score_samples(queries) != before).any()  # the second half of the route did silence more KCs

    # Trained on black views no KC fires (θ = 0): every weight stays 1, whatever the wiring. A sparse query
    # then fires the KCs wired to one of its lit pixels, which depends on the wiring.
    black = np.zeros((2, 20))
    sparse_queries = queries * (rng.random(queries.shape) < 0.15)
    mb = MushroomBody(**params, random_state=0).fit(black)
    first = mb.score_samples(sparse_queries)
    mb.random_state = 1
    mb.fit(black)
    assert (mb.weights_ == 1).all()
    want = MushroomBody(**params, random_state=1).fit(black).score_samples(sparse_queries)
    np.testing.assert_array_equal(mb.score_samples(sparse_queries), want)
    assert (want != first).any()
