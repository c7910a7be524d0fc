"""The cut path: views cut at N× their size and shrunk by area averaging, against the direct cut.

On a panorama that varies slowly, the mean of N×N samples under a view pixel differs from the
sample at the pixel's centre only by the curvature of the image: a direct small cut and a large cut
shrunk must agree within a bound worked out below. On real panoramas they do not (tests/test_panorama.py
checks that the default is the supersampled cut).
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import assert_user_error
from famcli.camera import Camera, PanoramaCutter, cut_view, supersampled
from famcli.infra.errors import ParameterError
from famcli.infra.limits import DEFAULT_SUPERSAMPLE

W, H = 2048, 1024  # panorama
A, M = 100.0, 4  # amplitude (grey levels) and cycles per turn of the stripes


def _stripes() -> np.ndarray:
    """g(azimuth) = 128 + A sin(M azimuth), the same on every row, float32 (no rounding in the cut)."""
    col = np.arange(W, dtype=np.float64)
    azimuth = ((W / 2 - 0.5) - col) * (2 * np.pi / W)  # docs/architecture.md §3: column → azimuth
    row = 128.0 + A * np.sin(M * azimuth)
    return np.repeat(np.tile(row, (H, 1))[..., None], 3, axis=2).astype(np.float32)


def _tolerance(camera: Camera, n: int) -> float:
    """The largest difference a smooth panorama allows between the direct cut and the N× cut shrunk.

    With pitch 0 the body ray through column u, (f, −x, ·) with x = u − (w−1)/2, has azimuth
    ψ + φ(u), φ = atan(−x/f), whatever its row: every pixel of the view is G(u) = g(ψ + φ(u)).
    The N× camera's sub-pixels under view pixel u sit at u + δ_k, δ_k = (k − (N−1)/2)/N, and their
    mean is G(u) + G'·mean(δ) + ½ G''(ξ)·mean(δ²) with mean(δ) = 0 and mean(δ²) = (N²−1)/(12N²):

        |mean − G(u)| ≤ max|G''| (N²−1)/(24N²),   G'' = −A M² sin(·) φ'² + A M cos(·) φ'',
        |φ'| = f/(f²+x²) ≤ 1/f,   |φ''| = 2f|x|/(f²+x²)² ≤ 2/√3 · 9/16 / f² (at x = f/√3).

    Each bilinear lookup adds at most |g_col''|/8 = A M² (2π/W)²/8 (one pixel apart), once per cut.
    """
    f = camera.focal_px
    g2 = A * (M ** 2 + M * (2 / np.sqrt(3)) * 9 / 16) / f ** 2
    curvature = g2 * (n * n - 1) / (24 * n * n)
    bilinear = A * M ** 2 * (2 * np.pi / W) ** 2 / 8
    return curvature + 2 * bilinear


@pytest.mark.parametrize("n", [2, 4, 8])
@pytest.mark.parametrize("heading", [0.0, 37.5, 211.0])
def test_direct_cut_and_supersampled_cut_agree_on_a_smooth_panorama(n, heading):
    pano, cam = _stripes(), Camera(64, 36, 90.0)
    tol = _tolerance(cam, n)
    assert 0.05 < tol < 0.1  # 64 px over 90°: f = 32, the bound is a tenth of a grey level
    direct = cut_view(pano, cam, heading)
    shrunk = cut_view(pano, cam, heading, supersample=n)
    assert shrunk.shape == direct.shape == (36, 64, 3) and shrunk.dtype == np.float32
    gap = np.abs(shrunk.astype(np.float64) - direct).max()
    assert gap <= tol
    # Not trivially equal: the shrunk view does average (curvature at the stripes' crests shows).
    assert gap > 0.2 * tol
    # The table-shifting cutter cuts the same view.
    np.testing.assert_allclose(PanoramaCutter(pano, cam, supersample=n).view(heading), shrunk, atol=1e-3)


def test_supersampled_view_is_the_block_mean_of_the_large_cut():
    rng = np.random.default_rng(5)
    pano = rng.uniform(0, 255, size=(256, 512, 3)).astype(np.float32)  # rough: every pixel differs
    cam = Camera(40, 30, 70.0)
    big = cut_view(pano, supersampled(cam, 3), 12.0)
    assert big.shape == (90, 120, 3)
    want = big.astype(np.float64).reshape(30, 3, 40, 3, 3).mean(axis=(1, 3))
    np.testing.assert_allclose(cut_view(pano, cam, 12.0, supersample=3), want, atol=1e-3)
    # …and on a rough panorama the direct cut is far from it (the reason for supersampling)
    assert np.abs(cut_view(pano, cam, 12.0) - want).mean() > 20


def test_supersampled_camera_keeps_the_field_of_view():
    cam = Camera(64, 36, 90.0)
    big = supersampled(cam, DEFAULT_SUPERSAMPLE)
    assert (big.width, big.height, big.hfov_deg) == (256, 144, 90.0)
    assert big.vfov_deg == pytest.approx(cam.vfov_deg, abs=1e-12)
    assert supersampled(cam, 1) is cam


@pytest.mark.parametrize("bad", [0, -2, 17, 2.5, True])
def test_bad_supersample_is_refused(bad):
    with pytest.raises(ParameterError, match="supersample"):
        cut_view(np.zeros((8, 16, 3), np.uint8), Camera(4, 4, 90.0), 0.0, supersample=bad)


@pytest.mark.parametrize("value", ["0", "17", "two"])
def test_cli_refuses_bad_supersample(cli, tmp_path, value):
    import cv2

    pano = tmp_path / "p.png"
    cv2.imwrite(str(pano), np.zeros((16, 32, 3), np.uint8))
    result = cli("extract", "panorama", pano, "-o", tmp_path / "out", "--supersample", value)
    assert_user_error(result, "--supersample")
    assert not (tmp_path / "out").exists()


def test_cli_default_is_supersampled_and_supersample_1_is_the_direct_cut(shared, tmp_path, cli):
    import json

    import yaml

    from famcli.dataset import Dataset
    from famcli.sources.panorama import read_panorama

    src = shared("polyhaven-hdri/lebombo_1k.hdr")
    pano, cam = read_panorama(src), Camera(48, 32, 90.0)
    for n in (None, 1):
        out = tmp_path / f"ds{n}"
        args = ["--quiet", "extract", "panorama", src, "-o", out, "--size", "48x32", "--step", "120", "--at", "0,0"]
        r = cli(*args, *(["--supersample", str(n)] if n else []))
        assert r.exit_code == 0, r.stderr
        ds = Dataset.read(out)
        n_used = n or 4
        assert yaml.safe_load((out / "dataset.yaml").read_text())["panorama"]["supersample"] == n_used
        assert json.loads((out / "run.json").read_text())["parameters"]["supersample"] == n_used
        for pos, heading in enumerate((0.0, 120.0, 240.0)):
            got = ds.read_image(pos).astype(np.float64)
            big = cut_view(pano, supersampled(cam, n_used), heading).astype(np.float64)
            want = big.reshape(32, n_used, 48, n_used, 3).mean(axis=(1, 3))  # block mean, written out
            assert np.abs(got - want).max() <= 1.5, (n, heading)  # a sample ±1 (shifted table), then rounding
