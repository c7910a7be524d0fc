"""Setup notes for REPORT.md, written from what each step's ``run.json`` (and ``route.csv``) records.

Nothing here is a fixed sentence about the run: grids, sizes, the way frames were written, photograph counts,
rates, noise, homes and route starts are read from the files the commands wrote, so a note cannot name a step
that did not run or a count the run does not have. What the thesis did is quoted beside it, as the thesis's.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

__all__ = ["scene_setup_note", "homing_setup_note", "photo_count", "read_run"]


def read_run(folder: Path) -> dict:
    """A step's run.json."""
    return json.loads((Path(folder) / "run.json").read_text())


def photo_count(world: dict) -> int:
    """Framed photographs of a world as its ``describe()`` records it (0 for worlds without any)."""
    return int(world.get("n_photos", len(world.get("photos", []))))


def _world_words(world: dict) -> str:
    name = world.get("name", "world")
    size = world.get("size_m")
    dims = f" ({size[0]:g}×{size[1]:g}×{size[2]:g} m)" if size else ""
    n = photo_count(world)
    return f"the {name.replace('-', ' ')}{dims}, {n} framed photograph{'s' if n != 1 else ''}"


def _grid_words(grid) -> tuple[str, int]:
    nx, ny = (grid, grid) if isinstance(grid, int) else tuple(grid)
    return f"{nx}×{ny}", int(nx) * int(ny)


def _patch_words(textons: dict, width: int, height: int) -> str:
    k = int(textons.get("patch_size", 5))
    total = (width - k + 1) * (height - k + 1)
    n = textons.get("patches_per_image")
    if n is None:
        return f"all {width - k + 1}×{height - k + 1} = {total:,} {k}×{k} patches of each {width}×{height} frame"
    return f"a seeded random {int(n):,} of the {total:,} {k}×{k} patches of each {width}×{height} frame"


def scene_setup_note(label: str, recording: Path, rotation_dir: Path, translation_dir: Path | None = None,
                     thesis: str = "") -> str:
    """The setup under one comparison table, from the render's and the analyses' run.json.

    ``recording`` is the ``datasets render`` folder; ``rotation_dir``/``translation_dir`` the analyses'
    output folders; ``thesis`` what the thesis's table used, quoted after famcli's.
    """
    render = read_run(recording)
    # the layout as planned (spacings resolved); the summary has what the options left to the world
    cam, lay = render["parameters"]["camera"], {**render["parameters"]["layout"], **{
        k: v for k, v in render.get("summary", {}).items() if k in ("spacing_m", "translation_spacing_m")}}
    world = render["inputs"]["world"]
    grid, n = _grid_words(lay["grid"])
    w, h = int(cam["width"]), int(cam["height"])
    ss = int(lay.get("supersample", 1))
    rendered = f"rendered at {w * ss}×{h * ss} and area-averaged to {w}×{h}" if ss > 1 else f"rendered at {w}×{h}"
    written = ("written as MP4 videos and read back with `famcli extract video --rotation`" if lay["turns"] == "videos"
               else "written directly as a dataset of frames (no video codec)")
    rot = read_run(rotation_dir)["parameters"]
    reps = rot["representations"]
    parts = [f"{label} setup (read from this run's run.json files): {grid} = {n} places {lay['spacing_m']:g} m apart "
             f"in {_world_words(world)}; {lay['headings']} headings per place, frames {rendered}, {written}"]
    if "raw" in reps:
        rw, rh = reps["raw"]["size"]
        parts.append(f"raw pixels {rw}×{rh}")
    if "textons" in reps:
        parts.append("textons on " + _patch_words(reps["textons"], w, h))
    if "hsv" in reps:
        hsv = reps["hsv"]
        parts.append(f"HSV on the frame ({hsv['bins']} hue + {hsv['bins']} value bins, pixels of saturation "
                     f"≥ {hsv['min_saturation']:g})")
    parts.append(f"smoothing reading `{rot.get('smoothing', 'circular')}`, BoA unsmoothed")
    if translation_dir is not None and (Path(translation_dir) / "run.json").is_file():
        tgrid, tn = _grid_words(lay["translation_grid"])
        traw = read_run(translation_dir)["parameters"]["representations"].get("raw", {}).get("size")
        parts.append(f"translation {tgrid} = {tn} stills {lay['translation_spacing_m']:g} m apart at one heading"
                     + (f", raw pixels {traw[0]}×{traw[1]}" if traw else ""))
    note = "; ".join(parts) + "."
    return note + (f" Thesis: {thesis}" if thesis else "")


def _rates_words(rates_hz: dict) -> str:
    """Control rates per representation (one per representation: every memory of it runs at its rate)."""
    names = {"raw": "raw pixels", "textons": "textons", "hsv": "HSV"}
    by_rep: dict[str, set] = {}
    for key, hz in rates_hz.items():
        by_rep.setdefault(key.split("/")[0], set()).add(float(hz))
    return ", ".join(f"{names.get(r, r)} {'/'.join(f'{v:g}' for v in sorted(hz))} Hz" for r, hz in by_rep.items())


def homing_setup_note(folder: Path, setups: Sequence | None = None) -> str:
    """The setup of a homing run (a ``simulate homing`` folder), or of the sports-hall study (its folder and setups)."""
    import pandas as pd

    folder = Path(folder)
    if setups is not None:
        first = next(iter(sorted(folder.glob("thesis/*/run.json"))), None) or next(iter(sorted(folder.glob("*/*/run.json"))))
        run = json.loads(first.read_text())
        p = run["parameters"]
        homes = []
        for route_csv in sorted(folder.glob("thesis/*/route.csv")):
            r = pd.read_csv(route_csv)
            homes.append(f"{route_csv.parent.name}: home at ({r.x.iloc[0]:.2f}, {r.y.iloc[0]:.2f}) m, "
                         f"{r.distance_m.iloc[-1]:.1f} m long")
        thesis = next((s for s in setups if s.name == "thesis"), None)
        cam = p["camera"]
        sizes = {k.split("/")[0] + "/" + k.split("/")[1]: v for k, v in p["models"].items()}
        raw = sizes.get("raw/perfect", {}).get("representation", {}).get("size")
        raw_i = sizes.get("raw/infomax", {}).get("representation", {}).get("size")
        words = [f"Study setup (read from this run's run.json and route.csv): {_world_words(p['world'])}; camera "
                 f"{cam['width']}×{cam['height']}, {cam['hfov_deg']:g}° wide; the stored and matched part of each view "
                 f"its centre third (the window rule)"]
        if raw:
            words.append(f"raw pixels {raw[0]}×{raw[1]} of that third" + (f" (Infomax {raw_i[0]}×{raw_i[1]})" if raw_i
                                                                          else ""))
        words.append(f"speed {p['homing']['speed_m_s']:g} m/s; rates " + _rates_words(run["rates_hz"]))
        if homes:
            words.append("routes: " + "; ".join(homes))
        replicated = next((s for s in setups if s.name == "replicated"), None)
        if thesis is not None and replicated is not None:
            words.append(f"heading noise: none in the noise-free flights, {replicated.noise_text()} in the "
                         f"{replicated.trials} replicated trial{'s' * (replicated.trials != 1)} per model")
        words.append(f"a flight stops within {p['homing']['stop_radius_m']:g} m of home")
        return "; ".join(words) + "."
    run = read_run(folder)
    p = run["parameters"]
    h = p["homing"]
    route = pd.read_csv(folder / "route.csv")
    noise = (f"{h['noise_deg_per_sqrt_s']:g}°/√s" if h.get("noise_deg_per_sqrt_s") else
             f"{h['noise_deg']:g}° per step" if h.get("noise_deg") else "none")
    trials = pd.read_csv(folder / "trials.csv")
    world = p["world"]
    recorded = run["inputs"]["world"]
    where = (_world_words(world) if "size_m" in world else
             f"the recorded world {recorded.get('path', recorded) if isinstance(recorded, dict) else recorded}")
    return (f"Setup (read from run.json and route.csv): {where}; camera {p['camera']['width']}×{p['camera']['height']}; "
            f"home at ({route.x.iloc[0]:.2f}, {route.y.iloc[0]:.2f}) m, route {route.distance_m.iloc[-1]:.1f} m; rates "
            + _rates_words(run["rates_hz"])
            + f"; heading noise {noise}; {trials.trial.nunique()} trial(s) per model; a flight stops within "
            f"{h['stop_radius_m']:g} m of home.")
