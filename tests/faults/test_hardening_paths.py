"""Third hardening pass, the path part (issue 26): symlinks resolved, image headers sized before decoding,
data errors instead of internal errors, no silent wrong results.

Every failing case goes through :func:`harness.check_failure`: the exit status, exactly one ``Error:``
line with the expected words, no traceback, no temporary output left, every input byte-identical. Most
run in-process (``cli``); those that need a process of their own (a closed or full stdout, a memory
limit, dropped root capabilities) run the real ``famcli``.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from harness import check_failure_of_result, write_halves_png, check_failure, hashes, run, temporaries, write_panorama


_failed = check_failure_of_result
_png = write_halves_png


def _forged_png(path: Path, width: int, height: int) -> Path:
    """A real 16x16 PNG whose IHDR declares width x height (CRC fixed), so only its header is huge."""
    ok, buf = cv2.imencode(".png", np.zeros((16, 16, 3), np.uint8))
    data = bytearray(buf.tobytes())
    assert ok and data[12:16] == b"IHDR"
    data[16:24] = struct.pack(">II", width, height)
    data[29:33] = struct.pack(">I", zlib.crc32(bytes(data[12:29])) & 0xFFFFFFFF)
    path.write_bytes(bytes(data))
    return path


def _forged_jpeg(path: Path, width: int, height: int) -> Path:
    """A real 16x16 baseline JPEG whose SOF0 segment declares width x height (read by Pillow, not by famcli)."""
    ok, buf = cv2.imencode(".jpg", np.zeros((16, 16, 3), np.uint8))
    data = bytearray(buf.tobytes())
    sof = data.index(b"\xff\xc0")  # marker, length (2), precision (1), height (2), width (2)
    assert ok
    data[sof + 5:sof + 9] = struct.pack(">HH", height, width)
    path.write_bytes(bytes(data))
    return path


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    """DS (12 views of 32x18 cut from one panorama) and m.npz (a raw perfect memory of DS), made once."""
    from conftest import run_cli
    from famcli.camera import Camera
    from famcli.sources.panorama import extract_panoramas

    root = tmp_path_factory.mktemp("hardening")
    write_panorama(root / "pano.png", width=256)
    extract_panoramas([root / "pano.png"], root / "DS", camera=Camera(32, 18, 90.0), step_deg=30.0)
    assert run_cli("-q", "build-memory", root / "DS", "-o", root / "m.npz", "--representation", "raw").exit_code == 0
    (root / "pano.png").unlink()
    return root


@pytest.fixture
def case(base, tmp_path, monkeypatch) -> Path:
    """A private copy of the base inputs in tmp_path (the working folder), plus victim.png beside them."""
    shutil.copytree(base / "DS", tmp_path / "DS", symlinks=True)
    shutil.copyfile(base / "m.npz", tmp_path / "m.npz")
    _png(tmp_path / "victim.png", 200)
    monkeypatch.chdir(tmp_path)
    return tmp_path


FRAME = "DS/frames/pano_0003.png"


# -- D1: one path policy --------------------------------------------------------------------------------------


def _link_out(case: Path, kind: str) -> tuple[str, Path]:
    """Make one of a dataset's files a link out of it; returns (words expected, the outside target)."""
    ds = case / "DS"
    if kind == "frame":
        shutil.copyfile(case / FRAME, case / "outside.png")
        (case / FRAME).unlink()
        (case / FRAME).symlink_to(case / "outside.png")
        return "'frames/pano_0003.png' resolves to", case / "outside.png"
    if kind == "frames-dir":
        shutil.move(ds / "frames", case / "outside-frames")
        (ds / "frames").symlink_to(case / "outside-frames")
        return "'frames/pano_0000.png' resolves to", case / "outside-frames"
    name = "frames.csv" if kind == "frames-csv" else "dataset.yaml"
    shutil.move(ds / name, case / f"outside-{name}")
    (ds / name).symlink_to(case / f"outside-{name}")
    return f"DS/{name} is a symbolic link to", case / f"outside-{name}"


COMMANDS = {
    "info": ["datasets", "info", "DS"],
    "build-memory": ["build-memory", "DS", "-o", "out.npz", "--representation", "raw"],
    "score": ["score", "m.npz", "DS", "-o", "out.csv"],
    "analyze": ["analyze", "rotation", "DS", "-o", "out", "--representations", "raw", "--step", "30"],
}


@pytest.mark.parametrize("command", list(COMMANDS))
@pytest.mark.parametrize("kind", ["frame", "frames-dir", "frames-csv", "dataset-yaml"])
def test_a_dataset_file_linked_out_of_the_folder_is_refused(cli, case, kind, command):
    words, outside = _link_out(case, kind)
    before = hashes(case / "DS", outside, case / "m.npz")
    result = cli(*COMMANDS[command])
    _failed(result, 1, [words, "outside the folder", "refusing to read it"], case, before,
            [case / "DS", outside, case / "m.npz"])
    assert not any((case / n).exists() for n in ("out.npz", "out.csv", "out"))


def test_etc_passwd_as_dataset_yaml_is_never_parsed(cli, case):
    (case / "DS" / "dataset.yaml").unlink()
    (case / "DS" / "dataset.yaml").symlink_to("/etc/passwd")
    line = _failed(cli("datasets", "info", "DS"), 1, ["DS/dataset.yaml is a symbolic link to /etc/passwd",
                                                      "outside the folder"], case)
    assert "YAML" not in line and "mapping" not in line


def test_an_output_onto_a_file_a_dataset_links_to_is_refused(cli, case):
    """``ln -sf $PWD/victim.png dv/frames/pano_0000.png; famcli score m.npz dv -o victim.png --overwrite``."""
    frame = case / "DS" / "frames" / "pano_0000.png"
    frame.unlink()
    frame.symlink_to(case / "victim.png")
    before = hashes(case / "DS", case / "victim.png", case / "m.npz")
    result = cli("score", "m.npz", "DS", "-o", "victim.png", "--overwrite")
    _failed(result, 1, ["the output victim.png is the input DS/frames/pano_0000.png",
                        f"(a link to {case / 'victim.png'})", "write the output outside every input"], case, before,
            [case / "DS", case / "victim.png", case / "m.npz"])
    assert cv2.imread(str(case / "victim.png")) is not None  # still the PNG, not a CSV


def _image_folder(case: Path) -> Path:
    folder = case / "imgs"
    folder.mkdir()
    _png(folder / "img1.png", 50)
    _png(case / "collection.png", 120)
    (folder / "img2.png").symlink_to(case / "collection.png")
    return folder


def test_extract_images_refuses_links_out_unless_follow_symlinks(cli, case):
    folder = _image_folder(case)
    before = hashes(folder, case / "collection.png")
    _failed(cli("extract", "images", "imgs", "-o", "ds"), 1,
            ["imgs: 'img2.png' resolves to", "collection.png, outside the folder"], case, before,
            [folder, case / "collection.png"])
    assert not (case / "ds").exists()
    result = cli("-q", "extract", "images", "imgs", "-o", "ds", "--follow-symlinks")
    assert result.exit_code == 0, result.stderr
    assert json.loads((case / "ds" / "run.json").read_text())["parameters"]["follow_symlinks"] is True
    frames = sorted(p.name for p in (case / "ds" / "frames").iterdir())
    assert frames == ["img1.png", "img2.png"] and not any(p.is_symlink() for p in (case / "ds" / "frames").iterdir())
    assert hashes(folder, case / "collection.png") == before


def test_follow_symlinks_never_writes_over_what_a_link_reads(cli, case):
    folder = _image_folder(case)
    (case / "big").mkdir()
    shutil.move(case / "collection.png", case / "big" / "collection.png")
    (folder / "img2.png").unlink()
    (folder / "img2.png").symlink_to(case / "big" / "collection.png")
    before = hashes(folder, case / "big")
    _failed(cli("extract", "images", "imgs", "-o", "big", "--follow-symlinks", "--overwrite"), 1,
            ["the output big contains the input imgs/img2.png", "write the output outside every input"], case,
            before, [folder, case / "big"])


def test_dangling_and_looping_links_and_fifos_are_named(cli, case):
    folder = case / "imgs"
    folder.mkdir()
    _png(folder / "a.png", 60)
    (folder / "gone.png").symlink_to(case / "nowhere.png")
    (folder / "loop1.png").symlink_to("loop2.png")
    (folder / "loop2.png").symlink_to("loop1.png")
    os.mkfifo(folder / "pipe.png")
    result = cli("extract", "images", "imgs", "-o", "ds")
    assert result.exit_code == 0, result.stderr
    warnings = sorted(l for l in result.stderr.splitlines() if l.startswith("Warning:"))
    assert warnings == [
        f"Warning: imgs/gone.png is a symbolic link to {case / 'nowhere.png'}, which does not exist: left out",
        "Warning: imgs/loop1.png is a symbolic link that loops: left out",
        "Warning: imgs/loop2.png is a symbolic link that loops: left out",
        "Warning: imgs/pipe.png is not a regular file (a FIFO, socket or device): left out",
    ]
    assert sorted(p.name for p in (case / "ds" / "frames").iterdir()) == ["a.png"]


@pytest.mark.parametrize("kind,words", [
    ("dangling", ["row 4, column 'file': image 'frames/pano_0003.png' is a symbolic link to nowhere.png, which does not exist"]),
    ("loop", ["row 4, column 'file': image 'frames/pano_0003.png' is a symbolic link that loops"]),
])
def test_a_broken_frame_link_is_named(cli, case, kind, words):
    frame = case / FRAME
    frame.unlink()
    frame.symlink_to("nowhere.png" if kind == "dangling" else frame.name)  # both stay inside the folder
    before = hashes(case / "DS")
    _failed(cli("score", "m.npz", "DS", "-o", "out.csv"), 1, words, case, before, [case / "DS"])


def test_a_fifo_frames_csv_is_not_a_regular_file(cli, case):
    (case / "DS" / "frames.csv").unlink()
    os.mkfifo(case / "DS" / "frames.csv")  # opening it would wait for a writer for ever
    _failed(cli("datasets", "info", "DS"), 1, ["DS/frames.csv is not a regular file (a FIFO)", "refusing to read it"],
            case)


def test_merge_refuses_a_looping_frame_link(cli, case):
    frame = case / FRAME
    frame.unlink()
    frame.symlink_to(frame.name)
    shutil.copytree(case / "DS", case / "DS2", symlinks=True)
    _failed(cli("datasets", "merge", "DS", "DS2", "-o", "M"), 1, ["image 'frames/pano_0003.png' is a symbolic link "
                                                                  "that loops"], case)
    assert not (case / "M").exists()


# -- D4 (images): sizes read from the header, before decoding -------------------------------------------------


@pytest.mark.parametrize("kind,size,words", [
    ("png", (10000, 10000), ["a frame of 10000x10000 pixels (100,000,000 pixels", "above the limit of 67,108,864"]),
    ("png", (30000, 30000), ["a frame of 30000x30000 pixels (900,000,000 pixels, 2.7 GB as RGB)",
                             "above the limit of 67,108,864"]),
    ("jpg", (9000, 9000), ["a frame of 9000x9000 pixels (81,000,000 pixels", "above the limit of 67,108,864"]),
    ("jpg", (30000, 30000), ["its header declares more than 178,956,970 pixels", "above the limit of 67,108,864"]),
], ids=["png-above-cap", "png-30000", "jpeg-above-cap", "jpeg-above-pillow-limit"])
def test_a_forged_image_header_is_refused_before_decoding(cli, case, kind, size, words):
    folder = case / "imgs"
    folder.mkdir()
    _png(folder / "a.png")
    (_forged_png if kind == "png" else _forged_jpeg)(folder / f"b.{kind}", *size)
    before = hashes(folder)
    _failed(cli("extract", "images", "imgs", "-o", "ds"), 1, [f"imgs/b.{kind}: ", *words, "--max-pixels"], case,
            before, [folder])
    assert not (case / "ds").exists()


def test_a_forged_frame_in_a_dataset_is_refused_under_a_memory_limit(case):
    """30000x30000 in a 900-byte PNG: decoding would ask 2.7 GB, over the 2 GB address-space limit set here."""
    import resource

    _forged_png(case / FRAME, 30000, 30000)
    before = hashes(case / "DS")

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))

    result = run(["score", "m.npz", "DS", "-o", "out.csv"], cwd=case, preexec_fn=limit)
    check_failure(result, 1, ["DS/frames/pano_0003.png: a frame of 30000x30000 pixels", "above the limit"], case,
                  before, [case / "DS"])
    assert not (case / "out.csv").exists()


def test_running_out_of_memory_while_decoding_is_a_data_error(cli, case, monkeypatch):
    """OpenCV's "Insufficient memory" (what a ulimit -v gives it: cv2.error with code StsNoMem) is not a bug."""
    import famcli.imagefile

    def out_of_memory(*args, **kwargs):
        exc = cv2.error("OpenCV(5.1.0) alloc.cpp:73: error: (-4:Insufficient memory) Failed to allocate 432000000 "
                        "bytes in function 'OutOfMemoryError'")
        exc.code = cv2.Error.StsNoMem
        raise exc

    monkeypatch.setattr(famcli.imagefile.cv2, "imdecode", out_of_memory)
    before = hashes(case / "DS")
    _failed(cli("score", "m.npz", "DS", "-o", "out.csv"), 1,
            ["not enough memory to decode image DS/frames/pano_0000.png (32x18 pixels)", "ulimit -v"], case, before,
            [case / "DS"])


# -- D6, D7: data errors, not internal errors ----------------------------------------------------------------


@pytest.mark.parametrize("where", ["dataset", "folder"])
def test_a_zero_byte_image_is_a_data_error(cli, case, where):
    if where == "dataset":
        (case / FRAME).write_bytes(b"")
        args, inputs = ["score", "m.npz", "DS", "-o", "out.csv"], [case / "DS"]
    else:
        (case / "imgs").mkdir()
        _png(case / "imgs" / "a.png")
        (case / "imgs" / "b.png").write_bytes(b"")
        args, inputs = ["extract", "images", "imgs", "-o", "ds"], [case / "imgs"]
    before = hashes(*inputs)
    path = FRAME if where == "dataset" else "imgs/b.png"
    _failed(cli(*args), 1, [f"image {path} is empty (0 bytes)"], case, before, inputs)


def test_poses_columns_named_like_parameters_are_kept(cli, case):
    """D7: ``stem``, ``image``, ``self`` and ``rel`` were keyword clashes (exit 3); they are extra columns."""
    (case / "imgs").mkdir()
    _png(case / "imgs" / "a.png", 10)
    _png(case / "imgs" / "b.png", 30)
    (case / "poses.csv").write_text("file,stem,image,self,rel,x\na.png,s1,i1,me,r1,1.5\nb.png,s2,i2,you,r2,2.5\n")
    result = cli("-q", "extract", "images", "imgs", "-o", "ds", "--poses", "poses.csv")
    assert result.exit_code == 0, result.stderr
    import pandas as pd

    table = pd.read_csv(case / "ds" / "frames.csv", dtype=str, keep_default_na=False)
    assert table[["file", "x", "stem", "image", "self", "rel"]].values.tolist() == [
        ["frames/a.png", "1.5", "s1", "i1", "me", "r1"], ["frames/b.png", "2.5", "s2", "i2", "you", "r2"]]
    # and merge carries them on (merge passed them as keywords too)
    result = cli("-q", "datasets", "merge", "ds", "-o", "merged")
    assert result.exit_code == 0, result.stderr
    merged = pd.read_csv(case / "merged" / "frames.csv", dtype=str, keep_default_na=False)
    assert merged["stem"].tolist() == ["s1", "s2"] and merged["rel"].tolist() == ["r1", "r2"]


# -- D9, D10, D13 and every numeric option: a range in click (exit 2) -----------------------------------------


@pytest.mark.parametrize("args,words", [
    (["build-memory", "DS", "-o", "o.npz", "--representation", "raw", "--seed", "-1"],
     ["Invalid value for '--seed'", "-1 is not in the range 0<=x<=4294967295"]),
    (["train-textons", "DS", "-o", "t.npz", "--seed", "4294967296"], ["Invalid value for '--seed'"]),
    (["analyze", "rotation", "DS", "-o", "r", "--smoothing-spans", "1e308"],
     ["Invalid value for '--smoothing-spans'", "must be <= 3600"]),
    (["build-memory", "DS", "-o", "o.npz", "--representation", "raw", "--memory", "infomax",
      "--infomax-epochs", str(10**20)], ["Invalid value for '--infomax-epochs'", "1<=x<=1000000"]),
    (["build-memory", "DS", "-o", "o.npz", "--representation", "raw", "--memory", "infomax",
      "--infomax-units", "10000000"], ["Invalid value for '--infomax-units'", "1<=x<=100000"]),
    (["sweep", "-o", "sw", "--dask-timeout", "banana", "--scheduler", "tcp://127.0.0.1:1", "--param", "step=30",
      "--", "analyze", "rotation", "DS"], ["Invalid value for '--dask-timeout'", "'banana' is not a time"]),
    (["sweep", "-o", "sw", "--dask-timeout", "-5s", "--param", "step=30", "--", "analyze", "rotation", "DS"],
     ["Invalid value for '--dask-timeout'", "'-5s' is not a time"]),
    (["sweep", "-o", "sw", "--dask-timeout", "0", "--param", "step=30", "--", "analyze", "rotation", "DS"],
     ["Invalid value for '--dask-timeout'", "must be a positive time"]),
    (["extract", "video", "none.avi", "-o", "ds", "--start", "-1"], ["Invalid value for '--start'", "x>=0"]),
    (["datasets", "render", "photo-room", "-o", "rr", "--route-length-m", "1e308"],
     ["Invalid value for '--route-length-m'", "0<x<=100000"]),
], ids=["seed-negative", "seed-too-large", "spans-1e308", "epochs-1e20", "units-1e7", "timeout-banana",
        "timeout-negative", "timeout-zero", "start-negative", "route-1e308"])
def test_numbers_out_of_range_are_usage_errors(cli, case, args, words):
    before = hashes(case / "DS", case / "m.npz")
    _failed(cli(*args), 2, words, case, before, [case / "DS", case / "m.npz"])


# -- D15, D16, D17: no silent wrong results --------------------------------------------------------------------


def test_a_closed_stdout_is_an_error(case):
    """``famcli score … -o - >&-`` exited 0 having written nothing."""
    before = hashes(case / "DS", case / "m.npz")
    result = run(["score", "m.npz", "DS", "-o", "-"], cwd=case, preexec_fn=lambda: os.close(1))
    check_failure(result, 1, ["cannot write standard output: it is closed"], case, before, [case / "DS", case / "m.npz"])


def test_a_full_stdout_is_an_error(case):
    def full() -> None:
        os.dup2(os.open("/dev/full", os.O_WRONLY), 1)

    before = hashes(case / "DS", case / "m.npz")
    result = run(["-q", "score", "m.npz", "DS", "-o", "-"], cwd=case, preexec_fn=full)
    check_failure(result, 1, ["cannot write standard output: no space left on the device"], case, before,
                  [case / "DS", case / "m.npz"])


def _bob(db: Path, x: str) -> None:
    db.mkdir()
    _png(db / "image_00000.png", 10)
    _png(db / "image_00001.png", 20)
    (db / "database_entries.csv").write_text("X [mm], Y [mm], Z [mm], Heading [degrees], Filename\n"
                                             f"0, 0, 10, 90, image_00000.png\n{x}, 0, 10, 90, image_00001.png\n")


@pytest.mark.parametrize("value", ["1e999", "-inf"])
def test_bob_coordinates_that_are_not_finite_are_refused(cli, case, value):
    _bob(case / "db", value)
    before = hashes(case / "db")
    _failed(cli("datasets", "import-bob", "db", "-o", "ds"), 1,
            ["db/database_entries.csv: row 2, column 'X [mm]'", f"{value!r} is not a finite number"], case, before,
            [case / "db"])
    assert not (case / "ds").exists()


def test_rotation_of_a_one_frame_video_is_too_short(cli, case):
    writer = cv2.VideoWriter(str(case / "one.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (32, 18))
    writer.write(np.full((18, 32, 3), 90, np.uint8))
    writer.release()
    before = hashes(case / "one.avi")
    _failed(cli("extract", "video", "one.avi", "-o", "ds", "--rotation"), 1,
            ["one.avi: the selected span (0 s, one frame) is too short to label a turn",
             "--rotation needs at least two frames"], case, before, [case / "one.avi"])
    assert not (case / "ds").exists()


# -- frictions -----------------------------------------------------------------------------------------------


def _without_root_file_permissions() -> None:
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    for capability in (1, 2):  # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH
        if libc.prctl(24, capability, 0, 0, 0) != 0:  # PR_CAPBSET_DROP
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


def test_an_unreadable_memory_exits_1_as_other_inputs(case):
    os.chmod(case / "m.npz", 0)
    try:
        result = run(["score", "m.npz", "DS", "-o", "out.csv"], cwd=case,
                     preexec_fn=_without_root_file_permissions if os.geteuid() == 0 else None)
    except subprocess.SubprocessError as exc:
        pytest.skip(f"cannot drop root's file-permission capabilities here: {exc}")
    finally:
        os.chmod(case / "m.npz", 0o644)
    check_failure(result, 1, ["m.npz: permission denied"], case)
    assert not (case / "out.csv").exists()


@pytest.mark.parametrize("args", [["score", "m.npz", "DS", "-o", "/dev/full"],
                                  ["extract", "images", "DS/frames", "-o", "/dev/full"]], ids=["score", "extract"])
def test_dev_full_is_a_device_not_an_existing_output(cli, case, args):
    _failed(cli(*args), 1, ["/dev/full is a device or special file, not an output famcli can write or replace"], case)
    assert temporaries(Path("/dev")) == []


def test_sweep_refuses_a_param_naming_the_output(cli, case):
    before = hashes(case / "DS")
    _failed(cli("sweep", "-o", "sw", "--param", "output=a,b", "--", "analyze", "rotation", "DS"), 1,
            ["--param 'output=a,b': each run's output folder is chosen by the sweep"], case, before, [case / "DS"])
    assert not (case / "sw").exists()


def test_a_bag_without_image_topics_says_so(cli, case):
    from famcli.sources.bag_writer import write_image_bag

    bag = write_image_bag(case / "poses-only", [], [(0.0, 0.0, 0.0, 0.0, 0.0)], image_topic=None, kind="ros2-mcap")
    before = hashes(bag)
    line = _failed(cli("extract", "bag", "poses-only", "-o", "ds"), 1,
                   ["poses-only has no image topics", "nothing to extract; topics: /pose"], case, before, [bag])
    assert "missing option" not in line


def test_a_failed_fetch_leaves_no_cache_folder(cli, case):
    """A download that fails (nothing listens on port 9) must not leave the cache folders it made."""
    result = cli("datasets", "fetch", "bebop-cyberzoo-frame", "--cache", "cache/deep",
                 "--base-url", "http://127.0.0.1:9")
    _failed(result, 1, ["could not download http://127.0.0.1:9/"], case)
    assert not (case / "cache").exists()


def test_import_bob_follows_links_out_only_when_asked(case):
    """The library side of ``--follow-symlinks`` for BoB databases (the CLI's: test_hardening_followups.py)."""
    from famcli.infra.errors import InputError
    from famcli.sources.bob import import_bob

    _bob(case / "db", "100")
    shutil.move(case / "db" / "image_00001.png", case / "elsewhere.png")
    (case / "db" / "image_00001.png").symlink_to(case / "elsewhere.png")
    with pytest.raises(InputError, match="'image_00001.png' resolves to .*elsewhere.png, outside the folder"):
        import_bob(case / "db", case / "ds")
    assert not (case / "ds").exists() and temporaries(case) == []
    import_bob(case / "db", case / "ds", follow_symlinks=True)
    assert json.loads((case / "ds" / "run.json").read_text())["parameters"]["follow_symlinks"] is True
    copied = case / "ds" / "frames" / "image_00001.png"
    assert not copied.is_symlink() and copied.read_bytes() == (case / "elsewhere.png").read_bytes()


def test_a_panorama_too_large_for_the_memory_limit_is_not_called_undecodable(case):
    """A 40000x20000 PNG header under a 2 GB address-space limit: out of memory, said so (was "not an image
    OpenCV can decode"); panoramas are inputs, not frames, so the frame cap does not apply to them."""
    import resource

    _forged_png(case / "big.png", 40000, 20000)
    before = hashes(case / "big.png")

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))

    result = run(["extract", "panorama", "big.png", "-o", "ds", "--size", "32x18", "--step", "90"], cwd=case,
                 preexec_fn=limit)
    line = check_failure(result, 1, ["big.png", "40000x20000 pixels", "memory"], case, before, [case / "big.png"])
    assert "not an image OpenCV can decode" not in line
    assert not (case / "ds").exists()
