"""Representations against per-pixel references (tests/reference.py) on hand-built images: every
window, a grey window, a window with one saturated pixel, the 5 % warning's edge, bad shapes."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from famcli.infra.errors import InputError, ParameterError
from famcli.features.hsv import HsvHistogram
from famcli.infra.progress import set_quiet

import reference as ref

RED, GREEN, GREY = (220, 30, 30), (40, 200, 60), (128, 128, 128)


def _hsv_pixels(image):
    """The 8-bit HSV triplets of an RGB image's pixels (OpenCV's documented RGB2HSV_FULL)."""
    return cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2HSV_FULL).reshape(-1, 3)


def _warnings(capsys):
    return [l for l in capsys.readouterr().err.splitlines() if l.startswith("Warning:")]


def test_hsv_windows_equal_the_per_pixel_reference():
    rng = np.random.default_rng(7)
    img = rng.integers(0, 256, (5, 12, 3), dtype=np.uint8)
    img[:, 8:] = GREY        # the last four columns select nothing (a grey right edge)
    img[:, 4] = GREY
    img[2, 4] = RED          # column 4: exactly one saturated pixel
    rep = HsvHistogram(bins=6, min_saturation=0.3)
    starts = np.arange(0, 12 - 1)
    got = rep.encode_windows(img, starts, 1)
    for k, x0 in enumerate(starts):
        want = ref.hsv_histogram(_hsv_pixels(img[:, x0:x0 + 1]), 6, 0.3)
        np.testing.assert_allclose(got[k], want, rtol=1e-6, atol=0, err_msg=f"window {x0}")
    assert got[4].sum() == pytest.approx(2.0) and got[4].max() == 1.0  # one pixel: a 1 in each half
    assert not got[8:].any()                                            # grey windows: zeros, not NaN
    wide = rep.encode_windows(img, np.array([0, 3, 6]), 5)
    for k, x0 in enumerate((0, 3, 6)):
        np.testing.assert_allclose(wide[k], ref.hsv_histogram(_hsv_pixels(img[:, x0:x0 + 5]), 6, 0.3), rtol=1e-6)


def test_hsv_batch_with_a_grey_image_first_equals_the_reference():
    rng = np.random.default_rng(3)
    colourful = rng.integers(0, 256, (4, 6, 3), dtype=np.uint8)
    batch = np.stack([np.full((4, 6, 3), GREY, np.uint8), colourful])
    got = HsvHistogram(bins=5).encode(batch)
    assert not got[0].any()
    np.testing.assert_allclose(got[1], ref.hsv_histogram(_hsv_pixels(colourful), 5, 0.2), rtol=1e-6)
    assert HsvHistogram(bins=5).encode(np.zeros((0, 4, 6, 3), np.uint8)).shape == (0, 10)


def _image_keeping(n_kept, h=10, w=20):
    img = np.full((h, w, 3), GREY, np.uint8)
    img.reshape(-1, 3)[:n_kept] = GREEN
    return img


@pytest.mark.parametrize("n_kept, warns", [(9, True), (10, False), (11, False)])
def test_hsv_warns_below_five_percent_of_a_frames_pixels(capsys, n_kept, warns):
    # 10 × 20 = 200 pixels: 9 kept is 4.5 % (warned), 10 is exactly 5 % (not: "fewer than 5 %").
    set_quiet(False)
    HsvHistogram().encode(_image_keeping(n_kept)[None])
    lines = _warnings(capsys)
    assert bool(lines) == warns, lines
    if warns:
        assert "4.5 % of its pixels (saturation >= 0.2; under 5 %)" in lines[0]
    set_quiet(False)
    # the same frame as a window of a wider image: 200 pixels of a 10-row, 20-column window
    wide = np.concatenate([_image_keeping(n_kept), np.full((10, 7, 3), GREEN, np.uint8)], axis=1)
    HsvHistogram().encode_windows(wide, np.array([0]), 20)
    lines = _warnings(capsys)
    assert bool(lines) == warns, lines
    if warns:
        assert "4.5 % of its pixels (saturation >= 0.2; under 5 %)" in lines[0]


def test_hsv_one_grey_pixel_warns(capsys):
    set_quiet(False)
    HsvHistogram().encode(np.full((1, 1, 1, 3), GREY, np.uint8))
    assert any("keeps only 0 % of its pixels" in l for l in _warnings(capsys))


def test_hsv_bad_shapes_and_bounds_are_refused():
    rep = HsvHistogram()
    with pytest.raises(InputError, match="colour"):
        rep.encode(np.zeros((2, 8, 8, 1), np.uint8))
    with pytest.raises(InputError, match="colour"):
        rep.encode(np.zeros((2, 8, 3), np.uint8))
    with pytest.raises(InputError, match="colour"):
        rep.encode_windows(np.zeros((8, 8), np.uint8), np.array([0]), 4)   # a grey image
    with pytest.raises(ParameterError, match="1..256"):
        HsvHistogram(bins=257)
    with pytest.raises(ParameterError, match="0-1 scale"):
        HsvHistogram(min_saturation=1.5)


# -- texton mosaics and figures (thesis Fig. 5) ----------------------------------------------------

def _mosaic_by_hand(textons, p, ch, cell_px, gap_px):
    """Rows of up to ten tiles, each texton value v → rint(255·v) repeated over (cell_px // p)² pixels,
    white (255) gaps of gap_px around every tile; built one pixel at a time."""
    k = len(textons)
    cols = min(k, 10)
    rows = (k + cols - 1) // cols
    rep = max(1, cell_px // p)
    cell = p * rep
    out = np.full((rows * (cell + gap_px) + gap_px, cols * (cell + gap_px) + gap_px, ch), 255, np.uint8)
    for i in range(k):
        t = np.asarray(textons[i], np.float64).reshape(p, p, ch)
        y0 = gap_px + (i // cols) * (cell + gap_px)
        x0 = gap_px + (i % cols) * (cell + gap_px)
        for y in range(cell):
            for x in range(cell):
                for c in range(ch):
                    out[y0 + y, x0 + x, c] = int(np.floor(t[y // rep, x // rep, c] * 255 + 0.5))
    return out


@pytest.mark.parametrize("k, p, gray, cell_px, gap_px", [(12, 2, True, 5, 1), (3, 3, False, 7, 2), (1, 5, True, 15, 2)])
def test_texton_mosaic_equals_the_tiles_by_hand(k, p, gray, cell_px, gap_px):
    from famcli.features.texton_figures import texton_mosaic
    from famcli.features.textons import TextonDictionary

    ch = 1 if gray else 3
    textons = np.random.default_rng(k).integers(0, 256, (k, p * p * ch)) / 255.0
    d = TextonDictionary.from_textons(textons, patch_size=p, gray=gray)
    got = texton_mosaic(d, cell_px=cell_px, gap_px=gap_px)
    want = _mosaic_by_hand(textons, p, ch, cell_px, gap_px)
    np.testing.assert_array_equal(got, want[..., 0] if gray else want)


@pytest.mark.parametrize("k, size", [(1, (75, 125)), (10, (750, 125)), (11, (750, 200)), (50, (750, 425))])
def test_mosaic_png_size_by_hand(k, size):
    from famcli.features.texton_figures import mosaic_shape_px

    # columns min(K, 10) × 0.75 in, rows ⌈K / columns⌉ × 0.75 in + a 0.5 in title band, at 100 dpi
    assert mosaic_shape_px(k) == size


def _png(path):
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def test_saved_mosaic_shows_the_textons_stretched_black_to_white(tmp_path):
    from famcli.features.texton_figures import save_texton_mosaic
    from famcli.features.textons import TextonDictionary

    # three greyscale 1×1 textons 0.2, 0.6, 0.4: displayed stretched, 0.2 black, 0.6 white, 0.4 mid-grey
    d = TextonDictionary.from_textons(np.array([[0.2], [0.6], [0.4]]), patch_size=1, gray=True)
    save_texton_mosaic(d, tmp_path / "m.png")
    img = _png(tmp_path / "m.png")[..., 0]
    assert img.shape == (125, 225)                             # 3 columns × 75 px, 1 row × 75 + 50 px
    band, body = img[:50], img[50:]
    assert (band < 128).any()                                  # the title's dark text
    # the mosaic is 53 × 19 px (15 px tiles after 2 px gaps) drawn over 225 × 75 px, aspect free
    tile = lambda i: body[int(2 * 75 / 19) + 2: int(17 * 75 / 19) - 2,
                          int((2 + 17 * i) * 225 / 53) + 2: int((17 + 17 * i) * 225 / 53) - 2]
    assert tile(0).max() <= 3 and tile(1).min() >= 252 and abs(float(np.median(tile(2))) - 127.5) <= 3
    assert body[:, :5].min() >= 252 and body[int(18.5 * 75 / 19):].min() >= 252  # white gaps
    colour = TextonDictionary.from_textons(np.array([[0.2, 0.4, 0.6]]), patch_size=1, gray=False)
    save_texton_mosaic(colour, tmp_path / "c.png")
    rgb = _png(tmp_path / "c.png")[60:115, 20:55].reshape(-1, 3)
    np.testing.assert_allclose(np.median(rgb, axis=0), [0, 127.5, 255], atol=3)  # each channel stretched 0.2..0.6


def test_histogram_figure_returns_the_histogram_and_draws_the_image(tmp_path):
    from famcli.features import TextonDictionary, TextonHistogram
    from famcli.features.texton_figures import save_histogram_figure

    d = TextonDictionary.from_textons(np.array([[0.0], [1.0]]), patch_size=1, gray=True)
    rep = TextonHistogram(d)
    image = np.zeros((8, 8), np.uint8)
    image[:, 4:] = 255                                         # half black, half white
    hist = save_histogram_figure(rep, image, tmp_path / "h.png")
    np.testing.assert_allclose(hist, [0.5, 0.5])               # 1×1 patches: 32 of each texton
    img = _png(tmp_path / "h.png")
    assert img.shape[:2] == (350, 1000)
    # the image panel (axes at x 2 %–38 %, y 12 %–88 %, aspect kept) shows black then white
    row = img[175, 20:380].min(axis=1)
    dark, light = np.flatnonzero(row < 40), np.flatnonzero(row > 215)
    assert len(dark) > 100 and dark.max() < 200 < light.max()


# -- texton windows (rotation scans share one labelling; docs/testing.md) --------------------------

def _three_level_textons(**params):
    """1 × 1 grey textons at 0, ½ and 1: pixels 0, 128 and 255 are labelled 0, 1 and 2 by hand."""
    from famcli.features import TextonDictionary, TextonHistogram

    d = TextonDictionary.from_textons(np.array([[0.0], [0.5], [1.0]]), patch_size=1)
    return TextonHistogram(d, **params)


def _label_image(rng, h, w):
    labels = rng.integers(0, 3, (h, w))
    labels[:, -6:] = np.minimum(labels[:, -6:], 1)  # no texton 2 in the last six columns (the last windows)
    return labels, np.array([0, 128, 255], np.uint8)[labels]


def test_texton_windows_count_their_own_patches():
    rng = np.random.default_rng(11)
    labels, img = _label_image(rng, 4, 12)
    rep = _three_level_textons()
    for width in (1, 3):  # a window one patch wide is allowed
        starts = np.arange(0, 12 - width + 1)
        got = rep.encode_windows(img, starts, width)
        assert got.dtype == np.float32
        for k, x0 in enumerate(starts):
            window = labels[:, x0:x0 + width].ravel().tolist()
            want = [window.count(t) / len(window) for t in range(3)]
            np.testing.assert_allclose(got[k], want, rtol=1e-6, err_msg=f"width {width}, window {x0}")
    # start columns as a narrow integer type, on an image wider than it counts (251 + 6 > 255)
    labels, img = _label_image(rng, 2, 300)
    got = rep.encode_windows(img, np.array([240, 251], np.uint8), 6)
    for k, x0 in enumerate((240, 251)):
        window = labels[:, x0:x0 + 6].ravel().tolist()
        np.testing.assert_allclose(got[k], [window.count(t) / 12 for t in range(3)], rtol=1e-6)


def test_texton_window_subsamples_draw_without_replacement_from_their_own_patches():
    rng = np.random.default_rng(12)
    labels, img = _label_image(rng, 4, 20)
    starts = np.arange(0, 20 - 4 + 1)
    # 15 of a window's 16 patches, without replacement: its counts less exactly one patch
    rep = _three_level_textons(patches_per_image=15)
    got = rep.encode_windows(img, starts, 4)
    assert got.dtype == np.float32
    for k, x0 in enumerate(starts):
        full = np.bincount(labels[:, x0:x0 + 4].ravel(), minlength=3)
        missing = full - np.round(got[k] * 15).astype(int)
        assert sorted(missing.tolist()) == [0, 0, 1], (x0, full, got[k] * 15)
    np.testing.assert_array_equal(rep.encode_windows(img, starts, 4), got)  # seeded: repeats
    # 5 of 16: counts of 5 samples, not the window's full counts
    few = _three_level_textons(patches_per_image=5).encode_windows(img, starts, 4)
    np.testing.assert_allclose(few * 5, np.round(few * 5), atol=1e-5)
    assert not np.allclose(few, _three_level_textons().encode_windows(img, starts, 4))


def test_hsv_window_starts_as_a_narrow_integer_type():
    rng = np.random.default_rng(13)
    img = rng.integers(0, 256, (3, 300, 3), dtype=np.uint8)
    rep = HsvHistogram(bins=4, min_saturation=0.3)
    got = rep.encode_windows(img, np.array([240, 251], np.uint8), 6)
    for k, x0 in enumerate((240, 251)):
        np.testing.assert_allclose(got[k], ref.hsv_histogram(_hsv_pixels(img[:, x0:x0 + 6]), 4, 0.3), rtol=1e-6)


def test_texton_parameters_without_a_seed_are_the_default_seed():
    # a memory file's representation without random_state (older files): the default seed 0
    from famcli.features import TextonHistogram

    rep = _three_level_textons(patches_per_image=5)
    params = {k: v for k, v in rep.get_params().items() if k != "random_state"}
    rebuilt = TextonHistogram.from_params(params, dictionary=rep.dictionary)
    labels, img = _label_image(np.random.default_rng(14), 4, 20)
    images = np.stack([img, img[:, ::-1]])
    np.testing.assert_array_equal(rebuilt.encode(images), rep.encode(images))
    assert not np.array_equal(_three_level_textons(patches_per_image=5, random_state=1).encode(images), rep.encode(images))
