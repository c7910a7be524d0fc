"""Benchmark: how cost grows with the work (issue 14, part 4). Time per unit of work at each size.

- ``famcli analyze rotation`` (the command, raw pixels 32×18, perfect memory) over 25 → 100 → 400 places
  of 72 views (frames 64×36 cut from a seeded synthetic panorama; writing them is not timed);
- a perfect memory of 1k → 10k → 100k stored views (raw 16×12, d = 192): the stored views streamed in
  with ``partial_fit`` in blocks, then 1000 views scored with ``nearest``; time per (view × stored view)
  and the peak RSS of the scoring above the RSS after storing, in a fresh subprocess each;
- ``simulate_homing`` (the library behind ``famcli simulate homing``) over 10 → 50 → 200 trials with
  2 jobs, raw pixels, a 5 m route in the photo room;
- ``famcli sweep`` of 32 points (``analyze rotation``, one grid value per trained heading) on joblib
  with 2 jobs and on a 2-worker Dask ``LocalCluster`` (started once, not timed): Dask's overhead.

Growth = time per unit at the largest size ÷ at the smallest; ≤ 1.25 is read as linear (or better).

``python -m famcli.bench --only scaling [--quick] [--scale small|default|large]``: ``--quick`` or
``small`` runs a quarter of the sizes (a few minutes on a loaded 2-core machine), ``large`` four times
the default's largest sizes.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import famcli.bench as bench
from famcli.bench import BenchTable

__all__ = ["run"]

#: Time per unit at the largest size over the smallest at or below which growth reads as linear.
LINEAR = 1.25


def _sizes(quick: bool) -> dict[str, tuple[int, ...]]:
    scale = "small" if quick else getattr(bench, "SCALE", "default")
    if scale == "small":
        return {"places": (10, 40), "stored": (1000, 10_000), "trials": (4, 16), "points": 8}
    if scale == "large":
        return {"places": (25, 400, 1600), "stored": (1000, 100_000, 400_000), "trials": (10, 200, 800),
                "points": 128}
    return {"places": (25, 100, 400), "stored": (1000, 10_000, 100_000), "trials": (10, 50, 200), "points": 32}


def _panorama(seed: int = 0) -> np.ndarray:
    """A seeded synthetic equirectangular panorama (512×256 RGB): smooth noise with colour blobs."""
    import cv2

    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.integers(0, 256, (256, 512, 3), dtype=np.uint8), (0, 0), 3.0)
    blobs = cv2.resize(rng.integers(0, 256, (8, 16, 3), dtype=np.uint8), (512, 256), interpolation=cv2.INTER_CUBIC)
    return cv2.addWeighted(img, 0.5, blobs, 0.5, 0)


def _write_places(target: Path, n_places: int, size=(64, 36)) -> Path:
    from famcli.camera import Camera, PanoramaCutter
    from famcli.dataset import DatasetWriter

    camera = Camera(size[0], size[1], 90.0)
    cutter = PanoramaCutter(_panorama(), camera)
    headings = np.arange(0.0, 360.0, 5.0)
    with DatasetWriter(target, name=target.name, camera=camera) as w:
        for k in range(n_places):
            views = cutter.views(headings + 37.0 * k)  # every place turned differently
            for j, (h, img) in enumerate(zip(headings, views)):
                w.add(img, sequence=f"p{k:03d}", index=j, t=0.1 * j, x=float(k % 20), y=float(k // 20), z=1.0,
                      heading_deg=float(h), place=f"p{k:03d}")
    return target


def _cli(*args) -> None:
    from famcli.cli.runner import run_command

    run_command(["--quiet", *map(str, args)])


def _growth(per_unit: list[float]) -> tuple[str, bool]:
    g = per_unit[-1] / per_unit[0]
    return f"{g:.2f}× per unit, smallest → largest", g <= LINEAR


def _rows(table: BenchTable, what: str, unit: str, sizes, seconds, fmt, note: str = "") -> None:
    per = [t / n for t, n in zip(seconds, sizes)]
    text, linear = _growth(per)
    for n, t, p in zip(sizes, seconds, per):
        table.add(f"{what}, {n:,} {unit}", f"{t:.2f} s; {fmt(p)} per {unit.rstrip('s')}", note if n == sizes[0] else "",
                  text if n == sizes[-1] else "", f"growth ≤ {LINEAR}× (linear)" if n == sizes[-1] else "",
                  linear if n == sizes[-1] else None)


def _analysis(table: BenchTable, sizes, tmp: Path) -> None:
    warm = _write_places(tmp / "places-warm", 2)  # imports and first-call costs, not timed
    _cli("analyze", "rotation", warm, "-o", tmp / "rot-warm", "--representations", "raw", "--raw-size", "32x18")
    seconds = []
    for n in sizes:
        ds = _write_places(tmp / f"places{n}", n)
        t0 = time.perf_counter()
        _cli("analyze", "rotation", ds, "-o", tmp / f"rot{n}", "--representations", "raw", "--raw-size", "32x18")
        seconds.append(time.perf_counter() - t0)
    _rows(table, "analyze rotation (command, raw 32×18, perfect memory, 72 views per place)", "places", sizes,
          seconds, lambda p: f"{p * 1e3:.1f} ms")


_MEMORY_CHILD = r"""
import json, resource, sys, time
import numpy as np
from famcli.memory.perfect import PerfectMemory

def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key + ":"):
            return int(line.split()[1])

n, d, block = int(sys.argv[1]), 192, 4096
rng = np.random.default_rng(0)
mem = PerfectMemory()
t0 = time.perf_counter()
for a in range(0, n, block):  # the stored views arrive in blocks, as a dataset streams in
    mem.partial_fit(rng.random((min(block, n - a), d), dtype=np.float32))
t_fit = time.perf_counter() - t0
views = rng.random((1000, d), dtype=np.float32)
before = status("VmRSS")
try:  # reset the high-water mark: VmHWM is then the peak while scoring (Linux >= 4.0)
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")
    reset = True
except OSError:
    reset = False
mem.nearest(views[:10])
samples = []
for _ in range(3):
    t0 = time.perf_counter()
    mem.nearest(views)
    samples.append(time.perf_counter() - t0)
samples.sort()
peak = status("VmHWM")
from famcli.infra.blas import one_blas_thread
one = []
with one_blas_thread():  # the same scoring with BLAS held to one thread at every size
    for _ in range(3):
        t0 = time.perf_counter()
        mem.nearest(views)
        one.append(time.perf_counter() - t0)
one.sort()
print(json.dumps({"fit_s": t_fit, "score_s": samples[1], "one_s": one[1], "before_kb": before, "peak_kb": peak,
                  "reset": reset, "stored_bytes": int(mem._raw.nbytes + mem._centred.nbytes)}))
"""


def _memory(table: BenchTable, sizes) -> None:
    rows = []
    for n in sizes:
        out = subprocess.run([sys.executable, "-c", _MEMORY_CHILD, str(n)], capture_output=True, text=True, check=True)
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
    per = [r["score_s"] / (1000 * n) for r, n in zip(rows, sizes)]
    per1 = [r["one_s"] / (1000 * n) for r, n in zip(rows, sizes)]
    text, linear = _growth(per)
    text1 = _growth(per1)[0].split(" per")[0]
    extra = [(r["peak_kb"] - r["before_kb"]) / 1024 for r in rows]
    for n, r, p, p1, mb in zip(sizes, rows, per, per1, extra):
        last = n == sizes[-1]
        table.add(f"PerfectMemory, 1000 views scored (nearest) against {n:,} stored (raw 16×12, d = 192)",
                  f"{r['score_s'] * 1e3:.1f} ms; {p * 1e9:.2f} ns per view pair",
                  f"stored in {r['fit_s']:.2f} s (partial_fit, blocks of 4096); buffers {r['stored_bytes'] / 2**20:.0f} MB; "
                  f"scoring peak +{mb:.0f} MB over the RSS after storing; on one BLAS thread "
                  f"{r['one_s'] * 1e3:.1f} ms ({p1 * 1e9:.2f} ns per view pair)",
                  f"{text} ({text1} on one BLAS thread)" if last else "",
                  f"growth ≤ {LINEAR}×; scoring peak bounded" if last else "",
                  (linear and max(extra) < 64) if last else None)
    if not all(r["reset"] for r in rows):
        table.notes.append("the RSS high-water mark could not be reset: the scoring peaks include storing")
    table.notes.append("PerfectMemory.nearest scores blocks of views against blocks of 8192 stored views into one "
                       "buffer of at most 8 M float32 values (32 MB), whatever the number of stored views: never all "
                       "scores at once. "
                       "The stored vectors (raw and centred, float32, buffers that grow geometrically) are the "
                       "memory itself and grow linearly.")


def _homing(table: BenchTable, sizes) -> None:
    from famcli.camera import Camera
    from famcli.homing.experiment import simulate_homing
    from famcli.homing.strategies import WindowStrategy
    from famcli.homing.trial import HomingParams, TrainingRoute
    from famcli.model import ModelSpec
    from famcli.routes import make_route
    from famcli.worlds import PhotoRoom

    room = PhotoRoom(seed=0)
    route = TrainingRoute.from_route(make_route("straight", length_m=5.0, spacing_m=0.25, start_m=(-2.5, 0.0),
                                                heading_deg=0.0, seed=0, bounds=room.bounds()))
    cam = Camera(64, 36, 90.0)
    seconds, steps = [], []
    for n in (2, *sizes):  # the first (2 trials, not timed) starts the worker processes
        t0 = time.perf_counter()
        res = simulate_homing(room, route, cam, [ModelSpec("raw", "perfect", crop="centre-third")], WindowStrategy(),
                              HomingParams(noise_deg=5.0, stop_radius_m=0.5), rate=5.0, n_trials=n, seed=0, jobs=2)
        seconds.append(time.perf_counter() - t0)
        steps.append(int(res.trials["steps"].sum()))
    seconds, steps = seconds[1:], steps[1:]
    _rows(table, "simulate homing (library, raw 64×36, window strategy, 5 m route, 2 jobs, training included)",
          "trials", sizes, seconds, lambda p: f"{p * 1e3:.0f} ms")
    table.notes.append("homing steps flown: " + ", ".join(f"{n} trials → {s:,} steps ({s / n:.0f} per trial)"
                                                          for n, s in zip(sizes, steps))
                       + "; per-trial time also follows the steps each trial flies")


def _sweep(table: BenchTable, n_points: int, tmp: Path, repeat: int) -> None:
    import distributed

    ds = _write_places(tmp / "sweep-places", 6, size=(48, 36))
    headings = ",".join(f"{360.0 * k / n_points:g}" for k in range(n_points))
    command = ["--", "analyze", "rotation", ds, "--representations", "raw", "--raw-size", "16x12"]
    k = [0]

    def local(grid=headings):
        k[0] += 1
        _cli("sweep", "-o", tmp / f"sw-local{k[0]}", "--param", f"trained-heading={grid}", "--jobs", "2", *command)

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", processes=True,
                                  dashboard_address=None) as cluster:
        address = cluster.scheduler_address

        def dask(grid=headings):
            k[0] += 1
            _cli("sweep", "-o", tmp / f"sw-dask{k[0]}", "--param", f"trained-heading={grid}", "--scheduler",
                 address, *command)

        local("0,90"), dask("0,90")  # warm-up (2 points): worker imports, file cache
        t_local, t_dask = bench.alternating_medians([local, dask], repeat=repeat, warmup=0)
    overhead = t_dask / t_local - 1.0
    table.add(f"famcli sweep, {n_points} points of analyze rotation (6 places × 72 views of 48×36, raw 16×12)",
              f"Dask LocalCluster, 2 workers: {t_dask:.2f} s ({t_dask / n_points * 1e3:.0f} ms per point)",
              f"joblib, --jobs 2: {t_local:.2f} s ({t_local / n_points * 1e3:.0f} ms per point)",
              f"Dask overhead {overhead * 100:+.0f} %", "≤ 15 %", overhead <= 0.15)


def run(quick: bool = False, data_dir: Path | None = None) -> BenchTable:
    sizes = _sizes(quick)
    table = BenchTable("cost as the work grows (famcli/bench/bench_scaling.py)")
    load0 = os.getloadavg()[0]
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="famcli-bench-scaling-") as tmp:
        tmp = Path(tmp)
        _analysis(table, sizes["places"], tmp)
        _memory(table, sizes["stored"])
        _homing(table, sizes["trials"])
        _sweep(table, sizes["points"], tmp, repeat=1 if quick else 3)
    table.notes.append(f"one run per size (the sweep: medians of {1 if quick else 3} alternating runs); "
                       f"1-minute load average {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end "
                       f"({os.cpu_count()} CPUs); this section took {time.perf_counter() - t_start:.0f} s")
    return table


if __name__ == "__main__":
    print(run(quick="--quick" in sys.argv).markdown())
