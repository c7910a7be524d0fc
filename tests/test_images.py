"""Image folders: natural order, poses joined by file name, resizing, real folders, bad input."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from conftest import assert_user_error
from famcli.dataset import Dataset
from famcli.sources.images import list_images, natural_key


def _grey(path, level, size=(12, 8)):
    img = np.full((size[1], size[0], 3), level, np.uint8)
    img[0, 0] = [255, 0, 0]  # a red corner (RGB) to catch channel swaps; BGR on disk is (0, 0, 255)
    assert cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    return img


@pytest.fixture
def folder(tmp_path):
    d = tmp_path / "route_a"
    d.mkdir()
    levels = {"img10.png": 100, "img2.png": 20, "img1.png": 10, "IMG3.PNG": 30, "b.tif": 50, "a.bmp": 40}
    for name, lv in levels.items():
        _grey(d / name, lv)
    (d / "notes.txt").write_text("not an image")
    (d / "sub").mkdir()
    _grey(d / "sub" / "img0.png", 1)  # not in the folder itself: left out
    return d


def test_natural_key_order():
    names = ["img10.png", "img2.png", "img1.png", "IMG3.PNG", "img02.png", "a.bmp"]
    assert sorted(names, key=natural_key) == ["a.bmp", "img1.png", "img02.png", "img2.png", "IMG3.PNG", "img10.png"]
    assert sorted(["x_+001000_y.png", "x_+000000_y.png", "x_+000100_y.png"], key=natural_key) == [
        "x_+000000_y.png", "x_+000100_y.png", "x_+001000_y.png"]


def test_folder_in_natural_order_with_pixels(folder, tmp_path, cli):
    assert [p.name for p in list_images(folder)] == ["a.bmp", "b.tif", "img1.png", "img2.png", "IMG3.PNG", "img10.png"]
    r = cli("--quiet", "extract", "images", folder, "-o", tmp_path / "ds")
    assert r.exit_code == 0, r.stderr
    ds = Dataset.read(tmp_path / "ds")
    assert len(ds) == 6 and set(ds.frames["sequence"]) == {"route_a"}
    np.testing.assert_array_equal(ds.frames["index"], np.arange(6))
    for i, lv in enumerate([40, 50, 10, 20, 30, 100]):
        img = ds.read_image(i)
        assert img[0, 0].tolist() == [255, 0, 0] and img[1:, 1:].min() == lv == img[1:, 1:].max()
    assert all(f.endswith(".png") for f in ds.frames["file"])
    assert np.isnan(ds.frames[["t", "x", "y", "heading_deg"]].to_numpy()).all()


def test_poses_joined_by_file_name(folder, tmp_path, cli):
    (tmp_path / "poses.csv").write_text(
        "file,x,y,heading_deg,t,place,quality\n"
        "img1.png,1.0,2.0,-90,0.5,start,good\n"
        "route_a/img10.png,3,4,450,2.5,,poor\n"  # a path: joined by its file name
        "a.bmp,0,0,0,0,,\n"
    )
    r = cli("--quiet", "extract", "images", folder, "-o", tmp_path / "ds", "--poses", tmp_path / "poses.csv",
            "--size", "6x4", "--gray")
    assert r.exit_code == 0, r.stderr
    assert "3 of 6 images have no row" in r.stderr
    ds = Dataset.read(tmp_path / "ds")
    f = ds.frames.set_index(ds.frames["file"].str.replace("frames/", "", regex=False))
    assert f.loc["img1.png", ["x", "y", "heading_deg", "t"]].tolist() == [1.0, 2.0, 270.0, 0.5]
    assert f.loc["img10.png", ["x", "y", "heading_deg", "t"]].tolist() == [3.0, 4.0, 90.0, 2.5]
    assert f.loc["img1.png", "place"] == "start" and f.loc["img1.png", "quality"] == "good"
    assert f.loc["img10.png", "quality"] == "poor" and np.isnan(f.loc["img2.png", "x"])
    img = ds.read_image(0, gray=True)
    assert img.shape == (4, 6)
    # INTER_AREA of the 12×8 grey-40 a.bmp with one red corner pixel: the corner 2×2 block holds it
    src = cv2.cvtColor(cv2.imread(str(folder / "a.bmp")), cv2.COLOR_BGR2GRAY)
    np.testing.assert_array_equal(img, cv2.resize(src, (6, 4), interpolation=cv2.INTER_AREA))
    red_grey = round(0.299 * 255)  # OpenCV's RGB→grey weights
    assert img[0, 0] == round((red_grey + 3 * 40) / 4) and img[1, 1] == 40


def test_real_folder_bob_route(shared, tmp_path, cli):
    src = shared("bob-example-databases/example_route")
    # the BoB entries (mm) as a poses CSV in metres
    lines = src.joinpath("database_entries.csv").read_text().strip().splitlines()[1:]
    rows = [[v.strip() for v in line.split(",")] for line in lines]
    (tmp_path / "poses.csv").write_text("file,x,y,z,heading_deg\n" + "".join(
        f"{r[4]},{float(r[0]) / 1000},{float(r[1]) / 1000},{float(r[2]) / 1000},{r[3]}\n" for r in rows))
    r = cli("--quiet", "extract", "images", src, "-o", tmp_path / "ds", "--poses", tmp_path / "poses.csv")
    assert r.exit_code == 0, r.stderr
    ds = Dataset.read(tmp_path / "ds")
    assert len(ds) == 3 and list(ds.frames["file"]) == [f"frames/image_0000{i}.png" for i in range(3)]
    np.testing.assert_allclose(ds.frames["x"], [6.3, 6.29358, 6.28726])
    np.testing.assert_allclose(ds.frames["heading_deg"], [219.962, 219.962, 219.159])
    for i in range(3):
        ref = cv2.cvtColor(cv2.imread(str(src / f"image_0000{i}.png")), cv2.COLOR_BGR2RGB)
        np.testing.assert_array_equal(ds.read_image(i), ref)
    assert ds.read_image(0).shape == (150, 720, 3)
    # the Bebop folder holds one image among other files
    r = cli("--quiet", "extract", "images", shared("bebop-cyberzoo"), "-o", tmp_path / "zoo")
    assert r.exit_code == 0 and list(Dataset.read(tmp_path / "zoo").frames["file"]) == ["frames/cyberzoo.png"]


# -- bad input ----------------------------------------------------------------------------------

def _only(path, *names):
    return sorted(p.name for p in path.iterdir()) == sorted(names)


def test_missing_or_empty_folder(tmp_path, cli):
    assert_user_error(cli("extract", "images", tmp_path / "nope", "-o", tmp_path / "ds"), "nope", "not found")
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "readme.md").write_text("x")
    assert_user_error(cli("extract", "images", tmp_path / "empty", "-o", tmp_path / "ds"), "no images", "empty")
    assert _only(tmp_path, "empty")


def test_bad_poses(folder, tmp_path, cli):
    cases = {
        "unknown.csv": ("file,x\nimg1.png,1\nghost.png,2\n", "ghost.png"),
        "nofile.csv": ("name,x\nimg1.png,1\n", "column 'file'"),
        "nan.csv": ("file,x,heading_deg\nimg1.png,1,0\nimg2.png,2,north\n", "row 2, column 'heading_deg'"),
        "twice.csv": ("file,x\nimg1.png,1\nimg1.png,2\n", "appears twice"),
    }
    for name, (text, fragment) in cases.items():
        (tmp_path / name).write_text(text)
        r = cli("extract", "images", folder, "-o", tmp_path / "ds", "--poses", tmp_path / name)
        assert_user_error(r, fragment)
    assert _only(tmp_path, "route_a", *cases)


def test_corrupt_image_and_existing_output(folder, tmp_path, cli):
    good = (folder / "img2.png").read_bytes()
    (folder / "img2.png").write_bytes(good[: len(good) // 3])
    r = cli("extract", "images", folder, "-o", tmp_path / "ds")
    assert_user_error(r, "img2.png")
    assert _only(tmp_path, "route_a")
    (folder / "img2.png").write_bytes(good)
    (tmp_path / "ds").mkdir()
    assert_user_error(cli("extract", "images", folder, "-o", tmp_path / "ds"), "already exists")
    assert list((tmp_path / "ds").iterdir()) == []


def test_mixed_sizes_warn_and_size_unifies(folder, tmp_path, cli):
    _grey(folder / "img20.png", 200, size=(24, 16))
    r = cli("--quiet", "extract", "images", folder, "-o", tmp_path / "ds")
    assert r.exit_code == 0 and "differ in size (2 sizes)" in r.stderr
    r = cli("--quiet", "extract", "images", folder, "-o", tmp_path / "ds2", "--size", "12x8")
    assert r.exit_code == 0 and "differ in size" not in r.stderr
    ds = Dataset.read(tmp_path / "ds2")
    assert len(ds) == 7 and {ds.read_image(i).shape for i in range(7)} == {(8, 12, 3)}
    # 24×16 → 12×8 with INTER_AREA averages 2×2 blocks: the interior stays 200
    assert ds.read_image(6)[2:, 2:].min() == 200 == ds.read_image(6)[2:, 2:].max()
