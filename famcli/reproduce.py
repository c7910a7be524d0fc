"""``make reproduce``: the thesis's validation end to end, offline, on the embedded photo room.

Steps (each an ordinary famcli command, so the data takes the same path a user's does):

1. render the photo room as a Cyberzoo-style recording (rotation videos on a grid, a translation
   grid, routes as ROS 2 bags): ``famcli datasets render photo-room --layout cyberzoo``;
2. extract the rotation videos (``famcli extract video --rotation --placements``) and the route
   bags (``famcli extract bag``);
3. train textons (``famcli train-textons``);
4. ``famcli analyze rotation`` and ``famcli analyze translation`` (thesis Table III, Figs. 16–17), and
   the same for the simulated sports hall and photo room (Tables I and II), each with its ablations;
5. the sports-hall homing study (:mod:`famcli.reproduction.homing_study`: Figs. 18–20 flown as the
   thesis flew them, replicated with noise, ablated one change at a time), and ``famcli simulate
   homing`` in the photo room and along the recorded (rendered-then-extracted) arena;
6. the control-loop step rate of each model on this machine, beside the thesis's ~1 / 5 / 20 Hz;
7. write ``results/REPORT.md`` and ``REPORT.html`` (figures inline): the tallies and the thesis's
   conclusions first (:mod:`famcli.reproduction.conclusions`), setup notes from each step's run.json
   (:mod:`famcli.reproduction.notes`); and check them: every table has its rows, every claim its
   verdict, every figure is a non-blank PNG. The renders' frames, videos and bags are removed at the
   end unless ``--keep-work``.

``--data DIR`` (a folder holding the catalogue's panoramas, e.g. famcli's dataset cache after
``famcli datasets fetch polyhaven-hdri`` or ``make fetch-data``) adds the 12-place real-imagery rotation table and an indoor
panorama-room arena. ``--quick`` is the reduced form CI runs.
"""

from __future__ import annotations

import json
import logging
import re
import shutil
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import click

from famcli.infra.errors import FamcliError, InputError, ParameterError
from famcli.infra.progress import info
from famcli.reproduction.checks import verify_results
from famcli.reproduction.memories_study import fly_memories_homing, run_memories
from famcli.reproduction.report import EXPECTED_WARNINGS, THESIS_TABLES, _per_place, measure_rates, write_report

__all__ = ["main", "run", "verify_results", "THESIS_TABLES", "THESIS_HOMING"]

from famcli.reproduction.homing_study import THESIS_HOMING  # noqa: E402  (re-exported: the thesis's §VII outcomes)

ROUTES = ("straight", "turns", "alternating", "half-circle")
MARKER = ".famcli-results"


@dataclass
class Plan:
    """Sizes of the reproduction: the full run, or the reduced one CI checks."""

    grid: int = 5
    translation_grid: int = 7
    routes: tuple[str, ...] = ROUTES
    route_length_m: float = 4.0
    trials: int = 3
    render_size: str = "160x90"
    patches_per_image: int = 2000
    homing_representations: str = "raw,textons,hsv"
    memory: str = "both"
    noise_deg_per_sqrt_s: float = 5.0  # heading noise per unit time (5° per step at 1 Hz)
    polyhaven_step_deg: float = 5.0
    # Thesis Table I/II scenes (famcli's hall and photo room after the thesis's description, §V):
    # frames 3:2 as the thesis's 480×320, textons on 240×160 frames, raw 48×32 (docs/validation.md).
    sim_render_size: str = "240x160"
    sim_patches_per_image: int | None = None  # None: all 236×156 patches of a 240×160 frame (the thesis)
    texton_train_frames: int = 1200  # frames of a scene its dictionary is trained on (every n-th)
    hall_grid: str = "11x21"  # 231 places (thesis Fig. 8)
    hall_spacing_m: float = 2.9  # 3 m would stand the outer ring on the walls (docs/validation.md)
    # Table II's grids cover each room as the thesis's did ("matched against views from the entire room"):
    # the places of the rotation grid, one still each.
    hall_translation_grid: str = "11x21"
    hall_translation_spacing_m: float = 2.9
    sim_room_grid: int = 9  # 81 places, 1 m apart (thesis Fig. 9)
    sim_room_translation_grid: int = 9
    ablation_grid: int = 3  # about this many places a side, spread over each scene's grid, re-rendered per ablation
    ablations: str = "all"  # "all", or "blur": motion blur only (QUICK)
    hall_routes: tuple[str, ...] = ("turns", "alternating", "half-circle")
    hall_route_length_m: float = 20.0
    hall_trials: int = 8  # replicated trials per model and route, each with its own heading noise (Wilson CI)
    homing_ablations: tuple[str, ...] | str = "all"  # famcli.reproduction.homing_study's ablations to fly
    before_trials: int = 10  # famcli 0.1's setup re-flown with its own 10 trials
    # The thesis's closed loop (§VII): home at x = 4 m, y = 12 m, routes of ≈ 20 m (famcli.reproduction.homing_study).
    homing_rate: str = "thesis"  # --rate: the thesis's 1 / 5 / 20 Hz for textons / raw / HSV


FULL = Plan(trials=5)
QUICK = Plan(grid=3, translation_grid=5, routes=("straight", "half-circle"), route_length_m=3.0, trials=1,
             render_size="128x72", patches_per_image=500, memory="both", hall_grid="3x5", hall_spacing_m=6.0,
             hall_translation_grid="3x5", hall_translation_spacing_m=6.0, sim_room_grid=3, sim_room_translation_grid=3, sim_render_size="120x80",
             sim_patches_per_image=None, texton_train_frames=300, ablations="blur", hall_routes=("turns",),
             hall_route_length_m=10.0, hall_trials=1, homing_ablations=("rate-5hz",), before_trials=1)


#: The smoothing reading that reproduces the shape of the thesis's Figs. 10–12 (docs/analyze-rotation.md).
THESIS_SMOOTHING = ("--smoothing", "matlab")
def _famcli(*args: object) -> None:
    """Run one famcli command in-process; a user error stops the reproduction with its message."""
    from famcli.cli.runner import CommandError, run_command

    argv = [str(a) for a in args]
    info(f"$ famcli {' '.join(argv)}")
    try:
        run_command(argv)
    except CommandError as exc:
        raise FamcliError(f"step `famcli {' '.join(argv)}` failed: {exc}") from None


class _ExpectedWarnings(logging.Filter):
    """Lets the first of each expected warning through and counts the rest (REPORT.md lists them)."""

    def __init__(self) -> None:
        super().__init__()
        self.counts = {shown: 0 for _, shown, _ in EXPECTED_WARNINGS}

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno < logging.WARNING:
            return True
        message = record.getMessage()
        for pattern, shown, _ in EXPECTED_WARNINGS:
            if re.search(pattern, message):
                self.counts[shown] += 1
                if self.counts[shown] == 1:
                    record.msg = f"{message} (expected; said once, listed in REPORT.md)"
                    record.args = ()
                    return True
                return False
        return True


@dataclass
class _Run:
    """One reproduction in progress: where it writes, what it has made, how long each step took."""

    out: Path
    plan: Plan
    jobs: int = 2  # worker processes of each parallel command
    timings: dict[str, float] = field(default_factory=dict)
    cpu: dict[str, float] = field(default_factory=dict)  # CPU seconds of each step (this process and its workers)
    sections: dict = field(default_factory=dict)
    homing_dirs: list[tuple[str, Path]] = field(default_factory=list)

    @property
    def work(self) -> Path:
        return self.out / "work"

    @contextmanager
    def step(self, name: str) -> Iterator[None]:
        info(f"\n== {name}")
        t0, c0 = time.perf_counter(), _cpu_seconds()
        try:
            yield
        finally:
            self.timings[name] = time.perf_counter() - t0
            self.cpu[name] = _cpu_seconds() - c0


def _cpu_seconds() -> float:
    """CPU time of this process, its finished children and its live worker processes (joblib's loky workers
    outlive a step, so the kernel's count of reaped children alone misses them); a loaded machine stretches
    wall time, not this."""
    import resource

    import psutil

    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    live = 0.0
    for child in psutil.Process().children(recursive=True):
        try:
            t = child.cpu_times()
            live += t.user + t.system
        except psutil.Error:  # it ended while being read: the kernel counts it among the reaped
            pass
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime + live


def _start(out: Path) -> None:
    """Make ``out`` empty, replacing only a folder an earlier reproduction made."""
    if out.exists():
        # Only a folder this command made is replaced: never delete what someone else put there.
        if out.is_dir() and ((out / MARKER).is_file() or not any(out.iterdir())):
            shutil.rmtree(out)
        else:
            raise ParameterError("out", f"{out} exists and is not a famcli results folder (no {MARKER}): "
                                        "choose another out (RESULTS=… with make)")
    (out / "work").mkdir(parents=True)
    (out / MARKER).write_text("made by famcli.reproduce; the whole folder is replaced by the next run\n")


def _extract_rotation(recording: Path, arena: Path) -> None:
    """The rendered turns as a dataset, through ``famcli extract video`` as a user's videos go."""
    _famcli("extract", "video", *sorted((recording / "rotation").glob("*.mp4")), "-o", arena, "--rotation",
            "--placements", recording / "rotation" / "placements.csv", "--hfov", 90)


def _photo_room(r: _Run) -> dict[str, Path]:
    """Render the photo room, extract it, train textons, analyse rotation and translation."""
    plan, work, out = r.plan, r.work, r.out
    rec, arena, textons = work / "recording", work / "arena", work / "textons.npz"
    with r.step("render photo room (Cyberzoo layout)"):
        _famcli("datasets", "render", "photo-room", "-o", rec, "--layout", "cyberzoo", "--grid", plan.grid,
                "--translation-grid", plan.translation_grid, "--routes", ",".join(plan.routes),
                "--route-length-m", plan.route_length_m, "--size", plan.render_size, "--seed", 0, "--jobs", r.jobs)
    with r.step("extract rotation videos"):
        _extract_rotation(rec, arena)
    routes = {}
    with r.step("extract route bags"):
        for kind in plan.routes:
            routes[kind] = work / "routes" / kind
            routes[kind].parent.mkdir(exist_ok=True)
            # a ROS 2 bag is a folder
            _famcli("extract", "bag", rec / "routes" / kind, "-o", routes[kind], "--topic", "/camera/image",
                    "--pose-topic", "/pose")
    with r.step("train textons"):
        _famcli("train-textons", arena, "-o", textons, "--seed", 0, "--patches-per-image", plan.patches_per_image)
    with r.step("analyze rotation"):
        _famcli("analyze", "rotation", *THESIS_SMOOTHING, arena, "-o", out / "rotation", "--textons", textons, "--jobs", r.jobs)
    with r.step("analyze translation"):
        _famcli("analyze", "translation", rec / "translation", "-o", out / "translation", "--textons", textons,
                "--raw-size", "64x48")
        # Table III's ablations (rotation and translation) run here, after both of its analyses.
        _ablations(r, "cyberzoo", {"recording": rec, "textons": textons})
    with r.step("memories: the mushroom body beside perfect memory and Infomax"):
        r.sections["memories"] = run_memories(_famcli, out, arena, rec / "translation", jobs=r.jobs)
    return {"recording": rec, "arena": arena, "textons": textons, **{f"route:{k}": v for k, v in routes.items()}}


@dataclass(frozen=True)
class _Scene:
    """One simulated scene of thesis Tables I and II, as ``datasets render`` lays it out."""

    key: str  # results folder
    world: str
    grid: str
    spacing_m: float
    translation_grid: int
    translation_spacing_m: float | None
    label: str
    # Table I's simulator frames are written as a dataset (SmartUAV's were never video-compressed);
    # the Cyberzoo scene's turns are videos, extracted as a real camera's are.
    turns: str = "dataset"

    def render_args(self, size: str, turns: str | None = None, supersample: int = 1, jobs: int = 2) -> list:
        args = ["--layout", "cyberzoo", "--grid", self.grid, "--spacing", self.spacing_m, "--translation-grid",
                self.translation_grid, "--routes", "none", "--size", size, "--seed", 0, "--turns", turns or self.turns,
                "--jobs", jobs]
        if supersample > 1:
            args += ["--supersample", supersample]
        if self.translation_spacing_m is not None:
            args += ["--translation-spacing", self.translation_spacing_m]
        return args


def _scenes(plan: Plan) -> dict[str, _Scene]:
    return {
        "hall": _Scene("sports-hall", "sports-hall", plan.hall_grid, plan.hall_spacing_m, plan.hall_translation_grid,
                       plan.hall_translation_spacing_m, "sports hall"),
        "room": _Scene("photo-room-48x32", "photo-room", str(plan.sim_room_grid), 1.0, plan.sim_room_translation_grid,
                       1.0, "photo room"),
    }


def _train_every(n_frames: int, target: int) -> int:
    """Every how many frames the textons are trained on: about ``target`` frames of a scene."""
    return max(1, n_frames // target)


def _sim_analysis_args(plan: Plan) -> list:
    """Thesis Table I's representations: raw 48×32 from the 3:2 frame, textons on the 240×160 frame."""
    patches = [] if plan.sim_patches_per_image is None else ["--patches-per-image", plan.sim_patches_per_image]
    return ["--raw-size", "48x32", *patches]


def _simulated_scene(r: _Run, scene: _Scene) -> dict[str, Path]:
    """Render one Table I scene as datasets, train its textons, analyse rotation and translation at 48×32."""
    plan, work, out = r.plan, r.work, r.out
    rec, textons = work / scene.key, work / f"textons-{scene.key}.npz"
    arena = rec / "rotation"  # `--turns dataset`: the turns are a dataset already
    _famcli("datasets", "render", scene.world, "-o", rec, *scene.render_args(plan.sim_render_size, jobs=r.jobs))
    (out / scene.key).mkdir()
    n_frames = sum(1 for _ in open(arena / "frames.csv")) - 1
    # Each environment gets its own dictionary, as the thesis trained textons on its scenes.
    _famcli("train-textons", arena, "-o", textons, "--seed", 0, "--patches-per-image", plan.patches_per_image,
            "--every", _train_every(n_frames, plan.texton_train_frames))
    _famcli("analyze", "rotation", *THESIS_SMOOTHING, arena, "-o", out / scene.key / "rotation", "--textons", textons,
            *_sim_analysis_args(plan), "--jobs", r.jobs)
    _famcli("analyze", "translation", rec / "translation", "-o", out / scene.key / "translation",
            "--textons", textons, *_sim_analysis_args(plan))
    return {"recording": rec, "arena": arena, "textons": textons}


def _photo_room_sim(r: _Run) -> dict[str, Path]:
    """The photo room as thesis Table I simulates it: 81 places, 3:2 frames, 48×32 raw."""
    with r.step("analyze photo room at the simulation size (48×32)"):  # now rendered at its own 81 places too
        room_sim = _simulated_scene(r, _scenes(r.plan)["room"])
        _ablations(r, "photo-room-48x32", room_sim)
    return room_sim


def _sports_hall(r: _Run) -> dict[str, Path]:
    """Render the sports hall (thesis Table I's other scene), extract it, train its textons, analyse it."""
    out = r.out
    with r.step("render and analyze the sports hall"):
        hall = _simulated_scene(r, _scenes(r.plan)["hall"])
        from famcli.report import write_smoothing_readings

        from famcli.report import smoothed_peak_offsets_deg

        r.sections["smoothing_readings"] = write_smoothing_readings(
            out / "sports-hall" / "rotation", out / "sports-hall" / "rotation" / "fig10-both-readings.png")
        spans = [float(k) for k in next(iter(r.sections["smoothing_readings"]["matlab"].values()))]
        r.sections["smoothing_offsets"] = smoothed_peak_offsets_deg(out / "sports-hall" / "rotation", spans, "matlab")
        _ablations(r, "sports-hall", hall)
        _hsv_ablation(r, hall)
    return hall


def _hsv_ablation(r: _Run, hall: dict[str, Path]) -> None:
    """The hall's HSV disagreement, one change at a time at the ablations' places (famcli.reproduction.hsv_ablation)."""
    from famcli.reproduction.hsv_ablation import (HSV_VARIANTS, hsv_ablation_block, render_without_photographs,
                                                  variant_metrics)

    plan = r.plan
    scene = _scenes(plan)["hall"]
    grid, spacing = _spread_grid(scene.grid, scene.spacing_m, plan.ablation_grid)
    info(f"HSV ablations of the sports hall at {grid} places {spacing:g} m apart")
    main_names = _placements(hall["recording"])
    rec = r.work / "ablations" / "sports-hall" / "no-photographs"
    rec.parent.mkdir(parents=True, exist_ok=True)
    size = tuple(int(v) for v in plan.sim_render_size.split("x"))
    no_photos = render_without_photographs(rec, grid, spacing, size, jobs=r.jobs)
    ab_names = {xy: name for xy, name in _placements(rec).items()}
    places = [main_names[xy] for xy in ab_names]
    results = variant_metrics(hall["arena"], places, {k: v[1] for k, v in HSV_VARIANTS.items()})
    photos = variant_metrics(no_photos, list(ab_names.values()), {"no-photographs": HSV_VARIANTS["famcli"][1]})
    results["no-photographs"] = {main_names[xy]: photos["no-photographs"][n] for xy, n in ab_names.items()}
    meanings = {k: v[0] for k, v in HSV_VARIANTS.items()}
    from famcli.reproduction.notes import photo_count, read_run

    n_photos = photo_count(read_run(hall["recording"])["inputs"]["world"])
    meanings["no-photographs"] = f"the hall re-rendered without famcli's {n_photos} photographs"
    table = _per_place(r.out / "sports-hall" / "rotation")["hsv"]
    r.sections["hsv_ablation"] = hsv_ablation_block(results, table, meanings)
    for name, per_place in results.items():  # the "why it differs" lines under Table I use them too
        if name != "famcli":
            r.sections.setdefault("ablations", {}).setdefault("sports-hall", []).append(
                {"label": f"HSV {name}", "meaning": f"HSV {meanings[name]}", "places": list(per_place),
                 "rename": {p: p for p in per_place}, "per_place": {"hsv": per_place}, "translation": None})


@dataclass(frozen=True)
class _Ablation:
    """One change to a scene, measured on places spread over its grid (and its whole translation grid)."""

    name: str  # results folder
    label: str  # as the report shows it
    meaning: str  # one line for the report's legend
    render: tuple = ()  # extra `datasets render` options
    all_patches: bool = False  # textons on every patch of the frame
    turns: str | None = None  # write the turns this way (default: as the scene does)
    supersample: int = 1  # render at this multiple of the scene's frame size, area-averaged back to it


_BLUR = _Ablation("motion-blur", "`--motion-blur 0.5`", "half of each frame's image motion smeared, as a camera "
                  "turning during its exposure", ("--motion-blur", 0.5))
_CAMERA = _Ablation("noise-jitter", "`--noise-sigma 4 --yaw-jitter-deg 2`", "sensor noise of σ = 4 grey levels and "
                    "a turn whose frames miss their 5° headings by σ = 2°", ("--noise-sigma", 4, "--yaw-jitter-deg", 2))
_THESIS_FRAMES = _Ablation("480x320", "480×320 renders", "frames rendered at the thesis's 480×320 and area-averaged "
                           "to the table's 240×160 (`datasets render --supersample 2`)", supersample=2)
_MP4 = _Ablation("mp4", "frames through MP4", "the turns written as MP4 videos and extracted with `extract video "
                 "--rotation`, as a real camera's are (the table's frames are written directly, as SmartUAV's were)",
                 turns="videos")
_THESIS_TEXTONS = _Ablation("480x320-all-patches", "480×320 renders and textons on all patches",
                            "as the 480×320 renders, and textons on every patch of the frame (the thesis's setup)",
                            supersample=2, all_patches=True)


def _ablation_plan(plan: Plan) -> dict[str, list[_Ablation]]:
    """Which ablations each table's scene gets (QUICK: motion blur only)."""
    if plan.ablations == "blur":
        return {"sports-hall": [_BLUR]}
    full = [_BLUR, _CAMERA]
    return {"sports-hall": full + [_THESIS_FRAMES, _MP4] + ([_THESIS_TEXTONS] if plan.sim_patches_per_image else []),
            "photo-room-48x32": full, "cyberzoo": full}


def _placements(recording: Path) -> dict[tuple[float, float], str]:
    import csv

    listing = recording / "rotation" / "placements.csv"
    if not listing.is_file():  # `--turns dataset`
        listing = recording / "rotation" / "places.csv"
    with open(listing, newline="") as fh:
        return {(round(float(row["x"]), 3), round(float(row["y"]), 3)): row["place"] for row in csv.DictReader(fh)}


def _ablations(r: _Run, key: str, main: dict[str, Path]) -> None:
    """Re-render one table's scene (``key``) with one change at places spread over its grid and analyse it as the table did.

    Runs inside the step of the scene it ablates (so each step's time includes its ablations).
    ``r.sections["ablations"][key]`` holds, per ablation, its label, the main run's names of the
    places it re-rendered, and its rotation and translation folders.
    """
    plan, out = r.plan, r.out
    scenes = _scenes(plan)
    n = plan.ablation_grid
    cyberzoo = _Scene("cyberzoo", "photo-room", str(plan.grid), 1.0, plan.translation_grid,
                      (plan.grid - 1) / max(1, plan.translation_grid - 1), "photo room (Cyberzoo layout)",
                      turns="videos")
    setups = {  # scene, its size, its analysis options (rotation, translation)
        "sports-hall": (scenes["hall"], plan.sim_render_size, _sim_analysis_args(plan), ["--raw-size", "48x32"]),
        "photo-room-48x32": (scenes["room"], plan.sim_render_size, _sim_analysis_args(plan), ["--raw-size", "48x32"]),
        "cyberzoo": (cyberzoo, plan.render_size, [], ["--raw-size", "64x48"]),
    }
    results: dict[str, list[dict]] = r.sections.setdefault("ablations", {})
    ablations = _ablation_plan(plan).get(key, [])
    if ablations:
        info(f"ablations of the {key} scene (why its table differs from the thesis's)")
    scene, size, rot_args, tr_args = setups[key]
    grid_ab, spacing_ab = _spread_grid(scene.grid, scene.spacing_m, n)
    small = _Scene(scene.key, scene.world, grid_ab, spacing_ab, scene.translation_grid,
                   scene.translation_spacing_m if scene.translation_spacing_m is not None else
                   (_grid_extent(scene.grid) - 1) * scene.spacing_m / max(1, _grid_extent(scene.translation_grid) - 1),
                   scene.label, scene.turns)
    main_names = _placements(main["recording"])
    rendered: dict[tuple, tuple[Path, Path]] = {}
    results[key] = []
    for ab in ablations:
        base = r.work / "ablations" / key
        base.mkdir(parents=True, exist_ok=True)
        render_key = (ab.render, ab.turns, ab.supersample)
        if render_key not in rendered:
            rec, arena = base / f"{ab.name}-recording", base / f"{ab.name}-arena"
            _famcli("datasets", "render", scene.world, "-o", rec, *small.render_args(size, ab.turns, ab.supersample, jobs=r.jobs),
                    *ab.render)
            if (ab.turns or scene.turns) == "videos":
                _famcli("extract", "video", *sorted((rec / "rotation").glob("*.mp4")), "-o", arena, "--rotation",
                        "--placements", rec / "rotation" / "placements.csv", "--hfov", 90)
            else:
                arena = rec / "rotation"
            # an MP4 ablation is one of the turns only (the stills are a dataset either way)
            tr = None if ab.turns else rec / "translation"
            rendered[render_key] = (rec, arena, tr)
        rec, arena, tr = rendered[render_key]
        folder = out / "ablations" / key / ab.name
        folder.mkdir(parents=True)
        args = [a for a in rot_args] if not ab.all_patches else ["--raw-size", "48x32"]
        _famcli("analyze", "rotation", arena, "-o", folder / "rotation", "--textons", main["textons"],
                *args, "--jobs", r.jobs)
        if tr is not None:
            _famcli("analyze", "translation", tr, "-o", folder / "translation", "--textons", main["textons"],
                    *(rot_args or tr_args))
        names = [main_names.get(xy) for xy in _placements(rec)]
        if None in names:
            raise FamcliError(f"ablation {ab.name} of {key}: its places are not the main run's")
        results[key].append({"label": ab.label, "meaning": ab.meaning, "places": names,
                             "rename": dict(zip(_placements(rec).values(), names)),
                             "rotation": folder / "rotation",
                             "translation": None if tr is None else folder / "translation"})


def _spread_grid(grid: str, spacing_m: float, n: int) -> tuple[str, float]:
    """An ablation grid of about n places a side spread over the whole of ``grid``, on the main run's places.

    Every k-th place along each axis, with k = (places along the shorter side − 1) // (n − 1), so the
    ablation sees the walls and the centre as the table does (a central block would see only the centre);
    an axis whose places would fall between the main places at that step keeps fewer.
    """
    nx, ny = (int(v) for v in (str(grid).lower().split("x") * 2)[:2])
    k = max(1, (min(nx, ny) - 1) // max(1, n - 1))

    def count(m: int) -> int:
        c = (m - 1) // k + 1
        # centred on the same centre as the main grid, its places are main places when (m − 1) − (c − 1)·k is even
        while c > 1 and ((m - 1) - (c - 1) * k) % 2:
            c -= 1
        return c

    return f"{count(nx)}x{count(ny)}", spacing_m * k


def _grid_extent(grid: str) -> int:
    """Places along the shorter side of a grid given as N or NXxNY."""
    return min(int(v) for v in str(grid).lower().split("x"))


# -- comparison tables (thesis | famcli with its CI | agrees?) -------------------------------------------------

#: Rows of thesis Tables I and III: (label, per-place key, statistic over places, unit).

def _homing(r: _Run, room: dict[str, Path], hall: dict[str, Path]) -> None:
    """Closed-loop homing: the sports-hall study (Figs. 18–20), the photo room, and along the recorded arena."""
    from famcli.reproduction.homing_study import StudyPlan, StudyResults, load_trials, run_study, summarise_study

    plan, out = r.plan, r.out
    (out / "homing").mkdir()
    study_dir = out / "homing" / "sports-hall"
    with r.step("simulate homing (sports hall, thesis Figs. 18–20, with ablations)"):
        study = StudyPlan(trials=plan.hall_trials, ablations=plan.homing_ablations, routes=plan.hall_routes,
                          route_length_m=plan.hall_route_length_m, before_trials=plan.before_trials)
        setups = run_study(study_dir, study, {"scene": hall["textons"], "room": room["textons"]}, jobs=r.jobs,
                           progress=info)
        trials = load_trials(study_dir)
        df = summarise_study(trials)
        df.to_csv(study_dir / "study.csv", index=False, float_format="%.4g")
    r.sections["homing_study"] = StudyResults(df, tuple(setups), study_dir, trials)
    with r.step("memories: the mushroom body homing (sports hall, the replicated setup)"):
        r.sections["memories_homing"] = fly_memories_homing(out, study, jobs=r.jobs, progress=info)
    noise = ("--noise-deg-per-sqrt-s", plan.noise_deg_per_sqrt_s)
    with r.step("simulate homing (photo room)"):
        for kind in plan.routes:
            d = out / "homing" / f"photo-room-{kind}"
            _famcli("simulate", "homing", "photo-room", "--route", kind, "-o", d, "--memory", plan.memory,
                    "--representations", plan.homing_representations, "--trials", plan.trials,
                    "--rate", plan.homing_rate, *noise, "--textons", room["textons"], "--jobs", r.jobs, "--seed", 0)
            r.homing_dirs.append((f"photo room, {kind} route", d))
    with r.step("simulate homing (recorded arena)"):
        d = out / "homing" / "recorded-arena-straight"
        first = plan.routes[0]
        _famcli("simulate", "homing", room["arena"], "--route", room[f"route:{first}"], "-o", d, "--memory",
                "perfect", "--representations", plan.homing_representations, "--trials", plan.trials,
                "--rate", plan.homing_rate, "--textons", room["textons"], *noise, "--seed", 0)
        r.homing_dirs.append((f"along the recorded arena (rendered → MP4 → extracted), {first} route from its bag", d))
    r.sections["homing"] = r.homing_dirs


def _real_imagery(r: _Run, data_dir: Path, textons: Path) -> None:
    """Rotation at the Poly Haven places, and in a panorama-room arena made from one of them."""
    plan, work, out = r.plan, r.work, r.out
    with r.step("real imagery: Poly Haven rotation"):
        panos = sorted(Path(data_dir).glob("**/*_1k.hdr"))
        if not panos:
            raise InputError(f"no Poly Haven panoramas (*_1k.hdr) under {data_dir}")
        ph = work / "polyhaven"
        _famcli("extract", "panorama", *panos, "-o", ph, "--size", "160x90", "--step", plan.polyhaven_step_deg)
        _famcli("analyze", "rotation", *THESIS_SMOOTHING, ph, "-o", out / "polyhaven-rotation", "--textons", textons, "--jobs", r.jobs)
        r.sections["polyhaven"] = out / "polyhaven-rotation"
    with r.step("real imagery: panorama-room arena"):
        name = "empty_warehouse_01"
        pano = next((p for p in panos if p.name.startswith(name)), panos[0])
        prec, parena = work / "panorama-room", work / "panorama-arena"
        _famcli("datasets", "render", f"panorama-room:{pano}", "-o", prec, "--layout", "cyberzoo",
                "--grid", plan.grid, "--translation-grid", 3, "--routes", "none", "--size", plan.render_size, "--jobs", r.jobs)
        _extract_rotation(prec, parena)
        _famcli("analyze", "rotation", *THESIS_SMOOTHING, parena, "-o", out / "panorama-room-rotation", "--textons", textons, "--jobs", r.jobs)
        r.sections["panorama_room"] = out / "panorama-room-rotation"
        r.sections["panorama_room_name"] = name


def _prune_work(work: Path) -> int:
    """Delete the renders' frames, videos and bags under ``work`` (keeping run.json, tables, dictionaries); bytes freed."""
    freed = 0
    for path in sorted(work.rglob("*"), reverse=True):
        if path.is_file() and (path.parent.name == "frames" or path.suffix in (".mp4", ".db3", ".bag", ".mcap")):
            freed += path.stat().st_size
            path.unlink()
        elif path.is_dir() and not any(path.iterdir()):
            path.rmdir()
    return freed


def run(out: Path, quick: bool = False, data_dir: Path | None = None, keep_work: bool = False, n_jobs: int = 2) -> Path:
    """Run the whole reproduction into ``out``; returns REPORT.md. ``n_jobs`` worker processes run each parallel
    step (the results do not depend on it).

    Raises
    ------
    ParameterError
        ``out`` holds something this command did not make.
    InputError
        ``data_dir`` has no panoramas.
    FamcliError
        A step failed, or the results failed their checks.
    """
    from famcli.infra.progress import logger

    out = Path(out)
    _start(out)
    expected = _ExpectedWarnings()
    logger.addFilter(expected)
    try:
        return _run(out, quick, data_dir, keep_work, expected, n_jobs)
    finally:
        logger.removeFilter(expected)


def _run(out: Path, quick: bool, data_dir: Path | None, keep_work: bool, expected: "_ExpectedWarnings",
         n_jobs: int = 2) -> Path:
    r = _Run(out, QUICK if quick else FULL, jobs=n_jobs)
    room = _photo_room(r)
    r.sections["recording"] = room["recording"]
    _photo_room_sim(r)
    hall = _sports_hall(r)
    _homing(r, room, hall)
    if data_dir is not None:
        _real_imagery(r, data_dir, room["textons"])
    for src, dst in ((room["recording"] / "preview.png", "arena-preview.png"),
                     (hall["recording"] / "preview.png", "sports-hall-preview.png"),
                     (r.work / "textons.png", "textons.png"), (r.work / "textons-histogram.png", "textons-histogram.png")):
        if src.is_file():
            shutil.copyfile(src, out / dst)
    with r.step("measure representation speeds"):
        r.sections["rates"] = measure_rates(r.sections["homing_study"].folder / "thesis" / r.plan.hall_routes[0])
    r.sections["cpu_s"] = r.cpu
    r.sections["warning_counts"] = expected.counts
    report = write_report(out, r.sections, r.timings, data_dir)
    problems = verify_results(out)
    (out / "checks.json").write_text(json.dumps({"problems": problems, "timings_s": r.timings, "cpu_s": r.cpu}, indent=2) + "\n")
    if problems:
        raise FamcliError("the reproduction's results failed their checks: " + "; ".join(problems))
    if not keep_work:
        freed = _prune_work(r.work)
        info(f"removed the intermediate renders ({freed / 1e6:,.0f} MB; --keep-work keeps them)")
    info(f"\nwrote {report} and {report.with_suffix('.html')} in {sum(r.timings.values()):.0f} s; all checks passed")
    return report


@click.command("reproduce", context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=Path("results"), show_default=True,
              help="Results folder (replaced if an earlier reproduction made it).")
@click.option("--quick", is_flag=True, help="The reduced form CI runs (about a minute).")
@click.option("--data", "data_dir", type=click.Path(exists=True, file_okay=False, path_type=Path), default=None,
              help="A folder holding the Poly Haven panoramas (adds the real-imagery tables).")
@click.option("--keep-work", is_flag=True, help="Keep the intermediate renders (frames, videos, bags) under OUT/work.")
@click.option("--jobs", "-j", "n_jobs", type=click.IntRange(1, None), default=2, show_default=True,
              help="Parallel workers of each step (the results do not depend on them).")
@click.option("--debug", is_flag=True, help="Show tracebacks for errors.")
def reproduce(out: Path, quick: bool, data_dir: Path | None, keep_work: bool, n_jobs: int, debug: bool) -> None:
    """The thesis's validation end to end, offline, on the embedded photo room (``make reproduce``)."""
    run(out, quick=quick, data_dir=data_dir, keep_work=keep_work, n_jobs=n_jobs)


def main(argv: list[str] | None = None) -> None:
    """``python -m famcli.reproduce``, with famcli's error contract (one ``Error:`` line, exit 1; 2 for a command-line mistake)."""
    from famcli.cli.main import main as famcli_main

    famcli_main(argv, command=reproduce, prog_name="python -m famcli.reproduce")


if __name__ == "__main__":
    from famcli.cli.main import run_as_program

    run_as_program(main)
