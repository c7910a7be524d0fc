"""``famcli sweep``: a grid of analysis runs, locally and on a Dask LocalCluster, gives one table."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from analysis_data import write_rotation_dataset
from conftest import assert_user_error
from famcli.camera import Camera
from famcli.sweep import grid_points, parse_grid


def test_parse_grid_and_points():
    grid = parse_grid(["raw-size=16x12,32x18", "smoothing-spans=0,10;0,30"])
    assert grid == [("raw-size", ["16x12", "32x18"]), ("smoothing-spans", ["0,10", "0,30"])]
    points = grid_points(["analyze", "rotation", "ds"], grid)
    assert len(points) == 4
    assert points[3].argv == ("analyze", "rotation", "ds", "--raw-size", "32x18", "--smoothing-spans", "0,30")
    assert points[1].params == (("raw-size", "16x12"), ("smoothing-spans", "0,30"))


@pytest.fixture(scope="module")
def small_rotation(shared, tmp_path_factory):
    panos = [shared("polyhaven-hdri/lebombo_1k.hdr"), shared("polyhaven-hdri/studio_small_03_1k.hdr")]
    return write_rotation_dataset(tmp_path_factory.mktemp("sw") / "rot", panos, camera=Camera(48, 27, 90.0))


def _table(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _run_table(run_dir: Path) -> list[dict]:
    return _table(run_dir / "table.csv")


@pytest.mark.slow  # a whole pipeline (make test runs it; -m 'not slow' skips it)
def test_sweep_local_equals_single_runs_and_dask(cli, small_rotation, tmp_path):
    command = ["analyze", "rotation", str(small_rotation), "--representations", "raw,hsv"]
    local = tmp_path / "local"
    r = cli("--quiet", "sweep", "-o", local, "--param", "raw-size=16x12,32x18", "--jobs", "2", "--", *command)
    assert r.exit_code == 0, r.stderr
    rows = _table(local / "table.csv")
    # every point's rows are its own run's table with the grid value in front
    for point, size in enumerate(["16x12", "32x18"]):
        own = _run_table(local / "runs" / f"{point:03d}")
        mine = [row for row in rows if row["point"] == str(point)]
        assert len(mine) == len(own) > 0
        for a, b in zip(mine, own):
            assert a["raw-size"] == size
            assert {k: a[k] for k in b} == b
    # the raw column differs between sizes, the hsv column does not (hsv ignores --raw-size)
    first = [r for r in rows if r["point"] == "0"]
    second = [r for r in rows if r["point"] == "1"]
    hsv_col = next(k for k in first[0] if k.lower().startswith("hsv"))
    assert [r[hsv_col] for r in first] == [r[hsv_col] for r in second]

    import distributed  # a declared test dependency (the test extra): missing is a failure, not a skip

    # threads, not processes: the sweep still reaches the scheduler over TCP and its tasks and results are
    # pickled, without two more Python processes importing famcli (6 s of the suite)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", processes=False,
                                  protocol="tcp", dashboard_address=None) as cluster:
        remote = tmp_path / "dask"
        r = cli("--quiet", "sweep", "-o", remote, "--param", "raw-size=16x12,32x18", "--scheduler",
                cluster.scheduler_address, "--", *command)
        assert r.exit_code == 0, r.stderr
    assert _table(remote / "table.csv") == rows


def test_sweep_bad_input(cli, small_rotation, tmp_path, monkeypatch):
    monkeypatch.setenv("FAMCLI_DASK_TIMEOUT", "2s")
    out = tmp_path / "bad"
    r = cli("sweep", "-o", out, "--param", "raw-size", "--", "analyze", "rotation", str(small_rotation))
    assert_user_error(r, "NAME=V1,V2")
    r = cli("sweep", "-o", out, "--param", "representations=raw,nope", "--", "analyze", "rotation", str(small_rotation))
    assert_user_error(r, "sweep point 1", "nope")
    r = cli("sweep", "-o", out, "--scheduler", "tcp://127.0.0.1:9", "--", "analyze", "rotation", str(small_rotation))
    assert_user_error(r, "Dask scheduler")
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == []


def test_quiet_sweep_prints_nothing_and_no_temporary_path(cli, small_rotation, tmp_path):
    out = tmp_path / "quiet"
    # 16x9 and 32x18 keep the frames' 16:9 aspect, so no point has a warning to give
    r = cli("--quiet", "sweep", "-o", out, "--param", "raw-size=16x9,32x18", "--",
            "analyze", "rotation", str(small_rotation), "--representations", "raw")
    assert r.exit_code == 0, r.stderr
    assert r.stderr == ""
    assert r.stdout == f"wrote {out}/table.csv (2 runs)\n"
    assert ".tmp-" not in r.stdout + r.stderr
    # without --quiet the points' own notes (which would name the temporary run folders) stay silent too
    r = cli("sweep", "-o", tmp_path / "loud", "--param", "raw-size=16x9,32x18", "--",
            "analyze", "rotation", str(small_rotation), "--representations", "raw")
    assert r.exit_code == 0, r.stderr
    assert ".tmp-" not in r.stdout + r.stderr


def test_sweep_over_a_command_without_table_stops_after_first_point(cli, small_rotation, tmp_path, monkeypatch):
    import famcli.cli.runner as runner

    ran = []
    real = runner.run_command
    monkeypatch.setattr(runner, "run_command", lambda argv: (ran.append(list(argv)), real(argv))[1])
    out = tmp_path / "mem"
    r = cli("sweep", "-o", out, "--param", "raw-size=16x9,32x18,64x36", "--",
            "build-memory", str(small_rotation), "--representation", "raw")
    assert_user_error(r, "famcli build-memory writes no table.csv", "point 0 wrote a file, not a folder")
    assert ".tmp-" not in r.stdout + r.stderr
    assert r.stderr.count("Error:") == 1
    assert [a[a.index("--raw-size") + 1] for a in ran] == ["16x9"]  # the 2nd and 3rd points never ran
    assert not out.exists() and not list(tmp_path.glob(".mem.tmp-*"))
