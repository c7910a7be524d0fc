"""Bad input found in review: each ends in one Error: line, a non-zero exit and no output left behind."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from conftest import assert_user_error
from famcli.dataset import Dataset, DatasetWriter
from famcli.infra.errors import DatasetError


def _dataset(tmp_path, name="ds"):
    out = tmp_path / name
    with DatasetWriter(out) as w:
        for i in range(3):
            w.add(np.full((8, 8, 3), 40 * i, np.uint8), sequence="s", heading_deg=120.0 * i, place="p")
    return out


def test_dataset_yaml_not_utf8_or_camera_not_a_mapping(cli, tmp_path):
    ds = _dataset(tmp_path)
    (ds / "dataset.yaml").write_bytes(b"\xff\xfe name: x\n")
    assert_user_error(cli("datasets", "info", ds), "not a UTF-8 text file")
    (ds / "dataset.yaml").write_text("camera: 5\n")
    assert_user_error(cli("datasets", "info", ds), "camera must be a mapping")


def test_fractional_index_and_ragged_rows_are_refused(tmp_path):
    ds = _dataset(tmp_path)
    csv = ds / "frames.csv"
    text = csv.read_text()
    lines = text.splitlines()
    # the index column is the third; 1.7 is no frame number
    fields = lines[2].split(",")
    fields[2] = "1.7"
    csv.write_text("\n".join([lines[0], lines[1], ",".join(fields), *lines[3:]]) + "\n")
    with pytest.raises(DatasetError, match=r"row 2, column 'index'"):
        Dataset.read(ds)
    # one field more on every data row must not shift the columns silently
    csv.write_text("\n".join([lines[0]] + [l + ",7" for l in lines[1:]]) + "\n")
    with pytest.raises(DatasetError, match="more fields than the header"):
        Dataset.read(ds)


def test_placements_csv_in_another_encoding(cli, tmp_path):
    import cv2

    video = tmp_path / "turn.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (32, 24))
    for k in range(5):
        writer.write(np.full((24, 32, 3), 30 * k, np.uint8))
    writer.release()
    placements = tmp_path / "placements.csv"
    placements.write_bytes("video,place,x,y\nturn.avi,p,0,0\n".encode("utf-16"))
    out = tmp_path / "out"
    assert_user_error(cli("extract", "video", video, "-o", out, "--rotation", "--placements", placements),
                      "not a UTF-8 text CSV file")
    assert not out.exists()


@pytest.mark.parametrize("args, fragment", [
    (["analyze", "rotation", "DS", "--trained-heading", "nan"], "not a finite number"),
    (["analyze", "translation", "DS", "--heading", "inf"], "not a finite number"),
    (["analyze", "rotation", "DS", "--representations", "hsv", "--example-place", "nowhere"], "not a place"),
    (["simulate", "homing", "photo-room", "--route", "straight", "--speed", "1e-300"], "steps (more than 1,000,000)"),
    (["simulate", "homing", "photo-room", "--route", "straight", "--rate", "inf"], "positive, finite"),
    (["simulate", "homing", "photo-room", "--route", "straight", "--size", "2x2"], "too small"),
])
def test_non_finite_and_degenerate_numbers(cli, tmp_path, args, fragment):
    ds = _dataset(tmp_path)
    out = tmp_path / "out"
    r = cli(*[str(ds) if a == "DS" else a for a in args], "-o", out)
    assert_user_error(r, fragment)
    assert not out.exists()


def test_corrupt_bob_metadata(cli, shared, tmp_path):
    src = shared("bob-example-databases/example_route")
    db = tmp_path / "db"
    shutil.copytree(src, db)
    (db / "database_metadata.yaml").write_text("garbage: [\n")
    out = tmp_path / "out"
    assert_user_error(cli("datasets", "import-bob", db, "-o", out), "database_metadata.yaml", "not a valid BoB metadata file")
    assert not out.exists()


def test_bench_only_an_unknown_benchmark_is_one_error_line():
    from click.testing import CliRunner

    from famcli.bench.__main__ import bench

    r = CliRunner().invoke(bench, ["--only", "export", "--only", "nosuch"])
    assert r.exit_code == 2
    lines = [l for l in r.output.splitlines() if l.startswith("Error:")]
    assert lines == ["Error: Invalid value for '--only': no benchmark 'nosuch'; the benchmarks are analysis, export, "
                     "features, floor, homing, memory, panorama, render, route, scaling, video, worlds"]
    assert "Traceback" not in r.output and "running" not in r.output  # refused before any benchmark ran
