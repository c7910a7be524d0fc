"""Homing speed: one control step (window strategy) and whole simulations (issue 6 targets).

- One step, textons (K = 50, 5×5, 2000 sampled patches per window), perfect memory of 200 views:
  famcli's shared-label windows vs the straightforward path (crop every window, encode each, score) — ≤ 5 ms.
- One step, raw pixels from a 64×36 camera, perfect memory of 200 views: famcli vs a Python loop over
  windows with a broadcast SSD against the stored views — ≤ 2 ms.
- One step, HSV histograms (64×36): one colour conversion and column cumulative sums vs encoding every crop.
- A 20 m route (the thesis's σ = 15° turns) in the sports hall, 10 trials per representation
  (raw, textons, HSV; 5° heading noise, 5 Hz, 2 jobs), training included — under a minute.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from famcli.bench import BenchTable, median_seconds

__all__ = ["run"]


def _route(n: int = 200, spacing_m: float = 0.1):
    from famcli.homing.trial import TrainingRoute

    x = -10.0 + spacing_m * np.arange(n)
    y = 0.5 * np.sin(x / 3.0)
    return TrainingRoute.from_travel(x, y, np.degrees(np.arctan2(np.gradient(y), np.gradient(x))))


def _step_case(world, camera, rep_name, textons=None):
    from famcli.homing.strategies import WindowStrategy
    from famcli.homing.trial import training_views
    from famcli.model import ModelSpec, build_model

    route = _route()
    params = {"patches_per_image": 2000} if rep_name == "textons" else {}
    model = build_model(ModelSpec(rep_name, "perfect", representation_params=params, crop="centre-third"),
                        textons=textons).fit(training_views(world, route, camera, 1.0))
    strategy = WindowStrategy()
    image = world.view(float(route.x_m[100]) + 0.1, float(route.y_m[100]) + 0.1, 1.0,
                       float(route.view_heading_deg[100]) + 8.0, camera)
    x0, x1 = model.crop_bounds(camera.width)
    starts, yaw = strategy.windows(camera, (x0, x1))
    crops = lambda: np.stack([image[:, s:s + (x1 - x0)] for s in starts])
    return model, strategy, image, crops, yaw


def _window_encode(table: BenchTable, hall, repeat: int) -> None:
    """The window encode of raw pixels and vertical edges at the thesis's camera (issue 28): one resize (and one
    Sobel pass) per column remainder where the column scale is exact in binary, else one batched overlap resize
    (80 → 22 columns, the export's models), against encoding every crop (the base class's path, famcli before)."""
    from famcli.camera import Camera
    from famcli.features.base import Representation, make_representation
    from famcli.features.crop import bounds
    from famcli.features.raw import shared_window_cells
    from famcli.homing.strategies import WindowStrategy

    cam_th = Camera(240, 160, 90.0)
    image = hall.view(0.3, -2.0, 1.0, 30.0, cam_th)
    x0, x1 = bounds(240, "centre-third")
    starts, _ = WindowStrategy().windows(cam_th, (x0, x1))
    for name, size in (("raw", (16, 32)), ("raw", (16, 12)), ("raw", (22, 36)), ("edges", (16, 12)), ("edges", (80, 36)),
                       ("edges", (22, 36))):
        rep = make_representation(name, size=size)
        shared = lambda rep=rep: rep.encode_windows(image, starts, x1 - x0)
        each = lambda rep=rep: Representation.encode_windows(rep, image, starts, x1 - x0)
        assert shared().tobytes() == each().tobytes()
        t_s, t_e = (median_seconds(f, repeat=repeat, min_time_s=0.05) for f in (shared, each))
        per_remainder = shared_window_cells(image, starts, x1 - x0, size) is not None
        how = "one resize per column remainder" if per_remainder else "one batched overlap resize"
        table.add(f"window encode: {name} {size[0]}×{size[1]}, {len(starts)} windows of a 240×160 frame "
                  f"({how})", f"{t_s * 1e3:.2f} ms",
                  f"{t_e * 1e3:.2f} ms (encode every window crop, famcli before)", f"{t_e / t_s:.1f}× faster",
                  "≥ 5× (issue 28)", t_e / t_s >= 5)


def run(quick: bool = False, data_dir: Path | None = None) -> BenchTable:
    from famcli.infra.blas import one_blas_thread
    from famcli.camera import Camera
    from famcli.features.textons import TextonDictionary
    from famcli.homing.strategies import WindowStrategy
    from famcli.worlds import PhotoRoom

    table = BenchTable("homing (famcli/homing)")
    repeat = 5 if quick else 9
    hall = PhotoRoom(hall=True, seed=0)
    with one_blas_thread():
        # --- one step, textons with 2000 sampled patches per window -----------------------------
        cam_t = Camera(128, 72, 90.0)  # windows 42×72 px: 38·68 = 2584 patches each, so 2000 are sampled
        sample_views = hall.views(np.array([[x, y, 1.0, h] for x in (-8, 0, 8) for y in (-10, 10) for h in (0, 120, 240)]), cam_t)
        textons = TextonDictionary(n_textons=50, patch_size=5, n_init=1, random_state=0).fit(sample_views)
        model, strategy, image, crops, _ = _step_case(hall, cam_t, "textons", textons)
        t_f = median_seconds(lambda: strategy.decide_image(image, cam_t, model), repeat=repeat, min_time_s=0.05)
        ref = lambda: int(np.argmax(model.memory.score_samples(model.representation.encode(crops()))))
        t_r = median_seconds(ref, repeat=3 if quick else 5, min_time_s=0.05)
        table.add("one step: window, textons 2000 patches, perfect memory of 200 views, 128×72 camera",
                  f"{t_f * 1e3:.2f} ms", f"{t_r * 1e3:.1f} ms (encode every window crop)", f"{t_r / t_f:.1f}×",
                  "≤ 5 ms", t_f <= 5e-3)
        # --- one step, raw 64×36 ------------------------------------------------------------------
        cam_r = Camera(64, 36, 90.0)
        model, strategy, image, crops, _ = _step_case(hall, cam_r, "raw")
        V = model.memory.vectors_.astype(np.float64)

        def ref_raw():
            best, best_f = 0, -np.inf
            for k, c in enumerate(crops()):  # the straightforward loop: one window at a time
                x = model.representation.encode(c[None])[0].astype(np.float64)
                f = -np.min(((V - x) ** 2).sum(axis=1))
                if f > best_f:
                    best, best_f = k, f
            return best

        t_f = median_seconds(lambda: strategy.decide_image(image, cam_r, model), repeat=repeat, min_time_s=0.05)
        t_r = median_seconds(ref_raw, repeat=3 if quick else 5, min_time_s=0.05)
        table.add("one step: window, raw pixels, 64×36 camera, perfect memory of 200 views",
                  f"{t_f * 1e3:.2f} ms", f"{t_r * 1e3:.1f} ms (loop over windows)", f"{t_r / t_f:.1f}×",
                  "≤ 2 ms", t_f <= 2e-3)
        # --- one step, HSV histograms (thesis: the fastest representation) ------------------------
        model, strategy, image, crops, _ = _step_case(hall, cam_r, "hsv")
        t_f = median_seconds(lambda: strategy.decide_image(image, cam_r, model), repeat=repeat, min_time_s=0.05)
        ref = lambda: int(np.argmax(model.memory.score_samples(model.representation.encode(crops()))))
        t_r = median_seconds(ref, repeat=3 if quick else 5, min_time_s=0.05)
        table.add("one step: window, HSV histograms, 64×36 camera, perfect memory of 200 views",
                  f"{t_f * 1e3:.2f} ms", f"{t_r * 1e3:.1f} ms (encode every window crop)", f"{t_r / t_f:.1f}×")
        _window_encode(table, hall, repeat)
    # --- whole simulation: 20 m route, 10 trials per representation ----------------------------
    from famcli.homing.experiment import simulate_homing
    from famcli.model import ModelSpec
    from famcli.homing.trial import HomingParams, TrainingRoute
    from famcli.routes import make_route

    n_trials = 2 if quick else 10
    route = TrainingRoute.from_route(make_route("turns", length_m=20.0, spacing_m=0.25, start_m=(-5.0, -15.0),
                                                heading_deg=90.0, seed=0, bounds=hall.bounds()))
    cam = Camera(64, 36, 90.0)
    t0 = time.perf_counter()
    run_ = simulate_homing(hall, route, cam, [ModelSpec(r, "perfect", crop="centre-third") for r in ("raw", "textons", "hsv")],
                           WindowStrategy(), HomingParams(noise_deg=5.0, stop_radius_m=1.0), rate=5.0,
                           n_trials=n_trials, seed=0, jobs=2)
    t_sim = time.perf_counter() - t0
    steps = int(run_.trials["steps"].sum())
    succ = ", ".join(f"{r.representation} {r.success_rate:.0%}" for r in run_.table.itertuples())
    table.add(f"simulate: 20 m route (turns), {n_trials} trials × raw/textons/hsv, 64×36, 2 jobs",
              f"{t_sim:.1f} s ({steps} steps)", "", "", "< 60 s" if not quick else "(quick: 2 trials)",
              t_sim < 60.0 if not quick else None)
    table.notes.append(f"success in the 20 m run (5° noise, 1 m stop radius): {succ}")
    table.notes.append("Per-step cases run with one BLAS thread, as the trials do (small matrices; the cores go to "
                       "parallel trials).")
    return table
