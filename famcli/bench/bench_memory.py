"""Benchmark: memories and rotation scans against straightforward references (one run, medians).

``python -m famcli.bench --only memory [--quick]``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from famcli.bench import BenchTable, alternating_medians, median_seconds
from famcli.memory.infomax import Infomax, infomax_init_weights, infomax_update
from famcli.infra.blas import one_blas_thread as _one_blas_thread
from famcli.memory.perfect import PerfectMemory
from famcli.memory.rotation import RotationScanner

__all__ = ["run"]

# BoB robotics' C++ PerfectMemory (its default MAD, 2 threads), ms per test view, as measured by the filer of
# issue 14 on a 2-core machine of this kind (BoB is not installed here; cited, never re-measured).
_BOB_MAD_MS = {(180, 25, 1000): 60.6, (180, 25, 100): 5.33, (90, 17, 1000): 17.6}


def _ms(t: float) -> str:
    return f"{t * 1e3:.2f} ms"


def _perfect(table: BenchTable, quick: bool) -> None:
    rng = np.random.default_rng(0)
    stored = rng.random((1000, 64 * 36), dtype=np.float32)
    views = rng.random((72, 64 * 36), dtype=np.float32)
    mem = PerfectMemory().fit(stored)

    def loop():
        out = np.empty(len(views))
        for a, x in enumerate(views):
            out[a] = -min(np.sum((x - v) ** 2) for v in stored)
        return out

    assert np.allclose(loop(), mem.score_samples(views), rtol=1e-4)
    t = median_seconds(lambda: mem.nearest(views), repeat=7 if quick else 15, min_time_s=0.05)
    t_ref = median_seconds(loop, repeat=1 if quick else 3, warmup=0)
    t_floor = median_seconds(lambda: views @ stored.T, repeat=7 if quick else 15, min_time_s=0.05)
    with _one_blas_thread():
        t_floor1 = median_seconds(lambda: views @ stored.T, repeat=7 if quick else 15, min_time_s=0.05)
    table.add("PerfectMemory: 72 views of 64×36 vs 1000 stored (nearest + score)", _ms(t),
              f"{_ms(t_ref)} (Python loop over stored, np.sum((x-v)**2))", f"{t_ref / t:.0f}× faster", "≤ 5 ms", t <= 5e-3)
    table.add("  … beside the matrix-product floor ((72×2304)·(2304×1000) float32), one BLAS thread as famcli uses "
              "for a product this small", _ms(t), _ms(t_floor1), f"{t / t_floor1:.1f}× the floor", "", None)
    table.add("  … the same product with the default BLAS threads", "", _ms(t_floor), "", "", None)


def _rotation(table: BenchTable, quick: bool) -> None:
    for w, h, n in ((180, 25, 1000), (90, 17, 100), (90, 17, 1000)):
        rng = np.random.default_rng(1)
        stored = rng.random((n, h, w), dtype=np.float32)
        view = rng.random((h, w), dtype=np.float32)
        scanner = RotationScanner(stored)
        flat = stored.reshape(n, -1)

        def naive():  # roll the view once per shift, compare with every stored panorama
            out = np.empty((n, w), dtype=np.float32)
            for k in range(w):
                d = flat - np.roll(view, k, axis=1).reshape(1, -1)
                out[:, k] = np.einsum("ij,ij->i", d, d)
            return out

        assert np.allclose(naive(), scanner.scan(view), rtol=1e-3, atol=1e-2)
        t, t_naive = alternating_medians([lambda: scanner.scan(view), naive], repeat=1 if quick else 3,
                                         min_time_s=0.05)
        target = "≤ 6 ms" if (w, h, n) == (180, 25, 1000) else ""
        table.add(f"rotation scan SSD, {w}×{h} vs {n} stored, all {w} rotations (FFT, stored spectra kept)", _ms(t),
                  f"{_ms(t_naive)} (np.roll loop)", f"{t_naive / t:.0f}× the roll loop", target,
                  (t <= 6e-3) if target else None)
        if (w, h, n) == (180, 25, 1000):
            t_fit = median_seconds(lambda: RotationScanner(stored).scan(view), repeat=3 if quick else 7)
            table.add("  … storing 1000 panoramas of 180×25 and their spectra, then one scan (once per memory)",
                      _ms(t_fit), "", "", "", None)
    _mad(table, quick)


def _mad(table: BenchTable, quick: bool) -> None:
    """MAD rotation scans of 8-bit panoramas (raw pixels k/255) against today's and an integer reference."""
    import cv2

    targets = {(180, 25, 1000): ("≥ 15× the float reference", lambda t, ref: ref / t >= 15),
               (90, 17, 100): ("≤ 6 ms", lambda t, ref: t <= 6e-3)}
    cases = ((180, 25, 1000), (180, 25, 100), (90, 17, 100), (90, 17, 1000))
    for w, h, n in cases:
        rng = np.random.default_rng(5)
        levels = rng.integers(0, 256, (n, h, w), dtype=np.uint8)
        view_u8 = rng.integers(0, 256, (h, w), dtype=np.uint8)
        stored = levels.astype(np.float32) / np.float32(255.0)  # as the raw representation encodes pixels
        view = view_u8.astype(np.float32) / np.float32(255.0)
        scanner = RotationScanner(stored)
        one = RotationScanner(stored, n_threads=1)
        flat = stored.reshape(n, -1)
        flat16 = levels.reshape(n, -1).astype(np.int16)
        n_px = h * w

        def float_reference():  # famcli's MAD scan before issue 14: float32, one np.roll per shift
            out = np.empty((n, w))
            for k in range(w):
                out[:, k] = np.abs(flat - np.roll(view, k, axis=1).reshape(1, n_px)).sum(axis=1) / n_px
            return out

        def int_reference():  # the same loop on int16 levels: exact integer sums
            out = np.empty((n, w), dtype=np.int64)
            for k in range(w):
                out[:, k] = np.abs(flat16 - np.roll(view_u8, k, axis=1).reshape(1, n_px).astype(np.int16)).sum(axis=1)
            return out

        sad = int_reference()
        fast = scanner.scan(view, "mad")
        assert np.array_equal(scanner.sad_levels(view_u8), sad) and np.array_equal(fast, sad / (255.0 * n_px))
        assert np.argmin(fast) == np.argmin(sad) == np.argmin(float_reference())
        big = (w, h, n) == (180, 25, 1000)
        repeat = 3 if quick or big else 5
        t, t1, t_float, t_int = alternating_medians(
            [lambda: scanner.scan(view, "mad"), lambda: one.scan(view, "mad"), float_reference, int_reference],
            repeat=repeat, min_time_s=0.02)
        target, met = targets.get((w, h, n), ("", None))
        bob = _BOB_MAD_MS.get((w, h, n))
        table.add(f"rotation scan MAD, {w}×{h} vs {n} stored, 8-bit (exact integer sums; "
                  f"{cv2.getNumThreads()} threads)", _ms(t),
                  f"{_ms(t_float)} (float32 np.roll loop, famcli before issue 14); {_ms(t_int)} (int16 np.roll loop)"
                  + (f"; BoB C++ {bob} ms (cited)" if bob else ""),
                  f"{t_float / t:.0f}× the float loop, {t_int / t:.0f}× the int16 loop"
                  + (f"; {t * 1e3 / bob:.2f}× BoB's time" if bob else ""),
                  target, met(t, t_float) if met else None)
        table.add("  … the same on one thread", _ms(t1), "", f"{t1 / t:.2f}× the threaded time", "", None)

def _infomax(table: BenchTable, quick: bool) -> None:
    rng = np.random.default_rng(2)
    X = rng.random((200, 192))
    epochs = 50 if quick else 500
    mem = Infomax(n_novelty=200, epochs=epochs, learning_rate=1e-3)
    t0 = time.perf_counter()
    mem.fit(X)
    t = time.perf_counter() - t0
    # The reference: eq. 4 as written (allocating numpy), on the same standardised inputs.
    Xs = (X - X.mean()) / X.std()
    ref_epochs = 5 if quick else 20
    W = infomax_init_weights(200, 192, 0)
    t0 = time.perf_counter()
    for x in Xs:
        for _ in range(ref_epochs):
            W = infomax_update(W, x, 1e-3)
    t_ref = (time.perf_counter() - t0) * epochs / ref_epochs
    full = t * 500 / epochs
    table.add(f"Infomax training: 200 samples × {epochs} epochs, N=192, M=200", f"{t:.2f} s"
              + ("" if epochs == 500 else f" (×{500 // epochs} → {full:.1f} s for 500)"),
              f"{t_ref:.2f} s (eq. 4 in plain numpy; timed on {ref_epochs} epochs, scaled)",
              f"{t_ref / t:.1f}× faster", "< 10 s for 500 epochs", full < 10)
    Q = rng.random((10000, 192))
    ts = median_seconds(lambda: mem.score_samples(Q), repeat=5 if quick else 11)
    t_one = median_seconds(lambda: [mem.score_samples(q[None]) for q in Q[:200]], repeat=3) / 200
    table.add("Infomax scoring, batches of 10,000 views (N=192, M=200)", f"{10000 / ts:,.0f} views/s",
              f"{1 / t_one:,.0f} views/s (one call per view)", f"{t_one * 10000 / ts:.0f}×", "≥ 10,000 views/s",
              10000 / ts >= 10000)


_BOB_INFOMAX_SCAN_MS = {(16, 12): 0.041, (90, 17): 12.6}  # issue 14, cited (see _BOB_MAD_MS)


def _infomax_rotation(table: BenchTable, quick: bool) -> None:
    """Infomax rotation scans (every column rotation of a view) against np.roll + score_samples per shift.

    famcli's path is chosen by width (DFTs as matrix products up to ``MATRIX_DFT_MAX_WIDTH_PX``, FFTs
    above); the other path is timed beside it.
    """
    from famcli.memory.infomax import MATRIX_DFT_MAX_WIDTH_PX
    from famcli.memory.rotation import roll_indices

    for w, h in ((16, 12), (90, 17)):
        rng = np.random.default_rng(3)
        n_px = w * h
        mem = Infomax(n_novelty=200, epochs=2, learning_rate=1e-3).fit(rng.random((200, n_px)))  # M = 200
        views = rng.random((100, n_px))
        idx = roll_indices(h, w)
        WT = np.ascontiguousarray(mem.weights_.T, dtype=np.float32)
        matrix = w <= MATRIX_DFT_MAX_WIDTH_PX
        path, other_path = ("DFT matrices", "FFT") if matrix else ("FFT", "DFT matrices")
        checked = mem._check_X(views)
        other = (lambda: mem._scan_fft(checked, h, w)) if matrix else (lambda: mem._scan_dft_matrices(checked, h, w))

        def roll_reference(v=views[0]):  # np.roll + score_samples per shift (famcli before issue 14)
            q = v.reshape(h, w)
            return np.array([mem.score_samples(np.roll(q, k, axis=1).reshape(1, -1))[0] for k in range(w)])

        def gather_reference():  # the suggestion: one column-index gather + one float32 product
            with _one_blas_thread():
                R = np.take(mem._standardized(views).astype(np.float32), idx, axis=1).reshape(-1, n_px)
                return -np.abs(R @ WT).sum(axis=1, dtype=np.float64).reshape(len(views), w)

        F = mem.score_rotations(views, w)
        assert np.allclose(F[0], roll_reference(), rtol=1e-5) and np.allclose(F, gather_reference(), rtol=1e-5)
        assert np.allclose(F, other(), rtol=1e-5)
        batch, one = (lambda: mem.score_rotations(views, w)), (lambda: mem.score_rotations(views[:1], w))
        t_batch, t_one, t_other, t_gather, t_roll = alternating_medians(
            [batch, one, other, gather_reference, roll_reference], repeat=3 if quick else 7, min_time_s=0.05)
        c_batch, c_one = alternating_medians([batch, one], repeat=3 if quick else 7, min_time_s=0.05,
                                             clock=time.process_time)
        n = len(views)
        per, per_gather, per_other = t_batch / n, t_gather / n, t_other / n
        limit = 0.05e-3 if (w, h) == (16, 12) else 3e-3
        bob = _BOB_INFOMAX_SCAN_MS[(w, h)]
        table.add(f"Infomax rotation scan, {w}×{h}, M=200, all {w} rotations ({path}; per view, batch of {n}; "
                  f"CPU {c_batch / n * 1e3:.4f} ms)",
                  f"{per * 1e3:.4f} ms", f"{t_roll * 1e3:.3f} ms (np.roll + score_samples per shift); "
                  f"{per_other * 1e3:.4f} ms (the {other_path} path, per view); "
                  f"{per_gather * 1e3:.4f} ms (gather + one float32 product, per view); BoB C++ {bob} ms (cited)",
                  f"{t_roll / per:.0f}× the roll loop, {per_other / per:.2f}× the {other_path} path, "
                  f"{per_gather / per:.1f}× the gather; {per * 1e3 / bob:.2f}× BoB's time",
                  f"≤ {limit * 1e3:g} ms", per <= limit)
        table.add(f"  … one view per call (CPU {c_one * 1e3:.4f} ms)", f"{t_one * 1e3:.4f} ms", "",
                  f"{t_roll / t_one:.0f}× the roll loop", "", None)
    table.notes.append("Infomax scans: wall-clock medians judge the targets; 'CPU' is the median process CPU "
                       "time (time.process_time) of the same call, which other jobs on the machine affect less.")


def _mb(table: BenchTable, quick: bool) -> None:
    """The mushroom body (paper defaults: 20,000 KCs of 10 inputs, 1 % active) against Infomax (M = 200) on the
    same inputs, and against a plain reference (a dense 0/1 connectivity matrix, one product, a stable sort)."""
    from famcli.memory.mushroom_body import MushroomBody

    for w, h in ((36, 10), (16, 12)):
        rng = np.random.default_rng(5)
        d = w * h
        train, step = rng.random((60, d)).astype(np.float32), rng.random((43, d)).astype(np.float32)
        im = Infomax(n_novelty=200, epochs=2).fit(train)
        for coding in ("threshold", "top-k"):
            mb = MushroomBody(coding=coding).fit(train)
            dense = np.zeros((mb.n_kcs, d))
            np.put_along_axis(dense, mb.wiring_.astype(np.intp), 1.0, axis=1)

            def reference(mb=mb, dense=dense, coding=coding):  # the model as written, on the 43 views
                A = step.astype(np.float64) @ dense.T
                if coding == "threshold":
                    on = A > mb.threshold_
                else:
                    order = np.argsort(-A, axis=1, kind="stable")[:, : mb.n_active]
                    on = np.zeros(A.shape, dtype=bool)
                    np.put_along_axis(on, order, True, axis=1)
                return -(on @ mb.weights_)

            assert np.array_equal(reference(), mb.score_samples(step))
            views = step[:10]
            t_mb, t_im, t_ref, s_mb, s_im = alternating_medians(
                [lambda: mb.score_samples(step), lambda: im.score_samples(step), reference,
                 lambda: mb.score_rotations(views, w), lambda: im.score_rotations(views, w)],
                repeat=3 if quick else 7, min_time_s=0.05)
            table.add(f"mb ({coding}) window step: 43 views of {w}×{h}, 20,000 KCs", _ms(t_mb),
                      f"Infomax M=200 {_ms(t_im)}; the plain reference {_ms(t_ref)}",
                      f"{t_mb / t_im:.0f}× Infomax, {t_ref / t_mb:.1f}× faster than the reference",
                      "≤ Infomax", t_mb <= t_im)
            table.add(f"mb ({coding}) rotation scan: 10 views × {w} rotations", _ms(s_mb),
                      f"Infomax M=200 {_ms(s_im)}", f"{s_mb / s_im:.0f}× Infomax", "≤ Infomax", s_mb <= s_im)
    table.notes.append("mb against Infomax: a view costs the mushroom body 200,000 additions (20,000 KCs × 10 inputs) "
                       "and a selection over 20,000 activations, Infomax 200 × N multiply-adds in BLAS; a rotation "
                       "scan repeats the mushroom body's work per rotation, where Infomax's is one FFT product.")


_RSS_CHILD = r"""
import json, resource, sys, numpy as np
from famcli.features.raw import RawPixels
from famcli.infra.blas import one_blas_thread as _one_blas_thread
from famcli.memory.perfect import PerfectMemory
n, chunk = int(sys.argv[1]), 256
rep = RawPixels(size=(16, 12))
rng = np.random.default_rng(0)
base = rng.integers(0, 256, (chunk, 48, 64, 3), dtype=np.uint8)
def frames():  # 48x64 RGB frames made on the fly, never all in memory
    for i in range(n):
        yield np.roll(base[i % chunk], i % 64, axis=1)
mem, batch = PerfectMemory(), []
def flush():
    global batch
    mem.partial_fit(rep.encode(np.stack(batch))) if batch else None
    batch = []
for f in frames():
    batch.append(f)
    if len(batch) == chunk:
        flush()
flush()
print(json.dumps({"n": mem.n_stored, "maxrss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
"""


def _rss(table: BenchTable, quick: bool) -> None:
    sizes = (1000, 10000) if quick else (10000, 100000)
    rows = {}
    for n in sizes:
        out = subprocess.run([sys.executable, "-c", _RSS_CHILD, str(n)], capture_output=True, text=True, check=True)
        rows[n] = json.loads(out.stdout)
    base = rows[sizes[0]]["maxrss_kb"] / 1024
    for n in sizes:
        mb = rows[n]["maxrss_kb"] / 1024
        frames_mb = n * 48 * 64 * 3 / 2**20
        vec_mb = n * 192 * 4 / 2**20
        table.add(f"streaming raw 16×12 encode of {n:,} frames of 64×48 into a PerfectMemory (chunks of 256)",
                  f"peak RSS {mb:.0f} MB", f"all frames at once would hold {frames_mb:,.0f} MB of pixels",
                  f"+{mb - base:.0f} MB vs {sizes[0]:,}; stored vectors {vec_mb:.0f} MB", "bounded", None)
    table.notes.append("Peak RSS: resource.getrusage(RUSAGE_SELF).ru_maxrss of a fresh subprocess that generates the frames "
                       "on the fly (no files), encodes them in chunks of 256 and appends the vectors to a PerfectMemory; "
                       "growth beyond the baseline is the stored vectors (kept raw and centred, in buffers that grow "
                       "geometrically); the frames themselves never accumulate.")


def run(quick: bool = False, data_dir: Path | None = None) -> BenchTable:
    """Measure every case; ``quick`` shortens the slow references and the Infomax epochs."""
    table = BenchTable("memories and rotation scans (famcli/bench/bench_memory.py)")
    load0 = os.getloadavg()[0]
    _perfect(table, quick)
    _rotation(table, quick)
    _infomax(table, quick)
    _infomax_rotation(table, quick)
    _mb(table, quick)
    _rss(table, quick)
    table.notes.append(f"1-minute load average {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end "
                       f"({os.cpu_count()} CPUs): other work on the machine slows every column alike.")
    table.notes.append("Medians of alternating runs (famcli, reference, famcli, …) in one process on this machine "
                       "(shared 2-core VM). BoB figures are cited from issue 14 (measured there by its filer with BoB "
                       "built from source, 2 threads); BoB is not installed here.")
    return table


if __name__ == "__main__":
    print(run(quick="--quick" in sys.argv).markdown())
