"""BoB robotics image databases: reading the real samples, import, export exactly as BoB writes, round trips."""

from __future__ import annotations

import re
import shutil

import numpy as np
import pytest

from conftest import assert_user_error
from famcli.dataset import Dataset, DatasetWriter
from famcli.sources.bob import (
    bob_to_famcli_heading_deg,
    export_bob,
    famcli_to_bob_heading_deg,
    format_bob_number,
    import_bob,
    read_bob,
    route_bearings_from_positions_deg,
)

GRID = "bob-example-databases/example_grid"
ROUTE = "bob-example-databases/example_route"
TRACTOR = "bob-metadata-samples/tractor-route1"
GANTRY = "bob-metadata-samples/gantry-2016-02-05_001"


def _csv_rows(path):
    """The CSV by hand: header names and rows split on ', '."""
    lines = [l for l in path.read_text().splitlines() if l.strip()]
    return lines[0].split(", "), [l.split(", ") for l in lines[1:]]


# -- reading the real samples ------------------------------------------------------------------------


def test_read_tractor_route_metadata_only(shared):
    folder = shared(TRACTOR)
    meta, e = read_bob(folder)
    header, rows = _csv_rows(folder / "database_entries.csv")
    assert meta["type"] == "route" and meta["camera"]["resolution"] == [720, 220]
    assert meta["time"] == "2015-07-28 10:09:50"
    assert len(e) == len(rows) == 10556
    assert header == ["X [mm]", "Y [mm]", "Z [mm]", "Heading [degrees]", "Filename"]
    k = 1234
    assert e["x_mm"].iat[k] == float(rows[k][0]) and e["y_mm"].iat[k] == float(rows[k][1])
    assert e["heading_deg"].iat[k] == float(rows[k][3])
    assert e["filename"].iat[-1] == rows[-1][4] == "frame10555.jpg"
    assert e["heading_deg"].iat[0] == -41.907  # BoB bearings may be negative: wrapped on import


def test_read_gantry_grid_written_by_matlab(shared):
    folder = shared(GANTRY)
    assert not (folder / "database_metadata.yaml").read_text().startswith("%YAML")
    meta, e = read_bob(folder)
    assert meta["type"] == "grid"
    g = meta["grid"]
    # MATLAB's float-valued integers come back as ints where BoB reads ints
    assert g["size"] == [29, 17, 1] and all(type(v) is int for v in g["size"])
    assert meta["camera"]["resolution"] == [720, 576] and meta["needsUnwrapping"] == 1
    assert g["beginAtMM"] == [0.0, 0.0, 250.0] and g["separationMM"] == [100.0, 100.0, 100.0]
    assert meta["gantry"]["arenaName"] == "" and meta["gantry"]["innerLimits"] == [2800.0, 1601.0, 1203.0]
    _, rows = _csv_rows(folder / "database_entries.csv")
    assert len(e) == len(rows) == 279
    # every position is beginAtMM + separationMM · grid index, and names are im_<row>_<col>.png (1-based)
    for axis, col in enumerate(("x_mm", "y_mm", "z_mm")):
        np.testing.assert_array_equal(e[col], g["beginAtMM"][axis] + g["separationMM"][axis] * e[f"grid_{'xyz'[axis]}"])
    assert e["grid_x"].max() == 28 and e["grid_y"].max() == 16
    for fn, gx, gy in zip(e["filename"], e["grid_x"], e["grid_y"]):
        assert fn == f"im_{gy + 1:03d}_{gx + 1:03d}.png"


def test_example_route_headings_are_bearings_from_positions(shared):
    """BoB's route headings are the bearing (clockwise from +y) of the step into each frame."""
    _, e = read_bob(shared(ROUTE))
    by_hand = [219.962, 219.962, 219.159]  # the CSV's values
    np.testing.assert_allclose(e["heading_deg"], by_hand)
    np.testing.assert_allclose(route_bearings_from_positions_deg(e["x_mm"], e["y_mm"]), by_hand, atol=0.01)


# -- conventions -------------------------------------------------------------------------------------


def test_heading_conversion_by_hand():
    # BoB 0° (facing +y, north) is famcli 90°; BoB 90° (facing +x, east) is famcli 0°; BoB −41.9° is famcli 131.9°
    np.testing.assert_allclose(bob_to_famcli_heading_deg([0.0, 90.0, -41.907, 219.962]), [90.0, 0.0, 131.907, 230.038])
    np.testing.assert_allclose(famcli_to_bob_heading_deg([90.0, 0.0, 131.907, 230.038]), [0.0, 90.0, 318.093, 219.962])
    assert [format_bob_number(v) for v in (0.0, 10.0, 6293.58, 1000.0000000001, -0.0, np.nan)] == \
        ["0", "10", "6293.58", "1000", "0", ""]


# -- import ------------------------------------------------------------------------------------------


def test_import_grid(shared, tmp_path, cli):
    src = shared(GRID)
    res = cli("--quiet", "datasets", "import-bob", src, "-o", tmp_path / "g")
    assert res.exit_code == 0, res.stderr
    ds = Dataset.read(tmp_path / "g")
    f = ds.frames
    _, rows = _csv_rows(src / "database_entries.csv")
    np.testing.assert_allclose(f["x"], [float(r[0]) / 1000 for r in rows])
    np.testing.assert_allclose(f["y"], [float(r[1]) / 1000 for r in rows])
    np.testing.assert_allclose(f["z"], 0.010)
    np.testing.assert_allclose(f["heading_deg"], 90.0)  # BoB heading 0 = facing +y
    assert list(f["place"]) == [f"{r[5]}_{r[6]}_{r[7]}" for r in rows]
    assert set(f["sequence"]) == {"example_grid"}
    assert (ds.camera.width, ds.camera.height) == (720, 150)
    for i, r in enumerate(rows):
        assert ds.image_path(i).read_bytes() == (src / r[4]).read_bytes()


def test_import_route_heading_is_direction_of_travel(shared, tmp_path, cli):
    res = cli("--quiet", "extract", "bob", shared(ROUTE), "-o", tmp_path / "r")
    assert res.exit_code == 0, res.stderr
    f = Dataset.read(tmp_path / "r").frames
    # famcli heading (CCW from +x) of the step into frame 1 is atan2(Δy, Δx) of the imported metres
    step = np.degrees(np.arctan2(np.diff(f["y"]), np.diff(f["x"]))) % 360
    np.testing.assert_allclose(f["heading_deg"].iloc[1:], step, atol=0.01)
    assert (f["place"] == "").all()
    res = cli("--quiet", "datasets", "import-bob", shared(ROUTE), "-o", tmp_path / "r2", "--headings-from-positions")
    f2 = Dataset.read(tmp_path / "r2").frames
    np.testing.assert_allclose(f2["heading_deg"].iloc[1:], step, atol=1e-6)
    assert list(f2["bob_heading_deg"]) == ["219.962", "219.962", "219.159"]


# -- export ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", [GRID, ROUTE])
def test_round_trip_is_byte_identical(shared, tmp_path, cli, name):
    src = shared(name)
    assert cli("--quiet", "datasets", "import-bob", src, "-o", tmp_path / "ds").exit_code == 0
    res = cli("--quiet", "datasets", "export-bob", tmp_path / "ds", "-o", tmp_path / "back")
    assert res.exit_code == 0, res.stderr
    back = tmp_path / "back"
    for fname in ("database_entries.csv", "database_metadata.yaml"):
        assert (back / fname).read_bytes() == (src / fname).read_bytes(), fname
    assert sorted(p.name for p in back.iterdir()) == sorted(p.name for p in src.iterdir())
    for p in src.glob("*.png"):
        assert (back / p.name).read_bytes() == p.read_bytes()
    # and re-importing gives the same dataset
    import_bob(back, tmp_path / "again")
    a, b = Dataset.read(tmp_path / "ds").frames, Dataset.read(tmp_path / "again").frames
    for col in ("x", "y", "z", "heading_deg"):
        np.testing.assert_allclose(a[col], b[col], atol=1e-12)
    assert list(a["place"]) == list(b["place"]) and list(a["file"]) == list(b["file"])


def test_export_plain_route_as_bob_writes_it(tmp_path):
    with DatasetWriter(tmp_path / "ds", name="walk") as w:
        for i, (x, y, h) in enumerate([(1.5, 0.0, 90.0), (1.5, 0.25, 0.0), (1.25, 0.25, 45.0)]):
            w.add(np.full((4, 6, 3), 40 * i, np.uint8), sequence="walk", x=x, y=y, z=0.0125, heading_deg=h)
    export_bob(tmp_path / "ds", tmp_path / "bob")
    assert (tmp_path / "bob" / "database_entries.csv").read_text() == (
        "X [mm], Y [mm], Z [mm], Heading [degrees], Filename\n"
        "1500, 0, 12.5, 0, image_00000.png\n"
        "1500, 250, 12.5, 90, image_00001.png\n"
        "1250, 250, 12.5, 45, image_00002.png\n"
    )
    text = (tmp_path / "bob" / "database_metadata.yaml").read_text()
    assert text.startswith("%YAML:1.0\n---\nmetadata:\n")
    meta, e = read_bob(tmp_path / "bob")
    assert meta["type"] == "route" and meta["camera"]["resolution"] == [6, 4]
    assert re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d", meta["time"])


def test_export_plain_grid_computes_grid_metadata(tmp_path):
    with DatasetWriter(tmp_path / "ds", name="g") as w:
        for gx in range(3):
            for gy in range(2):
                w.add(np.zeros((2, 2, 3), np.uint8), x=-0.5 + 0.25 * gx, y=2.0 * gy, z=0.1, heading_deg=90.0,
                      place=f"p{gx}{gy}", grid_x=gx, grid_y=gy, grid_z=0)
    export_bob(tmp_path / "ds", tmp_path / "bob")
    meta, e = read_bob(tmp_path / "bob")
    assert meta["grid"] == {"beginAtMM": [-500.0, 0.0, 100.0], "separationMM": [250.0, 2000.0, 0.0], "size": [3, 2, 1]}
    assert e["filename"].iat[0] == "image_-000500_+000000_+000100.png"
    assert e["filename"].iat[5] == "image_+000000_+002000_+000100.png"
    np.testing.assert_array_equal(e["grid_x"], [0, 0, 1, 1, 2, 2])


# -- bad input ---------------------------------------------------------------------------------------


def test_metadata_only_database_cannot_be_imported(shared, tmp_path, cli):
    res = cli("datasets", "import-bob", shared(TRACTOR), "-o", tmp_path / "t")
    assert_user_error(res, "10556 of 10556 images", "frame00000.jpg", "metadata-only")
    assert list(tmp_path.iterdir()) == []


def test_not_a_bob_folder(tmp_path, cli):
    (tmp_path / "empty").mkdir()
    res = cli("datasets", "import-bob", tmp_path / "empty", "-o", tmp_path / "out")
    assert_user_error(res, "database_entries.csv is missing")
    res = cli("datasets", "import-bob", tmp_path / "nope", "-o", tmp_path / "out")
    assert_user_error(res, "not a folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty"]


def test_bad_metadata_type_and_bad_number(shared, tmp_path, cli):
    db = tmp_path / "db"
    shutil.copytree(shared(ROUTE), db)
    (db / "database_metadata.yaml").chmod(0o644)
    (db / "database_entries.csv").chmod(0o644)
    (db / "database_metadata.yaml").write_text("%YAML:1.0\n---\nmetadata:\n   type: spiral\n")
    res = cli("datasets", "import-bob", db, "-o", tmp_path / "out")
    assert_user_error(res, "type must be 'grid' or 'route'", "'spiral'")
    shutil.copy(shared(ROUTE) / "database_metadata.yaml", db / "database_metadata.yaml")
    csv = db / "database_entries.csv"
    csv.chmod(0o644)
    csv.write_text(csv.read_text().replace("8442.34", "north"))
    res = cli("datasets", "import-bob", db, "-o", tmp_path / "out")
    assert_user_error(res, "row 2, column 'Y [mm]'", "'north'")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["db"]


def test_export_needs_positions_and_no_existing_output(tmp_path, cli):
    with DatasetWriter(tmp_path / "ds") as w:
        w.add(np.zeros((2, 2, 3), np.uint8), x=1.0, y=1.0, z=0.0, heading_deg=0.0)
        w.add(np.zeros((2, 2, 3), np.uint8), heading_deg=0.0)
    res = cli("datasets", "export-bob", tmp_path / "ds", "-o", tmp_path / "bob")
    assert_user_error(res, "frame 2", "has no position")
    (tmp_path / "bob").mkdir()
    res = cli("datasets", "export-bob", tmp_path / "ds", "-o", tmp_path / "bob")
    assert_user_error(res, "already exists")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bob", "ds"] and not any((tmp_path / "bob").iterdir())
