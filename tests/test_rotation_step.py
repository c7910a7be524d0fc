"""``analyze rotation`` finds the heading step of the dataset it reads (issue 16, item 13).

A dataset cut at 10° used to fail under the default ``--step 5`` after training textons; the step is
now inferred from the spacing of the turns' frames, and a step that does not fit is refused before any
representation is built.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from conftest import assert_user_error, run_cli
from famcli.analysis.rotation import STEP_CHOICES_DEG, infer_step_deg
from famcli.camera import Camera
from famcli.dataset import Dataset, DatasetWriter

W, H = 32, 18


def _turns(target, headings_by_place: dict[str, list[float]], seed: int = 0):
    """Grey frames of random texture, one turn per place at the given headings."""
    rng = np.random.default_rng(seed)
    with DatasetWriter(target, name=target.name, camera=Camera(W, H, 60.0)) as w:
        for k, (place, headings) in enumerate(headings_by_place.items()):
            for j, h in enumerate(headings):
                w.add(rng.integers(0, 256, (H, W), dtype=np.uint8), sequence=place, t=0.1 * j, x=float(k), y=0.0,
                      z=1.0, heading_deg=float(h), place=place)
    return target


@pytest.mark.parametrize("headings, step", [
    (np.arange(0, 360, 10.0), 10.0),                  # views cut at 10°
    (np.arange(3, 363, 10.0), 10.0),                  # at 10° from a capture heading of 3°
    (np.arange(0, 360, 2.5), 5.0),                    # denser than 5°: the thesis's 5° grid
    (np.arange(0, 360, 5.0), 5.0),
    (np.arange(0, 360, 7.2), 8.0),                    # 50 frames a turn: the next whole step dividing 360
    (np.arange(0, 360, 45.0), 45.0),
    (np.arange(0, 360, 120.0), 120.0),
])
def test_infer_step_deg(tmp_path, headings, step):
    ds = Dataset.read(_turns(tmp_path / "d", {"p0": list(headings), "p1": list(headings)}))
    assert infer_step_deg(ds) == step


def test_infer_step_deg_of_jittered_turns_is_their_median_spacing(tmp_path):
    rng = np.random.default_rng(1)
    # 72 frames a turn, each heading jittered by up to ±1°: the median spacing rounds to 360/72 = 5°
    h = np.arange(0, 360, 5.0) + rng.uniform(-1, 1, 72)
    ds = Dataset.read(_turns(tmp_path / "d", {"p0": list(h)}))
    assert infer_step_deg(ds) == 5.0
    # a minimum of 1° follows the frames: 5°
    assert infer_step_deg(ds, minimum_deg=1.0) == 5.0


def test_step_choices_divide_360():
    assert all(360 % d == 0 for d in STEP_CHOICES_DEG) and STEP_CHOICES_DEG[0] == 1 and STEP_CHOICES_DEG[-1] == 180
    assert len(STEP_CHOICES_DEG) == 23  # the divisors of 360 = 2³·3²·5 (24) but 360 itself


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    """Two places turned at 10°: 36 frames each."""
    h = list(np.arange(0, 360, 10.0))
    return _turns(tmp_path_factory.mktemp("coarse") / "coarse", {"p0": h, "p1": h})


def test_a_10_degree_dataset_is_analysed_at_10_degrees(coarse, tmp_path):
    out = tmp_path / "out"
    r = run_cli("analyze", "rotation", coarse, "-o", out, "--representations", "raw", "--raw-size", f"{W}x{H}",
                "--smoothing-spans", "0,20")
    assert r.exit_code == 0, r.stderr
    assert "inferred from the spacing of the frames" in r.stderr and "--step 10" in r.stderr
    run = json.loads((out / "run.json").read_text())
    assert run["parameters"]["step_deg"] == 10.0
    curves = pd.read_csv(out / "curves.csv")
    raw = curves[(curves["place"] == "p0") & (curves["representation"] == "raw") & (curves["smoothing_span_deg"] == 0)]
    assert sorted(raw["heading_deg"]) == list(np.arange(0, 360, 10.0))
    # F(h) = −SSD(v(h), v(180°)) of the raw vectors: the frames are WxH grey already, so v = pixels / 255
    ds = Dataset.read(coarse)
    rows = np.flatnonzero((ds.frames["place"] == "p0").to_numpy())
    images = {float(ds.frames["heading_deg"].iloc[i]): ds.read_image(int(i), gray=True).astype(float) / 255 for i in rows}
    want = {h: -np.sum((im - images[180.0]) ** 2) for h, im in images.items()}
    got = dict(zip(raw["heading_deg"], raw["familiarity"]))
    assert got.keys() == want.keys()
    np.testing.assert_allclose([got[h] for h in sorted(want)], [want[h] for h in sorted(want)], rtol=1e-5, atol=1e-6)


def test_a_step_finer_than_the_frames_is_refused_before_any_training(coarse, tmp_path, monkeypatch):
    def boom(*args, **kwargs):
        raise AssertionError("representations were built before the dataset's turns were checked")

    monkeypatch.setattr("famcli.analysis.build_models", boom)
    r = run_cli("analyze", "rotation", coarse, "-o", tmp_path / "out", "--representations", "raw,textons",
                "--step", "5")
    assert_user_error(r, "no place has a complete turn", "at a 5° step", "fit --step 10 (or leave --step out)")
    assert not (tmp_path / "out").exists()
