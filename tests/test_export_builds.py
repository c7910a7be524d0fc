"""``famcli export c`` under every build it is meant for: the same bytes from every compiler, flag set and target.

One model of every representation × memory the exporter writes (raw 16×12 perfect and Infomax, raw
z-scored, grey textons of all patches, colour textons of sampled patches, HSV perfect and Infomax, edges
perfect and z-scored Infomax, and a ``--uint8`` export) is compiled with the reference driver under each
flag set of ``BUILDS``: the host's ``cc -std=c99 -O2`` (the reference, whose windows are Python's
:class:`~famcli.homing.strategies.WindowStrategy` decisions), GNU dialects at -O2/-O3 with
``-march=native`` and with ``-mfma -mavx2`` (x86), and Debian's cross compilers for aarch64 and armhf
(Cortex-A9 with NEON, hard float), run under qemu-user. Every build runs the same query frames (rendered
photo-room frames and views of a real Poly Haven panorama) in one process with ``--vectors
--candidates``, and its stdout must be byte for byte the reference build's: every vector to 9 digits,
every window's familiarity to 17. Every build compiles with ``-Wall -Wextra``, and must print no warning
(a test of its own, so that the bytes are compared whatever the compiler says).

Cross binaries are linked ``-static``: qemu then runs them without the target's dynamic loader and
libraries (no ``-L /usr/aarch64-linux-gnu``, a path that differs between distributions), and starts them
faster. ``make cross-tools`` (a prerequisite of ``make test``) installs the compilers and qemu; a missing
tool skips its builds with the reason, and fails them under ``CI=true``.

The byte comparison can fail: with the model's contraction guard (``#pragma GCC optimize
("fp-contract=off")``) stripped from a copy of the generated source, a fused multiply-add changes a
model's bytes under ``-mfma`` and on aarch64 (``test_without_the_contraction_guard_a_build_differs``).

Last, the Paparazzi-style module of docs/export-c.md is compiled from the page against an exported
model and a stub autopilot, and must set the heading the reference driver prints.
"""

from __future__ import annotations

import os
import platform
import re
import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, run_cli
# the compiled cases' fixtures and helpers (the frames, the dataset and PPM writers) are test_export_c's
from test_export_c import CAM, CC, _dataset, _write_ppm, cc, panorama_frames, photo_room_frames  # noqa: F401

# Every build warns as the reference build of tests/test_export_c.py does; a warning is reported by its own test
# (test_every_build_compiles_without_warnings), so that the byte comparison runs whatever a compiler says.
WARNINGS = ("-Wall", "-Wextra")
A9 = ("-mcpu=cortex-a9", "-mfpu=neon", "-mfloat-abi=hard")
X86 = platform.machine().lower() in ("x86_64", "amd64", "i686", "i386")
# compile and run up to two at a time (the machine's two cores; the builds are independent processes)
JOBS = max(1, min(2, os.cpu_count() or 1))


@dataclass(frozen=True)
class Build:
    id: str
    compiler: str  # a program on PATH ("cc": the host's compiler)
    flags: tuple[str, ...]
    emulator: tuple[str, ...] = ()  # the command that runs the binary (qemu-user), if not the host
    x86_only: bool = False


REFERENCE = Build("host-c99-O2", "cc", ("-std=c99", "-O2"))
# Every flag of the set autopilots use at least once. Not built (to keep make test within its minutes): gnu99 -O2
# on baseline x86-64, which has no fused multiply-add to contract into (the reference's code), and armhf -O3, whose
# only difference from -O2 is the vectoriser, which keeps IEEE float code off NEON there.
BUILDS = [
    Build("host-gnu11-O3", "cc", ("-std=gnu11", "-O3")),
    Build("host-gnu99-O3-native", "cc", ("-std=gnu99", "-O3", "-march=native")),
    Build("host-gnu11-O2-fma-avx2", "cc", ("-std=gnu11", "-O2", "-mfma", "-mavx2"), x86_only=True),
    Build("aarch64-gnu99-O2", "aarch64-linux-gnu-gcc", ("-std=gnu99", "-O2", "-static"), ("qemu-aarch64",)),
    Build("aarch64-gnu11-O3", "aarch64-linux-gnu-gcc", ("-std=gnu11", "-O3", "-static"), ("qemu-aarch64",)),
    Build("armhf-gnu99-O2", "arm-linux-gnueabihf-gcc", ("-std=gnu99", "-O2", *A9, "-static"), ("qemu-arm",)),
]
BY_ID = {b.id: b for b in [REFERENCE, *BUILDS]}


def _require(build: Build) -> None:
    """Skip (fail under CI=true) a build whose compiler or emulator is not on PATH; skip an x86 build elsewhere."""
    if build.x86_only and not X86:
        pytest.skip(f"{build.id}: x86 flags, and this machine is {platform.machine()}")
    for tool in (build.compiler, *build.emulator[:1]):
        if shutil.which(tool) is None:
            reason = f"{tool} not on PATH: the {build.id} build cannot run here (make cross-tools installs it)"
            if os.environ.get("CI") == "true":
                pytest.fail(reason + " — CI must have it")
            pytest.skip(reason)


@dataclass(frozen=True)
class Case:
    name: str  # the export's --name
    frames: str  # the route it learns: "room" (photo room) or "pano" (the real panorama)
    args: tuple[str, ...]
    textons: str | None = None  # "grey" or "rgb": a dictionary of 12 textons fitted on the panorama
    uint8: bool = False
    step_px: int = 1


CASES = [
    Case("rawp", "room", ("--representation", "raw", "--raw-size", "16x12")),
    Case("rawi", "pano", ("--representation", "raw", "--raw-size", "16x12", "--memory", "infomax",
                          "--infomax-units", "40", "--infomax-epochs", "30")),
    Case("rawz", "pano", ("--representation", "raw", "--raw-size", "16x12", "--normalise", "zscore")),
    Case("texall", "pano", ("--representation", "textons"), textons="grey", step_px=2),
    Case("texsamp", "pano", ("--representation", "textons", "--patches-per-image", "150", "--seed", "3",
                             "--memory", "infomax", "--infomax-units", "40", "--infomax-epochs", "30"),
         textons="rgb", step_px=2),
    Case("hsvp", "room", ("--representation", "hsv")),
    Case("hsvi", "pano", ("--representation", "hsv", "--memory", "infomax", "--infomax-units", "60",
                          "--infomax-epochs", "30")),
    Case("edgep", "room", ("--representation", "edges"), step_px=2),
    Case("edgei", "pano", ("--representation", "edges", "--edges-size", "11x18", "--normalise", "zscore",
                           "--memory", "infomax", "--infomax-units", "40", "--infomax-epochs", "30"), step_px=2),
    Case("raw8", "pano", ("--representation", "raw", "--raw-size", "22x12"), uint8=True),
]


@dataclass
class Export:
    case: Case
    folder: Path  # NAME_model.h, NAME_model.c, NAME_main.c
    memory: Path
    textons: Path | None


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("builds")


@pytest.fixture(scope="module")
def exports(work, photo_room_frames, panorama_frames) -> list[Export]:
    from famcli.features.textons import TextonDictionary

    routes = {"room": photo_room_frames[0], "pano": panorama_frames[0]}
    datasets = {k: _dataset(work / f"{k}-route", v) for k, v in routes.items()}
    dictionaries = {}
    for kind in ("grey", "rgb"):
        dictionaries[kind] = work / f"textons-{kind}.npz"
        TextonDictionary(n_textons=12, patch_size=5, gray=kind == "grey", patches_per_image=200, n_init=1,
                         random_state=0).fit(routes["pano"]).save(dictionaries[kind])
    made = []
    for case in CASES:
        textons = dictionaries[case.textons] if case.textons else None
        extra = ("--textons", textons) if textons else ()
        mem = work / f"{case.name}.npz"
        r = run_cli("--quiet", "build-memory", datasets[case.frames], "-o", mem, *case.args, "--crop", "centre-third",
                    *extra)
        assert r.exit_code == 0, r.stderr
        out = work / f"{case.name}-c"
        r = run_cli("--quiet", "export", "c", mem, "-o", out, "--name", case.name, *extra,
                    *(("--uint8",) if case.uint8 else ()))
        assert r.exit_code == 0, r.stderr
        if case.uint8:  # one byte per stored value, not a float
            assert "static const unsigned char STORED_[]" in (out / f"{case.name}_model.c").read_text()
        made.append(Export(case, out, mem, textons))
    return made


@pytest.fixture(scope="module")
def queries(work, photo_room_frames, panorama_frames) -> tuple[list[Path], np.ndarray]:
    """The query frames every build runs: 8 photo-room frames and 9 views of the panorama, as PPM."""
    images = np.concatenate([photo_room_frames[1], panorama_frames[1]])
    folder = work / "queries"
    folder.mkdir()
    return [_write_ppm(folder / f"q{i:02d}.ppm", img) for i, img in enumerate(images)], images


def _in_parallel(fn, items):
    with ThreadPoolExecutor(JOBS) as pool:
        return list(pool.map(fn, items))


def _compile(build: Build, export: Export, dest: Path, model_c: Path | None = None) -> tuple[Path, str]:
    """Compile an export's driver and model (or another copy of its model.c) with one build's flags: the
    program and what the compiler printed (its warnings)."""
    name = export.case.name
    dest.mkdir(parents=True, exist_ok=True)
    exe = dest / f"{name}_homing"
    compiler = CC if build.compiler == "cc" else build.compiler
    cmd = [compiler, *build.flags, *WARNINGS, "-I", str(export.folder), str(export.folder / f"{name}_main.c"),
           str(model_c or export.folder / f"{name}_model.c"), "-lm", "-o", str(exe)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, f"{build.id}, {name}: {' '.join(cmd)}\n{r.stderr}"
    return exe, r.stderr


def _run(build: Build, export: Export, exe: Path, files: list[Path]) -> bytes:
    """The driver on every query frame in one process: its stdout, as bytes."""
    cmd = [*build.emulator, str(exe), "--hfov", str(CAM.hfov_deg), "--step", str(export.case.step_px), "--vectors",
           "--candidates", *map(str, files)]
    r = subprocess.run(cmd, capture_output=True)
    assert r.returncode == 0 and not r.stderr, f"{build.id}, {export.case.name}: {r.stderr.decode(errors='replace')}"
    return r.stdout


@dataclass
class Built:
    stdout: dict[str, bytes]  # export name → the driver's stdout on every query frame
    warnings: dict[str, str]  # export name → what the compiler printed, if anything


def _build(build: Build, exports: list[Export], files: list[Path], dest: Path) -> Built:
    """Every export compiled once with the build and run on every query frame."""
    compiled = _in_parallel(lambda e: _compile(build, e, dest / e.case.name), exports)
    outs = _in_parallel(lambda pair: _run(build, pair[0], pair[1][0], files), list(zip(exports, compiled)))
    return Built({e.case.name: out for e, out in zip(exports, outs)},
                 {e.case.name: text for e, (_, text) in zip(exports, compiled) if text.strip()})


@pytest.fixture(scope="module")
def built(cc, work, exports, queries):
    """``built(build_id)``: that build's outputs, compiled and run once for the module's tests."""
    done: dict[str, Built] = {}

    def get(build_id: str) -> Built:
        if build_id not in done:
            build = BY_ID[build_id]
            _require(build)
            done[build_id] = _build(build, exports, queries[0], work / build.id)
        return done[build_id]

    return get


def _first_difference(got: bytes, want: bytes) -> str:
    for i, (g, w) in enumerate(zip(got.splitlines(), want.splitlines())):
        if g != w:
            return f"line {i + 1}:\n  got  {g[:300]!r}\n  want {w[:300]!r}"
    return f"{len(got.splitlines())} lines against {len(want.splitlines())}"


def _parse(stdout: bytes) -> dict[str, dict]:
    out: dict[str, dict] = {}
    for line in stdout.decode().splitlines():
        t = line.split()
        if t[0] == "#":
            continue
        if t[0] == "vector":
            out[t[1]]["vector"] = np.array(t[2:-2], dtype=float)
        elif t[0] == "candidates":
            out[t[1]]["candidates"] = np.array(t[2:], dtype=float)
        else:
            out[t[0]] = {"start": int(t[1]), "yaw_deg": float(t[2]), "familiarity": float(t[3])}
    return out


@pytest.fixture(scope="module")
def reference(built) -> dict[str, bytes]:
    """The reference build's stdout for every export (host cc -std=c99 -O2)."""
    return built(REFERENCE.id).stdout


def test_reference_build_chooses_pythons_windows(exports, queries, reference):
    # The reference's decisions are Python's: the same window on every frame of every model, its heading to
    # rounding, and (for the float models) every window's familiarity within 1e-4 relative.
    from famcli.homing.strategies import WindowStrategy
    from famcli.model import load_model

    files, images = queries
    for e in exports:
        got = _parse(reference[e.case.name])
        assert sorted(got) == sorted(map(str, files)), e.case.name
        model = load_model(e.memory, textons=e.textons)
        strategy = WindowStrategy(e.case.step_px)
        bounds = model.crop_bounds(CAM.width)
        x0, (starts, _) = bounds[0], strategy.windows(CAM, bounds)
        moved = 0
        for f, img in zip(files, images):
            c, want = got[str(f)], strategy.decide_image(img, CAM, model)
            where = f"{e.case.name}, {f.name}"
            assert c["start"] == starts[list(want.candidates_yaw_deg).index(want.yaw_deg)], where
            assert c["yaw_deg"] == pytest.approx(want.yaw_deg, abs=1e-9), where
            assert len(c["candidates"]) == len(starts) and len(c["vector"]) == model.memory.n_features_in_, where
            if not e.case.uint8:  # --uint8 familiarities differ from Python's float model by the quantisation
                np.testing.assert_allclose(c["candidates"], want.candidates_familiarity, rtol=1e-4, atol=1e-12,
                                           err_msg=where)
            moved += c["start"] != x0
        # the frames test the search, not only "straight on"
        assert moved >= len(files) // 3, f"{e.case.name}: {moved} of {len(files)} frames turned"


@pytest.mark.parametrize("build_id", [b.id for b in BUILDS])
def test_every_build_gives_the_reference_bytes(build_id, built, reference):
    got = built(build_id).stdout
    differ = {name: _first_difference(got[name], want) for name, want in reference.items() if got[name] != want}
    assert not differ, f"{build_id} differs from {REFERENCE.id}:\n" + "\n".join(f"{k}: {v}" for k, v in differ.items())


@pytest.mark.parametrize("build_id", [REFERENCE.id] + [b.id for b in BUILDS])
def test_every_build_compiles_without_warnings(build_id, built):
    # -Wall -Wextra, and what GCC warns of by default at -O3 (e.g. -Waggressive-loop-optimizations)
    warned = built(build_id).warnings
    assert not warned, f"{build_id} warns:\n" + "\n".join(f"{k}:\n{v[:2000]}" for k, v in warned.items())


GUARD = '#pragma GCC optimize("fp-contract=off")'


@pytest.mark.parametrize("build_id", ["host-gnu11-O2-fma-avx2", "aarch64-gnu99-O2"])
def test_without_the_contraction_guard_a_build_differs(build_id, work, exports, queries, reference):
    # The byte comparison above can fail: with the guard stripped from a copy of model.c, GCC contracts a * b + c
    # into a fused multiply-add under -mfma and on aarch64 (GNU dialects default to -ffp-contract=fast), and
    # some model's bytes change. The models are tried in order until one differs.
    build = BY_ID[build_id]
    _require(build)
    tried = []
    for e in exports:
        source = (e.folder / f"{e.case.name}_model.c").read_text()
        stripped = "".join(line for line in source.splitlines(keepends=True) if line.strip() != GUARD)
        assert len(stripped) == len(source) - len(GUARD) - 1, f"{e.case.name}_model.c has the guard once, on its own line"
        copy = work / "unguarded" / build.id / f"{e.case.name}_model.c"
        copy.parent.mkdir(parents=True, exist_ok=True)
        copy.write_text(stripped)
        got = _run(build, e, _compile(build, e, copy.parent / e.case.name, model_c=copy)[0], queries[0])
        tried.append(e.case.name)
        if got != reference[e.case.name]:
            return
    pytest.skip(f"on this machine no model's bytes changed without the guard under {build.id} (tried {tried})")


def _tiny_export(folder: Path) -> Path:
    """A raw 8×4 model of 3 random frames, exported in-process: its model.c."""
    from famcli.export import write_c_model
    from famcli.features.base import make_representation
    from famcli.memory.perfect import PerfectMemory
    from famcli.model import FamiliarityModel

    frames = np.random.default_rng(4).integers(0, 256, (3, 12, 24, 3), dtype=np.uint8)
    model = FamiliarityModel(make_representation("raw", size=(8, 4)), PerfectMemory(), crop="centre-third").fit(frames)
    write_c_model(model, folder, name="t")
    return folder / "t_model.c"


@pytest.mark.parametrize("flag", ["-ffast-math", "-Ofast"])
def test_fast_math_is_refused_with_the_templates_message(cc, tmp_path, flag):
    model_c = _tiny_export(tmp_path / "c")
    base = [cc, "-std=gnu99", "-O2", "-c", str(model_c), "-o", str(tmp_path / "t.o")]
    ok = subprocess.run(base, capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr  # the same file, the same flags, without the fast-math one: it builds
    r = subprocess.run([*base, flag], capture_output=True, text=True)
    assert r.returncode != 0
    assert "#error" in r.stderr and "needs IEEE arithmetic: compile it without -ffast-math (or -Ofast)" in r.stderr, r.stderr


# --------------------------------------------------------------------------- docs/export-c.md's autopilot module
DOC = ROOT / "docs" / "export-c.md"
C_BLOCK = re.compile(r"^```c\n(/\* ([\w.]+): .*?)^```$", re.M | re.S)

# The autopilot's side, as the test's stand-in: a camera that hands over each frame once, a guidance loop that
# records the heading offset it is given, and a main that feeds raw RGB frames (argv: width height files...).
STUB_IMPLEMENTATION = r"""
#include "autopilot.h"
#include "famcli_homing.h"
#include <stdio.h>
#include <stdlib.h>

static struct image_t frame;
static int fresh, calls;
static float offset;

struct image_t *camera_latest_frame(void)
{
    if (!fresh) return NULL;
    fresh = 0;
    return &frame;
}

void guidance_set_heading_offset_deg(float offset_deg)
{
    calls++;
    offset = offset_deg;
}

int main(int argc, char **argv)
{
    int a;
    size_t n;
    if (argc < 4) return 2;
    frame.w = (uint16_t)atoi(argv[1]);
    frame.h = (uint16_t)atoi(argv[2]);
    n = (size_t)frame.w * frame.h * 3;
    frame.buf = malloc(n);
    if (frame.buf == NULL) return 1;
    famcli_homing_init();
    for (a = 3; a < argc; a++) {
        FILE *f = fopen(argv[a], "rb");
        if (f == NULL || fread(frame.buf, 1, n, f) != n) return 1;
        fclose(f);
        calls = 0;
        fresh = 1;
        famcli_homing_periodic(); /* a new frame: one heading */
        famcli_homing_periodic(); /* no new frame: nothing */
        printf("%s %d %.9g\n", argv[a], calls, (double)offset);
    }
    free(frame.buf);
    return 0;
}
"""


def test_named_c_blocks_are_on_the_export_page_only():
    # the convention (docs/commands.md): a ```c block naming its file is compiled, and only export-c.md's are read
    pages = {page.name: [m.group(2) for m in C_BLOCK.finditer(page.read_text())] for page in DOC.parent.glob("*.md")}
    assert {k: v for k, v in pages.items() if v} == {"export-c.md": ["autopilot.h", "famcli_homing.h", "famcli_homing.c"]}
    assert C_BLOCK.search("```c\n#include <x.h>\n```\n") is None  # a fragment is not named


def test_the_documented_autopilot_module_sets_the_drivers_heading(cc, work, exports, queries):
    blocks = {m.group(2): m.group(1) for m in C_BLOCK.finditer(DOC.read_text())}
    assert sorted(blocks) == ["autopilot.h", "famcli_homing.c", "famcli_homing.h"], sorted(blocks)
    module = blocks["famcli_homing.c"]
    assert '#include "turn_model.h"' in module and "turn_window_step(" in module
    assert "malloc(" in module.split("void famcli_homing_periodic")[0]  # the work buffer: allocated in init
    assert "malloc(" not in module.split("void famcli_homing_periodic")[1]  # never per frame
    # the page's model is the worked export's, raw 22x36 perfect of the panorama, named turn
    train = work / "pano-route"
    mem = work / "turn.npz"
    assert run_cli("--quiet", "build-memory", train, "-o", mem, "--representation", "raw", "--crop",
                   "centre-third").exit_code == 0
    folder = work / "autopilot"
    folder.mkdir()
    r = run_cli("--quiet", "export", "c", mem, "-o", folder / "turn-c", "--name", "turn")
    assert r.exit_code == 0, r.stderr
    for name, text in blocks.items():
        (folder / name).write_text(text)
    (folder / "stub.c").write_text(STUB_IMPLEMENTATION)
    build = [cc, "-std=gnu99", "-O2", "-Wall", "-Wextra", "-Werror", "-I", "turn-c"]
    r = subprocess.run([*build, "famcli_homing.c", "stub.c", "turn-c/turn_model.c", "-lm", "-o", "module"], cwd=folder,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([*build, "turn-c/turn_main.c", "turn-c/turn_model.c", "-lm", "-o", "driver"], cwd=folder,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    # the same frames to both: PPM to the driver, raw RGB to the stub camera
    files, images = queries
    raw = []
    for f, img in zip(files, images):
        raw.append(folder / (f.stem + ".rgb"))
        raw[-1].write_bytes(np.ascontiguousarray(img).tobytes())
    driver = _parse(subprocess.run([str(folder / "driver"), "--hfov", str(CAM.hfov_deg), *map(str, files)],
                                   capture_output=True, check=True).stdout)
    lines = subprocess.run([str(folder / "module"), str(CAM.width), str(CAM.height), *map(str, raw)],
                           capture_output=True, text=True, check=True).stdout.splitlines()
    assert len(lines) == len(files)
    turned = 0
    for line, f in zip(lines, files):
        name, calls, offset = line.split()
        assert int(calls) == 1, line  # one heading per new frame, none without one
        # the float the module hands the autopilot is the driver's yaw_deg, rounded to float
        assert np.float32(float(offset)) == np.float32(driver[str(f)]["yaw_deg"]), (line, driver[str(f)])
        turned += driver[str(f)]["yaw_deg"] != 0.0
    assert turned >= len(files) // 3
