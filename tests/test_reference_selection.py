"""Survivors of `make mutants` killed by hand-worked cases (docs/testing.md): frame selection,
HSV parameter bounds, translation views without headings."""

from __future__ import annotations

import numpy as np
import pytest

from famcli.camera import Camera
from famcli.dataset import Dataset, DatasetWriter


@pytest.fixture
def grid_of_sequences(tmp_path):
    # rows 0..7: sequence s0/s1 alternating in pairs, place p0/p1 alternating
    with DatasetWriter(tmp_path / "ds", camera=Camera(8, 6, 90.0)) as w:
        for k in range(8):
            w.add(np.full((6, 8, 3), 20 * k, np.uint8), sequence=f"s{(k // 2) % 2}", place=f"p{k % 2}",
                  x=float(k), y=0.0, heading_deg=0.0)
    return Dataset.read(tmp_path / "ds")


def test_select_frames_by_place_sequence_and_every(grid_of_sequences):
    from famcli.frames import select_frames

    ds = grid_of_sequences
    assert select_frames(ds).tolist() == list(range(8))
    assert select_frames(ds, places=["p1"]).tolist() == [1, 3, 5, 7]
    assert select_frames(ds, sequences=["s1"]).tolist() == [2, 3, 6, 7]
    assert select_frames(ds, sequences=["s1"], places=["p1"]).tolist() == [3, 7]  # both restrictions
    assert select_frames(ds, places=["p0"], every=2).tolist() == [0, 4]


def test_hsv_parameter_bounds_are_inclusive():
    from famcli.features.hsv import HsvHistogram

    assert HsvHistogram(bins=256).get_params()["bins"] == 256
    assert HsvHistogram(bins=1).get_params()["bins"] == 1
    assert HsvHistogram(min_saturation=1.0).get_params()["min_saturation"] == 1.0
    assert HsvHistogram(min_saturation=0.0).get_params()["min_saturation"] == 0.0


def test_translation_views_without_headings_take_each_places_first_frame(tmp_path):
    from famcli.analysis.translation import translation_views

    with DatasetWriter(tmp_path / "nohead", camera=Camera(8, 6, 90.0)) as w:
        for k in range(4):
            w.add(np.full((6, 8, 3), 30 * k, np.uint8), sequence="s", x=float(k // 2), y=0.0, place=f"p{k // 2}")
    places, frames, pts, heads, heading, missing = translation_views(Dataset.read(tmp_path / "nohead"))
    assert places == ["p0", "p1"] and frames.tolist() == [0, 2] and np.isnan(heading) and missing == []


def test_select_frames_one_frame_unknown_names_and_an_empty_selection(grid_of_sequences, tmp_path):
    from famcli.infra.errors import InputError
    from famcli.frames import select_frames

    ds = grid_of_sequences
    assert select_frames(ds, places=["p0"], sequences=["s0"], every=5).tolist() == [0]  # [0, 4] every 5th: one
    with pytest.raises(InputError, match="'p9'"):
        select_frames(ds, places=["p0", "p9"])
    # both names exist, but no frame has both: sequence s0 only visits p0, s1 only p1
    with DatasetWriter(tmp_path / "apart", camera=Camera(8, 6, 90.0)) as w:
        for k in range(4):
            w.add(np.zeros((6, 8, 3), np.uint8), sequence=f"s{k % 2}", place=f"p{k % 2}")
    with pytest.raises(InputError, match="empty"):
        select_frames(Dataset.read(tmp_path / "apart"), sequences=["s0"], places=["p1"])


def test_frame_size_without_a_recorded_camera_is_the_first_frames(tmp_path):
    from famcli.model import frame_size

    with DatasetWriter(tmp_path / "nocam") as w:
        w.add(np.zeros((5, 7, 3), np.uint8), sequence="s")
    assert frame_size(Dataset.read(tmp_path / "nocam")) == (7, 5)
    with DatasetWriter(tmp_path / "cam", camera=Camera(8, 6, 90.0)) as w:
        w.add(np.zeros((6, 8, 3), np.uint8), sequence="s")
    assert frame_size(Dataset.read(tmp_path / "cam")) == (8, 6)


def test_width_only_size_takes_the_height_of_the_cropped_frames():
    from famcli.model import ModelSpec

    spec = ModelSpec(representation="raw", representation_params={"size": (32, None)})
    assert spec.for_frames(64, 36).representation_params["size"] == (32, 18)   # 64 × 36 → 32 × 18
    whole = ModelSpec(representation="raw", representation_params={"size": (32, 10)})
    assert whole.for_frames(64, 36).representation_params["size"] == (32, 10)  # a whole size stays


def test_a_models_parameters_record_its_crop_as_fractions():
    from famcli.model import ModelSpec, build_model

    # "centre-third" is the columns from 1/3 to 2/3 of the width (famcli/features/crop.py)
    cropped = build_model(ModelSpec("raw", "perfect", representation_params={"size": (8, 6)}, crop="centre-third"))
    assert cropped.get_params()["crop"] == [1 / 3, 2 / 3]
    assert build_model(ModelSpec("raw", "perfect", representation_params={"size": (8, 6)})).get_params()["crop"] is None
