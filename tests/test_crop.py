"""The one crop rule (famcli.features.crop) against a hand-written reference, and every caller using it.

The reference below is written from the rule's words, not its formula: each edge
goes to the nearest column boundary (brute force over all boundaries, exact
rationals), and an exact half goes outwards — the left edge to the smaller
column, the right edge to the larger one.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from famcli.infra.errors import ParameterError
from famcli.features import crop

# (x0, x1) as exact fractions; the floats passed to the code are their nearest doubles.
CROPS = [
    (Fraction(1, 3), Fraction(2, 3)),    # the thesis's centre third
    (Fraction(1, 4), Fraction(3, 4)),    # exact halves at every even width not divisible by 4
    (Fraction(0), Fraction(1, 2)),       # left half
    (Fraction(3, 10), Fraction(4, 5)),   # asymmetric
    (Fraction(1, 10), Fraction(9, 10)),
    (Fraction(0), Fraction(1)),          # everything, written as fractions
]


def reference_bounds(width: int, x0: Fraction, x1: Fraction) -> tuple[int, int] | None:
    """Nearest boundary to x·w for each edge, ties outwards; None when nothing is kept."""
    boundaries = range(width + 1)
    c0 = min(boundaries, key=lambda c: (abs(c - x0 * width), c))    # tie: the smaller (outwards on the left)
    c1 = min(boundaries, key=lambda c: (abs(c - x1 * width), -c))   # tie: the larger (outwards on the right)
    return (c0, c1) if c1 > c0 else None


@pytest.mark.parametrize("x0, x1", CROPS, ids=lambda f: str(f))
def test_bounds_match_the_reference_at_every_width(x0, x1):
    for width in range(2, 200):
        want = reference_bounds(width, x0, x1)
        if want is None:
            with pytest.raises(ParameterError, match="keeps no column") as err:
                crop.bounds(width, (float(x0), float(x1)))
            assert err.value.param == "crop"
        else:
            assert crop.bounds(width, (float(x0), float(x1))) == want, width
            assert crop.bounds(width, f"{float(x0)!r},{float(x1)!r}") == want, width


def test_centre_third_is_centred_at_every_width():
    assert crop.parse("centre-third") == crop.parse("center-third") == (1 / 3, 2 / 3)
    for width in range(3, 200):
        c0, c1 = crop.bounds(width, "centre-third")
        assert c0 == width - c1, width  # equal margins: the crop's centre is the image centre
        assert abs((c1 - c0) - width / 3) <= 2 / 3 + 1e-9, width  # each margin is within 1/3 of w/3
    # By hand: 64 → ⌈21.33 − ½⌉ = 21 on either side, 22 columns; 6 → 2..3; 3 → column 1; 2 → nothing.
    assert crop.bounds(64, "centre-third") == (21, 43)
    assert crop.bounds(90, "centre-third") == (30, 60)
    assert crop.bounds(6, "centre-third") == (2, 4)
    assert crop.bounds(3, "centre-third") == (1, 2)
    with pytest.raises(ParameterError, match="of an image 2 pixels wide keeps no column"):
        crop.bounds(2, "centre-third")
    # Width 10, 0.25–0.75: both edges fall on exact halves (2.5, 7.5) and go outwards.
    assert crop.bounds(10, (0.25, 0.75)) == (2, 8)


def test_parse_forms_and_refusals():
    assert crop.parse(None) is None and crop.parse("full") is None and crop.parse("none") is None
    assert crop.parse("0.25,0.75") == (0.25, 0.75) and crop.parse([0, 0.5]) == (0.0, 0.5)
    assert crop.bounds(7, None) == (0, 7)
    assert crop.describe("centre-third") == "centre-third" and crop.describe((0.25, 0.75)) == "0.25,0.75"
    for bad in ["left-half", (0.6, 0.4), (0.0, 1.5), "0.1", "nan,0.5", (0.2, float("inf")), "1,2,3"]:
        with pytest.raises(ParameterError, match="crop") as err:
            crop.parse(bad)
        assert err.value.param == "crop" and "--" not in str(err.value)
    img = np.tile(np.arange(64, dtype=np.uint8), (3, 1))[None]
    np.testing.assert_array_equal(crop.apply(img, "centre-third")[0, 0], np.arange(21, 43))


def test_every_caller_keeps_the_same_columns(tmp_path):
    """The model (encoding), the window strategy (window width and position), build-memory's
    record of the stored size and the simulate CLI's parser all give the reference's columns."""
    from famcli.camera import Camera
    from famcli.cli.options import CROP
    from famcli.dataset import Dataset, DatasetWriter
    from famcli.homing.strategies import WindowStrategy
    from famcli.frames import encode_dataset, fit_dataset
    from famcli.model import ModelSpec, build_model

    for width in (6, 10, 31, 64, 97):
        # A ramp whose pixel value is its column: the encoded vector lists the columns kept.
        ramp = np.tile(np.arange(width, dtype=np.uint8), (4, 1))
        frames = np.repeat(np.stack([ramp] * 3, axis=-1)[None], 2, axis=0)
        root = tmp_path / f"w{width}"
        with DatasetWriter(root, name=f"w{width}") as w:
            for img in frames:
                w.add(img, sequence="s")
        ds = Dataset.read(root)
        for x0, x1 in [CROPS[0], CROPS[1], CROPS[3]]:
            fr = (float(x0), float(x1))
            c0, c1 = reference_bounds(width, x0, x1)
            assert CROP.convert(f"{fr[0]!r},{fr[1]!r}", None, None) == fr
            model = build_model(ModelSpec("raw", "perfect", representation_params={"size": (c1 - c0, 4)}, crop=fr))
            assert model.crop_bounds(width) == (c0, c1)
            X = encode_dataset(ds, model)
            np.testing.assert_allclose(X[0].reshape(4, -1)[0] * 255.0, np.arange(c0, c1), atol=1e-3)
            fit_dataset(model, ds)
            assert model.memory.metadata["image_size"] == [c1 - c0, 4]
            starts, yaw = WindowStrategy(step_px=1).windows(Camera(width, 4, 90.0), model.crop_bounds(width))
            assert c0 in starts and yaw[list(starts).index(c0)] == 0.0
            assert starts.max() + (c1 - c0) <= width and starts.min() >= 0
            d = WindowStrategy(step_px=1).decide_image(frames[0], Camera(width, 4, 90.0), model)
            assert d.yaw_deg == 0.0  # the stored part itself is found straight ahead


def test_an_empty_fraction_range_is_refused_and_errors_name_the_parameter():
    # x0 = x1 keeps nothing: 0 <= x0 < x1 <= 1 is strict on the left
    with pytest.raises(ParameterError):
        crop.parse((0.5, 0.5))
    # the given parameter name is what the error reports (bounds and apply pass it on)
    with pytest.raises(ParameterError) as bad_bounds:
        crop.bounds(100, "nonsense", param="window_crop")
    assert bad_bounds.value.param == "window_crop"
    with pytest.raises(ParameterError) as bad_apply:
        crop.apply(np.zeros((1, 2, 30), dtype=np.uint8), (0.9, 0.2), param="memory_crop")
    assert bad_apply.value.param == "memory_crop"
