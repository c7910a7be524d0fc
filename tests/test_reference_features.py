"""Representations against per-pixel references (tests/reference.py) on hand-built images: every
window, a grey window, a window with one saturated pixel, the 5 % warning's edge, bad shapes."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from famcli.errors import InputError, ParameterError
from famcli.features.hsv import HsvHistogram
from famcli.progress import set_quiet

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
