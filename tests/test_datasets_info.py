"""``famcli datasets info`` and ``merge``: the printed numbers, worked out by hand."""

from __future__ import annotations

import json

import numpy as np

from conftest import assert_user_error
from famcli.camera import Camera
from famcli.dataset import Dataset, DatasetWriter


def _arena(path, name="arena"):
    """Place A: a full turn in 10° steps at (1, 2); place B: headings 0, 90, 100 at (3, 4); a route of 2."""
    with DatasetWriter(path, name=name, camera=Camera(8, 6, 60.0)) as w:
        for k in range(36):
            w.add(np.full((6, 8, 3), k, np.uint8), sequence="turnA", t=0.1 * k, x=1.0, y=2.0, z=0.5,
                  heading_deg=10.0 * k, place="A")
        for k, h in enumerate([100.0, 0.0, 90.0]):
            w.add(np.zeros((6, 8, 3), np.uint8), sequence="turnB", t=0.5 * k, x=3.0, y=4.0, z=0.5,
                  heading_deg=h, place="B")
        for k in range(2):
            w.add(np.zeros((6, 8, 3), np.uint8), sequence="route", t=float(k), x=-1.0 + 5.5 * k, y=0.0, z=1.25,
                  heading_deg=45.0)
    return path


def test_info_json_numbers(tmp_path, cli):
    ds = _arena(tmp_path / "arena")
    res = cli("datasets", "info", ds, "--json")
    assert res.exit_code == 0, res.stderr
    s = json.loads(res.stdout)
    assert s["frames"] == 41
    assert s["sequences"] == {"turnA": 36, "turnB": 3, "route": 2}
    assert s["camera"] == {"width": 8, "height": 6, "hfov_deg": 60.0}
    a, b = s["places"]["A"], s["places"]["B"]
    assert (a["frames"], a["headings"], a["x"], a["y"]) == (36, 36, 1.0, 2.0)
    assert a["largest_heading_gap_deg"] == 10.0  # uniform 10° steps
    assert (b["frames"], b["headings"]) == (3, 3)
    assert b["largest_heading_gap_deg"] == 260.0  # from 100° round to 360° = 0°
    assert s["ranges"]["x"] == [-1.0, 4.5] and s["ranges"]["z"] == [0.5, 1.25]
    assert s["ranges"]["t"] == [0.0, 3.5] and s["ranges"]["heading_deg"] == [0.0, 350.0]


def test_info_text_table(tmp_path, cli):
    ds = _arena(tmp_path / "arena")
    res = cli("datasets", "info", ds)
    assert res.exit_code == 0, res.stderr
    lines = res.stdout.splitlines()
    assert "frames     41" in lines
    assert "camera     8x6, hfov 60°" in lines
    assert "sequences  3" in lines and "places     2" in lines
    row_a = next(l for l in lines if l.strip().startswith("A ")).split()
    row_b = next(l for l in lines if l.strip().startswith("B ")).split()
    assert row_a == ["A", "36", "1", "2", "36", "10°"]
    assert row_b == ["B", "3", "3", "4", "3", "260°"]
    assert next(l for l in lines if l.strip().startswith("x ")).split() == ["x", "-1", "…", "4.5"]


def test_info_on_real_bob_grid(shared, tmp_path, cli):
    assert cli("--quiet", "datasets", "import-bob", shared("bob-example-databases/example_grid"),
               "-o", tmp_path / "g").exit_code == 0
    s = json.loads(cli("datasets", "info", tmp_path / "g", "--json").stdout)
    assert s["frames"] == 4 and sorted(s["places"]) == ["0_0_0", "0_1_0", "1_0_0", "1_1_0"]
    assert s["places"]["1_1_0"]["x"] == 1.0 and s["places"]["1_1_0"]["y"] == 1.0
    assert s["ranges"]["z"] == [0.01, 0.01]


def test_merge_counts_sequences_and_images(tmp_path, cli):
    a = _arena(tmp_path / "a", name="a")
    b = _arena(tmp_path / "b", name="b")
    res = cli("--quiet", "datasets", "merge", a, b, "-o", tmp_path / "m")
    assert res.exit_code == 0, res.stderr
    m = Dataset.read(tmp_path / "m")
    assert len(m) == 82
    # b's sequences clash with a's, so they are prefixed with b's name
    assert m.sequences() == ["turnA", "turnB", "route", "b/turnA", "b/turnB", "b/route"]
    assert m.meta["camera"] == {"width": 8, "height": 6, "hfov_deg": 60.0}
    src = Dataset.read(a)
    for i in (0, 17, 40):
        assert m.image_path(i).read_bytes() == src.image_path(i).read_bytes()
        assert m.image_path(41 + i).read_bytes() == Dataset.read(b).image_path(i).read_bytes()
    np.testing.assert_allclose(m.frames["heading_deg"][:41], src.frames["heading_deg"])
    s = json.loads(cli("datasets", "info", tmp_path / "m", "--json").stdout)
    assert s["places"]["A"]["frames"] == 72 and s["places"]["A"]["largest_heading_gap_deg"] == 10.0


def test_info_and_merge_bad_input(tmp_path, cli):
    a = _arena(tmp_path / "a")
    res = cli("datasets", "info", tmp_path / "nope")
    assert_user_error(res, "not a folder")
    (tmp_path / "plain").mkdir()
    res = cli("datasets", "merge", a, tmp_path / "plain", "-o", tmp_path / "m")
    assert_user_error(res, "dataset.yaml is missing")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "plain"]
    res = cli("datasets", "merge", a, a, "-o", tmp_path / "plain")
    assert_user_error(res, "already exists", "--overwrite")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "plain"] and not any((tmp_path / "plain").iterdir())


def test_written_frame_table_is_what_pandas_writes_and_reads_back(tmp_path):
    # DatasetWriter writes frames.csv with the csv module (an extraction then needs no pandas); the reference is
    # the table pandas wrote before: the same rows through DataFrame.to_csv, the numeric columns as _fmt gives
    # them. Cells that need quoting (commas, quotes, line breaks), unicode, NumPy and Python numbers, booleans
    # and extra columns in every row.
    import pandas as pd

    from famcli.dataset import NUMERIC_COLUMNS, _fmt

    texts = ["plain", "a,b", 'say "hi"', "two\nlines", "é ü 東京", " padded ", ""]
    with DatasetWriter(tmp_path / "ds", camera=Camera(4, 3, 60.0)) as w:
        for k, text in enumerate(texts):
            w.add(np.full((3, 4, 3), k, np.uint8), sequence=f"s{k % 2}", t=0.1 * k, x=np.float64(1 / 3) * k,
                  y=np.float32(0.5) * k, heading_deg=370.0 - 45.5 * k, place=text,
                  columns={"note": text, "count": np.int64(k), "ok": k % 2 == 0, "ratio": 0.1 * k,
                           "gain": np.float32(0.1) * (k + 1)})
        rows = [dict(r) for r in w.rows]
    want = pd.DataFrame(rows, columns=list(rows[0]))
    for col in NUMERIC_COLUMNS:
        want[col] = [_fmt(v) for v in want[col]]
    assert (tmp_path / "ds" / "frames.csv").read_text(encoding="utf-8") == want.to_csv(index=False)
    back = Dataset.read(tmp_path / "ds").frames
    assert list(back["place"]) == texts and list(back["note"]) == texts
    assert list(back["count"]) == [str(k) for k in range(len(texts))]
    assert list(back["gain"]) == [str(np.float32(0.1) * (k + 1)) for k in range(len(texts))]
    np.testing.assert_array_equal(back["heading_deg"], [(370.0 - 45.5 * k) % 360 for k in range(len(texts))])


def test_written_frame_table_leaves_unknown_and_missing_extra_cells_empty(tmp_path):
    # Worked by hand: an extra column a frame lacks, None and NaN are empty cells; a whole number stays whole
    # (pandas made a column with a gap float: "3.0").
    with DatasetWriter(tmp_path / "ds", camera=Camera(4, 3, 60.0)) as w:
        w.add(np.zeros((3, 4, 3), np.uint8), sequence="s", columns={"lap": 3, "tag": None})
        w.add(np.zeros((3, 4, 3), np.uint8), sequence="s", columns={"tag": float("nan"), "speed": np.float64(np.nan)})
    lines = (tmp_path / "ds" / "frames.csv").read_text(encoding="utf-8").splitlines()
    assert lines == ["file,sequence,index,t,x,y,z,heading_deg,pitch_deg,roll_deg,place,lap,tag,speed",
                     "frames/s_000000.png,s,0,,,,,,,,,3,,",
                     "frames/s_000001.png,s,1,,,,,,,,,,,"]


def test_the_extraction_summary_counts_what_the_dataset_reads_back(tmp_path, capsys):
    # echo_dataset_summary (every extract command's last line) counts frames.csv as text; the reference is
    # Dataset.read's own count (pandas), on frames with empty, repeated and quoted sequence and place names.
    from famcli.cli.output import echo_dataset_summary
    from famcli.dataset import frame_counts

    labels = [("a,1", "P"), ("a,1", ""), ("", "Q"), ("b", "P"), ("b", 'say "q"'), ("", "")]
    with DatasetWriter(tmp_path / "ds", camera=Camera(4, 3, 60.0)) as w:
        for k, (seq, place) in enumerate(labels):
            w.add(np.full((3, 4, 3), k, np.uint8), sequence=seq, place=place)
    ds = Dataset.read(tmp_path / "ds")
    assert frame_counts(tmp_path / "ds") == (len(ds), len(ds.sequences()), len(ds.places())) == (6, 2, 3)
    echo_dataset_summary(tmp_path / "ds")
    assert capsys.readouterr().out == f"{tmp_path / 'ds'}: 6 frames, 2 sequences, 3 places\n"
    with DatasetWriter(tmp_path / "one", camera=Camera(4, 3, 60.0)) as w:
        w.add(np.zeros((3, 4, 3), np.uint8), sequence="s")
    echo_dataset_summary(tmp_path / "one")
    assert capsys.readouterr().out == f"{tmp_path / 'one'}: 1 frame, 1 sequence, 0 places\n"
