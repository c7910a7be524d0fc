"""``famcli simulate``: closed-loop homing (``homing``) and the open-loop route analysis (``route``)."""

from __future__ import annotations

from pathlib import Path

import click

from famcli.cli.options import (
    InputPath,
    RATE,
    Option,
    XY,
    complete_world,
    deprecated,
    figure_options,
    height_option,
    hfov_option,
    infomax_memory_params,
    jobs_option,
    max_pixels_option,
    memory_params_for,
    model_options,
    output_option,
    overwrite_option,
    capture_height_option,
    room_box_option,
    route_length_option,
    size_option,
)
from famcli.cli.output import check_stdout, echo_text
from famcli.infra.errors import InputError

__all__ = ["simulate", "homing", "route"]

@click.group()
def simulate() -> None:
    """Simulate homing by scene familiarity (thesis §VII; Baddeley et al. 2012)."""


def _memories(text: str) -> list[str]:
    return ["perfect", "infomax"] if text == "both" else [text]


def _load_textons(path):
    if path is None:
        return None
    from famcli.features.textons import TextonDictionary

    return TextonDictionary.load(path)


def _load_world(spec: str, room_box_m=None, capture_height_m=None):
    """The world of a WORLD argument; ``room_box_m``/``capture_height_m`` are for panorama-room only."""
    from famcli.cli.options import load_world_with_room

    return load_world_with_room(spec, room_box_m, capture_height_m)


def _write_tables(out: Path, table, name: str = "table") -> None:
    from famcli.report.tables import markdown_table

    table.to_csv(out / f"{name}.csv", index=False, float_format="%.4g")
    (out / f"{name}.md").write_text(markdown_table([str(c) for c in table.columns], list(table.itertuples(index=False))))


def _model_options(command: str):
    """The model options both simulations take (the crop is the stored part of each training view)."""
    options = model_options(both=True, crop="centre-third", textons_role="default: learned from the training views")
    alias = deprecated("--train-crop", "--crop", "crop", command)
    return lambda f: options(alias(f))


def _specs(reps, memory, raw_size, edges_size, normalise, patches_per_image, infomax_units, infomax_epochs,
           learning_rate, infomax_init, infomax_standardise, mb_params, crop, seed, frame_wh):
    """One spec per memory and representation; ``frame_wh`` gives a width-only size its height (the views' aspect)."""
    from famcli.model import ModelSpec, check_normalise_applies

    check_normalise_applies(reps, normalise)
    per_rep = {"raw": {"size": raw_size, "normalise": normalise}, "edges": {"size": edges_size, "normalise": normalise},
               "textons": {"patches_per_image": patches_per_image}}
    infomax = infomax_memory_params(infomax_units, infomax_epochs, learning_rate, infomax_init, infomax_standardise)
    return [ModelSpec(r, m, representation_params=per_rep.get(r, {}), memory_params=memory_params_for(m, infomax, mb_params),
                      crop=crop, seed=seed).for_frames(*frame_wh) for m in _memories(memory) for r in reps]


@simulate.command("homing")
@click.argument("world_spec", metavar="WORLD", shell_complete=complete_world)
@click.option("--route", "route_spec", required=True,
              help="A route kind (straight, turns, alternating, half-circle) generated in the world, a route CSV, "
                   "or a dataset folder with poses.")
@output_option("Output folder.")
@_model_options("simulate homing")
@click.option("--strategy", type=click.Choice(["window", "scan"]), default="window", show_default=True,
              help="Heading from the best-matching window of the forward view (thesis) or a scan of headings "
                   "(Baddeley).")
@click.option("--speed", "speed_m_s", type=click.FloatRange(min=0, min_open=True), default=0.5, show_default=True,
              help="Forward speed, m/s (thesis: 0.5).")
@click.option("--rate", type=RATE, default="5", show_default=True, cls=Option,
              help="Control rate in Hz; 'auto' (measured step time × --cpu-scale); one per representation, "
                   "REP=HZ,… (e.g. raw=5,textons=1,hsv=20; each HZ may be auto); or 'thesis' (raw 5, textons 1, "
                   "hsv 20 Hz, the thesis's SmartUAV rates).")
@click.option("--cpu-scale", type=click.FloatRange(min=0, min_open=True), default=1.0, show_default=True,
              help="With --rate auto: how many times slower the on-board processor is than this machine.")
@click.option("--max-rate", "max_rate_hz", type=click.FloatRange(min=0, min_open=True), default=20.0, show_default=True,
              help="Upper limit of --rate auto, Hz.")
@click.option("--max-turn-rate-deg-s", type=click.FloatRange(min=0, min_open=True), default=90.0, show_default=True,
              help="Largest turn rate, degrees per second.")
@click.option("--noise-deg", type=click.FloatRange(min=0), default=0.0, show_default=True,
              help="Gaussian heading noise per control step, s.d. in degrees (Baddeley: about 5): a faster loop "
                   "gets more draws per second.")
@click.option("--noise-deg-per-sqrt-s", type=click.FloatRange(min=0), default=0.0, show_default=True,
              help="Gaussian heading noise per unit time, degrees per √second (σ·√Δt per step, the same drift "
                   "at any rate); it and the per-step noise exclude each other.")
@click.option("--stop-radius-m", type=click.FloatRange(min=0, min_open=True), default=0.5, show_default=True,
              help="A trial succeeds within this distance of home, metres.")
@click.option("--max-steps", type=click.IntRange(1, None), default=None,
              help="Step budget (default: enough steps to fly --budget × the route length).")
@click.option("--budget", type=click.FloatRange(min=0, min_open=True), default=2.0, show_default=True,
              help="Distance budget as a multiple of the route length.")
@click.option("--start-offset", type=XY, default=None, help="DX,DY metres added to the start (the route's far end).")
@click.option("--heading-offset-deg", type=float, default=0.0, show_default=True,
              help="Added to the start heading, degrees.")
@click.option("--max-lookup-m", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Recorded world: a trial fails once the nearest recorded place is farther than this "
                   "(default: the median spacing of the places).")
@click.option("--trials", type=click.IntRange(1, None), default=1, show_default=True, help="Trials per model.")
@jobs_option
@size_option("64x36", help="Camera image WxH in pixels.")
@hfov_option()
@height_option()
@room_box_option
@capture_height_option
@click.option("--window-step-px", type=click.IntRange(1, None), default=1, show_default=True,
              help="Window strategy: step between windows, pixels.")
@click.option("--scan-width-deg", type=click.FloatRange(min=0), default=90.0, show_default=True,
              help="Scan strategy: width of the fan of headings, degrees.")
@click.option("--scan-step-deg", type=click.FloatRange(min=0, min_open=True), default=5.0, show_default=True,
              help="Scan strategy: step between headings, degrees.")
@route_length_option("min(20, 0.6 × the world's x extent)")
@click.option("--route-spacing-m", type=click.FloatRange(min=0, min_open=True), default=0.25, show_default=True,
              help="Generated routes: distance between training views, metres.")
@click.option("--home", type=XY, default=None, help="X,Y of home (the route's start) for generated routes.")
@click.option("--route-heading-deg", type=float, default=0.0, show_default=True,
              help="Generated routes: initial heading, degrees.")
@click.option("--turn-sigma-deg", type=float, default=15.0, show_default=True,
              help="The turns route: s.d. of its random turns, degrees (thesis: 15).")
@max_pixels_option
@figure_options(110)
@overwrite_option
@deprecated("--z", "--height", "height_m", "simulate homing")
def homing(world_spec, route_spec, output, representations, memory, crop, raw_size, edges_size, normalise, textons,
           patches_per_image, infomax_units, infomax_epochs, learning_rate, infomax_init, infomax_standardise, mb_params, seed,
           strategy, speed_m_s, rate, cpu_scale,
           max_rate_hz, max_turn_rate_deg_s, noise_deg, noise_deg_per_sqrt_s, stop_radius_m, max_steps, budget, start_offset, heading_offset_deg,
           max_lookup_m, trials, jobs, size, hfov_deg, height_m, room_box_m, capture_height_m, window_step_px, scan_width_deg, scan_step_deg,
           route_length_m, route_spacing_m, home, route_heading_deg, turn_sigma_deg, max_pixels, figure_format, dpi,
           overwrite):
    """Train a route memory in WORLD, then fly home from the route's far end.

    WORLD is photo-room, sports-hall, panorama-room:NAME_OR_PATH, or a dataset
    folder (the recorded world: the view from the nearest recorded place and heading).
    """
    import time

    from famcli.infra.atomic import atomic_dir, check_output
    from famcli.camera import Camera
    from famcli.homing.experiment import resolve_route, simulate_homing
    from famcli.homing.strategies import make_strategy
    from famcli.homing.trial import HomingParams, check_start, recorded_area_limit_m
    from famcli.infra.limits import VIEW_BYTES_PER_PIXEL, check_frame_size, check_memory
    from famcli.worlds.recorded import RecordedWorld
    from famcli.infra.progress import info
    from famcli.infra.provenance import write_run_json
    from famcli.report.homing_figures import plot_homing_paths
    from famcli.worlds.base import camera_height_m

    t_start = time.perf_counter()
    check_output(output, overwrite, inputs=[world_spec, world_spec.partition(":")[2] or None, route_spec, textons])
    check_stdout()  # the output's path is printed there
    check_frame_size(size[0], size[1], max_pixels)
    check_memory(size[0] * size[1] * VIEW_BYTES_PER_PIXEL, "rendering a view")
    reps, textons_path, z_m = representations, textons, height_m
    if size[0] < 6 or size[1] < 6:
        raise InputError(f"--size {size[0]}x{size[1]} is too small: the stored third of a view needs at least "
                         "2 columns (and textons 5×5 patches); use at least 6x6")
    offset = start_offset if start_offset else (0.0, 0.0)
    home_xy = home
    textons = _load_textons(textons_path) if "textons" in reps else None
    world = _load_world(world_spec, room_box_m, capture_height_m)
    camera = Camera(size[0], size[1], hfov_deg)
    z = camera_height_m(world) if z_m is None else z_m
    route_tr, route_source = resolve_route(route_spec, world, route_length_m, route_spacing_m, home_xy,
                                           route_heading_deg, turn_sigma_deg, seed)
    params = HomingParams(speed_m_s=speed_m_s, rate_hz=5.0, max_turn_rate_deg_s=max_turn_rate_deg_s,
                          noise_deg=noise_deg, noise_deg_per_sqrt_s=noise_deg_per_sqrt_s, stop_radius_m=stop_radius_m, max_steps=max_steps, budget_factor=budget,
                          start_offset_m=offset, heading_offset_deg=heading_offset_deg, z_m=z,
                          max_lookup_m=max_lookup_m)
    # Before any view is rendered or learned: a route no trial can fly is an error, not "success 1, steps 0".
    check_start(route_tr, params)
    if isinstance(world, RecordedWorld):
        world.check_inside(route_tr.x_m, route_tr.y_m,
                           max_lookup_m if max_lookup_m is not None else recorded_area_limit_m(world))
    strat = make_strategy(strategy, window_step_px=window_step_px, scan_width_deg=scan_width_deg,
                          scan_step_deg=scan_step_deg)
    specs = _specs(reps, memory, raw_size, edges_size, normalise, patches_per_image, infomax_units, infomax_epochs,
                   learning_rate, infomax_init, infomax_standardise, mb_params, crop, seed, (camera.width, camera.height))
    run = simulate_homing(world, route_tr, camera, specs, strat, params, rate=rate, cpu_scale=cpu_scale,
                          max_rate_hz=max_rate_hz, n_trials=trials, seed=seed, jobs=jobs, textons=textons, progress=info)
    with atomic_dir(output, overwrite) as tmp:
        run.trajectories.to_csv(tmp / "trajectories.csv", index=False, float_format="%.6g")
        run.to_frame().to_csv(tmp / "trials.csv", index=False, float_format="%.6g")
        route_tr.to_frame().to_csv(tmp / "route.csv", index=False, float_format="%.6g")
        _write_tables(tmp, run.table)
        plot_homing_paths(route_tr.x_m, route_tr.y_m, run.trajectories, tmp / f"homing.{figure_format}",
                          stop_radius_m=stop_radius_m, bounds=world.bounds(), dpi=dpi,
                          title=f"{world_spec}, route {route_spec}, {strategy} strategy")
        lookups = run.trials["max_lookup_distance_m"].dropna()
        write_run_json(
            tmp,
            inputs={"world": world_spec, "route": route_spec, **({"textons": str(textons_path)} if textons_path else {})},
            parameters={"world": world.describe(), "route": route_source, "camera": camera.to_dict(),
                        "strategy": strat.get_params(), "homing": {**params.__dict__, "rate": rate, "cpu_scale": cpu_scale,
                                                                  "max_rate_hz": max_rate_hz},
                        "trials": trials, "seed": seed, "jobs": jobs, "models": run.models,
                        "route_length_m": route_tr.length_m},
            timings_s={**run.timings_s, "total": time.perf_counter() - t_start},
            rates_hz=run.rates_hz, step_time_s=run.step_times_s,
            largest_lookup_distance_m=float(lookups.max()) if len(lookups) else None,
            recorded_area_limit_m=params.max_lookup_m if params.max_lookup_m is not None else recorded_area_limit_m(world),
        )
    for _, r in run.table.iterrows():
        info(f"{r['representation']:>8} {r['memory']:>8} {r['strategy']}: success {r['success_rate']:.0%}, "
             f"final distance {r['final_distance_m']:.2f} m at {r['rate_hz']:.3g} Hz")
    echo_text(str(output), written=output)


@simulate.command("route")
@click.argument("train", type=InputPath())
@click.option("--test", "test", type=InputPath(), default=None,
              help="A second recording of the route (default: the frames of TRAIN not stored, see --every).")
@output_option("Output folder.")
@click.option("--every", type=click.IntRange(2, None), default=2, show_default=True,
              help="Without --test: store every N-th frame, walk the others.")
@_model_options("simulate route")
@click.option("--window-step-px", type=click.IntRange(1, None), default=1, show_default=True,
              help="Window strategy: step between windows, pixels.")
@figure_options(110)
@overwrite_option
def route(train, test, output, every, representations, memory, crop, raw_size, edges_size, normalise, textons,
          patches_per_image, infomax_units, infomax_epochs, learning_rate, infomax_init, infomax_standardise, mb_params, seed,
          window_step_px, figure_format, dpi, overwrite):
    """Open loop: heading error along a recorded traversal of a trained route (window strategy)."""
    import time

    from famcli.infra.atomic import atomic_dir, check_output
    from famcli.dataset import Dataset
    from famcli.homing.openloop import route_analysis
    from famcli.infra.progress import info, progress
    from famcli.infra.provenance import write_run_json
    from famcli.report.homing_figures import plot_open_loop_errors

    t_start = time.perf_counter()
    check_output(output, overwrite, inputs=[train, test, textons])
    check_stdout()
    reps, textons_path = representations, textons
    for p, what in ((train, "TRAIN"), (test, "--test")):
        if p is not None and not p.is_dir():
            raise InputError(f"{what} dataset not found: {p}")
    train_ds = Dataset.read(train)
    test_ds = Dataset.read(test) if test is not None else None
    textons = _load_textons(textons_path) if "textons" in reps else None
    from famcli.model import frame_size

    specs = _specs(reps, memory, raw_size, edges_size, normalise, patches_per_image, infomax_units, infomax_epochs,
                   learning_rate, infomax_init, infomax_standardise, mb_params, crop, seed, frame_size(train_ds))
    errors, table, details = route_analysis(
        train_ds, test_ds, every=every, specs=specs, window_step_px=window_step_px, textons=textons,
        seed=seed, progress=lambda it, desc, total: progress(it, desc=desc, total=total))
    with atomic_dir(output, overwrite) as tmp:
        errors.to_csv(tmp / "errors.csv", index=False, float_format="%.6g")
        _write_tables(tmp, table)
        plot_open_loop_errors(errors, tmp / f"heading_error.{figure_format}", dpi=dpi,
                              title=f"{train.name}: heading error along the route")
        write_run_json(tmp, inputs={"train": train, **({"test": test} if test else {})},
                       parameters={"every": every if test is None else None, "representations": reps,
                                   "memory": memory, "crop": None if crop is None else list(crop), "seed": seed,
                                   **details},
                       timings_s={"total": time.perf_counter() - t_start})
    for _, r in table.iterrows():
        info(f"{r['representation']:>8} {r['memory']:>8}: median |error| {r['median_abs_error_deg']:.1f} deg")
    echo_text(str(output), written=output)
