"""``famcli export c``: one window-strategy step in the exported C, against Python and against the floor.

Memories of 200 views (64×36 and the thesis's 240×160 views of ``lebombo_1k.hdr`` every 1.8°, when the
real-data folder is present, else a seeded random panorama), every representation × memory at both
frame sizes: raw at famcli's default size with a perfect memory, raw 16×12 with Infomax (200 units),
and textons (K = 50, 5×5, all patches), HSV (25 + 25 bins) and edges with each memory; textons of
2000 sampled patches (perfect) at 240×160 only, since a 64×36 window has only 576.
Python: :meth:`famcli.homing.strategies.WindowStrategy.decide_image` (what ``simulate homing`` runs); C:
``PREFIX_window_step`` of the export, compiled with ``cc -std=c99 -O2`` and timed by the reference
driver (``--repeat``), C and Python in turn on each frame; processor time per step, medians over the
frames. The floor is the step's multiply-adds (:func:`_step_macs`) at this machine's single-thread
float32 rate (:func:`float32_mac_rate`), measured in the same run. Model bytes are those of the exported
arrays (float32; ``--uint8`` a quarter); the work buffer's bytes are the header's ``PREFIX_WORK_BYTES``.
"""

from __future__ import annotations

import os
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from famcli.bench import BenchTable
from famcli.bench.bench_panorama import load_panorama

__all__ = ["run", "models"]

N_VIEWS = 200
MB = 1 << 20


def models(pano: np.ndarray, quick: bool = False):
    """(label, model, query frames, camera, C repeats) of the benchmark, each fitted on 200 views of the panorama.

    Every representation × memory at 64×36 and at the thesis's 240×160 frames (``quick``: 64×36 and the
    240×160 raw, HSV and edges cases).
    """
    from famcli.camera import Camera, PanoramaCutter
    from famcli.features.textons import TextonDictionary
    from famcli.model import ModelSpec, build_model

    crop = "centre-third"
    cams = {"64×36": (Camera(64, 36, 90.0), 4, 24, 50), "240×160": (Camera(240, 160, 90.0), 2, 8, 5)}
    frames, dictionaries = {}, {}
    for size, (cam, supersample, n_query, _) in cams.items():
        cutter = PanoramaCutter(pano, cam, supersample=supersample)
        train = cutter.views(np.arange(N_VIEWS) * 360.0 / N_VIEWS)
        frames[size] = (train, cutter.views(np.arange(n_query) * 360.0 / n_query + 4.0))
        c0, c1 = (21, 43) if size == "64×36" else (80, 160)  # the centre third (famcli.features.crop)
        dictionaries[size] = TextonDictionary(n_textons=50, patch_size=5, patches_per_image=500, n_init=1,
                                              random_state=0).fit(train[:, :, c0:c1])
    infomax = {"epochs": 50}
    cases = [("raw", "perfect", {}), ("raw 16×12", "infomax", {"size": (16, 12)}), ("textons (all patches)", "perfect", {}),
             ("textons (all patches)", "infomax", {}), ("textons (2000 sampled patches)", "perfect", {"patches_per_image": 2000}),
             ("HSV", "perfect", {}), ("HSV", "infomax", {}), ("edges", "perfect", {}), ("edges", "infomax", {})]
    out = []
    for size, (cam, _, _, repeat) in cams.items():
        for label, memory, params in cases:
            sampled = "sampled" in label
            if (sampled and size == "64×36") or (quick and size == "240×160" and label.startswith("textons")):
                continue  # 2000 samples need more than a 64×36 window's 576 patches
            kind = label.split()[0].lower()
            spec = ModelSpec(kind, memory, crop=crop, representation_params=params,
                             memory_params=infomax if memory == "infomax" else {})
            model = build_model(spec, textons=dictionaries[size] if kind == "textons" else None)
            model.fit(frames[size][0])
            out.append((f"{label}, {memory}, {size}", model, frames[size][1], cam, repeat))
    return out


def _step_macs(model, cam) -> tuple[int, str]:
    """The multiply-adds of one window step, by the rule the docs state (docs/export-c.md)."""
    from famcli.homing.strategies import WindowStrategy

    x0, x1 = model.crop_bounds(cam.width)
    n_windows = len(WindowStrategy(1).windows(cam, (x0, x1))[0])
    ww, h, rep, mem = x1 - x0, cam.height, model.representation, model.memory
    d = mem.n_features_in_
    memory = n_windows * d * (mem.n_stored if mem.kind == "perfect" else mem.n_novelty)
    if rep.name in ("raw", "edges"):
        encode = n_windows * ww * h  # one weight per source pixel of each window's area resize
    elif rep.name == "textons":
        p = rep.dictionary.patch_size
        encode = (cam.width - p + 1) * (h - p + 1) * rep.dictionary.n_textons * p * p * (1 if rep.dictionary.gray else 3)
    else:
        encode = cam.width * h  # HSV: one operation per pixel, once per frame
    return memory + encode, f"{n_windows} windows"


def _work_bytes(header: str, width: int, height: int) -> int:
    """The value of the header's PREFIX_WORK_BYTES(width, height)."""
    import re

    expr = next(l for l in header.splitlines() if l.startswith("#define") and "_WORK_BYTES(width, height)" in l)
    expr = expr.split("(width, height)", 1)[1]
    expr = re.sub(r"(\d+)u\b", r"\1", expr.replace("(size_t)", "")).replace("(width)", str(width)).replace("(height)", str(height))
    return int(eval(expr, {"__builtins__": {}}))  # the header's own arithmetic: integers, + and *


def float32_mac_rate(quick: bool = False) -> float:
    """This machine's single-thread float32 multiply-add rate (MAC/s): a 256×256 by 256×256 product, one BLAS thread."""
    from famcli.bench import median_seconds
    from famcli.infra.blas import one_blas_thread

    a = np.random.default_rng(0).random((256, 256), dtype=np.float32)
    out = np.empty_like(a)
    with one_blas_thread():
        t = median_seconds(lambda: np.matmul(a, a, out=out), repeat=5 if quick else 15, min_time_s=0.05)
    return 256 ** 3 / t


def rate_note(rates: list[float]) -> str:
    """How each case's floor rate was chosen: the larger of the measurements just before and just after it."""
    return (f"measured before the first case and after each, {min(rates) / 1e9:.1f}–{max(rates) / 1e9:.1f} G "
            "multiply-adds/s in this run; each case's floor takes the larger of the two measurements beside it, "
            "because this shared machine's speed moves between runs and within one")


def _python_step_s(strategy, model, frame, cam) -> float:
    strategy.decide_image(frame, cam, model)  # warm-up (caches)
    t0 = time.process_time()
    for _ in range(3):
        strategy.decide_image(frame, cam, model)
    return (time.process_time() - t0) / 3


def _step_s(model, frames, cam, folder: Path, cc: str, repeat: int = 50) -> tuple[float, float, int, int]:
    """Median C and Python step times (s) over the frames, timed frame by frame in turn; the C's data and work bytes."""
    from famcli.export import c_sources
    from famcli.homing.strategies import WindowStrategy

    name = "bench"
    sources = c_sources(model, name=name)
    for fname, text in sources.items():
        (folder / fname).write_text(text)
    subprocess.run([cc, "-std=c99", "-O2", f"{name}_main.c", f"{name}_model.c", "-lm", "-o", "bench_homing"],
                   cwd=folder, check=True, capture_output=True)
    strategy = WindowStrategy(1)
    c_times, py_times = [], []
    for i, f in enumerate(frames):  # C then Python on each frame: both see the same drift of the load
        p = folder / f"q{i:02d}.ppm"
        p.write_bytes(b"P6\n%d %d\n255\n" % (f.shape[1], f.shape[0]) + np.ascontiguousarray(f).tobytes())
        out = subprocess.run([str(folder / "bench_homing"), "--repeat", str(repeat), str(p)], capture_output=True,
                             text=True, check=True).stdout
        c_times += [float(line.split()[2]) / 1e3 for line in out.splitlines() if line.startswith("time ")]
        py_times.append(_python_step_s(strategy, model, f, cam))
    data_bytes = int(next(l for l in sources[f"{name}_model.c"].splitlines() if "model data:" in l)
                     .split("model data:")[1].split("bytes")[0].replace(",", ""))
    work = _work_bytes(sources[f"{name}_model.h"], cam.width, cam.height)
    return statistics.median(c_times), statistics.median(py_times), data_bytes, work


def run(quick: bool = False, data_dir: Path | None = None) -> BenchTable:
    pano, origin = load_panorama(data_dir)
    table = BenchTable(f"famcli export c: one window step, C against Python and against the floor (memories of "
                       f"{N_VIEWS} views of {origin})")
    cc = shutil.which("cc")
    if cc is None:
        table.notes.append("no C compiler (cc) on PATH: nothing measured")
        return table
    rates = [float32_mac_rate(quick)]
    cases = models(pano, quick)
    measured = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, (label, model, query, cam, repeat) in enumerate(cases):
            frames = query[:4] if quick else query
            folder = Path(tmp) / f"case{i}"
            folder.mkdir(exist_ok=True)
            measured.append((label, model, cam, *_step_s(model, frames, cam, folder, cc, repeat)))
            rates.append(float32_mac_rate(quick=True))
    sizes: list[str] = []
    for i, (label, model, cam, c_s, py_s, nbytes, work) in enumerate(measured):
        macs, windows = _step_macs(model, cam)
        floor = macs / max(rates[i], rates[i + 1])  # the rate measured beside this case
        table.add(label, f"C {1e3 * c_s:.3g} ms/step", f"Python {1e3 * py_s:.3g} ms/step",
                  f"C ÷ Python {c_s / py_s:.2f}; C ÷ floor {c_s / floor:.1f}; Python ÷ floor {py_s / floor:.1f}",
                  "C ≤ Python, C ≤ 3× floor", c_s <= py_s and c_s <= 3 * floor)
        sizes.append(f"{label}: {windows}, floor {1e3 * floor:.3g} ms ({macs:,} multiply-adds); model data "
                     f"{nbytes:,} bytes (float32), work buffer {work:,} bytes")
    table.notes += sizes
    table.notes.append(f"floor: the step's multiply-adds at this machine's single-thread float32 rate (a 256×256 by "
                       f"256×256 sgemm, one BLAS thread; {rate_note(rates)}); "
                       f"multiply-adds: windows × values × stored views (or units), plus the encoding "
                       f"(raw, edges: windows × window pixels; textons: frame patches × K × patch values; HSV: pixels)")
    table.notes.append(f"processor time per step, medians over {4 if quick else 24} frames (8 at 240×160); "
                       f"C: cc -std=c99 -O2 ({cases[0][4]} steps per frame; 5 at 240×160), Python: 3 steps per frame "
                       f"after one, C and Python in turn frame by frame; {os.cpu_count()} CPUs shared")
    return table
