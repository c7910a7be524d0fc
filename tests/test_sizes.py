"""Width-only sizes (``--raw-size 16x``, ``--edges-size 24x``): the height keeps the frames' aspect ratio."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import assert_user_error
from famcli.dataset import DatasetWriter
from famcli.infra.errors import ParameterError
from famcli.memory.base import Memory
from famcli.model import ModelSpec, build_model


def _frames(n: int = 5) -> np.ndarray:
    rng = np.random.default_rng(11)
    return rng.integers(0, 256, size=(n, 24, 48, 3), dtype=np.uint8)  # 48x24: aspect 2


@pytest.fixture
def wide(tmp_path):
    root = tmp_path / "wide"
    with DatasetWriter(root, name="wide") as w:
        for i, img in enumerate(_frames()):
            w.add(img, sequence="s", index=i, x=0.1 * i, y=0.0, heading_deg=0.0)
    return root


def test_spec_fills_the_height_from_the_frames_after_the_crop():
    raw = ModelSpec("raw", representation_params={"size": (32, None)})
    assert raw.for_frames(320, 180).representation_params["size"] == (32, 18)  # 32 · 180/320
    # centre third of 320 columns is 107..213: 106 wide, so 32 · 180/106 = 54.3 → 54
    edges = ModelSpec("edges", crop="centre-third", representation_params={"size": (32, None)})
    assert edges.for_frames(320, 180).representation_params["size"] == (32, 54)
    whole = ModelSpec("raw", representation_params={"size": (10, 10)})
    assert whole.for_frames(320, 180) is whole
    with pytest.raises(ParameterError, match="width 32 only"):
        build_model(raw)  # unresolved: the frames' size is needed


def test_build_memory_raw_width_only_keeps_the_aspect(wide, tmp_path, cli):
    out = tmp_path / "m.npz"
    r = cli("--quiet", "build-memory", wide, "-o", out, "--representation", "raw", "--raw-size", "16x")
    assert r.exit_code == 0, r.stderr
    mem = Memory.load(out)
    assert mem.representation["size"] == [16, 8]  # 48x24 → 16 wide, 24 · 16/48 = 8 high
    # Each value is the mean grey of a 3x3 block (INTER_AREA by a whole factor), over 255.
    rgb = _frames().astype(np.float64)
    gray = np.rint(rgb @ [0.299, 0.587, 0.114])  # OpenCV's RGB2GRAY, rounded to uint8
    want = gray.reshape(5, 8, 3, 16, 3).mean(axis=(2, 4)).reshape(5, -1) / 255.0
    np.testing.assert_allclose(mem.vectors_, want, atol=1 / 255 + 1e-6)  # OpenCV rounds the block mean


def test_build_memory_edges_width_only(wide, tmp_path, cli):
    out = tmp_path / "e.npz"
    r = cli("--quiet", "build-memory", wide, "-o", out, "--representation", "edges", "--edges-size", "24x")
    assert r.exit_code == 0, r.stderr
    mem = Memory.load(out)
    assert mem.representation["size"] == [24, 12] and mem.n_features_in_ == 24  # one value per column


def test_analyze_route_takes_a_width_only_raw_size(wide, tmp_path, cli):
    out = tmp_path / "route"
    r = cli("--quiet", "analyze", "route", wide, wide, "-o", out, "--representations", "raw", "--raw-size", "12x",
            "--tolerance-frames", "0")
    assert r.exit_code == 0, r.stderr
    import json

    run = json.loads((out / "run.json").read_text())
    assert "[12, 6]" in json.dumps(run)  # the size recorded is the resolved one
    summary = json.loads((out / "summary.json").read_text())
    assert summary["recall_at_k"]["raw"][0] == 1.0  # identical traversals


@pytest.mark.parametrize("value", ["0x", "x", "16xx"])
def test_bad_width_only_sizes(wide, tmp_path, cli, value):
    r = cli("build-memory", wide, "-o", tmp_path / "m.npz", "--representation", "raw", "--raw-size", value)
    assert_user_error(r, "--raw-size")
    assert not (tmp_path / "m.npz").exists()
