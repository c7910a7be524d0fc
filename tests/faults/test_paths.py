"""Path safety, outputs over inputs, racing and leftover outputs, caps (in-process: the library and the CLI entry point)."""

from __future__ import annotations

import errno
import fcntl
import os
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from conftest import assert_user_error
from harness import hashes, temporaries, write_panorama

import famcli.infra.atomic as atomic
from famcli.infra.atomic import atomic_dir, atomic_file, os_error_cause
from famcli.infra.errors import InputError, OutputError, OutputExistsError
from famcli.infra.limits import MAX_FRAME_PIXELS, check_frame_count, check_frame_size, worker_count


def _png(path: Path, value: int, size=(24, 16)) -> Path:
    img = np.full((size[1], size[0], 3), value, np.uint8)
    img[:, : size[0] // 2] = 255 - value  # not uniform, so it is an image worth comparing
    assert cv2.imwrite(str(path), img)
    return path


def _bob_entries(db: Path, names: list[str]) -> None:
    if not db.exists():
        db.mkdir()
    rows = ["X [mm], Y [mm], Z [mm], Heading [degrees], Filename"]
    for k, name in enumerate(names):
        if "/" not in name and not (db / name).exists():
            _png(db / name, 30 * k)
        rows.append(f"{100 * k}, 0, 10, 90, {name}")
    (db / "database_entries.csv").write_text("\n".join(rows) + "\n")


@pytest.fixture
def outside(tmp_path) -> Path:
    """A perfectly decodable image outside every source folder (a file that must not leak into a dataset)."""
    return _png(tmp_path / "outside.png", 200)


# -- 1. importers copy only files inside their source, and only images ---------------------------------------


@pytest.mark.parametrize("entry,words", [
    ("../outside.png", ["'../outside.png' resolves to", "outside the folder"]),
    ("ABSOLUTE", ["is not a path relative to the folder"]),
    ("link.png", ["'link.png' resolves to", "outside the folder"]),
    ("garbage.png", ["cannot decode image", "garbage.png"]),
], ids=["dotdot", "absolute", "symlink-out", "garbage-png"])
def test_import_bob_refuses_files_outside_or_not_images(cli, tmp_path, outside, entry, words):
    db = tmp_path / "db"
    db.mkdir()
    if entry == "link.png":
        (db / "link.png").symlink_to(outside)
    if entry == "garbage.png":
        (db / "garbage.png").write_bytes(b"\x89PNG\r\n\x1a\n" + os.urandom(300))
    _bob_entries(db, ["image_00000.png", str(outside) if entry == "ABSOLUTE" else entry, "image_00002.png"])
    before = hashes(db, outside)
    result = cli("datasets", "import-bob", db, "-o", tmp_path / "ds")
    assert_user_error(result, *words)
    assert result.exit_code == 1
    assert not (tmp_path / "ds").exists() and temporaries(tmp_path) == []
    assert hashes(db, outside) == before


def test_import_bob_copies_the_images_unchanged(cli, tmp_path):
    db = tmp_path / "db"
    _bob_entries(db, ["image_00000.png", "image_00001.png"])
    result = cli("-q", "datasets", "import-bob", db, "-o", tmp_path / "ds")
    assert result.exit_code == 0, result.stderr
    for name in ("image_00000.png", "image_00001.png"):
        assert (tmp_path / "ds" / "frames" / name).read_bytes() == (db / name).read_bytes()


def _dataset(target: Path, values=(10, 90, 170)) -> Path:
    from famcli.dataset import DatasetWriter

    with DatasetWriter(target, name=target.name) as w:
        for k, v in enumerate(values):
            w.add(cv2.cvtColor(cv2.imread(str(_png(target.parent / f"_{target.name}{k}.png", v))), cv2.COLOR_BGR2RGB),
                  sequence="s", heading_deg=120.0 * k, place="p", x=0.0, y=0.0, z=1.0)
    return target


@pytest.mark.parametrize("fault,words", [
    ("symlink-out", ["resolves to", "outside the folder"]),
    ("garbage", ["cannot decode image", "frames/s_000001.png"]),
])
@pytest.mark.parametrize("command", ["merge", "export-bob"])
def test_merge_and_export_refuse_frames_symlinked_out_or_broken(cli, tmp_path, outside, fault, words, command):
    a, b = _dataset(tmp_path / "a"), _dataset(tmp_path / "b")
    frame = b / "frames" / "s_000001.png"
    frame.unlink()
    if fault == "symlink-out":
        frame.symlink_to(outside)
    else:
        frame.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 100)
    before = hashes(a, b, outside)
    args = ("datasets", "merge", a, b, "-o", tmp_path / "m") if command == "merge" else \
        ("datasets", "export-bob", b, "-o", tmp_path / "m")
    result = cli(*args)
    assert_user_error(result, *words)
    assert not (tmp_path / "m").exists() and temporaries(tmp_path) == []
    assert hashes(a, b, outside) == before


def test_extract_images_refuses_a_symlink_out_of_the_folder(cli, tmp_path, outside):
    folder = tmp_path / "imgs"
    folder.mkdir()
    _png(folder / "img1.png", 50)
    (folder / "img2.png").symlink_to(outside)
    result = cli("extract", "images", folder, "-o", tmp_path / "ds")
    assert_user_error(result, "'img2.png' resolves to", "outside the folder")
    assert not (tmp_path / "ds").exists()


# -- 2. an output is never, contains or lies inside an input -------------------------------------------------


@pytest.fixture
def inputs(tmp_path) -> Path:
    """DS (rotation dataset), DS2, pano.png, mem.npz, t.npz, turn.mp4, run.bag, imgs/, db/ — all cheap."""
    from famcli.camera import Camera
    from famcli.sources.panorama import extract_panoramas

    write_panorama(tmp_path / "pano.png")
    extract_panoramas([tmp_path / "pano.png"], tmp_path / "DS", camera=Camera(32, 18, 90.0), step_deg=30.0)
    _dataset(tmp_path / "DS2")
    for name in ("mem.npz", "t.npz", "turn.mp4", "run.bag"):
        (tmp_path / name).write_bytes(b"not read: the check comes first")
    (tmp_path / "imgs").mkdir()
    _png(tmp_path / "imgs" / "a.png", 9)
    _bob_entries(tmp_path / "db", ["image_00000.png"])
    (tmp_path / "link").symlink_to(tmp_path / "DS")
    for p in tmp_path.glob("_*.png"):
        p.unlink()
    return tmp_path


CASES = [
    (["analyze", "rotation", "DS", "-o", "DS", "--overwrite"], "DS is the input DS"),
    (["analyze", "rotation", "DS", "-o", "link", "--overwrite"], "link is the input DS"),
    (["analyze", "rotation", "DS", "-o", ".", "--overwrite"], ". contains the input DS"),
    (["analyze", "translation", "DS", "-o", "DS/sub"], "DS/sub lies inside the input DS"),
    (["analyze", "route", "DS2", "DS", "-o", "DS", "--tolerance-frames", "1", "--overwrite"], "DS is the input DS"),
    (["build-memory", "DS", "-o", "DS/m.npz", "--representation", "raw"], "DS/m.npz lies inside the input DS"),
    (["score", "mem.npz", "DS", "-o", "mem.npz", "--overwrite"], "mem.npz is the input mem.npz"),
    (["score", "mem.npz", "DS", "-o", "DS/scores.csv"], "DS/scores.csv lies inside the input DS"),
    (["score", "mem.npz", "DS", "-o", "t.npz", "--textons", "t.npz", "--overwrite"], "t.npz is the input t.npz"),
    (["train-textons", "DS", "-o", "DS/t.npz"], "DS/t.npz lies inside the input DS"),
    (["extract", "images", "imgs", "-o", "imgs/ds"], "imgs/ds lies inside the input imgs"),
    (["extract", "panorama", "pano.png", "-o", "pano.png", "--overwrite"], "pano.png is the input pano.png"),
    (["extract", "video", "turn.mp4", "-o", "turn.mp4", "--overwrite"], "turn.mp4 is the input turn.mp4"),
    (["extract", "bag", "run.bag", "-o", "run.bag", "--topic", "/cam", "--overwrite"], "run.bag is the input run.bag"),
    (["datasets", "merge", "DS", "DS2", "-o", "DS2", "--overwrite"], "DS2 is the input DS2"),
    (["datasets", "import-bob", "db", "-o", "db/ds"], "db/ds lies inside the input db"),
    (["datasets", "export-bob", "DS", "-o", "DS", "--overwrite"], "DS is the input DS"),
    (["datasets", "render", "panorama-room:pano.png", "-o", "pano.png", "--overwrite"], "pano.png is the input pano.png"),
    (["simulate", "homing", "DS", "--route", "straight", "-o", "DS", "--overwrite"], "DS is the input DS"),
    (["simulate", "route", "DS", "-o", "DS/sub"], "DS/sub lies inside the input DS"),
    (["sweep", "-o", "DS", "--overwrite", "--param", "step=30", "--", "analyze", "rotation", "DS"], "DS is the input DS"),
]


@pytest.mark.parametrize("args,words", CASES, ids=[" ".join(a[:2]) + f" -o {a[a.index('-o') + 1]}" for a, _ in CASES])
def test_output_over_an_input_is_refused(cli, inputs, monkeypatch, args, words):
    monkeypatch.chdir(inputs)
    before = hashes(inputs)
    result = cli(*args)
    assert_user_error(result, f"the output {words}", "write the output outside every input")
    assert result.exit_code == 1
    assert hashes(inputs) == before and temporaries(inputs) == []


# -- 3. racing writers, swaps and leftovers (the library) ------------------------------------------------------


@pytest.fixture(params=["renameat2", "fallback"])
def rename_path(request, monkeypatch):
    """Every case runs with renameat2 and with the portable fallback (link / rename / move aside)."""
    if request.param == "fallback":
        monkeypatch.setattr(atomic, "_rename2", lambda src, dst, flags: False)
    return request.param


@pytest.mark.parametrize("kind", ["folder", "file"])
def test_a_rival_output_that_appears_meanwhile_is_never_replaced(tmp_path, rename_path, kind):
    target = tmp_path / ("out" if kind == "folder" else "out.csv")
    with pytest.raises(OutputExistsError, match="already exists"):
        with (atomic_dir if kind == "folder" else atomic_file)(target) as tmp:
            (tmp / "table.csv").write_text("mine\n") if kind == "folder" else tmp.write_text("mine\n")
            if kind == "folder":  # the rival finishes first
                target.mkdir()
                (target / "table.csv").write_text("rival\n")
            else:
                target.write_text("rival\n")
    assert (target / "table.csv" if kind == "folder" else target).read_text() == "rival\n"
    assert temporaries(tmp_path) == []


def test_an_empty_folder_that_appears_meanwhile_is_not_replaced(tmp_path):
    target = tmp_path / "out"
    with pytest.raises(OutputExistsError):
        with atomic_dir(target) as tmp:
            (tmp / "a").write_text("x")
            target.mkdir()
    assert list(target.iterdir()) == [] and temporaries(tmp_path) == []


@pytest.mark.parametrize("kind", ["folder", "file"])
def test_overwrite_swaps_whole_outputs(tmp_path, rename_path, kind):
    target = tmp_path / ("out" if kind == "folder" else "out.csv")
    opener = atomic_dir if kind == "folder" else atomic_file
    with opener(target) as tmp:
        (tmp / "old-only.txt").write_text("old") if kind == "folder" else tmp.write_text("old")
    with pytest.raises(RuntimeError):
        with opener(target, overwrite=True) as tmp:
            raise RuntimeError("a failure half-way")
    assert (target / "old-only.txt" if kind == "folder" else target).read_text() == "old"  # older output intact
    with opener(target, overwrite=True) as tmp:
        (tmp / "new.txt").write_text("new") if kind == "folder" else tmp.write_text("new")
    if kind == "folder":
        assert sorted(p.name for p in target.iterdir()) == ["new.txt"]
    else:
        assert target.read_text() == "new"
    assert temporaries(tmp_path) == []


def test_output_of_the_other_kind_is_refused(tmp_path):
    (tmp_path / "out").mkdir()
    with pytest.raises(OutputExistsError, match="is a folder, but the output is a file"):
        with atomic_file(tmp_path / "out", overwrite=True):
            pass


def _age(path: Path, seconds: float = 60) -> None:
    past = time.time() - seconds
    os.utime(path, (past, past))


def test_stale_temporaries_are_removed_with_one_note(tmp_path, capsys):
    stale_dir, stale_file = tmp_path / ".out.tmp-dead1", tmp_path / ".out.tmp-dead2"
    stale_dir.mkdir()
    (stale_dir / "frames").mkdir()
    stale_file.write_text("x")
    fresh = tmp_path / ".out.tmp-fresh"  # may be a run that has not locked it yet
    fresh.mkdir()
    locked = tmp_path / ".out.tmp-live"  # a live run holds its lock
    locked.mkdir()
    other = tmp_path / ".other.tmp-dead"  # another output's: not ours to judge
    other.mkdir()
    for p in (stale_dir, stale_file, locked, other):
        _age(p)
    fd = os.open(locked, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        with atomic_dir(tmp_path / "out") as tmp:
            (tmp / "a").write_text("a")
    finally:
        os.close(fd)
    assert sorted(p.name for p in tmp_path.iterdir()) == [".other.tmp-dead", ".out.tmp-fresh", ".out.tmp-live", "out"]
    notes = [l for l in capsys.readouterr().err.splitlines() if l.startswith("note:")]
    assert notes == [f"note: removed 2 temporary outputs left by an interrupted run: {stale_dir}, {stale_file}"]


def test_an_old_output_moved_aside_by_a_killed_run_is_restored(tmp_path, capsys):
    aside = tmp_path / ".out.old-4242"  # killed between moving the old output aside and renaming the new one in
    aside.mkdir()
    (aside / "table.csv").write_text("old\n")
    _age(aside)
    with pytest.raises(OutputExistsError):  # restored first, so the output exists again
        with atomic_dir(tmp_path / "out"):
            pass
    assert (tmp_path / "out" / "table.csv").read_text() == "old\n" and temporaries(tmp_path) == []
    assert f"note: restored {tmp_path / 'out'} from .out.old-4242, left by an interrupted run" in capsys.readouterr().err


# -- 7. the user's environment is not an internal error ---------------------------------------------------------


@pytest.mark.parametrize("code,cause", [
    (errno.ENOSPC, "no space left on the device"), (errno.EROFS, "read-only file system"),
    (errno.EACCES, "permission denied"), (errno.EFBIG, "file too large"), (errno.EDQUOT, "disk quota exceeded"),
])
def test_environment_errors_while_writing_name_the_output_and_cause(tmp_path, code, cause):
    with pytest.raises(OutputError, match=f"cannot write {tmp_path / 'out.npz'}: {cause}"):
        with atomic_file(tmp_path / "out.npz"):
            raise OSError(code, os.strerror(code))  # a write through a file object: no file name
    assert temporaries(tmp_path) == [] and not (tmp_path / "out.npz").exists()
    assert os_error_cause(OSError(code, "x")).startswith(cause)


def test_an_input_error_inside_the_output_block_stays_the_input_error(tmp_path):
    with pytest.raises(PermissionError):
        with atomic_dir(tmp_path / "out"):
            raise PermissionError(errno.EACCES, "Permission denied", "/elsewhere/frame.png")
    assert temporaries(tmp_path) == []


def test_cli_reports_an_environment_oserror_as_a_user_error(cli, tmp_path, monkeypatch):
    import famcli.dataset

    def refuse(*args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied", "/data/arena/frames.csv")

    monkeypatch.setattr(famcli.dataset.Dataset, "read", refuse)
    result = cli("datasets", "info", tmp_path)
    assert_user_error(result, "Error: /data/arena/frames.csv: permission denied")
    assert result.exit_code == 1


# -- 4 and 6. caps ---------------------------------------------------------------------------------------------


def test_frame_size_cap_boundary():
    check_frame_size(8192, 8192)  # exactly MAX_FRAME_PIXELS
    assert MAX_FRAME_PIXELS == 8192 * 8192
    with pytest.raises(InputError, match="8193x8192 pixels .67,117,056 pixels"):
        check_frame_size(8193, 8192)
    check_frame_size(100, 10, max_pixels=1000)
    with pytest.raises(InputError, match="limit of 1,000 pixels"):
        check_frame_size(101, 10, max_pixels=1000)


def test_frame_count_cap_boundary():
    check_frame_count(1_000_000)
    with pytest.raises(InputError, match="1,000,001 frames are above the limit of 1,000,000"):
        check_frame_count(1_000_001, what="frames")
    # 360° at a 1e-300° step: a count of 303 digits is written as 3.6e+302, not digit by digit
    with pytest.raises(InputError, match=r"^3\.6e\+302 views are above"):
        check_frame_count(int(np.ceil(360.0 / 1e-300)), what="views")


def test_worker_count():
    cpus = os.cpu_count() or 1
    assert worker_count(5000, 2) == min(2, cpus)
    assert worker_count(5000, 10_000) == cpus
    assert worker_count(1, 10) == 1 and worker_count(4, 0) == 1


def test_homing_trials_cap_workers(monkeypatch):
    import joblib

    from famcli.homing import trial

    seen = {}

    class Recorder:
        def __init__(self, n_jobs):
            seen["n_jobs"] = n_jobs

        def __call__(self, calls):
            return [c[0](*c[1], **c[2]) for c in calls]

    monkeypatch.setattr(joblib, "Parallel", Recorder)
    monkeypatch.setattr(trial, "run_trial", lambda *a: a[-2])
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    assert trial.run_trials(None, None, None, None, None, None, n_trials=2, jobs=5000) == [0, 1]
    assert seen["n_jobs"] == 2


@pytest.mark.parametrize("args", [
    ["datasets", "render", "photo-room", "-o", "OUT", "--size", "60000x40000"],
    ["extract", "bag", "run.bag", "-o", "OUT", "--topic", "/cam", "--size", "60000x40000"],
    ["extract", "images", "imgs", "-o", "OUT", "--size", "60000x40000"],
], ids=["render", "bag", "images"])
def test_frame_cap_in_every_extractor(cli, inputs, monkeypatch, args):
    monkeypatch.chdir(inputs)
    result = cli(*args)
    assert_user_error(result, "a frame of 60000x40000 pixels (2,400,000,000 pixels, 7.2 GB as RGB)",
                      "limit of 67,108,864 pixels")
    assert result.exit_code == 1 and not (inputs / "OUT").exists()


def test_sweep_command_words_are_not_inputs(cli, inputs, monkeypatch):
    """A sweep output named like a subcommand (``rotation``) is an output, not an input of ``analyze rotation``."""
    monkeypatch.chdir(inputs)
    (inputs / "rotation").mkdir()
    result = cli("sweep", "-o", "rotation", "--param", "step=30", "--", "analyze", "rotation", "DS")
    assert_user_error(result, "rotation already exists (use --overwrite to replace it)")


def test_overwrite_never_replaces_a_device(cli, inputs, monkeypatch):
    """``-o /dev/null --overwrite`` (as root, a rename there would replace the device with a file)."""
    monkeypatch.chdir(inputs)
    result = cli("extract", "images", "imgs", "-o", "/dev/null", "--overwrite")
    assert_user_error(result, "/dev/null is a device or special file, not an output famcli can write or replace")
    assert Path("/dev/null").is_char_device() and temporaries(Path("/dev")) == []
    os.mkfifo(inputs / "pipe")
    result = cli("extract", "images", "imgs", "-o", inputs / "pipe", "--overwrite")
    assert_user_error(result, "pipe is a device or special file")


def test_a_file_name_too_long_is_the_users(cli, inputs, monkeypatch):
    monkeypatch.chdir(inputs)
    result = cli("extract", "images", "imgs", "-o", "a" * 300)
    assert_user_error(result, "file name too long")
    assert result.exit_code == 1


def test_a_signal_that_surfaces_as_another_exception_is_still_aborted(cli, tmp_path, monkeypatch):
    """SIGTERM can land inside library code (joblib starting its threads) and come out as a RuntimeError."""
    import famcli.cli.main as main_module
    import famcli.dataset

    def interrupted(*args, **kwargs):
        main_module._signalled.append(15)  # what the SIGTERM handler records before raising
        raise RuntimeError("cannot join thread before it is started")

    monkeypatch.setattr(famcli.dataset.Dataset, "read", interrupted)
    result = cli("datasets", "info", tmp_path)
    assert result.exit_code == 143 and result.stderr.splitlines() == ["Error: aborted"]
