"""Issue 26, part B: no header trusted, one memory policy, data errors instead of internal ones.

Damaged files are forged the way a user would meet them: a real memory or texton dictionary
written by famcli's own save functions, its JSON header then edited (or an array swapped).
Every failure is checked by the harness (:func:`harness.check_failure`): the exit status, one
``Error:`` line holding the expected words, no traceback, no temporary output left, inputs
byte-identical. Most cases run famcli in-process (the real entry point, error contract included);
those that need a process of their own — an address-space limit (``ulimit -v``, set with
``resource.setrlimit`` in the child), a broken OpenCV on ``PYTHONPATH``, an unwritable ``HOME``,
how Python warnings reach the terminal — run the venv's ``famcli`` script.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import struct
import subprocess
import sys
import zipfile
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from conftest import run_cli
from harness import FAMCLI, check_failure, error_lines, famcli_env, hashes, run, temporaries, write_panorama

#: The child's address-space limit for the memory cases: famcli (Python, NumPy, OpenCV, SciPy) starts in
#: about 1 GB of address space, so ~1 GB is left, far below the 3–4 GB the cases ask for.
ADDRESS_SPACE = 2 << 30
CC = shutil.which("cc") or shutil.which("gcc")


def address_space_limit(n_bytes: int = ADDRESS_SPACE):
    """A ``preexec_fn`` setting the child's RLIMIT_AS (``ulimit -v``)."""
    import resource

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (n_bytes, n_bytes))

    return limit


def cli(*args, cwd: Path) -> subprocess.CompletedProcess:
    """famcli ARGS in-process (conftest.run_cli), with relative paths taken from ``cwd``, as a CompletedProcess."""
    old = os.getcwd()
    os.chdir(cwd)
    try:
        r = run_cli(*map(str, args))
    finally:
        os.chdir(old)
    return subprocess.CompletedProcess(list(args), r.exit_code, r.stdout, r.stderr)


# -- inputs: a dataset, memories and a dictionary written by famcli itself ----------------------------------


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    """DS (12 views of 32x18 cut from a panorama), mem.npz (perfect, raw 32x18), im.npz (Infomax, 4 units),
    tex.npz (a 4-texton dictionary) and texmem.npz (a perfect memory of its histograms)."""
    from famcli.camera import Camera
    from famcli.dataset import Dataset
    from famcli.features import TextonDictionary
    from famcli.sources.panorama import extract_panoramas

    root = tmp_path_factory.mktemp("headers")
    write_panorama(root / "pano.png")
    extract_panoramas([root / "pano.png"], root / "DS", camera=Camera(32, 18, 90.0), step_deg=30.0)
    for args in (["build-memory", "DS", "-o", "mem.npz", "--representation", "raw", "--raw-size", "32x18"],
                 ["build-memory", "DS", "-o", "im.npz", "--representation", "raw", "--raw-size", "8x6", "--memory",
                  "infomax", "--infomax-units", "4", "--infomax-epochs", "2"]):
        r = cli("-q", *args, cwd=root)
        assert r.returncode == 0, r.stderr
    ds = Dataset.read(root / "DS")
    images = [ds.read_image(i) for i in range(len(ds))]
    TextonDictionary(n_textons=4, patches_per_image=200, n_init=1, random_state=0).fit(images).save(root / "tex.npz")
    r = cli("-q", "build-memory", "DS", "-o", "texmem.npz", "--representation", "textons", "--textons", "tex.npz",
            cwd=root)
    assert r.returncode == 0, r.stderr
    return root


@pytest.fixture
def case(work, tmp_path) -> Path:
    """A fresh folder holding copies of the inputs."""
    for name in ("mem.npz", "im.npz", "tex.npz", "texmem.npz"):
        shutil.copy(work / name, tmp_path)
    shutil.copytree(work / "DS", tmp_path / "DS")
    return tmp_path


def forge(src: Path, dst: Path, change=None, text_edit=None, **arrays) -> Path:
    """Copy a famcli .npz, editing its JSON header (``change(dict)``, then ``text_edit(str)``) and swapping arrays.

    The header keeps its stored form (uint8 bytes for memories, a 0-d string for dictionaries).
    """
    with np.load(src, allow_pickle=False) as z:
        raw = z["header"]
        stored = {k: np.array(z[k]) for k in z.files if k != "header"}
    as_bytes = raw.dtype == np.uint8
    header = json.loads(bytes(raw).decode() if as_bytes else str(raw[()]))
    if change is not None:
        change(header)
    text = json.dumps(header)
    if text_edit is not None:
        text = text_edit(text)
    stored.update(arrays)
    with open(dst, "wb") as fh:
        np.savez(fh, header=np.frombuffer(text.encode(), np.uint8) if as_bytes else np.array(text), **stored)
    return dst


def _set(path: str, value):
    """A header change setting the field at ``a.b.c`` to ``value``."""
    def change(header: dict) -> None:
        *parents, last = path.split(".")
        node = header
        for key in parents:
            node = node[key]
        node[last] = value
    return change


# -- 1. memory headers: every field typed, every size checked against the arrays (D8, D3) ---------------------


MEMORY_CASES = {
    # D8: values of the wrong type, or not finite, in the header
    "units-infinity": ("im.npz", _set("params.n_novelty", float("inf")), None, {},
                       ["its header holds Infinity, not a finite number"]),
    "units-text": ("im.npz", _set("params.n_novelty", "4"), None, {},
                   ['header field params.n_novelty is "4", not a whole number of units']),
    "units-float": ("im.npz", _set("params.n_novelty", 4.5), None, {}, ["header field params.n_novelty is 4.5"]),
    "rate-beyond-float": ("im.npz", None, lambda t: t.replace('"learning_rate": 0.001', '"learning_rate": 1e400'), {},
                          ["its header holds 1e400, not a finite number"]),
    "image-size-text": ("mem.npz", _set("metadata.image_size", ["a", 18]), None, {},
                        ['header field metadata.image_size is ["a", 18], not [width, height] in whole pixels']),
    "stored-frames-number": ("mem.npz", _set("metadata.stored_frames", {"file": 5, "index": 3}), None, {},
                             ["header field metadata.stored_frames is", "not a mapping of file names"]),
    "stored-frames-count": ("mem.npz", _set("metadata.stored_frames", {"file": ["a.png"], "index": [0]}), None, {},
                            ["metadata.stored_frames.file lists 1 frames for 12 stored views"]),
    "size-float": ("mem.npz", _set("representation.size", [32.5, 18]), None, {},
                   ["header field representation.size is [32.5, 18], not null or [width, height]"]),
    # D3: a header size far beyond the cap, and one that disagrees with the stored vectors
    "size-huge": ("mem.npz", _set("representation.size", [100000, 100000]), None, {},
                  ["representation.size is 100000x100000 (10,000,000,000 pixels), above the limit"]),
    "size-not-the-vectors": ("mem.npz", _set("representation.size", [16, 9]), None, {},
                             ["is a damaged perfect memory", "raw 16x9 gives vectors of 144 values",
                              "the stored ones have 576"]),
    # friction: a memory of no views names its file
    "no-views": ("mem.npz", None, None, {"vectors": np.zeros((0, 576), np.float32)},
                 ["is a damaged perfect memory: it stores no views"]),
    "infomax-no-views": ("im.npz", None, None, {"n_samples_seen": np.array(0)},
                         ["is a damaged infomax memory: it has learned no views"]),
}


@pytest.mark.parametrize("name", sorted(MEMORY_CASES))
def test_score_refuses_a_damaged_memory_header(case, name):
    src, change, text_edit, arrays, words = MEMORY_CASES[name]
    forge(case / src, case / f"{name}.npz", change, text_edit, **arrays)
    before = hashes(case / f"{name}.npz", case / "DS")
    r = cli("score", f"{name}.npz", "DS", "-o", "out.csv", cwd=case)
    check_failure(r, 1, [f"{name}.npz", *words], case, before, [case / f"{name}.npz", case / "DS"])
    assert not (case / "out.csv").exists()


# -- 2. texton dictionaries: the checksum is required, every field typed (D18, D8) ------------------------------


@pytest.mark.parametrize("name, change, words", [
    ("no-checksum", lambda h: h.pop("checksum"), ["header field checksum is missing", "the file is damaged"]),
    ("textons-infinity", _set("params.n_textons", float("inf")), ["its header holds Infinity, not a finite number"]),
    ("textons-text", _set("params.n_textons", "4"), ['header field params.n_textons is "4", not a whole number']),
    ("patches-bool", _set("params.patch_size", True), ["header field params.patch_size is true"]),
    ("count-text", _set("training.n_patches", "many"), ['header field training.n_patches is "many"']),
])
def test_a_damaged_texton_dictionary_is_refused(case, name, change, words):
    forge(case / "tex.npz", case / f"{name}.npz", change)
    before = hashes(case / f"{name}.npz", case / "texmem.npz", case / "DS")
    r = cli("score", "texmem.npz", "DS", "-o", "out.csv", "--textons", f"{name}.npz", cwd=case)
    check_failure(r, 1, [f"{name}.npz", *words], case, before, [case / f"{name}.npz", case / "texmem.npz", case / "DS"])
    assert not (case / "out.csv").exists()


# -- 3. export c: VECTOR_LEN is the stored vectors' length, checked before any C is written (D2) ----------------


@pytest.mark.parametrize("change, words", [
    (lambda h: (h["representation"].update(size=[64, 36]), h["metadata"].update(image_size=[64, 36])),
     ["raw 64x36 gives vectors of 2,304 values", "the stored ones have 576"]),  # C would read past STORED_
    (_set("representation.size", [100000, 100000]), ["100000x100000"]),  # VECTOR_LEN 10000000000 before
], ids=["larger-than-the-vectors", "huge"])
def test_export_refuses_a_header_that_disagrees_with_its_vectors(case, change, words):
    forge(case / "mem.npz", case / "forged.npz", change)
    before = hashes(case / "forged.npz")
    r = cli("export", "c", "forged.npz", "-o", "C", cwd=case)
    check_failure(r, 1, ["forged.npz", "damaged", *words], case, before, [case / "forged.npz"])
    assert not (case / "C").exists()


def test_export_library_refuses_mismatched_arrays_before_writing(case):
    # The export's own check, for a model built in Python (not read from a file): VECTOR_LEN from the
    # representation's size against the stored vectors.
    from famcli.export import write_c_model
    from famcli.features.raw import RawPixels
    from famcli.infra.errors import ParameterError
    from famcli.memory import PerfectMemory
    from famcli.model import FamiliarityModel

    memory = PerfectMemory(representation={"name": "raw", "size": [32, 18]}).fit(np.zeros((3, 144), np.float32))
    model = FamiliarityModel(RawPixels(size=(32, 18)), memory)
    with pytest.raises(ParameterError, match=r"gives vectors of 576 values, but its stored perfect arrays are "
                                             r"\(3, 144\) \(the memory file is damaged\); nothing was written"):
        write_c_model(model, case / "C")
    assert not (case / "C").exists() and temporaries(case) == []


@pytest.mark.parametrize("name", ["1abc", "_", "__x", "é", "a-b"])
def test_export_name_must_be_an_unreserved_c_identifier(case, name):
    before = hashes(case / "mem.npz")
    r = cli("export", "c", "mem.npz", "-o", "C", "--name", name, cwd=case)
    check_failure(r, 2, ["--name", repr(name), "is not a C identifier prefix"], case, before, [case / "mem.npz"])
    assert r.stderr.startswith("Usage: ") and not (case / "C").exists()


def _ppm(path: Path, width: int, height: int, pixels: bytes | None = None) -> Path:
    data = pixels if pixels is not None else bytes((7 * i) % 256 for i in range(width * height * 3))
    path.write_bytes(b"P6\n%d %d\n255\n" % (width, height) + data)
    return path


@pytest.mark.slow
@pytest.mark.skipif(CC is None, reason="no C compiler")
def test_exported_c_checks_its_sizes_under_asan(case):
    """The C's sizes equal its arrays (the compiler refuses C whose header and arrays disagree), and the driver
    refuses a frame above the cap before allocating: compiled with -fsanitize=address,undefined."""
    r = cli("-q", "export", "c", "mem.npz", "-o", "C", "--name", "hh", cwd=case)
    assert r.returncode == 0, r.stderr
    out = case / "C"
    flags = ["-std=c99", "-O1", "-g", "-Wall", "-Wextra", "-Werror", "-fsanitize=address,undefined",
             "-fno-sanitize-recover=all"]
    probe = subprocess.run([CC, *flags, "-x", "c", "-", "-o", str(case / "probe")], input="int main(void){return 0;}",
                           capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"{CC} cannot build with -fsanitize=address,undefined here")
    env = {**os.environ, "ASAN_OPTIONS": "detect_leaks=1", "UBSAN_OPTIONS": "halt_on_error=1"}

    def build(folder: Path) -> subprocess.CompletedProcess:
        return subprocess.run([CC, *flags, "hh_main.c", "hh_model.c", "-lm", "-o", "hh"], cwd=folder,
                              capture_output=True, text=True)

    assert build(out).returncode == 0
    frame = _ppm(case / "frame.ppm", 32, 18)
    ok = subprocess.run([str(out / "hh"), "--vectors", str(frame)], capture_output=True, text=True, env=env)
    assert ok.returncode == 0 and ok.stderr == "", ok.stderr
    assert len(ok.stdout.splitlines()[2].split()) == 2 + 576 + 2  # "vector FILE" + 576 values + "familiarity F"
    # a frame whose header claims 40000x40000 (or more than int holds) is refused before any allocation
    for w, h in ((40000, 40000), (9000, 9000)):
        big = case / f"big-{w}.ppm"
        big.write_bytes(b"P6\n%d %d\n255\n" % (w, h))
        r = subprocess.run([str(out / "hh"), str(big)], capture_output=True, text=True, env=env)
        assert r.returncode == 1 and r.stderr == (f"Error: {big}: a frame of {w}x{h} pixels is above the limit of "
                                                  "67108864 pixels (at most 32767 a side)\n"), r.stderr
    huge = case / "huge.ppm"
    huge.write_bytes(b"P6\n99999999999 2\n255\n")
    r = subprocess.run([str(out / "hh"), str(huge)], capture_output=True, text=True, env=env)
    assert r.returncode == 1 and "needs a positive width and height" in r.stderr
    # C whose header says longer vectors than its arrays hold (as a 64x36 header over 32x18 vectors did), or
    # whose array lost a value, no longer compiles: the length checks fail instead of a buffer overflow at run time
    def edited(name: str, edit) -> subprocess.CompletedProcess:
        bad = case / f"bad-{name}"
        shutil.copytree(out, bad)
        target = bad / name
        target.write_text(edit(target.read_text()))
        return build(bad)

    longer = edited("hh_model.h", lambda t: t.replace("#define HH_VECTOR_LEN 576", "#define HH_VECTOR_LEN 2304"))
    opening = "static const float STORED_[] = {\n    "
    shorter = edited("hh_model.c", lambda t: t.replace(opening, opening + "\x00", 1).replace("\x00" + t.split(
        opening, 1)[1].split(", ", 1)[0] + ", ", "", 1))
    for r in (longer, shorter):
        assert r.returncode != 0 and "length_check" in r.stderr, r.stderr


# -- 4. one memory policy: caps on sizes given, header sizes, npz members; the limit under ulimit -v (D3, D4) --


def _zip(path: Path, members: list[tuple[str, list[bytes], int, int]]) -> Path:
    """Write a zip of deflated members by hand: (name, raw-deflate pieces, uncompressed size, crc32) each."""
    with open(path, "wb") as fh:
        central = []
        for name, pieces, size, crc in members:
            offset = fh.tell()
            csize = sum(len(p) for p in pieces)
            n = name.encode()
            fh.write(struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, 0, 8, 0, 0x21, crc, csize, size, len(n), 0) + n)
            for p in pieces:
                fh.write(p)
            central.append(struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 20, 20, 0, 8, 0, 0x21, crc, csize, size,
                                       len(n), 0, 0, 0, 0, 0, offset) + n)
        start = fh.tell()
        for c in central:
            fh.write(c)
        fh.write(struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, len(central), len(central), fh.tell() - start, start, 0))
    return path


def _deflated(data: bytes) -> tuple[list[bytes], int, int]:
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    return [c.compress(data) + c.flush()], len(data), zlib.crc32(data)


def npz_bomb(src: Path, dst: Path, shape=(434_028, 2304)) -> Path:
    """``src`` with its ``vectors`` replaced by zeros of ``shape`` (float32: 4.0 GB) in a file of about 4 MB.

    A valid .npz: the zeros are deflated once per MiB (a full flush makes every MiB's deflate bytes alike).
    """
    head = io.BytesIO()
    np.lib.format.write_array_header_1_0(head, {"descr": "<f4", "fortran_order": False, "shape": shape})
    header = head.getvalue()
    n = int(np.prod(shape)) * 4
    mib = bytes(1 << 20)
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    pieces = [c.compress(header) + c.flush(zlib.Z_FULL_FLUSH)]
    block = c.compress(mib) + c.flush(zlib.Z_FULL_FLUSH)
    assert c.compress(mib) + c.flush(zlib.Z_FULL_FLUSH) == block  # the compressor's state repeats
    whole, rest = divmod(n, len(mib))
    pieces += [block] * (whole - 1) + [c.compress(bytes(rest)) + c.flush()]
    crc = zlib.crc32(header)
    chunk = bytes(64 << 20)
    left = n
    while left:
        k = min(left, len(chunk))
        crc = zlib.crc32(chunk[:k] if k < len(chunk) else chunk, crc)
        left -= k
    with zipfile.ZipFile(src) as zf:
        others = [(i.filename, *_deflated(zf.read(i))) for i in zf.infolist() if i.filename != "vectors.npy"]
    return _zip(dst, [*others, ("vectors.npy", pieces, len(header) + n, crc)])


@pytest.fixture(scope="module")
def bomb(work) -> Path:
    return npz_bomb(work / "mem.npz", work / "bomb.npz")


def test_npz_bomb_is_refused_from_its_zip_directory_under_ulimit(case, bomb):
    shutil.copy(bomb, case / "bomb.npz")
    assert (case / "bomb.npz").stat().st_size < 8_000_000
    with zipfile.ZipFile(case / "bomb.npz") as zf:  # a real 4 GB member (the zip's own directory says so)
        assert zf.getinfo("vectors.npy").file_size > 4_000_000_000
    before = hashes(case / "bomb.npz", case / "DS")
    r = run(["score", "bomb.npz", "DS", "-o", "out.csv"], case, preexec_fn=address_space_limit())
    check_failure(r, 1, ["bomb.npz: its arrays take 4.0 GB when loaded, but", "of memory is available",
                         "(the address-space limit (ulimit -v))"], case, before, [case / "bomb.npz", case / "DS"])
    assert not (case / "out.csv").exists()


def test_npz_member_whose_sizes_disagree_is_damaged(case):
    # the .npy header inside says more values than the zip member holds
    path = case / "mem.npz"
    with zipfile.ZipFile(path) as zf:
        members = {i.filename: zf.read(i) for i in zf.infolist()}
    head = io.BytesIO()
    np.lib.format.write_array_header_1_0(head, {"descr": "<f4", "fortran_order": False, "shape": (12, 5760)})
    members["vectors.npy"] = head.getvalue() + members["vectors.npy"][128:]
    _zip(case / "lying.npz", [(k, *_deflated(v)) for k, v in members.items()])
    before = hashes(case / "lying.npz")
    r = cli("score", "lying.npz", "DS", "-o", "out.csv", cwd=case)
    check_failure(r, 1, ["lying.npz is a damaged file: stored array 'vectors' says (12, 5760) float32 "
                         "(276,480 bytes) but holds 27,648 bytes"], case, before, [case / "lying.npz"])


@pytest.mark.parametrize("args, words", [
    (["--raw-size", "20000x20000"], ["--raw-size 20000x20000 (400,000,000 pixels per view) is above the limit of "
                                     "67,108,864 pixels a frame may have"]),
    (["--raw-size", "100000x100000"], ["--raw-size 100000x100000 (10,000,000,000 pixels per view)"]),
], ids=["20000", "100000"])
def test_build_memory_caps_the_raw_size(case, args, words):
    before = hashes(case / "DS")
    r = cli("build-memory", "DS", "-o", "m.npz", "--representation", "raw", *args, cwd=case)
    check_failure(r, 1, words, case, before, [case / "DS"])
    assert not (case / "m.npz").exists()


@pytest.mark.parametrize("args, words", [
    (["--representation", "raw", "--raw-size", "8192x8192"],
     ["storing the vectors of 12 frames (raw 8192x8192: 67,108,864 values each) needs about 3.2 GB of memory, but",
      "is available (the address-space limit (ulimit -v)): choose a smaller --raw-size or fewer frames"]),
], ids=["raw-size"])
def test_build_memory_sizes_against_the_address_space_limit(case, args, words):
    before = hashes(case / "DS")
    r = run(["build-memory", "DS", "-o", "m.npz", *args], case, preexec_fn=address_space_limit())
    check_failure(r, 1, words, case, before, [case / "DS"])
    assert not (case / "m.npz").exists()


def test_infomax_units_beyond_any_memory_are_refused_before_training(case):
    before = hashes(case / "DS")
    # the most units click allows (100,000) over 1,000 × 1,000 raw inputs: 1.6 TB of float64 weights, twice
    r = cli("build-memory", "DS", "-o", "m.npz", "--representation", "raw", "--memory", "infomax", "--infomax-units",
            "100000", "--raw-size", "1000x1000", cwd=case)
    check_failure(r, 1, ["an Infomax memory of 100,000 units over 1,000,000 inputs needs about 1.6 TB of memory, but",
                         "choose fewer units (--infomax-units)"], case, before, [case / "DS"])


_OOM_SCRIPT = """
import sys
import cv2
import numpy as np
import famcli.frames
from famcli.cli.main import main

def allocate(*args, **kwargs):
    if sys.argv[1] == "numpy":
        return np.ones((50_000, 50_000))
    return cv2.resize(np.zeros((2, 2), np.uint8), (50_000, 50_000))

famcli.frames.encode_frames = allocate
main(["build-memory", "DS", "-o", "m.npz", "--representation", "raw"])
"""


@pytest.mark.parametrize("kind, words", [
    ("numpy", ["out of memory: famcli asked for 18.6 GiB (an array of shape (50000, 50000))"]),
    ("opencv", ["out of memory: famcli asked for 2.5 GB"]),
], ids=["numpy", "opencv"])
def test_an_allocation_that_fails_is_exit_1_with_the_size_and_the_limit(case, kind, words):
    # An allocation no estimate foresaw (here: an encoder replaced by one that asks for too much) fails
    # under ulimit -v: MemoryError and OpenCV's Insufficient memory are the user's sizes, not a bug.
    before = hashes(case / "DS")
    proc = subprocess.run([sys.executable, "-c", _OOM_SCRIPT, kind], cwd=case, capture_output=True, text=True,
                          env=famcli_env(), preexec_fn=address_space_limit(), timeout=120)
    check_failure(proc, 1, [*words, "is available (the address-space limit (ulimit -v))",
                            "choose smaller sizes or fewer frames"], case, before, [case / "DS"])
    assert "internal error" not in proc.stderr and not (case / "m.npz").exists()


def test_memory_limit_is_the_smallest_of_free_memory_address_space_and_cgroup(tmp_path, monkeypatch):
    import famcli.infra.limits as limits

    # a cgroup v2 hierarchy: the job's own limit, under a parent's tighter one
    root = tmp_path / "cgroup"
    (root / "jobs" / "job1").mkdir(parents=True)
    (root / "jobs" / "memory.max").write_text("3000000000\n")
    (root / "jobs" / "memory.current").write_text("1000000000\n")
    (root / "jobs" / "job1" / "memory.max").write_text("max\n")
    (root / "jobs" / "job1" / "memory.current").write_text("500000000\n")
    proc = tmp_path / "cgroup.txt"
    proc.write_text("0::/jobs/job1\n")
    assert limits._cgroup_left(root, proc) == 2_000_000_000  # the parent's 3 GB less its 1 GB in use
    (root / "jobs" / "memory.max").write_text("max\n")
    assert limits._cgroup_left(root, proc) is None  # "max" everywhere: no limit
    monkeypatch.setattr(limits, "_meminfo_available", lambda: 8_000_000_000)
    monkeypatch.setattr(limits, "_address_space_left", lambda: 5_000_000_000)
    monkeypatch.setattr(limits, "_cgroup_left", lambda: 2_000_000_000)
    assert limits.memory_limit() == (2_000_000_000, "the cgroup's memory limit (memory.max)")
    monkeypatch.setattr(limits, "_address_space_left", lambda: 1_000_000_000)
    assert limits.memory_limit() == (1_000_000_000, "the address-space limit (ulimit -v)")
    monkeypatch.setattr(limits, "_address_space_left", lambda: None)
    monkeypatch.setattr(limits, "_cgroup_left", lambda: None)
    assert limits.memory_limit() == (8_000_000_000, "free memory (MemAvailable)")


def test_panoramas_beyond_remap_are_refused_before_any_copy(monkeypatch):
    # 40000x20000 RGB (2.4 GB) as a read-only view of one pixel: a copy would allocate it all
    from famcli.camera import Camera, PanoramaCutter, cut_view
    from famcli.infra.errors import InputError, ParameterError
    from famcli.worlds.panorama_room import PanoramaRoom

    big = np.broadcast_to(np.zeros((1, 1, 3), np.uint8), (20000, 40000, 3))
    cam = Camera(64, 36, 90.0)
    words = ("a panorama of 40000x20000 pixels (40001 pixels wide once padded for lookups across its seam) is too "
             "large for OpenCV's remap, which reads images of at most 32766 pixels a side (SHRT_MAX): downscale it")
    for make in (lambda: PanoramaCutter(big, cam), lambda: cut_view(big, cam, 0.0)):
        with pytest.raises(InputError) as err:
            make()
        assert str(err.value) == words
    with pytest.raises(InputError, match=r"40003 pixels wide once padded .*\(SHRT_MAX\)"):
        PanoramaRoom(big, (-3, 3, -3, 3, 0, 3), (0, 0, 1.5))
    # the room's padded copy grows with the capture heading: 20000 columns at 359° need 39948
    half = np.broadcast_to(np.zeros((1, 1, 3), np.uint8), (10000, 20000, 3))
    with pytest.raises(InputError, match=r"a panorama of 20000x10000 pixels \(39948 pixels wide"):
        PanoramaRoom(half, (-3, 3, -3, 3, 0, 3), (0, 0, 1.5), capture_heading_deg=359.0)
    # and the copy must fit in memory (600 MB here against a limit of 100 MB)
    import famcli.infra.limits as limits

    monkeypatch.setattr(limits, "memory_limit", lambda: limits.MemoryLimit(100_000_000, "free memory (MemAvailable)"))
    with pytest.raises(ParameterError, match=r"the panorama room's padded copy of a 20000x10000 panorama needs about "
                                             r"600.\d MB of memory, but 100.0 MB is available \(free memory"):
        PanoramaRoom(half, (-3, 3, -3, 3, 0, 3), (0, 0, 1.5))


# -- 5. data errors, not internal errors (D5, D11, D12) -------------------------------------------------------


def _bag_frames(n: int = 20):
    rng = np.random.default_rng(0)
    return [(0.1 * i, rng.integers(0, 256, (18, 32, 3), dtype=np.uint8)) for i in range(n)]


def _first_chunk_records(data: bytes) -> int:
    """Offset of the records inside the first Chunk of an MCAP file (the spec's record layout)."""
    at = 8  # magic
    while True:
        op, length = data[at], struct.unpack_from("<Q", data, at + 1)[0]
        if op == 0x06:  # Chunk: start, end, uncompressed size (u64 each), crc (u32), compression, records
            body = at + 9 + 8 * 3 + 4
            (n,) = struct.unpack_from("<I", data, body)
            compression = data[body + 4 : body + 4 + n]
            assert compression == b"", compression  # rosbags writes uncompressed chunks
            return body + 4 + n + 8
        at += 9 + length


def test_corrupt_mcap_during_message_iteration_is_a_data_error(case):
    from famcli.sources.bag_writer import write_image_bag

    bag = write_image_bag(case / "bag", _bag_frames(), kind="ros2-mcap")
    mcap = next(bag.glob("*.mcap"))
    data = bytearray(mcap.read_bytes())
    records = _first_chunk_records(bytes(data))
    data[records + 1 : records + 9] = b"\xff" * 8  # the first record's length: beyond the file
    mcap.write_bytes(bytes(data))
    before = hashes(bag)
    r = cli("extract", "bag", "bag", "--topic", "/camera/image", "-o", "out", cwd=case)
    check_failure(r, 1, ["bag is damaged: reading topic /camera/image stopped after 0 message(s)"], case, before,
                  [bag])
    assert not (case / "out").exists()


def test_image_message_with_step_zero_is_named_as_such(case):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    img = _bag_frames(1)[0][1]
    with Writer(case / "bag", version=9) as w:
        conn = w.add_connection("/camera/image", "sensor_msgs/msg/Image", typestore=ts)
        msg = T["sensor_msgs/msg/Image"](
            header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="c"),
            height=18, width=32, encoding="rgb8", is_bigendian=0, step=0, data=img.reshape(-1))
        w.write(conn, 10**9, ts.serialize_cdr(msg, "sensor_msgs/msg/Image"))
    before = hashes(case / "bag")
    r = cli("extract", "bag", "bag", "--topic", "/camera/image", "-o", "out", cwd=case)
    line = check_failure(r, 1, ["topic /camera/image: Image step (bytes per row) is 0, less than a row of 32 rgb8 "
                                "pixels (96 bytes): the message is damaged"], case, before, [case / "bag"])
    assert "too short" not in line and not (case / "out").exists()


def test_analyze_route_on_one_frame_traversals(case):
    from famcli.dataset import DatasetWriter

    rng = np.random.default_rng(1)
    for name, n in (("R1", 1), ("Q3", 3)):
        with DatasetWriter(case / name, name=name) as w:
            for i in range(n):
                w.add(rng.integers(0, 256, (18, 32, 3), dtype=np.uint8), sequence="s", index=i, x=0.1 * i, y=0.0,
                      heading_deg=0.0)
    for ref, query in (("R1", "R1"), ("Q3", "R1")):  # a matrix of one cell, of one column
        out = case / f"{ref}-{query}"
        r = cli("-q", "analyze", "route", ref, query, "-o", out.name, "--representations", "raw",
                "--tolerance-frames", "0", cwd=case)
        assert r.returncode == 0, r.stderr
        summary = json.loads((out / "summary.json").read_text())
        assert (summary["n_reference"], summary["n_queries_total"]) == ({"R1": 1, "Q3": 3}[ref], {"R1": 1, "Q3": 3}[query])
        assert cv2.imread(str(out / "fig-score-matrix.png")) is not None


def test_doctor_survives_an_opencv_that_cannot_import(tmp_path):
    fake = tmp_path / "site" / "cv2"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('libGL.so.1: cannot open shared object file')\n")
    env = {**famcli_env(), "PYTHONPATH": str(tmp_path / "site")}
    text = subprocess.run([str(FAMCLI), "doctor"], capture_output=True, text=True, env=env, timeout=120)
    assert text.returncode == 0 and "Traceback" not in text.stderr and error_lines(text.stderr) == [], text.stderr
    lines = text.stdout.splitlines()
    assert ("opencv      CANNOT BE IMPORTED: ImportError: libGL.so.1: cannot open shared object file (reinstall "
            "opencv-python-headless, or install the system libraries it names)") in lines
    assert any(l.startswith("c compiler  ") for l in lines) and any(l.startswith("cache       ") for l in lines)


def test_doctor_report_keeps_the_sections_that_work(monkeypatch):
    from famcli.doctor import environment_report

    monkeypatch.setitem(sys.modules, "cv2", None)  # import cv2 now raises ImportError
    report = environment_report()
    assert report["opencv"] == {"error": "ModuleNotFoundError: import of cv2 halted; None in sys.modules"}
    assert report["famcli"]["version"] and "found" in report["c_compiler"] and "folder" in report["cache"]


# -- 6. no silent wrong results: homing in a world that shows nothing (D14) ------------------------------------


@pytest.mark.parametrize("value, words", [
    (0, ["every raw vector of the", "training views of the route is empty (all zeros)"]),
    (128, ["every raw vector of the", "training views of the route is the same: the world looks alike"]),
], ids=["black", "grey"])
def test_homing_refuses_a_world_that_shows_nothing(case, value, words):
    cv2.imwrite(str(case / "pano.png"), np.full((128, 256, 3), value, np.uint8))
    before = hashes(case / "pano.png")
    r = cli("simulate", "homing", "panorama-room:pano.png", "-o", "H", "--size", "24x12", "--representations", "raw",
            "--route", "straight", "--room-box=-4,4,-4,4,0,3", "--capture-height", "1.5", "--route-length-m", "2",
            cwd=case)
    check_failure(r, 1, [*words, "not familiarity's"], case, before, [case / "pano.png"])
    assert not (case / "H").exists()


# -- 7. frictions --------------------------------------------------------------------------------------------


def _dataset(root: Path, image: np.ndarray, n: int, **fields) -> Path:
    from famcli.dataset import DatasetWriter

    with DatasetWriter(root, name=root.name) as w:
        for i in range(n):
            w.add(image, sequence="s", index=i, **{k: v(i) for k, v in fields.items()})
    return root


def test_identical_frames_warn_that_the_basin_says_nothing(case):
    img = np.random.default_rng(0).integers(0, 256, (18, 32, 3), dtype=np.uint8)
    _dataset(case / "SAME", img, 36, x=lambda i: 0.0, y=lambda i: 0.0, heading_deg=lambda i: 10.0 * i,
             place=lambda i: "p0")
    r = cli("analyze", "rotation", "SAME", "-o", "rot", "--representations", "raw", cwd=case)
    assert r.returncode == 0, r.stderr
    warnings = [l for l in r.stderr.splitlines() if l.startswith("Warning: every raw vector")]
    assert warnings == ["Warning: every raw vector of the 36 frames of SAME is the same: familiarity "
                        "cannot tell the views apart, so the results say nothing about the scene (a basin of "
                        "attraction of 100 % is no recognition)"], r.stderr


#: Put on the child's PYTHONPATH: numpy overflows inside a command (what a recorded world with coordinates near
#: the float limit did, before datasets refused coordinates beyond ±1e8 m: test_hardening_followups.py).
_OVERFLOWING = """
import numpy as np
import famcli.dataset

_summary = famcli.dataset.Dataset.summary


def summary(self):
    big = np.array([1.7e308, -1.7e308])
    big * 10.0  # overflow encountered in multiply
    np.diff(big)  # overflow encountered in reduce/subtract: another operation, the same cause
    return _summary(self)


famcli.dataset.Dataset.summary = summary
"""


def test_library_warnings_are_one_line_without_source_paths(case):
    img = np.random.default_rng(0).integers(0, 256, (18, 32, 3), dtype=np.uint8)
    ds = _dataset(case / "DSW", img, 3, x=lambda i: float(i), y=lambda i: 0.0, heading_deg=lambda i: 0.0)
    hook = case / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(_OVERFLOWING)
    before = hashes(ds)
    r = subprocess.run([str(FAMCLI), "datasets", "info", "DSW"], cwd=case, capture_output=True, text=True, timeout=120,
                       env={**famcli_env(), "PYTHONPATH": str(hook)})
    assert r.returncode == 0, r.stderr
    assert hashes(ds) == before
    assert "RuntimeWarning" not in r.stderr and ".py:" not in r.stderr, r.stderr
    numeric = [l for l in r.stderr.splitlines() if l.startswith("Warning: a computation overflowed or gave NaN (numpy: ")]
    assert len(numeric) == 1 and numeric[0].endswith("the inputs may hold extreme values; famcli --debug shows where")


def test_extreme_ranges_print_in_a_few_digits(case):
    """A 309-digit range in ``datasets info``; times are not capped as coordinates are (±1e8 m)."""
    img = np.random.default_rng(0).integers(0, 256, (18, 32, 3), dtype=np.uint8)
    _dataset(case / "HUGE", img, 3, t=lambda i: [1.7e308, -1.7e308, 0.5][i], y=lambda i: 0.001 * i,
             heading_deg=lambda i: 0.0)
    r = cli("datasets", "info", "HUGE", cwd=case)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert "  t            -1.7e+308 … 1.7e+308" in lines and "  y            0 … 0.002" in lines
    assert max(len(l) for l in lines) < 120


@pytest.mark.slow  # matplotlib builds its font cache afresh in the temporary folder: seconds
def test_matplotlib_says_nothing_when_home_is_unwritable(case, tmp_path):
    img = np.random.default_rng(0).integers(0, 256, (18, 32, 3), dtype=np.uint8)
    _dataset(case / "TURN", img, 12, x=lambda i: 0.0, y=lambda i: 0.0, heading_deg=lambda i: 30.0 * i,
             place=lambda i: "p0")
    home = tmp_path / "home"
    home.write_text("a file, so that no folder can be made under it")
    env = {k: v for k, v in famcli_env().items() if k not in ("MPLCONFIGDIR", "XDG_CONFIG_HOME", "XDG_CACHE_HOME")}
    env["HOME"] = str(home)
    temporary = sorted(Path("/tmp").glob("famcli-matplotlib-*"))
    r = subprocess.run([str(FAMCLI), "-q", "analyze", "rotation", "TURN", "-o", "rot", "--representations", "raw"],
                       cwd=case, capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "atplotlib" not in r.stderr and "mkdir" not in r.stderr, r.stderr
    assert (case / "rot" / "fig06-single-place.png").is_file()
    assert sorted(Path("/tmp").glob("famcli-matplotlib-*")) == temporary  # its temporary folder is removed


def test_render_says_the_world_is_too_small_for_its_margin(case):
    write_panorama(case / "pano.png")
    before = hashes(case / "pano.png")
    r = cli("datasets", "render", "panorama-room:pano.png", "-o", "R", "--room-box=-0.1,3,-0.1,3,0,3",
            "--capture-height", "1.5", cwd=case)
    line = check_failure(r, 1, ["the world is too small: the recording is centred on the panorama's capture point "
                                "(0, 0 m), 0.10 m from the nearest wall, and famcli keeps poses 0.25 m inside the "
                                "walls"], case, before, [case / "pano.png"])
    assert "-0." not in line and not (case / "R").exists()
