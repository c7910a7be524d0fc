"""Representations raw, hsv, edges, textons (histograms), the registry and dataset encoding.

Every expected number below is worked out by hand from the definitions in
docs/representations.md (and the thesis), not by running the code under test.
"""

from __future__ import annotations

import numpy as np
import pytest

from famcli.infra.errors import InputError, ParameterError
from famcli.features import (
    HsvHistogram,
    RawPixels,
    TextonDictionary,
    TextonHistogram,
    VerticalEdges,
    make_representation,
    representation_from_params,
    representation_names,
)


# -- raw -------------------------------------------------------------------------------------------
def test_raw_inter_area_2x2_blocks_are_block_means():
    # 4x4 -> 2x2: INTER_AREA averages each 2x2 block (means chosen to be whole numbers).
    img = np.array(
        [
            [10, 20, 0, 0],
            [30, 40, 0, 4],
            [200, 200, 90, 110],
            [200, 200, 100, 100],
        ],
        dtype=np.uint8,
    )
    v = RawPixels(size=(2, 2)).encode(img[None])
    expected = np.array([[25, 1, 200, 100]], dtype=np.float64) / 255.0  # row-major blocks
    assert v.dtype == np.float32 and v.shape == (1, 4)
    np.testing.assert_allclose(v, expected, rtol=0, atol=1e-7)


def test_raw_non_square_resize_and_row_major_order():
    # 6 wide x 2 high -> 3x1: horizontal pairs averaged, the single output row is the mean of both rows.
    img = np.array([[0, 10, 20, 30, 100, 100], [10, 20, 30, 40, 200, 200]], dtype=np.uint8)
    v = RawPixels(size=(3, 1)).encode(img[None])[0]
    np.testing.assert_allclose(v * 255.0, [(0 + 10 + 10 + 20) / 4, (20 + 30 + 30 + 40) / 4, 150.0], atol=1e-4)


def test_raw_colour_to_grey_uses_rec601_weights():
    # cv2 RGB2GRAY = 0.299 R + 0.587 G + 0.114 B, rounded: red 76.2 -> 76, green 149.7 -> 150, blue 29.1 -> 29.
    img = np.array([[[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 255]]], dtype=np.uint8)
    v = RawPixels(size=None).encode(img[None])[0]
    np.testing.assert_allclose(v * 255.0, [76, 150, 29, 255], atol=1e-4)
    assert make_representation("raw", size=(64, 36)).encode(np.zeros((2, 72, 128, 3), np.uint8)).shape == (2, 64 * 36)


# -- hsv -------------------------------------------------------------------------------------------
def _hue_bin(hue_deg: float, bins: int = 25) -> int:
    """The documented rule: H8 = round(256 h / 360) mod 256, bin = floor(H8 · bins / 256)."""
    h8 = int(np.floor(256.0 * hue_deg / 360.0 + 0.5)) % 256
    return h8 * bins // 256


def test_hsv_histogram_of_known_colours_counts_by_hand():
    colours = [  # (RGB, number of pixels, hue in degrees or None, value V, selected?)
        ((255, 0, 0), 30, 0.0, 255, True),  # red
        ((0, 255, 0), 20, 120.0, 255, True),  # green
        ((0, 0, 100), 10, 240.0, 100, True),  # dark blue
        ((255, 204, 204), 5, 0.0, 255, True),  # saturation exactly 51/255 = 0.2: kept
        ((255, 0, 43), 5, 360.0 - 60.0 * 43 / 255, 255, True),  # hue 349.9 deg: last hue bin
        ((250, 201, 201), 10, None, 250, False),  # saturation 49/250 = 0.196: dropped
        ((128, 128, 128), 15, None, 128, False),  # grey
        ((0, 0, 0), 5, None, 0, False),  # black
    ]
    pixels = [np.tile(np.array(rgb, np.uint8), (n, 1)) for rgb, n, *_ in colours]
    img = np.concatenate(pixels).reshape(10, 10, 3)
    assert _hue_bin(0.0) == 0 and _hue_bin(120.0) == 8 and _hue_bin(240.0) == 16 and _hue_bin(349.88) == 24
    expected = np.zeros(50)
    n_sel = 0
    for rgb, n, hue, value, keep in colours:
        if keep:
            expected[_hue_bin(hue)] += n
            expected[25 + value * 25 // 256] += n
            n_sel += n
    expected /= n_sel  # each half by the 70 selected pixels
    assert n_sel == 70
    v = HsvHistogram().encode(img[None])[0]
    assert v.shape == (50,) and v.dtype == np.float32
    np.testing.assert_allclose(v, expected, atol=1e-7)
    # hue: red 35, green 20, blue 10, pink-red 5 in bin 24; value: 255 -> bin 24 (60), 100 -> bin 9 (10)
    np.testing.assert_allclose(v[[0, 8, 16, 24]] * 70, [35, 20, 10, 5], atol=1e-5)
    np.testing.assert_allclose(v[[25 + 9, 25 + 24]] * 70, [10, 60], atol=1e-5)
    np.testing.assert_allclose([v[:25].sum(), v[25:].sum()], [1.0, 1.0], atol=1e-6)


def test_hsv_unsaturated_image_gives_zeros_and_batch_matches_single():
    grey = np.full((8, 8, 3), 128, np.uint8)
    assert not HsvHistogram().encode(grey[None]).any()
    rng = np.random.default_rng(3)
    batch = rng.integers(0, 256, (3, 16, 20, 3), dtype=np.uint8)
    rep = HsvHistogram(bins=10, min_saturation=0.5)
    enc = rep.encode(batch)
    assert enc.shape == (3, 20)
    for i in range(3):
        np.testing.assert_array_equal(enc[i], rep.encode_one(batch[i]))
    # Independent float reference for the selection rule (S = (V - min) / V >= 0.5, rounded as OpenCV does).
    img = batch[0].astype(np.int64)
    vmax, vmin = img.max(-1), img.min(-1)
    s8 = np.where(vmax > 0, np.floor(255.0 * (vmax - vmin) / np.maximum(vmax, 1) + 0.5), 0)
    sel = s8 >= 128  # ceil(0.5 * 255) = 128
    ref_value = np.bincount((vmax[sel] * 10) // 256, minlength=10) / sel.sum()
    np.testing.assert_allclose(enc[0, 10:], ref_value, atol=1e-6)


def test_hsv_needs_colour():
    with pytest.raises(InputError, match="colour"):
        HsvHistogram().encode(np.zeros((2, 8, 8), np.uint8))


# -- edges -----------------------------------------------------------------------------------------
def test_edges_vertical_step_is_split_between_the_two_step_columns():
    # Columns 0..11 black, 12..29 at 200. Sobel x = [-1 0 1; -2 0 2; -1 0 1]: columns 11 and 12 see a
    # left-right difference of 200 weighted 1+2+1 in every row (reflected border rows repeat the row),
    # i.e. 800 per row; all other columns 0. Normalised to sum 1: 0.5 and 0.5.
    img = np.zeros((20, 30), np.uint8)
    img[:, 12:] = 200
    v = VerticalEdges(size=None).encode(img[None])[0]
    expected = np.zeros(30)
    expected[[11, 12]] = 0.5
    np.testing.assert_allclose(v, expected, atol=1e-7)
    # Downscaled 2x with INTER_AREA the step sits between columns 5 and 6 (block means stay 0 / 200).
    v2 = VerticalEdges(size=(15, 10)).encode(np.stack([img, img]))
    expected2 = np.zeros(15)
    expected2[[5, 6]] = 0.5
    np.testing.assert_allclose(v2, [expected2, expected2], atol=1e-7)


def test_edges_horizontal_edge_and_flat_image_give_zeros():
    img = np.zeros((2, 12, 16), np.uint8)
    img[0, 6:, :] = 255  # a horizontal edge: no x-derivative anywhere
    v = VerticalEdges(size=None).encode(img)
    assert v.shape == (2, 16) and not v.any()


def test_edges_ramp_profile():
    # A linear ramp of slope 10 per column: Sobel x = (10·2)·4 = 80 in interior columns; the border
    # columns reflect (column -1 = column 1), so their derivative is 0.
    img = np.tile((np.arange(8) * 10).astype(np.uint8), (5, 1))
    v = VerticalEdges(size=None).encode(img[None])[0]
    expected = np.array([0, 80, 80, 80, 80, 80, 80, 0], float)
    np.testing.assert_allclose(v, expected / expected.sum(), atol=1e-7)


# -- texton histograms -----------------------------------------------------------------------------
def _three_textons() -> TextonDictionary:
    black = np.zeros(4)
    white = np.ones(4)
    edge = np.array([0, 1, 0, 1.0])  # 2x2 row-major: left column black, right column white
    return TextonDictionary.from_textons(np.stack([black, white, edge]), patch_size=2)


def test_texton_histogram_of_a_step_image_counts_by_hand():
    # 3x6 image, columns 0-2 black, 3-5 white; 2x2 patches at 2 rows x 5 columns = 10 patches:
    # corner columns 0, 1 -> black (texton 0), 2 -> edge (texton 2), 3, 4 -> white (texton 1).
    img = np.zeros((3, 6), np.uint8)
    img[:, 3:] = 255
    rep = TextonHistogram(_three_textons())
    h = rep.encode(img[None])[0]
    np.testing.assert_allclose(h, [4 / 10, 4 / 10, 2 / 10], atol=1e-7)
    np.testing.assert_array_equal(rep.labels(img), [[0, 0, 2, 1, 1], [0, 0, 2, 1, 1]])


def test_patches_equal_to_textons_are_assigned_to_themselves():
    rng = np.random.default_rng(0)
    d = TextonDictionary.from_textons(rng.random((50, 25)), patch_size=5)
    np.testing.assert_array_equal(d.transform(d.textons_), np.arange(50))
    np.testing.assert_array_equal(d.transform(d.textons_.reshape(50, 5, 5)[::-1]), np.arange(50)[::-1])
    # distances = the SSD written out
    P = rng.random((7, 25)).astype(np.float32)
    ref = ((P[:, None, :].astype(np.float64) - d.textons_[None].astype(np.float64)) ** 2).sum(-1)
    np.testing.assert_allclose(d.distances(P), ref, atol=1e-5)


def test_image_tiled_from_textons_histogram_is_the_tile_counts():
    # Textons: 3 distinct 2x2 patterns. An image made of non-overlapping tiles has its tile patches at
    # even corners; take every patch, count by brute force in float64 (the reference).
    rng = np.random.default_rng(1)
    d = TextonDictionary.from_textons(rng.random((6, 9)), patch_size=3)
    img = rng.integers(0, 256, (40, 50), dtype=np.uint8)
    h = TextonHistogram(d).encode(img[None])[0]
    win = np.lib.stride_tricks.sliding_window_view(img, (3, 3)).reshape(-1, 9) / 255.0
    dist = ((win[:, None, :] - d.textons_[None].astype(np.float64)) ** 2).sum(-1)
    ref = np.bincount(dist.argmin(1), minlength=6) / len(win)
    np.testing.assert_allclose(h, ref, atol=1e-7)
    assert len(win) == 38 * 48


def test_duplicate_textons_tie_to_the_lowest_index():
    t = np.array([[0.2] * 4, [0.2] * 4, [0.9] * 4])
    d = TextonDictionary.from_textons(t, patch_size=2)
    img = np.full((4, 4), 51, np.uint8)  # 51 / 255 = 0.2 exactly at every patch
    np.testing.assert_allclose(TextonHistogram(d).encode(img[None])[0], [1.0, 0.0, 0.0])


def test_texton_histograms_sum_to_one_full_and_subsampled():
    rng = np.random.default_rng(2)
    d = TextonDictionary.from_textons(rng.random((50, 25)), patch_size=5)
    imgs = rng.integers(0, 256, (3, 30, 41, 3), dtype=np.uint8)
    full = TextonHistogram(d).encode(imgs)
    sub = TextonHistogram(d, patches_per_image=100).encode(imgs)
    np.testing.assert_allclose(full.sum(1), 1.0, atol=1e-5)
    np.testing.assert_allclose(sub.sum(1), 1.0, atol=1e-5)
    # a histogram of 100 patches has multiples of 1/100; of all 26*37 patches multiples of 1/962
    np.testing.assert_allclose(sub * 100, np.rint(sub * 100), atol=1e-4)
    np.testing.assert_allclose(full * 962, np.rint(full * 962), atol=1e-3)


def _pcg32_reference(initstate: int, initseq: int, n: int) -> list[int]:
    """PCG32 (pcg32_srandom_r / pcg32_random_r of the PCG C library) one output at a time, in Python ints."""
    mask = (1 << 64) - 1
    state, inc = 0, ((initseq << 1) | 1) & mask

    def step() -> int:
        nonlocal state
        old = state
        state = (old * 6364136223846793005 + inc) & mask
        x = (((old >> 18) ^ old) >> 27) & 0xFFFFFFFF
        rot = old >> 59
        return ((x >> rot) | (x << ((-rot) & 31))) & 0xFFFFFFFF

    step()
    state = (state + initstate) & mask
    step()
    return [step() for _ in range(n)]


def _first_distinct_reference(total: int, n: int, key: int, seed: int) -> list[int]:
    """The sampler's rule drawn one by one: floor(r * total / 2^32), repeats skipped, the first n kept."""
    k = n
    while True:  # the stream is fixed: more draws only extend it
        out: list[int] = []
        for r in _pcg32_reference(key, seed, k):
            pos = (r * total) >> 32
            if pos not in out:
                out.append(pos)
                if len(out) == n:
                    return out
        k *= 2


def test_pcg32_matches_its_published_test_vector_and_a_scalar_reference():
    from famcli.features.sampling import pcg32_outputs, pcg32_seed

    # pcg32-demo of the PCG C library (pcg32_srandom_r(&rng, 42u, 54u)), round 1, as published
    published = [0xA15C02B7, 0x7B47F409, 0xBA1D3330, 0x83D2F293, 0xBFA4784B, 0xCBED606E]
    assert _pcg32_reference(42, 54, 6) == published
    got, _ = pcg32_outputs(*pcg32_seed(42, 54), 6)
    assert got.dtype == np.uint32 and got.tolist() == published
    # the vectorised jump-ahead across its 4096-output blocks, and resumed from the returned state
    state, inc = pcg32_seed(2**40 + 12345, 2**63 + 7)
    a, state = pcg32_outputs(state, inc, 5000)
    b, _ = pcg32_outputs(state, inc, 3300)
    # assert_array_equal: a wrong stream fails at once (pytest's diff of two 8300-item lists takes minutes)
    np.testing.assert_array_equal(np.concatenate([a, b]), np.array(_pcg32_reference(2**40 + 12345, 2**63 + 7, 8300),
                                                                   dtype=np.uint32))


def test_patch_sample_is_the_first_distinct_pcg32_draws_seeded_by_the_image():
    from famcli.features.sampling import frame_key, sample_positions

    rng = np.random.default_rng(4)
    d = TextonDictionary.from_textons(rng.random((20, 25)), patch_size=5)
    img = rng.integers(0, 256, (60, 80), dtype=np.uint8)
    other = img.copy()
    other[0, 0] ^= 1
    batch = np.stack([img, img, other])
    a = TextonHistogram(d, patches_per_image=200, random_state=7).encode(batch)
    np.testing.assert_array_equal(a, TextonHistogram(d, patches_per_image=200, random_state=7).encode(batch))
    # the sample is seeded by the image's bytes and the seed: equal images anywhere in a batch are equal …
    np.testing.assert_array_equal(a[0], a[1])
    one = TextonHistogram(d, patches_per_image=200, random_state=7)
    np.testing.assert_array_equal(one.encode(img[None], first_index=5)[0], a[0])
    # … one grey level changed, or another seed, draws another sample
    assert not np.array_equal(a[0], a[2])
    assert not np.array_equal(a[0], TextonHistogram(d, patches_per_image=200, random_state=8).encode(img[None])[0])
    # the positions, worked out one draw at a time from the PCG32 definition
    key = int(img.astype(np.int64).sum()) % 2**32
    assert frame_key(img) == key
    flat = _first_distinct_reference(56 * 76, 200, key, 7)
    assert sample_positions(56 * 76, 200, key, 7).tolist() == flat and len(set(flat)) == 200
    win = np.lib.stride_tricks.sliding_window_view(img, (5, 5)).reshape(-1, 25)[flat] / 255.0
    dist = ((win[:, None, :] - d.textons_[None].astype(np.float64)) ** 2).sum(-1)
    np.testing.assert_allclose(a[0], np.bincount(dist.argmin(1), minlength=20) / 200, atol=1e-7)
    # nearly every patch (coupon collecting over many repeats) and n at least the number of patches
    assert sorted(sample_positions(50, 49, 3, 0).tolist()) == sorted(_first_distinct_reference(50, 49, 3, 0))
    np.testing.assert_array_equal(TextonHistogram(d, patches_per_image=10**6).encode(img[None]),
                                  TextonHistogram(d).encode(img[None]))


def test_pcg32_block_powers_computed_afresh_are_the_lcg_powers(monkeypatch):
    # The powers and per-stream sums are cached in the module: an earlier test (or, under mutmut, the
    # parent process a mutant is forked from) fills them, so they are emptied here and built again.
    from famcli.features import sampling

    monkeypatch.setattr(sampling, "_POWERS", None)
    monkeypatch.setattr(sampling, "_INC_SUMS", {})
    a, mask = 6364136223846793005, (1 << 64) - 1
    pw, sums, a_block, s_block = sampling._powers()
    # a^k and Σ_{j<k} a^j modulo 2^64, in Python ints, one k at a time
    want_pw, want_sums, power, total = [], [], 1, 0
    for _ in range(4096):
        want_pw.append(power)
        want_sums.append(total)
        total = (total + power) & mask
        power = (power * a) & mask
    assert pw.dtype == np.uint64 and sums.dtype == np.uint64
    assert pw.tolist() == want_pw and sums.tolist() == want_sums
    assert (a_block, s_block) == (power, total)  # a^4096 and Σ_{j<4096} a^j: the jump of one whole block
    # a stream over two whole blocks and a part, from the fresh caches, against the one-at-a-time reference
    state, inc = sampling.pcg32_seed(99, 2**64 - 3)
    got, _ = sampling.pcg32_outputs(state, inc, 2 * 4096 + 17)
    np.testing.assert_array_equal(got, np.array(_pcg32_reference(99, 2**64 - 3, 2 * 4096 + 17), dtype=np.uint32))


def test_frame_key_is_the_byte_sum_modulo_2_32_for_any_shape():
    from famcli.features.sampling import frame_key

    rng = np.random.default_rng(11)
    # grey, 3 and 4 channels (OpenCV's sum), 5 channels, 1-D and 4-D (numpy's): the sum of every byte
    for shape in [(7, 9), (7, 9, 3), (7, 9, 4), (7, 9, 5), (63,), (2, 3, 4, 5), (2, 3, 5, 2)]:
        img = rng.integers(0, 256, shape, dtype=np.uint8)
        assert frame_key(img) == sum(int(v) for v in img.ravel()), shape
    # 4200 × 4200 bytes of 255 sum to 4,498,200,000 ≥ 2^32: the key wraps to 203,232,704
    assert frame_key(np.full((4200, 4200), 255, dtype=np.uint8)) == 4200 * 4200 * 255 - 2**32 == 203_232_704
    # wider integers are summed exactly modulo 2^32 too (2^53 + 1 is not a float64: a float sum loses the 1)
    assert frame_key(np.array([[2**53 + 1, 2**32 + 5]], dtype=np.int64)) == 6


def test_sample_positions_of_one_draw_and_its_bounds():
    from famcli.features.sampling import sample_positions

    # n = 1 is the first draw: floor(r0 · total / 2^32) of the stream seeded (key, seed)
    r0 = _pcg32_reference(12345, 6, 1)[0]
    assert sample_positions(1000, 1, 12345, 6).tolist() == [(r0 * 1000) >> 32]
    assert sample_positions(1000, 1, 12345, 6).tolist() == _first_distinct_reference(1000, 1, 12345, 6)
    # n must be below the number of positions (all of them means no sampling) and at least 1
    for total, n in [(10, 10), (10, 11), (10, 0)]:
        with pytest.raises(ValueError):
            sample_positions(total, n, 0, 0)


def test_sampled_texton_memories_record_their_sampler():
    from famcli.features.base import representation_from_params

    rng = np.random.default_rng(5)
    d = TextonDictionary.from_textons(rng.random((6, 9)), patch_size=3)
    params = TextonHistogram(d, patches_per_image=30).get_params()
    assert params["sampler"] == "pcg32-first-distinct"
    assert "sampler" not in TextonHistogram(d).get_params()  # all patches: nothing sampled, as before
    assert representation_from_params(params, dictionary=d).get_params() == params
    old = {k: v for k, v in params.items() if k != "sampler"}  # a memory from before the PCG32 sampler
    with pytest.raises(InputError, match="rebuild the memory"):
        representation_from_params(old, dictionary=d)


def test_colour_textons_use_rgb_patches_channel_last():
    # 1x1 colour textons: red, green, blue; the histogram is the fraction of each pure colour.
    d = TextonDictionary.from_textons(np.eye(3), patch_size=1, gray=False)
    img = np.zeros((2, 5, 3), np.uint8)
    img[:, :2, 0] = 255
    img[:, 2:, 2] = 255
    np.testing.assert_allclose(TextonHistogram(d).encode(img[None])[0], [0.4, 0.0, 0.6], atol=1e-7)
    with pytest.raises(InputError, match="RGB"):
        TextonHistogram(d).encode(np.zeros((1, 5, 5), np.uint8))


# -- registry and rebuilding ------------------------------------------------------------------------
def test_registry_names_and_textons_without_dictionary_names_the_parameter():
    assert set(representation_names()) >= {"raw", "textons", "hsv", "edges"}
    with pytest.raises(ParameterError, match="texton dictionary") as err:
        make_representation("textons")
    assert err.value.param == "dictionary" and "--" not in str(err.value)
    with pytest.raises(ParameterError, match="known: ") as err:
        make_representation("sift")
    assert err.value.param == "representation"


def test_representation_from_params_round_trip(tmp_path):
    rng = np.random.default_rng(5)
    d = TextonDictionary.from_textons(rng.random((8, 25)), patch_size=5)
    path = d.save(tmp_path / "d.npz")
    imgs = rng.integers(0, 256, (2, 24, 32, 3), dtype=np.uint8)
    reps = [
        make_representation("raw", size=(16, 12)),
        make_representation("hsv", bins=10),
        make_representation("edges", size=(20, 10)),
        make_representation("textons", dictionary=d, patches_per_image=50, random_state=3),
    ]
    for rep in reps:
        params = rep.get_params()
        again = representation_from_params(params, dictionary=path if rep.name == "textons" else None)
        assert again.get_params() == params
        np.testing.assert_array_equal(again.encode(imgs), rep.encode(imgs))
    tparams = reps[-1].get_params()
    assert tparams["dictionary_checksum"] == d.checksum() and tparams["n_textons"] == 8
    with pytest.raises(InputError, match="texton dictionary"):
        representation_from_params(tparams)
    other = TextonDictionary.from_textons(rng.random((8, 25)), patch_size=5)
    with pytest.raises(InputError, match="not the one"):
        representation_from_params(tparams, dictionary=other)


def test_edges_parameters_rebuild_the_same_profile():
    # one vertical step (columns 0-3 black, 4-7 at 100): Sobel |Gx| = (1 + 2 + 1)·100 in columns 3 and 4
    # of every row, so the summed profile is half in each
    img = np.zeros((4, 8), np.uint8)
    img[:, 4:] = 100
    hand = [0, 0, 0, 0.5, 0.5, 0, 0, 0]
    plain = VerticalEdges(size=None)
    assert plain.get_params() == {"name": "edges", "size": None, "normalise": "sum"}  # the recorded name
    for params in (plain.get_params(), {"name": "edges", "size": None},                # files before normalise
                   {"name": "edges", "size": None, "normalise": "sum"}):
        np.testing.assert_allclose(VerticalEdges.from_params(params).encode(img[None])[0], hand, atol=1e-7)
    z = VerticalEdges.from_params(VerticalEdges(size=[8, 4], normalise="zscore").get_params())
    assert z.get_params()["normalise"] == "zscore" and z.get_params()["size"] == [8, 4]
    v = z.encode(np.stack([img, np.zeros_like(img)]))
    # z-scored (population s.d.) indicator of 2 of 8 columns, p = 1/4: (1 − p)/√(p(1 − p)) = √3 and
    # −p/√(p(1 − p)) = −1/√3; a profile without edges stays all zeros
    np.testing.assert_allclose(v[0], [-1 / np.sqrt(3)] * 3 + [np.sqrt(3)] * 2 + [-1 / np.sqrt(3)] * 3, rtol=1e-6)
    assert v[1].tolist() == [0.0] * 8


def test_edges_profile_of_a_rise_and_a_fall_beyond_8_bits():
    # columns 0-3 at 0, 4-8 at 250, 9-12 at 10: Sobel x = 4·250 = 1000 in columns 3 and 4, 4·(10 − 250) = −960
    # in columns 8 and 9 (a fall counts by its size; neither is clipped to 8 bits)
    img = np.zeros((3, 13), np.uint8)
    img[:, 4:9], img[:, 9:] = 250, 10
    expected = np.zeros(13)
    expected[[3, 4]], expected[[8, 9]] = 1000, 960
    np.testing.assert_allclose(VerticalEdges(size=None).encode(img[None])[0], expected / expected.sum(), rtol=1e-6)


def test_representation_labels_name_size_and_normalisation():
    # the labels of tables and figures: width × height, and the normalisation unless it is none
    assert RawPixels(size=(64, 36)).describe() == "raw 64x36"
    assert RawPixels(size=None, normalise="zscore").describe() == "raw zscore"
    assert RawPixels(size=(16, 12), normalise="zscore").describe() == "raw 16x12 zscore"
    assert VerticalEdges(size=(32, 8)).describe() == "edges 32x8"
    assert VerticalEdges(size=None, normalise="zscore").describe() == "edges zscore"


def test_zscore_rows_of_small_spreads():
    from famcli.features.base import zscore_rows

    # [0, 0.5, 0.25]: mean 0.25, population s.d. √(0.125/3) = 0.204 (below 1): [−√1.5, √1.5, 0];
    # [0.2, 0.2, 0.8]: mean 0.4, s.d. √(0.08) = 0.283: [−1/√2, −1/√2, √2]
    v = zscore_rows(np.array([[0.0, 0.5, 0.25], [0.2, 0.2, 0.8]], np.float32))
    np.testing.assert_allclose(v, [[-np.sqrt(1.5), np.sqrt(1.5), 0.0], [-1 / np.sqrt(2), -1 / np.sqrt(2), np.sqrt(2)]],
                               rtol=1e-6, atol=1e-7)


# -- surviving mutants of issue 17 (raw, base, crop): numbers worked out by hand ------------------------


def test_raw_resize_keeps_the_aspect_for_a_free_height_and_averages_3x3_blocks(monkeypatch):
    from famcli.features import raw

    seen = []
    monkeypatch.setattr(raw, "warn_aspect_change", lambda *args: seen.append(args))
    img = np.random.default_rng(23).integers(0, 256, (1, 6, 12), dtype=np.uint8)  # not a ramp: its centres are no means
    # width 4 of a 12 × 6 frame keeps 2:1: height round(4 · 6 / 12) = 2; each output pixel a 3 × 3 block mean
    small = raw.resize_batch(img, (4, None))
    blocks = img[0].reshape(2, 3, 4, 3).astype(np.float64).mean(axis=(1, 3))
    np.testing.assert_array_equal(small[0], np.rint(blocks).astype(np.uint8))
    assert seen == [((12, 6), (4, 2), "representation")]  # asked to warn about (12, 6) → (4, 2), which keeps 2:1
    # RawPixels of a 3× reduction: the 3 × 3 block means / 255 (INTER_AREA; a bilinear resize takes centre pixels)
    np.testing.assert_allclose(RawPixels(size=(4, 2)).encode(img)[0], np.rint(blocks).ravel() / 255.0, atol=1e-7)


def test_raw_sizes_must_be_positive_and_zscore_rows_are_standardised():
    assert RawPixels(size=(1, 1)).size == (1, 1)
    for bad in [(0, 5), (5, 0), (-1, 3)]:
        with pytest.raises(ParameterError):
            RawPixels(size=bad)
    # 2 × 2 frame of 0, 0, 0, 4 (/255): mean 1/255, population s.d. √3/255 → (−1, −1, −1, 3)/√3
    img = np.array([[[0, 0], [0, 4]]], dtype=np.uint8)
    np.testing.assert_allclose(RawPixels(size=(2, 2), normalise="zscore").encode(img)[0],
                               np.array([-1.0, -1.0, -1.0, 3.0]) / np.sqrt(3.0), rtol=1e-6)
    # a 4-channel batch is neither grey nor RGB
    with pytest.raises(ParameterError):
        RawPixels(size=(2, 2)).encode(np.zeros((1, 4, 4, 4), dtype=np.uint8))


def test_register_records_the_class_and_unnamed_params_are_an_input_error(monkeypatch):
    from famcli.features import base

    monkeypatch.setattr(base, "REGISTRY", dict(base.REGISTRY))

    class Probe(RawPixels):
        name = "probe-for-register"

    assert base.register(Probe) is Probe and base.REGISTRY["probe-for-register"] is Probe
    with pytest.raises(InputError):
        representation_from_params({"size": [4, 4]})
