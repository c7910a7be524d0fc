"""Benchmark: ``famcli analyze rotation`` (25 places × 72 views × raw/textons/HSV) and ``analyze translation`` (7×7).

Datasets are generated in a temporary folder from the real Poly Haven panoramas
(``*_1k.hdr`` below ``python -m famcli.bench --data DATA``): rotation places cut with PanoramaCutter
(panorama k mod 12, turned by 37°·k so that no two places coincide); the
translation grid by projecting one panorama onto a 8 × 8 × 3 m box room. Frames
are 160×90 px PNG. The texton dictionary is given (trained once, not timed).

Timed: the whole command in-process (read, encode, score, metrics, tables, CSV,
JSON, four figures), and — side by side — the library's curve computation
against a straightforward reference (every representation reads and encodes each
frame one at a time, −SSD in a Python loop per view).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from famcli.bench import BenchTable, median_seconds, real_data

__all__ = ["run"]


def _write_rotation(target: Path, panos: list[Path], n_places: int, camera) -> None:
    from famcli.camera import PanoramaCutter
    from famcli.dataset import DatasetWriter
    from famcli.sources.panorama import read_panorama

    cache = {}
    with DatasetWriter(target, name="bench-rotation", camera=camera) as w:
        for k in range(n_places):
            p = panos[k % len(panos)]
            if p not in cache:
                cache[p] = PanoramaCutter(read_panorama(p), camera)
            for j, h in enumerate(np.arange(0, 360, 5.0)):
                w.add(cache[p].view(h + 37.0 * k), sequence=f"p{k:02d}", t=0.1 * j, x=float(k % 5), y=float(k // 5),
                      heading_deg=h, place=f"p{k:02d}")


def _write_translation(target: Path, panorama: Path, camera, n: int = 7, spacing_m: float = 0.5) -> None:
    from famcli.camera import direction_to_equirect, world_rays
    from famcli.dataset import DatasetWriter
    from famcli.sources.panorama import read_panorama

    pano = read_panorama(panorama)
    padded = np.concatenate([pano, pano[:, :1]], axis=1)
    d = world_rays(camera, 90.0)
    coords = (np.arange(n) - (n - 1) / 2) * spacing_m
    with DatasetWriter(target, name="bench-translation", camera=camera) as w:
        for r, y in enumerate(coords):
            for c, x in enumerate(coords):
                p = np.array([x, y, 1.0])
                with np.errstate(divide="ignore", invalid="ignore"):
                    ts = [np.where(d[..., 0] > 0, (4 - x) / d[..., 0], (-4 - x) / d[..., 0]),
                          np.where(d[..., 1] > 0, (4 - y) / d[..., 1], (-4 - y) / d[..., 1]),
                          np.where(d[..., 2] > 0, 2.0 / d[..., 2], -1.0 / d[..., 2])]
                t = np.min(np.stack([np.where(v > 0, v, np.inf) for v in ts]), axis=0)
                col, row = direction_to_equirect(p + t[..., None] * d - [0, 0, 1.0], pano.shape[1], pano.shape[0])
                img = cv2.remap(padded, col.astype(np.float32), row.astype(np.float32), cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_REPLICATE)
                w.add(img, sequence="grid", x=float(x), y=float(y), z=1.0, heading_deg=90.0, place=f"g{r}{c}")


def _reference_curves(ds, models) -> dict:
    """Straightforward: per representation, per place, read + encode each frame alone, −SSD in a loop."""
    out = {}
    f = ds.frames
    for name, model in models.items():
        rep = model.representation
        for place in ds.places():
            pos = np.flatnonzero((f["place"] == place).to_numpy())
            vecs = [rep.encode_one(ds.read_image(int(i))) for i in pos]
            trained = vecs[36]
            out[(name, place)] = np.array([-float(np.sum((v.astype(np.float64) - trained) ** 2)) for v in vecs])
    return out


def _run_cli(*args) -> None:
    from famcli.cli.runner import run_command

    run_command(["--quiet", *args])


def run(quick: bool = False, data_dir: Path | None = None) -> BenchTable:
    from famcli.analysis import build_models
    from famcli.analysis.rotation import rotation_curves, rotation_metrics
    from famcli.camera import Camera
    from famcli.dataset import Dataset
    from famcli.features.textons import TextonDictionary

    table = BenchTable("analyze rotation / translation")
    panos, lebombo = real_data(data_dir, "*_1k.hdr"), real_data(data_dir, "lebombo_1k.hdr")
    if not panos or not lebombo:
        table.notes.append("not run: needs the Poly Haven panoramas (python -m famcli.bench --data DIR, "
                           "with DIR holding *_1k.hdr, e.g. after make fetch-data)")
        return table
    repeat = 1 if quick else 3
    camera = Camera(160, 90, 90.0)
    with tempfile.TemporaryDirectory(prefix="famcli-bench-analysis-") as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        _write_rotation(tmp / "rot", panos, 25, camera)
        _write_translation(tmp / "tr", lebombo[0], camera)
        t_gen = time.perf_counter() - t0
        ds = Dataset.read(tmp / "rot")
        sample = np.concatenate([im for _, im in ds.iter_images(range(0, len(ds), 60))])
        dict_path = tmp / "textons.npz"
        TextonDictionary(patches_per_image=500, n_init=1, random_state=0).fit(sample).save(dict_path)
        reps, _ = build_models(["raw", "textons", "hsv"], ds, textons=dict_path)

        k = [0]

        def command_rotation():
            k[0] += 1
            _run_cli("analyze", "rotation", tmp / "rot", "-o", tmp / f"rot-out{k[0]}", "--textons", dict_path)

        def command_translation():
            k[0] += 1
            _run_cli("analyze", "translation", tmp / "tr", "-o", tmp / f"tr-out{k[0]}", "--textons", dict_path)

        def library():
            rotation_metrics(rotation_curves(ds, reps, progress_desc=None), (0, 10, 20, 30, 40, 50, 60, 70, 80, 90))

        t_cmd = median_seconds(command_rotation, repeat=repeat, warmup=0)
        t_lib = median_seconds(library, repeat=repeat, warmup=0)
        t_ref = median_seconds(lambda: _reference_curves(ds, reps), repeat=1, warmup=0)
        table.add("analyze rotation, 25 places × 72 views × raw/textons/HSV (command, incl. figures)",
                  f"{t_cmd:.2f} s", "", "", "< 10 s", t_cmd < 10.0)
        table.add("rotation curves + metrics + smoothing sweep (library) vs per-frame reference curves",
                  f"{t_lib:.2f} s", f"{t_ref:.2f} s", f"{t_ref / t_lib:.1f}× faster", "", None)
        t_tr = median_seconds(command_translation, repeat=repeat, warmup=0)
        table.add("analyze translation, 7×7 grid × raw/textons/HSV (command, incl. figure)",
                  f"{t_tr:.2f} s", "", "", "< 3 s", t_tr < 3.0)
        table.notes += [
            f"frames 160×90 px PNG cut from the Poly Haven panoramas (generated in {t_gen:.1f} s, not timed); "
            "texton dictionary given (K = 50, 5×5 patches, all patches per image when encoding)",
            f"medians of {repeat} run(s); reference = read + encode each frame per representation, −SSD in a Python loop",
            f"machine: {os.cpu_count()} cores, shared",
        ]
    return table


if __name__ == "__main__":
    print(run(quick=False, data_dir=Path(os.environ["FAMCLI_SHARED_DATASETS"])).markdown())
