"""``normalise``: per-image z-scoring of raw and edges vectors (issue 13, part 2), library and CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from famcli.camera import Camera
from famcli.dataset import DatasetWriter
from famcli.infra.errors import ParameterError
from famcli.features import RawPixels, VerticalEdges
from famcli.memory.base import Memory
from famcli.model import ModelSpec, build_model
from tests.conftest import assert_user_error, run_cli

W, H = 64, 36
N_FRAMES = 4
#: Frame k: level LEVELS[k] (doubling) plus a seeded ±4 pattern; all values even, so the dimmed copy I/2 is exact.
LEVELS = (30, 60, 120, 240)


def _frames() -> np.ndarray:
    signs = np.random.default_rng(7).choice([-4, 4], size=(N_FRAMES, H, W))
    return (np.asarray(LEVELS)[:, None, None] + signs).astype(np.uint8)  # 36..244: no clipping


def test_hand_worked_2x2_zscore():
    # [[0, 51], [102, 153]] / 255 = [0, .2, .4, .6]: mean .3, deviations ±.3, ±.1, s.d. sqrt((.09+.01)*2/4) = sqrt(.05).
    image = np.array([[0, 51], [102, 153]], np.uint8)
    v = RawPixels(size=None, normalise="zscore").encode(image[None])[0]
    sd = np.sqrt(0.05)
    np.testing.assert_allclose(v, [-0.3 / sd, -0.1 / sd, 0.1 / sd, 0.3 / sd], rtol=1e-6)
    np.testing.assert_allclose(v, [-3 / np.sqrt(5), -1 / np.sqrt(5), 1 / np.sqrt(5), 3 / np.sqrt(5)], rtol=1e-6)


@pytest.mark.parametrize("gain, offset", [(2.0, 10.0), (0.5, 0.0), (1.0, 100.0), (3.0, -20.0)])
def test_zscored_raw_is_invariant_to_affine_brightness(gain, offset):
    # Base values in [10, 60]: a·I + b stays integer in [10, 250] for every (a, b) here (no clipping, no rounding).
    base = np.random.default_rng(3).integers(5, 31, size=(3, 12, 16)) * 2
    relit = gain * base + offset
    assert relit.min() >= 0 and relit.max() <= 255 and np.all(relit == np.round(relit))
    rep = RawPixels(size=None, normalise="zscore")
    np.testing.assert_allclose(rep.encode(relit.astype(np.uint8)), rep.encode(base.astype(np.uint8)), atol=1e-5)
    # Plain raw pixels are not: they are the values / 255.
    plain = RawPixels(size=None).encode(relit.astype(np.uint8))
    np.testing.assert_allclose(plain, relit.reshape(3, -1) / 255.0, rtol=1e-6)


def test_constant_image_gives_zeros():
    flat = np.full((2, 6, 8), 77, np.uint8)
    raw = RawPixels(size=None, normalise="zscore").encode(flat)
    assert raw.shape == (2, 48) and np.all(raw == 0.0)
    edges = VerticalEdges(size=None, normalise="zscore").encode(flat)  # no edges: a constant (zero) profile
    assert np.all(edges == 0.0)


def test_zscored_edges_are_the_standardised_profile():
    # One vertical step (0 | 200) in an 8×4 image: the profile is non-zero only at the two step columns.
    image = np.zeros((4, 8), np.uint8)
    image[:, 4:] = 200
    profile = VerticalEdges(size=None).encode(image[None])[0]  # sums to 1
    z = VerticalEdges(size=None, normalise="zscore").encode(image[None])[0]
    expected = (profile - profile.mean()) / profile.std()
    np.testing.assert_allclose(z, expected, rtol=1e-5, atol=1e-6)
    assert abs(z.mean()) < 1e-6 and abs(z.std() - 1) < 1e-5


def test_header_records_normalise_and_refusals():
    assert RawPixels(size=(4, 2), normalise="zscore").get_params() == {"name": "raw", "size": [4, 2],
                                                                       "normalise": "zscore"}
    assert RawPixels(size=(4, 2)).get_params() == {"name": "raw", "size": [4, 2]}  # old headers still match
    assert VerticalEdges(size=(4, 2), normalise="zscore").get_params()["normalise"] == "zscore"
    assert VerticalEdges(size=(4, 2)).get_params()["normalise"] == "sum"
    for name in ("hsv", "textons"):
        with pytest.raises(ParameterError) as err:
            ModelSpec(name, normalise="zscore")
        assert err.value.param == "normalise" and name in str(err.value)
    with pytest.raises(ParameterError) as err:
        ModelSpec("raw", normalise="l2")
    assert err.value.param == "normalise"


def test_memory_recognises_relit_copy_only_when_zscored():
    frames = _frames()
    dimmed = frames // 2  # exact: every value is even
    assert np.all(dimmed * 2 == frames)
    # Plain raw: dimmed frame k ≥ 1 (level L_k/2 = L_{k-1}, pattern ±2) is within 6/255 per pixel of frame k-1
    # but at least (L_k/2 - 6)/255 ≥ 24/255 from frame k, so it matches its predecessor; dimmed frame 0 (level
    # 15) is nearest frame 0: recall@1 = 1/4. Z-scored, dimmed frame k equals frame k: recall@1 = 1.
    plain = build_model(ModelSpec("raw", representation_params={"size": (W, H)}))
    z = build_model(ModelSpec("raw", representation_params={"size": (W, H)}, normalise="zscore"))

    def best(model):  # brute-force nearest stored view by SSD (the perfect memory's −SSD, thesis eq. 1)
        stored, queries = model.encode(frames), model.encode(dimmed)
        return ((queries[:, None] - stored[None]) ** 2).sum(axis=2).argmin(axis=1)

    assert best(plain).tolist() == [0, 0, 1, 2]
    assert best(z).tolist() == [0, 1, 2, 3]


@pytest.fixture(scope="module")
def traversals(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("relit")
    camera = Camera(W, H, 90.0)
    frames = _frames()
    for name, images in (("ref", frames), ("dimmed", frames // 2)):
        with DatasetWriter(root / name, name=name, source="test", camera=camera) as w:
            for i, img in enumerate(images):
                w.add(np.repeat(img[:, :, None], 3, axis=2), sequence="route", index=i, t=0.1 * i,
                      x=0.25 * i, y=0.0, z=1.0, heading_deg=0.0)
    return root


def _recall1(out: Path) -> float:
    return json.loads((out / "summary.json").read_text())["recall_at_k"]["raw"][0]


def test_analyze_route_relit_traversal(traversals, tmp_path):
    args = ("-q", "analyze", "route", traversals / "ref", traversals / "dimmed", "--representations", "raw",
            "--raw-size", f"{W}x{H}", "--tolerance-frames", "0", "--top-k", "1")
    z = run_cli(*args, "-o", tmp_path / "z", "--normalise", "zscore")
    assert z.exit_code == 0, z.stderr
    assert _recall1(tmp_path / "z") == 1.0
    plain = run_cli(*args, "-o", tmp_path / "plain")
    assert plain.exit_code == 0, plain.stderr
    assert _recall1(tmp_path / "plain") == pytest.approx(1 / 4)
    summary = json.loads((tmp_path / "z" / "summary.json").read_text())
    assert summary["representation_params"]["raw"]["normalise"] == "zscore"


def test_build_memory_header_and_score_apply_it(traversals, tmp_path):
    mem_path = tmp_path / "ref.npz"
    r = run_cli("-q", "build-memory", traversals / "ref", "-o", mem_path, "--representation", "raw",
                "--raw-size", f"{W}x{H}", "--normalise", "zscore")
    assert r.exit_code == 0, r.stderr
    assert Memory.load(mem_path).representation == {"name": "raw", "size": [W, H], "normalise": "zscore"}
    r = run_cli("-q", "score", mem_path, traversals / "dimmed", "-o", tmp_path / "s.csv", "--top-k", "1")
    assert r.exit_code == 0, r.stderr
    table = pd.read_csv(tmp_path / "s.csv")
    assert table["match_1_stored"].tolist() == [0, 1, 2, 3]
    # An exact re-lit copy of a stored view: z-scored vectors equal, familiarity −SSD = 0.
    np.testing.assert_allclose(table["match_1_familiarity"], 0.0, atol=1e-6)


def test_normalise_refused_where_it_does_not_apply(traversals, tmp_path):
    r = run_cli("build-memory", traversals / "ref", "-o", tmp_path / "m.npz", "--representation", "hsv",
                "--normalise", "zscore")
    assert_user_error(r, "--normalise", "hsv")
    assert not (tmp_path / "m.npz").exists()
    r = run_cli("analyze", "route", traversals / "ref", traversals / "dimmed", "-o", tmp_path / "out",
                "--representations", "hsv", "--tolerance-frames", "0", "--normalise", "zscore")
    assert_user_error(r, "--normalise", "hsv")
    assert not (tmp_path / "out").exists()


def test_simulations_take_and_record_it(traversals, tmp_path):
    r = run_cli("-q", "simulate", "route", traversals / "ref", "-o", tmp_path / "open", "--representations", "raw",
                "--normalise", "zscore")
    assert r.exit_code == 0, r.stderr
    spec = json.loads((tmp_path / "open" / "run.json").read_text())["parameters"]["models"][0]
    assert spec["representation_params"]["normalise"] == "zscore"
    r = run_cli("-q", "simulate", "homing", "photo-room", "--route", "straight", "-o", tmp_path / "homing",
                "--size", "48x24", "--route-length-m", "1", "--home", "-2,0", "--representations", "raw,hsv",
                "--normalise", "zscore", "--max-steps", "1")
    assert r.exit_code == 0, r.stderr
    models = json.loads((tmp_path / "homing" / "run.json").read_text())["parameters"]["models"]
    assert models["raw/perfect/window"]["representation"]["normalise"] == "zscore"
    assert "normalise" not in models["hsv/perfect/window"]["representation"]  # in a list: raw and edges only
