"""The Python window step against its floor, on 1 and on 2 threads (issue 28).

Every representation × memory of :func:`famcli.bench.bench_export.models` (memories of 200 views at 64×36 and
at the thesis's 240×160 frames): the wall time of ``WindowStrategy.decide_image`` per frame, with every pool
of the process on 1 thread and on 2 (threadpoolctl's BLAS and OpenMP copies and OpenCV's pool; the two
settings alternate, so both see the same drift of the load; switching is not timed). The floor is the step's multiply-adds
(:func:`famcli.bench.bench_export._step_macs`, the rule docs/export-c.md states) at this machine's
single-thread float32 rate (:func:`famcli.bench.bench_export.float32_mac_rate`), measured in the same run.
"""

from __future__ import annotations

import contextlib
import statistics
import time
from pathlib import Path

from famcli.bench import BenchTable

__all__ = ["run"]


@contextlib.contextmanager
def _threads(n: int):
    """Every pool of the process on ``n`` threads for the block (restored after)."""
    import cv2
    from threadpoolctl import threadpool_limits

    before = cv2.getNumThreads()
    cv2.setNumThreads(n)
    try:
        with threadpool_limits(n):
            yield
    finally:
        cv2.setNumThreads(before)


def _per_frame_s(strategy, model, frames, cam, repeat: int) -> tuple[float, float]:
    """Median wall time per frame of the window step on 1 and on 2 threads, the two settings in turn.

    Only the steps are timed: switching the pools (threadpoolctl inspects every library; OpenCV remakes its
    pool) happens outside the clock, and one step after each switch warms the pools up.
    """
    times: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(repeat):
        for n in (1, 2):
            with _threads(n):
                strategy.decide_image(frames[0], cam, model)
                t0 = time.perf_counter()
                for frame in frames:
                    strategy.decide_image(frame, cam, model)
                times[n].append((time.perf_counter() - t0) / len(frames))
    return statistics.median(times[1]), statistics.median(times[2])


def run(quick: bool = False, data_dir: Path | None = None) -> BenchTable:
    from famcli.bench.bench_export import _step_macs, float32_mac_rate, models, rate_note
    from famcli.bench.bench_panorama import load_panorama
    from famcli.homing.strategies import WindowStrategy

    pano, origin = load_panorama(data_dir)
    rates = [float32_mac_rate(quick)]
    table = BenchTable(f"Python window step against its floor, 1 and 2 threads (memories of 200 views of {origin})")
    strategy = WindowStrategy(1)
    measured = []
    for label, model, query, cam, _ in models(pano, quick):
        frames = query[:4] if quick else query
        measured.append((label, model, cam, *_per_frame_s(strategy, model, frames, cam, repeat=3 if quick else 7)))
        rates.append(float32_mac_rate(quick=True))
    for i, (label, model, cam, t1, t2) in enumerate(measured):
        macs, windows = _step_macs(model, cam)
        floor = macs / max(rates[i], rates[i + 1])  # the rate measured beside this case
        table.add(f"{label} ({windows})", f"{1e3 * t1:.3g} ms on 1 thread, {1e3 * t2:.3g} ms on 2",
                  f"floor {1e3 * floor:.3g} ms ({macs:,} multiply-adds)",
                  f"{t1 / floor:.1f}× the floor; 2 threads {t2 / t1:.2f}× 1 thread",
                  "≤ 3× floor, 2 threads ≤ 1", t1 <= 3 * floor and t2 <= t1)
    table.notes.append(f"floor: the step's multiply-adds at this machine's single-thread float32 rate (a 256×256 by "
                       f"256×256 sgemm, one BLAS thread; {rate_note(rates)}); "
                       "multiply-adds as in famcli export c's benchmark (windows × values × stored views or units, "
                       "plus the encoding: raw and edges windows × window pixels, textons frame patches × K × patch "
                       "values, HSV pixels). Wall time per frame, medians of alternating runs over "
                       f"{4 if quick else 24} frames (8 at 240×160).")
    return table
