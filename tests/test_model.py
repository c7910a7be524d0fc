"""famcli.model: the one default policy, the spec → model seam, dataset encoding, and the same model from every command.

Expected values come from the thesis's parameters (DESIGN §4, §6) and from
encoding the same frames by hand with the array-level representations.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from famcli.errors import InputError, ParameterError
from famcli.features import RawPixels, TextonDictionary, TextonHistogram
from famcli.memory import PerfectMemory
from famcli.model import FamiliarityModel, ModelSpec, build_model, encode_dataset


def _model(rep, crop=None):
    return FamiliarityModel(rep, PerfectMemory(), crop=crop)


@pytest.fixture
def small_dataset(tmp_path):
    from famcli.dataset import DatasetWriter

    rng = np.random.default_rng(6)
    images = rng.integers(0, 256, (7, 18, 24, 3), dtype=np.uint8)
    with DatasetWriter(tmp_path / "ds", name="ds") as w:
        for i, img in enumerate(images):
            w.add(img, sequence="s", t=0.1 * i, heading_deg=10.0 * i)
    return tmp_path / "ds", images


def test_encode_dataset_streams_chunks_equal_to_one_batch(small_dataset):
    path, images = small_dataset
    raw = RawPixels(size=(12, 9))
    ref = raw.encode(images)
    for chunk in (1, 3, 256):
        np.testing.assert_array_equal(encode_dataset(path, _model(raw), chunk_size=chunk), ref)
    sel = [5, 0, 2]
    np.testing.assert_array_equal(encode_dataset(path, _model(raw), indices=sel, chunk_size=2), ref[sel])
    # 24 columns: the centre third is 8..15 (8 = ⌈24/3 − ½⌉, 16 = 24 − 8)
    cropped = encode_dataset(path, _model(RawPixels(size=None), crop="centre-third"), chunk_size=4)
    np.testing.assert_array_equal(cropped, RawPixels(size=None).encode(images[:, :, 8:16]))
    # subsampled textons: the seeds follow the position in the selection, not the chunk
    d = TextonDictionary.from_textons(np.random.default_rng(0).random((10, 25)), patch_size=5)
    tex = TextonHistogram(d, patches_per_image=30)
    np.testing.assert_array_equal(encode_dataset(path, _model(tex), chunk_size=2), tex.encode(images))


def test_encode_dataset_empty_selection_is_a_user_error(small_dataset):
    path, _ = small_dataset
    with pytest.raises(InputError, match="no frames selected"):
        encode_dataset(path, _model(RawPixels()), indices=[])
    with pytest.raises(InputError, match="0..6"):
        encode_dataset(path, _model(RawPixels()), indices=[7])


def test_encode_dataset_holds_one_chunk_of_images_at_a_time():
    # A stand-in dataset that records how many images each chunk brings and how many are alive.
    class Streamed:
        root = "streamed"

        def __init__(self, n):
            self.n, self.chunks = n, []

        def __len__(self):
            return self.n

        def iter_images(self, positions, chunk_size=256, gray=False):
            for s in range(0, len(positions), chunk_size):
                pos = positions[s : s + chunk_size]
                self.chunks.append(len(pos))
                # frame i is filled with the value i % 256, so the encoded means identify the frames
                yield pos, np.repeat((np.asarray(pos) % 256).astype(np.uint8)[:, None, None], 8, 1).repeat(8, 2)

    ds = Streamed(1000)
    X = encode_dataset(ds, _model(RawPixels(size=(2, 2))), chunk_size=64)
    assert ds.chunks == [64] * 15 + [40]
    np.testing.assert_allclose(X[:, 0] * 255.0, np.arange(1000) % 256, atol=1e-4)
