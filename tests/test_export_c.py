"""``famcli export c``: the exported C gives the vectors, familiarities and windows Python gives.

Each case builds a memory with ``famcli build-memory``, exports it with ``famcli export c``,
compiles the model with the reference driver (``cc -std=c99 -O2 -Wall -Wextra -Werror``; one
case also with ``-fsanitize=address,undefined``) and runs it on camera frames written as PPM:
frames rendered in the embedded photo room, and views of a real panorama from the team's data.
Python's answers come from :class:`famcli.homing.strategies.WindowStrategy` and the model's
representation, the code ``simulate homing`` runs.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import assert_user_error
from famcli.camera import Camera
from famcli.dataset import DatasetWriter

CC = shutil.which("cc")
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror"]
SANITIZE = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g"]
CAM = Camera(64, 36, 90.0)


@pytest.fixture(scope="module")
def cc():
    if CC is None:
        if os.environ.get("CI") == "true":
            pytest.fail("no C compiler (cc) on PATH: CI must have one to check famcli export c")
        pytest.skip("no C compiler (cc) on PATH: the exported C cannot be compiled here")
    return CC


@pytest.fixture(scope="module")
def photo_room_frames():
    """Training views along a route in the photo room and query frames near it, turned off its heading."""
    from famcli.worlds.photo_room import PhotoRoom

    room = PhotoRoom()
    train = np.stack([room.view(-2.0 + 0.25 * i, 0.5, 1.5, 0.0, CAM) for i in range(16)])  # 4 m, every 0.25 m
    rng = np.random.default_rng(7)
    poses = [(-2.0 + 4.0 * rng.random(), 0.5 + 0.3 * rng.standard_normal(), 1.5, 25.0 * rng.standard_normal())
             for _ in range(8)]
    query = np.stack([room.view(x, y, z, h, CAM) for x, y, z, h in poses])
    return train, query


@pytest.fixture(scope="module")
def panorama_frames(shared):
    """Real imagery: views of a Poly Haven panorama (training every 20°, queries in between)."""
    from famcli.camera import PanoramaCutter
    from famcli.sources.panorama import read_panorama

    cutter = PanoramaCutter(read_panorama(shared("polyhaven-hdri/lebombo_1k.hdr")), CAM, supersample=4)
    train = cutter.views(np.arange(0.0, 360.0, 20.0))
    query = cutter.views(np.arange(3.0, 360.0, 41.0))
    return train, query


def _dataset(root: Path, frames: np.ndarray) -> Path:
    with DatasetWriter(root, name=root.name) as w:
        for i, img in enumerate(frames):
            w.add(img, sequence="route", index=i, x=0.1 * i, y=0.0, heading_deg=0.0)
    return root


def _write_ppm(path: Path, img: np.ndarray) -> Path:
    if img.ndim == 2:
        path.write_bytes(b"P5\n%d %d\n255\n" % (img.shape[1], img.shape[0]) + img.tobytes())
    else:
        path.write_bytes(b"P6\n%d %d\n255\n" % (img.shape[1], img.shape[0]) + np.ascontiguousarray(img).tobytes())
    return path


def _compile(folder: Path, name: str, cc: str, extra=()) -> Path:
    exe = folder / f"{name}_homing"
    cmd = [cc, *CFLAGS, *extra, f"{name}_main.c", f"{name}_model.c", "-lm", "-o", exe.name]
    r = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return exe


def _run(exe: Path, files, step_px: int = 1, hfov: float = 90.0) -> dict[str, dict]:
    env = {**os.environ, "ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0", "UBSAN_OPTIONS": "halt_on_error=1"}
    r = subprocess.run([str(exe), "--hfov", str(hfov), "--step", str(step_px), "--vectors", "--candidates",
                        *map(str, files)], capture_output=True, text=True, env=env)
    assert r.returncode == 0 and not r.stderr, r.stderr
    out: dict[str, dict] = {}
    for line in r.stdout.splitlines():
        t = line.split()
        if t[0] == "#":
            continue
        if t[0] == "vector":
            out[t[1]]["vector"] = np.array(t[2:-2], dtype=float)
            out[t[1]]["vector_familiarity"] = float(t[-1])
        elif t[0] == "candidates":
            out[t[1]]["candidates"] = np.array(t[2:], dtype=float)
        else:
            out[t[0]] = {"start": int(t[1]), "yaw_deg": float(t[2]), "familiarity": float(t[3])}
    return out


def _export(cli, tmp_path: Path, train: np.ndarray, name: str, *build_args: str, textons=None) -> tuple[Path, Path]:
    ds = _dataset(tmp_path / f"{name}-route", train)
    mem = tmp_path / f"{name}.npz"
    extra = ("--textons", textons) if textons else ()
    r = cli("--quiet", "build-memory", ds, "-o", mem, *build_args, *extra)
    assert r.exit_code == 0, r.stderr
    out = tmp_path / f"{name}-c"
    r = cli("--quiet", "export", "c", mem, "-o", out, "--name", name, *extra)
    assert r.exit_code == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == [f"{name}_main.c", f"{name}_model.c", f"{name}_model.h"]
    return mem, out


def _check_equivalent(mem: Path, out: Path, name: str, query: np.ndarray, cc: str, tmp_path: Path,
                      step_px: int = 1, extra=(), textons=None) -> None:
    from famcli.homing.strategies import WindowStrategy
    from famcli.model import load_model

    model = load_model(mem, textons=textons)
    exe = _compile(out, name, cc, extra)
    files = [_write_ppm(tmp_path / f"{name}-q{i:02d}.ppm", img) for i, img in enumerate(query)]
    got = _run(exe, files, step_px)
    strategy = WindowStrategy(step_px)
    x0, x1 = model.crop_bounds(CAM.width)
    starts, _ = strategy.windows(CAM, (x0, x1))
    moved = 0
    for f, img in zip(files, query):
        c = got[str(f)]
        want = strategy.decide_image(img, CAM, model)
        # the chosen window, identical; its heading to rounding
        assert c["start"] == starts[list(want.candidates_yaw_deg).index(want.yaw_deg)], f.name
        assert c["yaw_deg"] == pytest.approx(want.yaw_deg, abs=1e-9)
        moved += c["start"] != x0
        # the whole frame's vector within 1e-5 relative (printed to 9 digits), and its familiarity
        v = model.representation.encode(img[None])[0]
        np.testing.assert_allclose(c["vector"], v, rtol=1e-5, atol=1e-7)
        assert c["vector_familiarity"] == pytest.approx(float(model.memory.score_samples(v[None])[0]), rel=1e-4)
        # every window's familiarity within 1e-4 relative
        np.testing.assert_allclose(c["candidates"], want.candidates_familiarity, rtol=1e-4, atol=1e-12)
        assert c["familiarity"] == pytest.approx(want.familiarity, rel=1e-4)
    # The frames test the search, not only "straight on": most choose another window.
    assert moved >= len(query) // 2


@pytest.mark.filterwarnings("ignore")
def test_raw_perfect_photo_room_with_sanitizers(cli, tmp_path, cc, photo_room_frames):
    # 16x12 raw of the 22-column stored third: the generic area path (weights by overlap)
    train, query = photo_room_frames
    mem, out = _export(cli, tmp_path, train, "room", "--representation", "raw", "--raw-size", "16x12",
                       "--crop", "centre-third")
    _check_equivalent(mem, out, "room", query, cc, tmp_path, extra=SANITIZE)
    header = (out / "room_model.h").read_text()
    assert "#define ROOM_VECTOR_LEN 192" in header and "#define ROOM_N_STORED 16" in header
    assert "sha256" in header and "raw 16x12" in header


@pytest.mark.parametrize("size,step", [("22x36", 1), ("11x18", 2), ("22x12", 3)])
def test_raw_perfect_real_panorama(cli, tmp_path, cc, panorama_frames, size, step):
    # 22x36: no resize; 11x18: the 2x2 path (sums rounded half up); 22x12: a whole 3x factor (float mean)
    train, query = panorama_frames
    mem, out = _export(cli, tmp_path, train, "pano", "--representation", "raw", "--raw-size", size,
                       "--crop", "centre-third")
    _check_equivalent(mem, out, "pano", query, cc, tmp_path, step_px=step)


def test_raw_zscore_on_grey_frames(cli, tmp_path, cc, panorama_frames):
    import cv2

    train, query = panorama_frames
    gray_train = np.stack([cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in train])
    gray_query = np.stack([cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in query])
    mem, out = _export(cli, tmp_path, gray_train, "z", "--representation", "raw", "--raw-size", "16x12",
                       "--crop", "centre-third", "--normalise", "zscore")
    _check_equivalent(mem, out, "z", gray_query, cc, tmp_path)


def test_greyscale_matches_opencv_on_every_colour():
    # All 2^24 RGB triples through the exported greyscale rule against cv2.cvtColor (COLOR_RGB2GRAY).
    import cv2

    v = np.arange(256, dtype=np.uint8)
    rgb = np.stack(np.meshgrid(v, v, v, indexing="ij"), axis=-1).reshape(4096, 4096, 3)
    want = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).reshape(256, 256, 256)
    c = np.arange(256, dtype=np.int32)
    # the rule as written in famcli/export/templates/raw.c, for R, G, B on the three axes
    got = (9798 * c[:, None, None] + 19235 * c[None, :, None] + 3735 * c[None, None, :] + (1 << 14)) >> 15
    np.testing.assert_array_equal(got, want)


def test_bad_exports(cli, tmp_path):
    ds = _dataset(tmp_path / "route", np.random.default_rng(2).integers(0, 256, (3, 12, 24, 3), dtype=np.uint8))
    assert_user_error(cli("export", "c", tmp_path / "none.npz", "-o", tmp_path / "a"), "memory not found")
    raw = tmp_path / "raw.npz"
    assert cli("--quiet", "build-memory", ds, "-o", raw, "--representation", "raw", "--raw-size", "8x4").exit_code == 0
    assert_user_error(cli("export", "c", raw, "-o", tmp_path / "c", "--name", "2fast"), "--name", "C identifier")
    assert cli("--quiet", "export", "c", raw, "-o", tmp_path / "d").exit_code == 0
    assert_user_error(cli("export", "c", raw, "-o", tmp_path / "d"), "exists")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d", "raw.npz", "route"]


def test_sampled_texton_memory_of_the_old_sampler_is_refused(cli, tmp_path):
    # A memory whose texton sample NumPy's generator drew (no "sampler" recorded) cannot be repeated in C.
    import json

    from famcli.features.textons import TextonDictionary

    frames = np.random.default_rng(2).integers(0, 256, (3, 12, 24, 3), dtype=np.uint8)
    ds = _dataset(tmp_path / "route", frames)
    textons = tmp_path / "t.npz"
    TextonDictionary.from_textons(np.random.default_rng(3).random((3, 9)), patch_size=3).save(textons)
    mem = tmp_path / "m.npz"
    assert cli("--quiet", "build-memory", ds, "-o", mem, "--representation", "textons", "--textons", textons,
               "--patches-per-image", "50").exit_code == 0
    with np.load(mem, allow_pickle=False) as z:
        header = json.loads(bytes(z["header"]).decode())
        arrays = {k: z[k] for k in z.files if k != "header"}
    assert header["representation"].pop("sampler") == "pcg32-first-distinct"
    old = tmp_path / "old.npz"
    with open(old, "wb") as fh:
        np.savez(fh, header=np.frombuffer(json.dumps(header).encode(), np.uint8), **arrays)
    assert cli("--quiet", "export", "c", mem, "-o", tmp_path / "new-c", "--textons", textons).exit_code == 0
    assert_user_error(cli("export", "c", old, "-o", tmp_path / "old-c", "--textons", textons),
                      "50 sampled texton patches", "NumPy's generator", "rebuild the memory")
    assert not (tmp_path / "old-c").exists()


@pytest.mark.parametrize("frames,args", [
    ("panorama", ("--representation", "raw", "--memory", "infomax", "--infomax-epochs", "40")),
    ("photo_room", ("--representation", "hsv")),
    ("panorama", ("--representation", "hsv", "--memory", "infomax", "--infomax-units", "60", "--infomax-epochs", "40")),
], ids=["raw-infomax-panorama", "hsv-perfect-photo-room", "hsv-infomax-panorama"])
def test_hsv_and_infomax(cli, tmp_path, cc, request, frames, args):
    # Infomax raw: 16x12 of the stored third (the thesis's 192 inputs); HSV: 25 + 25 bins, S >= 0.2
    train, query = request.getfixturevalue(f"{frames}_frames")
    mem, out = _export(cli, tmp_path, train, "m", *args, "--crop", "centre-third")
    _check_equivalent(mem, out, "m", query, cc, tmp_path)


@pytest.mark.parametrize("gray,memory,k", [(True, "perfect", 12), (False, "infomax", 12), (True, "perfect", 50),
                                           (False, "perfect", 29)],
                         ids=["grey-perfect", "rgb-infomax", "grey-perfect-k50", "rgb-perfect-k29"])
def test_textons_all_patches(cli, tmp_path, cc, panorama_frames, gray, memory, k):
    # K textons of 5x5 patches (grey, the thesis's; or RGB), every patch of each window counted. The C scores
    # textons in blocks (templates/textons.c): K = 12 takes blocks of 8 and 4; the default 50 two blocks of 24
    # and a last 4 that overlaps them; 29 a block of 24, a block of 4 and an overlapping last 4.
    from famcli.features.textons import TextonDictionary

    train, query = panorama_frames
    dictionary = tmp_path / "textons.npz"
    TextonDictionary(n_textons=k, patch_size=5, gray=gray, patches_per_image=200, n_init=1,
                     random_state=0).fit(train).save(dictionary)
    args = ("--representation", "textons", "--memory", memory, "--crop", "centre-third")
    if memory == "infomax":
        args += ("--infomax-units", "40", "--infomax-epochs", "30")
    mem, out = _export(cli, tmp_path, train, "tex", *args, textons=dictionary)
    assert f"#define TEX_N_TEXTONS {k}" in (out / "tex_model.h").read_text()
    _check_equivalent(mem, out, "tex", query, cc, tmp_path, step_px=2, textons=dictionary)


@pytest.mark.parametrize("frames,args", [
    ("photo_room", ("--representation", "edges")),
    ("panorama", ("--representation", "edges", "--edges-size", "11x18", "--memory", "infomax", "--infomax-units", "40",
                  "--infomax-epochs", "30", "--normalise", "zscore")),
], ids=["perfect-photo-room-22x36", "infomax-zscore-panorama-11x18"])
def test_edges(cli, tmp_path, cc, request, frames, args):
    # Sobel x column profiles of the stored third: 22x36 (no resize, sum-normalised), 11x18 (the 2x2 path, z-scored)
    train, query = request.getfixturevalue(f"{frames}_frames")
    mem, out = _export(cli, tmp_path, train, "e", *args, "--crop", "centre-third")
    assert "#define E_REPRESENTATION 4 /* edges */" in (out / "e_model.h").read_text()
    _check_equivalent(mem, out, "e", query, cc, tmp_path, step_px=2)


# A harness that includes the exported model.c itself, to reach its static PCG32 and the sample pattern.
_PATTERN_HARNESS = r"""
#include "tex_model.c"
#include <stdio.h>
#include <stdlib.h>

int main(int argc, char **argv)
{
    pcg32_t g;
    int i, a;
    pcg32_seed(&g, 42u, 54u);
    printf("pcg32");
    for (i = 0; i < 6; i++) printf(" %lu", (unsigned long)pcg32_next(&g));
    printf("\n");
    for (a = 4; a < argc; a++) { /* raw RGB frames of width argv[1] x height argv[2]; windows argv[3] wide */
        int w = atoi(argv[1]), h = atoi(argv[2]), ww = atoi(argv[3]);
        size_t n = (size_t)w * (size_t)h * 3;
        unsigned char *pixels = malloc(n);
        void *work = malloc(TEX_WORK_BYTES(w, h));
        float v[TEX_VECTOR_LEN];
        FILE *f = fopen(argv[a], "rb");
        if (f == NULL || pixels == NULL || work == NULL || fread(pixels, 1, n, f) != n) return 1;
        fclose(f);
        if (prepare_frame(pixels, w, h, 3, work) != 0 || encode_prepared(work, w, h, 0, ww, v) != 0) return 1;
        printf("pattern");
        for (i = 0; i < N_SAMPLE; i++) { /* the pattern holds each position's patch in the frame's label grid */
            int at = ((int *)((unsigned char *)work + off_pattern(w, h)))[i], wp = w - PATCH + 1, wwp = ww - PATCH + 1;
            printf(" %d", (at / wp) * wwp + at % wp);
        }
        printf("\n");
        free(work);
        free(pixels);
    }
    return 0;
}
"""


@pytest.fixture(scope="module")
def sampled_textons(tmp_path_factory, panorama_frames):
    from famcli.features.textons import TextonDictionary

    train, _ = panorama_frames
    path = tmp_path_factory.mktemp("sampled") / "textons.npz"
    TextonDictionary(n_textons=12, patch_size=5, gray=True, patches_per_image=200, n_init=1,
                     random_state=0).fit(train).save(path)
    return path


@pytest.mark.parametrize("memory", ["perfect", "infomax"])
def test_textons_sampled_patches(cli, tmp_path, cc, panorama_frames, sampled_textons, memory):
    # 150 of the 576 patches of each 22-column window (and of the 1,920 of a whole frame) drawn by PCG32, seed 3
    train, query = panorama_frames
    args = ("--representation", "textons", "--memory", memory, "--crop", "centre-third", "--patches-per-image", "150",
            "--seed", "3")
    if memory == "infomax":
        args += ("--infomax-units", "40", "--infomax-epochs", "30")
    mem, out = _export(cli, tmp_path, train, "tex", *args, textons=sampled_textons)
    assert "#define TEX_PATCHES_PER_WINDOW 150" in (out / "tex_model.h").read_text()
    assert "150 patches sampled as famcli samples them (pcg32-first-distinct, seed 3)" in (out / "tex_model.c").read_text()
    # the perfect case under the sanitizers: the bitmap, the label cache and the pattern are new indexing
    _check_equivalent(mem, out, "tex", query, cc, tmp_path, step_px=2, textons=sampled_textons,
                      extra=SANITIZE if memory == "perfect" else ())
    if memory == "infomax":
        return
    # The C's own sample: the positions Python draws, and PCG32's published first outputs.
    from famcli.features.sampling import frame_key, sample_positions

    (out / "pattern.c").write_text(_PATTERN_HARNESS)
    r = subprocess.run([cc, *CFLAGS, "-Wno-unused-function", "pattern.c", "-lm", "-o", "pattern"], cwd=out,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    files = []
    for i, img in enumerate(query):
        files.append(out / f"q{i}.rgb")
        files[-1].write_bytes(np.ascontiguousarray(img).tobytes())
    lines = subprocess.run([str(out / "pattern"), "64", "36", "22", *map(str, files)], capture_output=True,
                           text=True, check=True).stdout.splitlines()
    assert lines[0].split()[1:] == [str(v) for v in (0xA15C02B7, 0x7B47F409, 0xBA1D3330, 0x83D2F293, 0xBFA4784B,
                                                     0xCBED606E)]
    for line, img in zip(lines[1:], query):
        got = [int(v) for v in line.split()[1:]]
        assert got == sample_positions(32 * 18, 150, frame_key(img), 3).tolist()
    assert len(lines) == 1 + len(query)


def test_uint8_codes_are_within_half_a_step():
    from famcli.export import quantise_uint8

    v = np.random.default_rng(3).normal(0.2, 0.05, size=(40, 30))
    q, lo, scale = quantise_uint8(v)
    assert q.dtype == np.uint8 and q.min() == 0 and q.max() == 255
    assert lo == v.min() and scale == pytest.approx((v.max() - v.min()) / 255)
    assert np.abs(lo + scale * q - v).max() <= scale / 2 * (1 + 1e-9)
    q, lo, scale = quantise_uint8(np.full((2, 3), 0.5))  # constant: every code 0, exact
    assert not q.any() and lo == 0.5 and scale == 1.0


def test_uint8_export_chooses_the_same_windows(cli, tmp_path, cc, photo_room_frames, panorama_frames):
    # A quarter of the bytes; the windows chosen must agree with Python's float model on >= 99 % of frames.
    from famcli.homing.strategies import WindowStrategy
    from famcli.model import load_model

    cases = [("rp", photo_room_frames, ("--representation", "raw", "--raw-size", "16x12")),
             ("hp", photo_room_frames, ("--representation", "hsv")),
             ("rz", panorama_frames, ("--representation", "raw", "--normalise", "zscore")),
             ("ri", panorama_frames, ("--representation", "raw", "--memory", "infomax", "--infomax-epochs", "30"))]
    frames = differ = 0
    for name, (train, query), args in cases:
        ds = _dataset(tmp_path / f"{name}-route", train)
        mem, out = tmp_path / f"{name}.npz", tmp_path / f"{name}-c"
        assert cli("--quiet", "build-memory", ds, "-o", mem, *args, "--crop", "centre-third").exit_code == 0
        r = cli("--quiet", "export", "c", mem, "-o", out, "--name", name, "--uint8")
        assert r.exit_code == 0, r.stderr
        source = (out / f"{name}_model.c").read_text()
        assert "static const unsigned char" in source and "_SCALE" in source and "static const float STORED_" not in source
        model = load_model(mem)
        files = [_write_ppm(tmp_path / f"{name}-q{i:02d}.ppm", img) for i, img in enumerate(query)]
        got = _run(_compile(out, name, cc), files)
        strategy = WindowStrategy(1)
        starts, _ = strategy.windows(CAM, model.crop_bounds(CAM.width))
        for f, img in zip(files, query):
            want = strategy.decide_image(img, CAM, model)
            frames += 1
            differ += got[str(f)]["start"] != starts[list(want.candidates_yaw_deg).index(want.yaw_deg)]
    assert differ <= 0.01 * frames, f"{differ} of {frames} frames chose another window with --uint8"


# Each window's familiarity from the window step (ranked in float32, then exact for the views it cannot rule
# out) against PREFIX_familiarity of PREFIX_encode_window, the full double loop over every stored view.
_FULL_LOOP_DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include "NAME_model.h"
int main(int argc, char **argv)
{
    int w, h, maxval, a, n, i, ch;
    char kind;
    FILE *f = fopen(argv[1], "rb");
    unsigned char *px;
    NAME_decision d;
    void *work;
    double *cand;
    float *v = malloc(UPPER_VECTOR_LEN * sizeof(float));
    if (f == NULL || fscanf(f, "P%c %d %d %d", &kind, &w, &h, &maxval) != 4 || fgetc(f) == EOF) return 2;
    ch = kind == '6' ? 3 : 1;
    px = malloc((size_t)w * h * ch);
    if (fread(px, 1, (size_t)w * h * ch, f) != (size_t)w * h * ch) return 2;
    work = malloc(UPPER_WORK_BYTES(w, h));
    n = NAME_window_count(w, 1);
    cand = malloc((size_t)n * sizeof(double));
    if (NAME_window_step(px, w, h, ch, 90.0, 1, &d, cand, work)) return 3;
    for (i = 0; i < n; i++) printf("%.17g ", cand[i]);
    printf("\n");
    for (a = 2; a < argc; a++) {
        if (NAME_encode_window(px, w, h, ch, atoi(argv[a]), d.window_width, v, work)) return 4;
        printf("%.17g ", NAME_familiarity(v));
    }
    printf("\n");
    return 0;
}
"""


@pytest.mark.parametrize("uint8", [False, True], ids=["float32", "uint8"])
def test_window_step_familiarities_are_the_full_double_loops(cli, tmp_path, cc, panorama_frames, uint8):
    """Every window's familiarity from the window step equals the full double loop's, to the last bit: on real
    frames, and on a memory of near ties (the query itself, shifted and with ±1 grey levels on a few pixels), whose
    SSDs differ far less than the float32 ranking can resolve, so the exact recheck alone decides."""
    from famcli.homing.strategies import WindowStrategy
    from famcli.model import load_model

    train, query = panorama_frames
    rng = np.random.default_rng(21)
    bright = rng.integers(200, 256, (CAM.height, CAM.width, 3)).astype(np.int16)  # |x|² ≈ 640 for 792 values
    near = []
    for k in range(40):  # views a grey level or two from a bright frame at a few pixels, at various shifts
        img = np.roll(bright, int(rng.integers(-2, 3)), axis=1)
        ys, xs = rng.integers(0, CAM.height, 3), rng.integers(0, CAM.width, 3)
        img[ys, xs] -= rng.integers(1, 3, (3, 1))
        near.append(img.astype(np.uint8))
    query = np.concatenate([bright.astype(np.uint8)[None], query])
    # SSDs a few (1/255)² apart beside float32 steps of |x|²·2⁻²⁴ ≈ 4·10⁻⁵: the ranking cannot order them
    for name, stored, size in (("pf", train, "16x12"), ("nt", np.stack(near), "22x36")):
        name += "u" if uint8 else ""
        ds = _dataset(tmp_path / f"{name}-route", stored)
        mem, out = tmp_path / f"{name}.npz", tmp_path / f"{name}-c"
        assert cli("--quiet", "build-memory", ds, "-o", mem, "--representation", "raw", "--raw-size", size,
                   "--crop", "centre-third").exit_code == 0
        r = cli("--quiet", "export", "c", mem, "-o", out, "--name", name, *(["--uint8"] if uint8 else []))
        assert r.exit_code == 0, r.stderr
        (out / "full.c").write_text(_FULL_LOOP_DRIVER.replace("NAME", name).replace("UPPER", name.upper()))
        build = subprocess.run([cc, *CFLAGS, "full.c", f"{name}_model.c", "-lm", "-o", "full"], cwd=out,
                               capture_output=True, text=True)
        assert build.returncode == 0, build.stderr
        starts, _ = WindowStrategy(1).windows(CAM, load_model(mem).crop_bounds(CAM.width))
        for i, img in enumerate(query):
            f = _write_ppm(tmp_path / f"{name}-q{i}.ppm", img)
            run = subprocess.run([str(out / "full"), str(f), *map(str, starts)], capture_output=True, text=True)
            assert run.returncode == 0, run.stderr
            step, full = (line.split() for line in run.stdout.splitlines())
            assert len(step) == len(full) == len(starts) and step == full, (name, i)


def test_duplicate_textons_send_ties_to_the_first_in_python_and_in_c(cli, tmp_path, cc, panorama_frames):
    """A dictionary may hold the same texton twice (features/textons.py allows it): every patch nearest to
    it is counted at the lower index, by the library and by the exported C alike."""
    from famcli.features import TextonDictionary, TextonHistogram

    train, query = panorama_frames
    fitted = TextonDictionary(n_textons=8, patch_size=5, gray=True, patches_per_image=200, n_init=1,
                              random_state=0).fit(train)
    textons = fitted.textons_.copy()
    textons[5] = textons[2]  # texton 5 is texton 2 again
    dictionary = TextonDictionary.from_textons(textons, patch_size=5, gray=True)
    path = dictionary.save(tmp_path / "dup-textons.npz")
    # the library: the brute-force nearest texton in float64, first index on ties
    from famcli.features.textons import _prepare

    hist = TextonHistogram(dictionary)
    img = query[0]
    labels = hist.labels(img)
    grey = _prepare(img, True).astype(np.float64) / 255.0
    patches = np.lib.stride_tricks.sliding_window_view(grey, (5, 5)).reshape(-1, 25)
    d2 = ((patches[:, None, :] - textons.astype(np.float64)[None]) ** 2).sum(axis=2)
    np.testing.assert_array_equal(labels.ravel(), d2.argmin(axis=1))
    assert (labels == 2).any() and not (labels == 5).any()
    # the exported C chooses the same windows and computes the same histograms (texton 5's bin stays empty)
    mem, out = _export(cli, tmp_path, train, "dup", "--representation", "textons", "--crop", "centre-third",
                       textons=path)
    _check_equivalent(mem, out, "dup", query, cc, tmp_path, step_px=2, textons=path)


# --------------------------------------------------------------------------- the generated text, in-process
def _fitted(rep, memory="perfect", crop="centre-third", n=5):
    """A model fitted on n random 24×12 RGB frames (its stored part: 8 columns)."""
    from famcli.memory.infomax import Infomax
    from famcli.memory.perfect import PerfectMemory
    from famcli.model import FamiliarityModel

    mem = PerfectMemory() if memory == "perfect" else Infomax(n_novelty=3, epochs=1, random_state=0)
    frames = np.random.default_rng(5).integers(0, 256, (n, 12, 24, 3), dtype=np.uint8)
    return FamiliarityModel(rep, mem, crop=crop).fit(frames)


def _texts(model, **kw):
    from famcli.export import c_sources

    s = c_sources(model, name="t", **kw)
    return s["t_model.h"], s["t_model.c"]


def test_generated_c_describes_raw_and_edges_models():
    from famcli.features.base import make_representation

    for kind, rep_id in (("raw", 1), ("edges", 4)):
        for normalise in ("none", "zscore"):
            model = _fitted(make_representation(kind, size=(8, 6), normalise=normalise))
            header, source = _texts(model)
            length = 48 if kind == "raw" else 8
            z = normalise == "zscore"
            assert f"#define T_REPRESENTATION {rep_id} /* {kind} */" in header
            assert "#define T_MEMORY 1 /* perfect */" in header and f"#define T_VECTOR_LEN {length}\n" in header
            assert f" * model: {kind} 8x6{' z-scored' if z else ''}, perfect memory of 5 views, float32\n" in header
            # 5 float32 vectors, each one's |v|² and the largest |v|² and |v| in double (the window step's ranking)
            assert f" * model data: {5 * length * 4 + 5 * 8 + 16:,} bytes of static const arrays\n" in header
            assert "area-averaging resize of a window to 8x6 (OpenCV's INTER_AREA for uint8)" in source
            if kind == "raw":
                note = ", z-scored (mean 0, s.d. 1, in double)" if z else ""
                assert f"/* raw pixels: the greyscale window resized to 8x6, divided by 255{note}. */" in source
            else:
                assert "the greyscale window resized to 8x6, its 3x3 Sobel x-derivative" in source
                note = "z-scored (mean 0, s.d. 1, in double)" if z else "divided by their sum in float32 (all zeros without an edge)"
                assert f" * integers), {note}. */" in source
            assert (f"/* the 5 stored views, float32, column-major (5 x {length}: value j of every row, then j + 1) */\n"
                    f"static const float STORED_[] = {{") in source
            assert "familiarity = -min_i SSD(x, v_i) over the 5 stored views" in source
            expr = "VW * VH" if kind == "raw" else "VW"
            assert f"typedef char t_vector_len_check[((T_VECTOR_LEN) == ({expr})) ? 1 : -1];" in source


def test_generated_c_describes_hsv_and_its_tables_are_opencvs():
    import re

    import cv2

    from famcli.features.base import make_representation

    header, source = _texts(_fitted(make_representation("hsv", bins=7, min_saturation=0.3), memory="infomax"))
    assert "#define T_REPRESENTATION 3 /* hsv */" in header and "#define T_MEMORY 2 /* infomax */" in header
    assert "saturation S >= 77 (min_saturation 0.3 on a 0-1 scale)" in source  # ⌈0.3 · 255⌉ = 77
    assert "with B = 7; the hue histogram" in source and "#define BINS 7" in source

    def table(name):
        body = re.search(r"static const int %s\[256\] = \{(.*?)\};" % name, source, re.S).group(1)
        return np.array([int(v) for v in body.replace("\n", " ").split(",")])

    sdiv, hdiv = table("SDIV"), table("HDIV")
    # OpenCV's RGB2HSV_FULL tables: index 0 holds 0 (a grey pixel), then round((255 << 12) / i), round((256 << 12) / 6i)
    assert sdiv[0] == 0 and hdiv[0] == 0
    # the C's integer conversion with these tables gives cv2's H, S, V for every 5th level of each channel
    v = np.arange(0, 256, 5)
    rgb = np.stack(np.meshgrid(v, v, v, indexing="ij"), axis=-1).reshape(-1, 1, 3).astype(np.uint8)
    want = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV_FULL).reshape(-1, 3).astype(np.int64)
    r, g, b = (rgb[:, 0, k].astype(np.int64) for k in range(3))
    vmax, vmin = np.maximum(np.maximum(r, g), b), np.minimum(np.minimum(r, g), b)
    diff = vmax - vmin
    s = (diff * sdiv[vmax] + (1 << 11)) >> 12
    h = np.where(vmax == r, g - b, np.where(vmax == g, b - r + 2 * diff, r - g + 4 * diff))
    h = (h * hdiv[diff] + (1 << 11)) >> 12
    h = np.minimum(np.where(h < 0, h + 256, h), 255)
    np.testing.assert_array_equal(np.stack([h, s, vmax], axis=1), want)
    # the Infomax data: its weights (3 units x 24 + 24 inputs), its standardisation in the comment
    model = _fitted(make_representation("hsv", bins=12), memory="infomax")
    header, source = _texts(model)
    mem = model.memory
    assert ("/* the Infomax weights (3 units x 24 inputs), float32, column-major (3 x 24: value j of every row, then j + 1) */"
            "\nstatic const float WEIGHTS_[]") in source
    assert f"x' = (x - {mem.offset_:.6g}) / {mem.scale_:.6g}; h = W x' over 3 novelty units" in source


def test_generated_c_describes_texton_models_and_seeds_the_sampler_modulo_2_64():
    from famcli.features.texton_histogram import TextonHistogram
    from famcli.features.textons import TextonDictionary

    grey = TextonDictionary.from_textons(np.random.default_rng(1).random((4, 9)), patch_size=3, gray=True)
    header, source = _texts(_fitted(TextonHistogram(grey)))
    assert "a 3x3 patch of the greyscale image" in source
    assert "the patches whose corner lies in it (all patches, as the thesis), divided by their number" in source
    # the data: 5 stored histograms of 4 bins with their |v|² (and the largest |v|² and |v|), the dictionary
    # (4 textons of 9 values and an offset each)
    assert f" * model data: {5 * 4 * 4 + 5 * 8 + 16 + 4 * 4 * (9 + 1):,} bytes of static const arrays\n" in header
    rgb = TextonDictionary.from_textons(np.random.default_rng(2).random((6, 27)), patch_size=3, gray=False)
    for seed, c_seed in ((5, 5), (2 ** 64 + 3, 3), (-1, 2 ** 64 - 1)):  # the sampler's initseq is the seed mod 2⁶⁴
        header, source = _texts(_fitted(TextonHistogram(rgb, patches_per_image=20, random_state=seed)))
        assert "a 3x3 patch of the RGB image" in source
        assert f"20 patches sampled as famcli samples them (pcg32-first-distinct, seed {seed})" in source
        assert f"static const uint64_t SAMPLE_SEED = {c_seed}u;" in source
        assert f" * model data: {5 * 6 * 4 + 5 * 8 + 16 + 6 * 4 * (27 + 1):,} bytes of static const arrays\n" in header


def test_uint8_codes_are_the_nearest_also_for_float32_values():
    from fractions import Fraction

    from famcli.export import quantise_uint8

    # three float32 values (a perfect memory stores float32) whose middle code is 104.5000016: 105, not 104
    v = np.float32([0.07236341387033463, 0.3447260856628418, 0.18397870659828186])
    q, lo, scale = quantise_uint8(v)
    lo_f, scale_f = Fraction(float(v.min())), (Fraction(float(v.max())) - Fraction(float(v.min())))
    exact = [(Fraction(float(x)) - lo_f) / scale_f * 255 for x in v]
    assert q.tolist() == [round(e) for e in exact] == [0, 255, 105]
    assert np.abs(lo + scale * q.astype(float) - v.astype(float)).max() <= scale / 2


def test_export_refuses_bad_sizes_and_damaged_memories():
    from famcli.export import c_sources
    from famcli.export.c import _checked_size
    from famcli.features.base import make_representation
    from famcli.infra.errors import ParameterError
    from famcli.infra.limits import MAX_FRAME_PIXELS

    assert _checked_size([1, 1]) == (1, 1) and _checked_size((np.int64(16), 12)) == (16, 12)
    assert _checked_size([MAX_FRAME_PIXELS, 1]) == (MAX_FRAME_PIXELS, 1)  # the cap itself is allowed
    for bad in ([0, 5], [5, 0], [-1, 5], [True, 5], [16.5, 12], [4, 4, 4], "16x12", [MAX_FRAME_PIXELS, 2],
                [MAX_FRAME_PIXELS // 2 + 1, 2]):
        with pytest.raises(ParameterError):
            _checked_size(bad)
    # a raw memory without a size in its representation takes the image size recorded in its metadata
    model = _fitted(make_representation("raw", size=None), crop=None)
    model.memory.metadata = {"image_size": [24, 12]}
    header = c_sources(model, name="t")["t_model.h"]
    assert "#define T_RAW_WIDTH 24" in header and "#define T_RAW_HEIGHT 12" in header
    # memories whose stored arrays disagree with the representation's vector length: refused, as damaged
    model = _fitted(make_representation("raw", size=(4, 3)))
    model.memory.n_features_in_ = 13
    with pytest.raises(ParameterError, match="damaged"):
        c_sources(model)
    for raw in (lambda r: r[:, :, None], lambda r: r.ravel()):
        model = _fitted(make_representation("raw", size=(4, 3)))
        model.memory._raw = raw(model.memory._raw)
        with pytest.raises(ParameterError, match="damaged"):
            c_sources(model)


def test_write_c_model_defaults_float32_and_refuses_to_overwrite(tmp_path):
    from famcli.export import write_c_model
    from famcli.features.base import make_representation

    model = _fitted(make_representation("raw", size=(4, 3)))
    files = write_c_model(model, tmp_path / "c", name="t")
    assert [f.name for f in files] == ["t_model.h", "t_model.c", "t_main.c"]
    assert "static const float STORED_[]" in (tmp_path / "c" / "t_model.c").read_text()
    with pytest.raises(Exception, match="exists"):
        write_c_model(model, tmp_path / "c", name="t")
    write_c_model(model, tmp_path / "c", name="t", uint8=True, overwrite=True)
    assert "static const unsigned char STORED_[]" in (tmp_path / "c" / "t_model.c").read_text()


def test_c_prefixes_crop_fractions_data_sizes_and_exact_weights():
    import re

    from famcli.export import c_sources, check_prefix
    from famcli.features.base import make_representation
    from famcli.infra.errors import ParameterError

    assert [check_prefix(n) for n in ("t", "a1", "my_model", "Fly2_x")] == ["t", "a1", "my_model", "Fly2_x"]
    for bad in ("a-b", "_a", "1a", "a b", "é", ""):
        with pytest.raises(ParameterError):
            check_prefix(bad)
    # the crop as exact fractions of the width: none is [0/1, 1/1), the centre third [1/3, 2/3)
    for crop, fractions in ((None, "0, CROP_Q0 = 1, CROP_P1 = 1, CROP_Q1 = 1"),
                            ("centre-third", "1, CROP_Q0 = 3, CROP_P1 = 2, CROP_Q1 = 3")):
        _, source = _texts(_fitted(make_representation("raw", size=(4, 3)), crop=crop))
        assert f"static const long long CROP_P0 = {fractions};" in source
    # data sizes: 5 stored views of 12 values, 4 bytes each as float32 (with |v|² a view and the largest |v|² and
    # |v|, in double), 1 as uint8 codes
    model = _fitted(make_representation("raw", size=(4, 3)))
    assert " * model data: 296 bytes of static const arrays\n" in _texts(model)[0]
    assert " * model data: 60 bytes of static const arrays\n" in _texts(model, uint8=True)[0]
    # Infomax weights are float64; the C's float literals read back as their float32 values exactly, also for a
    # weight whose 9-digit float64 decimal would read back as the neighbouring float32
    model = _fitted(make_representation("raw", size=(4, 3)), memory="infomax")
    W = np.full((3, 12), 0.25)
    W[1, 5] = 0.13696169108152392  # float32: 0.136961699; its own 9 digits, 0.136961691, read back as 0.13696168
    model.memory.weights_ = W
    source = c_sources(model, name="t")["t_model.c"]
    body = re.search(r"static const float WEIGHTS_\[\] = \{(.*?)\};", source, re.S).group(1)
    written = np.array([np.float32(v.strip().rstrip("f")) for v in body.replace("\n", " ").split(",")])
    np.testing.assert_array_equal(written, W.astype(np.float32).T.ravel())  # input-major: the C's inner loop runs across units


def test_heading_ties_go_to_the_smallest_turn_then_the_lower_yaw_in_python_and_in_c(cli, tmp_path, cc):
    """Columns striped with period 6: the stored third (columns 21-42 of 64) matches the query exactly 3 columns
    to either side, at yaws of exactly +θ and -θ, and not straight on; farther exact matches turn more. Both
    pick the smallest turn, then the lower yaw: the window 3 columns to the right (start 24, yaw < 0)."""
    from famcli.homing.strategies import WindowStrategy
    from famcli.model import load_model

    stripes = np.array([0, 40, 80, 120, 160, 200], dtype=np.uint8)
    c0, s = 21, 3
    train = np.zeros((1, 36, 64, 3), dtype=np.uint8)
    train[0, :, :, :] = stripes[(np.arange(64) - c0) % 6][None, :, None]
    query = np.zeros((1, 36, 64, 3), dtype=np.uint8)
    query[0, :, :, :] = stripes[(np.arange(64) - (c0 - s)) % 6][None, :, None]
    mem, out = _export(cli, tmp_path, train, "tie", "--representation", "raw", "--crop", "centre-third")
    model = load_model(mem)
    want = WindowStrategy(1).decide_image(query[0], CAM, model)
    starts, yaws = WindowStrategy(1).windows(CAM, model.crop_bounds(CAM.width))
    f = np.asarray(want.candidates_familiarity)
    assert f[list(starts).index(c0 - s)] == f[list(starts).index(c0 + s)] == 0.0 > f[list(starts).index(c0)]
    assert yaws[list(starts).index(c0 - s)] == -yaws[list(starts).index(c0 + s)] > 0
    assert want.yaw_deg == yaws[list(starts).index(c0 + s)]
    exe = _compile(out, "tie", cc)
    got = _run(exe, [_write_ppm(tmp_path / "tie.ppm", query[0])])
    assert got[str(tmp_path / "tie.ppm")]["start"] == c0 + s
    assert got[str(tmp_path / "tie.ppm")]["yaw_deg"] == pytest.approx(want.yaw_deg, abs=1e-12)


def test_the_benchmarks_work_bytes_are_the_headers_own(tmp_path, cc):
    """bench_export reads PREFIX_WORK_BYTES(w, h) from the header's text: the C compiler's value of it."""
    from famcli.bench.bench_export import _work_bytes
    from famcli.export import c_sources
    from famcli.features.base import make_representation

    for rep in (make_representation("raw", size=(4, 3)), make_representation("hsv")):
        sources = c_sources(_fitted(rep), name="t")
        (tmp_path / "t_model.h").write_text(sources["t_model.h"])
        (tmp_path / "w.c").write_text('#include <stdio.h>\n#include "t_model.h"\n'
                                      'int main(void) { printf("%lu %lu", (unsigned long)T_WORK_BYTES(64, 36), '
                                      '(unsigned long)T_WORK_BYTES(240, 160)); return 0; }\n')
        subprocess.run([cc, "-std=c99", "w.c", "-o", "w"], cwd=tmp_path, check=True)
        printed = subprocess.run([str(tmp_path / "w")], capture_output=True, text=True, check=True).stdout.split()
        assert [int(v) for v in printed] == [_work_bytes(sources["t_model.h"], 64, 36),
                                             _work_bytes(sources["t_model.h"], 240, 160)], rep.name
