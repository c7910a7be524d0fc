"""famcli.model: the one default policy, the spec → model seam, dataset encoding, and the same model from every command.

Expected values come from the thesis's parameters (docs/architecture.md §4, §6) and from
encoding the same frames by hand with the array-level representations.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from famcli.infra.errors import InputError, ParameterError
from famcli.features import RawPixels, TextonDictionary, TextonHistogram
from famcli.memory import PerfectMemory
from famcli.frames import encode_dataset
from famcli.model import FamiliarityModel, ModelSpec, build_model


def _model(rep, crop=None):
    return FamiliarityModel(rep, PerfectMemory(), crop=crop)


@pytest.fixture
def small_dataset(tmp_path):
    from famcli.dataset import DatasetWriter

    rng = np.random.default_rng(6)
    images = rng.integers(0, 256, (7, 18, 24, 3), dtype=np.uint8)
    with DatasetWriter(tmp_path / "ds", name="ds") as w:
        for i, img in enumerate(images):
            w.add(img, sequence="s", t=0.1 * i, heading_deg=10.0 * i)
    return tmp_path / "ds", images


def test_encode_dataset_streams_chunks_equal_to_one_batch(small_dataset):
    path, images = small_dataset
    raw = RawPixels(size=(12, 9))
    ref = raw.encode(images)
    for chunk in (1, 3, 256):
        np.testing.assert_array_equal(encode_dataset(path, _model(raw), chunk_size=chunk), ref)
    sel = [5, 0, 2]
    np.testing.assert_array_equal(encode_dataset(path, _model(raw), indices=sel, chunk_size=2), ref[sel])
    # 24 columns: the centre third is 8..15 (8 = ⌈24/3 − ½⌉, 16 = 24 − 8)
    cropped = encode_dataset(path, _model(RawPixels(size=None), crop="centre-third"), chunk_size=4)
    np.testing.assert_array_equal(cropped, RawPixels(size=None).encode(images[:, :, 8:16]))
    # subsampled textons: the seeds follow the position in the selection, not the chunk
    d = TextonDictionary.from_textons(np.random.default_rng(0).random((10, 25)), patch_size=5)
    tex = TextonHistogram(d, patches_per_image=30)
    np.testing.assert_array_equal(encode_dataset(path, _model(tex), chunk_size=2), tex.encode(images))


def test_encode_dataset_empty_selection_is_a_user_error(small_dataset):
    path, _ = small_dataset
    with pytest.raises(InputError, match="no frames selected"):
        encode_dataset(path, _model(RawPixels()), indices=[])
    with pytest.raises(InputError, match="0..6"):
        encode_dataset(path, _model(RawPixels()), indices=[7])


def test_encode_dataset_holds_one_chunk_of_images_at_a_time():
    # A stand-in dataset that records how many images each chunk brings and how many are alive.
    class Streamed:
        root = "streamed"

        def __init__(self, n):
            self.n, self.chunks = n, []

        def __len__(self):
            return self.n

        def iter_images(self, positions, chunk_size=256, gray=False):
            for s in range(0, len(positions), chunk_size):
                pos = positions[s : s + chunk_size]
                self.chunks.append(len(pos))
                # frame i is filled with the value i % 256, so the encoded means identify the frames
                yield pos, np.repeat((np.asarray(pos) % 256).astype(np.uint8)[:, None, None], 8, 1).repeat(8, 2)

    ds = Streamed(1000)
    X = encode_dataset(ds, _model(RawPixels(size=(2, 2))), chunk_size=64)
    assert ds.chunks == [64] * 15 + [40]
    np.testing.assert_allclose(X[:, 0] * 255.0, np.arange(1000) % 256, atol=1e-4)


# -- the one default policy -------------------------------------------------------------------------
def test_default_policy_by_hand():
    # Infomax raw pixels: 16×12 = 192 inputs (thesis ch. 5), crop or not.
    for crop in (None, "centre-third"):
        m = build_model(ModelSpec("raw", "infomax", crop=crop))
        assert m.representation.get_params() == {"name": "raw", "size": [16, 12]}
        assert m.memory.get_params() == {"n_novelty": 200, "epochs": 500, "learning_rate": 1e-3, "standardize": True,
                                         "order": "sample", "random_state": 0, "init": "thesis"}
    # Otherwise the thesis's 64×36 frame; the centre third keeps 22 of its 64 columns (21 on either side).
    assert build_model(ModelSpec("raw")).representation.size == (64, 36)
    assert build_model(ModelSpec("raw", crop="centre-third")).representation.size == (22, 36)
    assert build_model(ModelSpec("edges", crop=(0.25, 0.75))).representation.size == (32, 36)
    assert build_model(ModelSpec("raw", representation_params={"size": (8, 4)})).representation.size == (8, 4)
    assert build_model(ModelSpec("raw", "infomax", memory_params={"n_novelty": 7}, seed=5)).memory.random_state == 5
    # the Infomax initialisation and input standardisation are spec parameters, recorded in the spec's dict
    spec = ModelSpec("raw", "infomax", memory_params={"init": "baddeley", "standardize": False})
    assert (spec.to_dict()["memory_params"]["init"], spec.to_dict()["memory_params"]["standardize"]) == ("baddeley", False)
    assert (build_model(spec).memory.init, build_model(spec).memory.standardize) == ("baddeley", False)
    with pytest.raises(ParameterError, match="init applies to infomax memories, not perfect"):
        ModelSpec("raw", "perfect", memory_params={"init": "baddeley"})


def test_spec_refuses_what_does_not_apply():
    with pytest.raises(ParameterError, match="size applies to the edges and raw representations, not hsv") as err:
        ModelSpec("hsv", representation_params={"size": (8, 8)})
    assert err.value.param == "size"
    with pytest.raises(ParameterError, match="n_novelty applies to infomax memories, not perfect"):
        ModelSpec("raw", "perfect", memory_params={"n_novelty": 3})
    with pytest.raises(ParameterError, match="unknown representation 'sift'"):
        ModelSpec("sift")
    with pytest.raises(ParameterError, match="unknown memory kind 'hopfield'"):
        ModelSpec("raw", "hopfield")
    with pytest.raises(ParameterError, match="texton dictionary") as err:
        build_model(ModelSpec("textons"))
    assert err.value.param == "textons"
    for e in (err.value,):
        assert "--" not in str(e)


def test_fallback_textons_recipe_is_the_same_everywhere():
    from famcli.model import FALLBACK_TEXTONS, fallback_textons

    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, (40, 20, 30, 3), dtype=np.uint8)
    m = build_model(ModelSpec("textons", crop="centre-third", seed=4), training_images=images)
    d = m.representation.dictionary
    assert (d.n_textons, d.patch_size, d.patches_per_image, d.n_init, d.random_state) == (50, 5, 500, 1, 4)
    assert d.n_images_ == 32  # at most 32 images, spread evenly over the 40
    assert m.notes["textons"]["dictionary"] == "fallback" and FALLBACK_TEXTONS["n_textons"] == 50
    # the same images, cropped as the spec crops them, give the same dictionary
    again = fallback_textons(images[:, :, 10:20], seed=4)
    assert again.checksum() == d.checksum()
    assert fallback_textons(images[:3, :10, :10]).random_state == 0  # the documented default seed


# -- the same spec through every command that builds a model ---------------------------------------------
def _write(root, rows, size=(96, 54)):
    from famcli.dataset import DatasetWriter

    rng = np.random.default_rng(7)
    with DatasetWriter(root, name=root.name) as w:
        for row in rows:
            w.add(rng.integers(0, 256, (size[1], size[0], 3), dtype=np.uint8), **row)
    return root


@pytest.fixture(scope="module")
def seam_data(tmp_path_factory):
    base = tmp_path_factory.mktemp("seam")
    rot = _write(base / "rot", [dict(sequence=f"p{k}", place=f"p{k}", x=float(k), y=0.0, z=1.0, heading_deg=float(h))
                                for k in range(2) for h in range(0, 360, 30)])
    grid = _write(base / "grid", [dict(sequence="g", place=f"g{i}{j}", x=float(i), y=float(j), z=1.0, heading_deg=90.0)
                                  for i in range(3) for j in range(3)])
    route = _write(base / "route", [dict(sequence="r", x=0.25 * i, y=0.0, z=1.0, heading_deg=180.0) for i in range(8)])
    return base, rot, grid, route


def test_build_memory_raw_infomax_stores_16x12_by_default(seam_data, cli):
    base, rot, _, _ = seam_data
    out = base / "im.npz"
    r = cli("--quiet", "build-memory", rot, "-o", out, "--representation", "raw", "--kind", "infomax",
            "--epochs", "2", "--novelty", "5")
    assert r.exit_code == 0, r.stderr
    with np.load(out, allow_pickle=False) as z:
        header = json.loads(bytes(z["header"]))
        assert z["weights"].shape == (5, 192)
    assert header["representation"] == {"name": "raw", "size": [16, 12]} and header["n_features"] == 192


@pytest.mark.slow  # a whole pipeline (make test runs it; -m 'not slow' skips it)
def test_every_command_builds_the_same_model_from_the_same_options(seam_data, cli):
    """raw pixels + Infomax with the defaults: the stored header, the analyses' and the simulations'
    run.json all record the same representation and memory parameters (famcli.model's policy)."""
    base, rot, grid, route = seam_data
    want_rep = {"name": "raw", "size": [16, 12]}
    want_mem = {"kind": "infomax", "n_novelty": 200, "epochs": 500, "learning_rate": 1e-3, "standardize": True,
                "order": "sample", "random_state": 0, "init": "thesis"}
    seen = {}
    assert cli("--quiet", "build-memory", rot, "-o", base / "m.npz", "--representation", "raw", "--kind", "infomax",
               "--place", "p0").exit_code == 0
    with np.load(base / "m.npz", allow_pickle=False) as z:
        h = json.loads(bytes(z["header"]))
    seen["build-memory"] = (h["representation"], {"kind": h["kind"], **h["params"]})
    for cmd, data in (("rotation", rot), ("translation", grid)):
        out = base / cmd
        r = cli("--quiet", "analyze", cmd, data, "-o", out, "--representations", "raw", "--memory", "infomax",
                *(["--step", "30"] if cmd == "rotation" else []))
        assert r.exit_code == 0, r.stderr
        m = json.loads((out / "run.json").read_text())["parameters"]["models"]["raw"]
        seen[f"analyze {cmd}"] = (m["representation"], m["memory"])
    out = base / "homing"
    r = cli("--quiet", "simulate", "homing", "photo-room", "--route", "straight", "-o", out, "--size", "48x24",
            "--route-length-m", "1", "--home", "-2,0", "--representations", "raw", "--memory", "infomax",
            "--max-steps", "1")
    assert r.exit_code == 0, r.stderr
    m = json.loads((out / "run.json").read_text())["parameters"]["models"]["raw/infomax/window"]
    seen["simulate homing"] = (m["representation"], m["memory"])
    out = base / "open-loop"
    r = cli("--quiet", "simulate", "route", route, "-o", out, "--representations", "raw", "--memory", "infomax")
    assert r.exit_code == 0, r.stderr
    spec = json.loads((out / "run.json").read_text())["parameters"]["models"][0]
    seen["simulate route"] = ({"name": "raw", **spec["representation_params"]},
                              {"kind": spec["memory"], **spec["memory_params"]})
    out = base / "sweep"
    r = cli("--quiet", "sweep", "-o", out, "--param", "seed=0", "--", "analyze", "rotation", rot,
            "--representations", "raw", "--memory", "infomax", "--step", "30")
    assert r.exit_code == 0, r.stderr
    m = json.loads((out / "runs" / "000" / "run.json").read_text())["parameters"]["models"]["raw"]
    seen["sweep"] = (m["representation"], m["memory"])
    for command, (rep, mem) in seen.items():
        assert rep == want_rep, command
        assert mem == want_mem, command


# -- issue 17: tests that bite the surviving mutants of famcli.model ---------------------------------------
def test_spec_normalise_one_spelling_from_either_place():
    # given as the spec's field or inside representation_params, "zscore" reaches the representation
    for spec in (ModelSpec("raw", normalise="zscore"), ModelSpec("raw", representation_params={"normalise": "zscore"})):
        assert spec.normalise == "zscore" and spec.representation_params["normalise"] == "zscore"
        assert build_model(spec).representation.get_params() == {"name": "raw", "size": [64, 36], "normalise": "zscore"}
    # "none" is spelt None (as encoded), and the representation records no normalisation
    spec = ModelSpec("raw", normalise="none")
    assert spec.normalise is None and spec.representation_params["normalise"] is None
    assert build_model(spec).representation.get_params() == {"name": "raw", "size": [64, 36]}


def test_spec_for_frames_keeps_the_cropped_aspect_ratio():
    # 96×54 frames, centre third: columns 32..64 (32 = ⌈96/3 − ½⌉), so 32×54 → a width of 32 keeps height 54
    spec = ModelSpec("raw", representation_params={"size": (32, None)}, crop="centre-third")
    assert spec.for_frames(96, 54).representation_params["size"] == (32, 54)
    # no crop: 96×54 → width 32 gives height 18
    assert ModelSpec("raw", representation_params={"size": (32, None)}).for_frames(96, 54).representation_params["size"] == (32, 18)
    assert ModelSpec("raw", crop=(0.25, 0.75)).to_dict()["crop"] == [0.25, 0.75]
    # a width-only size must be resolved before a model is built
    with pytest.raises(ParameterError, match="resolve it first") as err:
        build_model(ModelSpec("raw", representation_params={"size": (32, None)}))
    assert err.value.param == "size"


def test_spec_refusal_names_who_takes_the_parameter():
    with pytest.raises(ParameterError, match=r"patches_per_image applies to the textons representation, not raw"):
        ModelSpec("raw", representation_params={"patches_per_image": 10})
    with pytest.raises(ParameterError, match=r"colour applies to no representation, not raw"):
        ModelSpec("raw", representation_params={"colour": 1})
    with pytest.raises(ParameterError, match=r"colour applies to no memory, not perfect"):
        ModelSpec("raw", memory_params={"colour": 1})


def test_frame_size_prefers_the_recorded_camera():
    class Camera:
        width, height = 640, 480

    class Stand:
        camera = Camera()

        def read_image(self, i):
            return np.zeros((18, 24, 3), np.uint8)

    from famcli.model import frame_size

    assert frame_size(Stand()) == (640, 480)
    Stand.camera = None
    assert frame_size(Stand()) == (24, 18)


def test_spread_is_evenly_spaced_first_and_last():
    from famcli.model import _spread

    # linspace(0, 9, 3) = 0, 4.5, 9 → rounded half to even: 0, 4, 9
    np.testing.assert_array_equal(_spread(10, 3), [0, 4, 9])
    np.testing.assert_array_equal(_spread(4, 32), [0, 1, 2, 3])


def test_model_records_its_representation_and_clones_its_memory():
    from famcli.memory import Infomax

    m = FamiliarityModel(RawPixels(size=(12, 9)), Infomax(n_novelty=7, epochs=3))
    assert m.memory.representation == {"name": "raw", "size": [12, 9]}
    fresh = m.new_memory()
    assert isinstance(fresh, Infomax) and (fresh.n_novelty, fresh.epochs) == (7, 3)
    assert fresh.representation == {"name": "raw", "size": [12, 9]}
    spec = ModelSpec("raw", representation_params={"size": (12, 9)})
    assert build_model(spec).spec is spec


def test_timings_accumulate_exactly(monkeypatch, small_dataset):
    from types import SimpleNamespace

    import famcli.model as model_module

    _, images = small_dataset
    clock = iter([0.0, 1.0, 3.0, 10.0, 14.0, 15.0])
    m = FamiliarityModel(RawPixels(size=(12, 9)), PerfectMemory()).fit(images)
    # famcli.model's own clock only (other modules keep the real one)
    monkeypatch.setattr(model_module, "time", SimpleNamespace(perf_counter=lambda: next(clock)))
    m.score(images[:2])
    m.score_windows(images[0], [0, 4], 12)
    # encode: (1 − 0) + (14 − 10) = 5; score: (3 − 1) + (15 − 14) = 3; two calls
    assert m.timings_s == {"encode": 5.0, "score": 3.0} and m.calls == 2
    m.reset_timings()
    assert m.timings_s == {"encode": 0.0, "score": 0.0} and m.calls == 0


def test_encode_dataset_is_float32_and_refuses_all_zero_vectors(small_dataset):
    path, _ = small_dataset
    assert encode_dataset(path, _model(RawPixels(size=(12, 9)))).dtype == np.float32

    class Black:
        root = "black"

        def __len__(self):
            return 3

        def iter_images(self, positions, chunk_size=256, gray=False):
            yield positions, np.zeros((len(positions), 8, 8, 3), np.uint8)

    with pytest.raises(InputError, match="every raw vector of the 3 frames of black is empty"):
        encode_dataset(Black(), _model(RawPixels(size=(2, 2))))


def test_select_frames_lists_at_most_20_known_names():
    import pandas as pd

    from famcli.frames import select_frames

    class Stand:
        root = "ds"

        def __init__(self, n_seq):
            self.names = [f"s{i:02d}" for i in range(n_seq)]
            self.frames = pd.DataFrame({"sequence": self.names or ["x"], "place": [""] * max(1, n_seq)})

        def sequences(self):
            return self.names

        def places(self):
            return []

    def message(n_seq, column="sequence"):
        with pytest.raises(InputError) as err:
            select_frames(Stand(n_seq), **{column + "s": ["nope"]})
        return str(err.value)

    twenty = ", ".join(f"s{i:02d}" for i in range(20))
    assert message(20).endswith(f"(sequences: {twenty})")
    assert message(21).endswith(f"(sequences: {twenty} …)")
    assert message(3).endswith("(sequences: s00, s01, s02)")
    assert message(3, "place").endswith("(places: none)")


def test_num_gives_json_numbers():
    from famcli.frames import _num

    assert _num(3.0) == 3 and isinstance(_num(3.0), int)
    assert _num("2.5") == 2.5 and isinstance(_num(2.5), float)
    assert _num(float("nan")) is None and _num("x") is None and _num(None) is None


def test_fit_dataset_records_what_it_stored(small_dataset):
    from famcli.dataset import Dataset
    from famcli.frames import fit_dataset

    path, images = small_dataset
    ds = Dataset.read(path)
    spec = ModelSpec("raw", representation_params={"size": (12, 9)})
    m = fit_dataset(build_model(spec), ds, indices=[3])
    np.testing.assert_array_equal(m.memory.vectors_, RawPixels(size=(12, 9)).encode(images[[3]]))
    assert m.memory.metadata == {
        "crop": None, "image_size": [24, 18], "dataset": "ds",
        "stored_frames": {"file": [ds.frames["file"][3]], "index": [3]},
        "model": {"representation": "raw", "representation_params": {"size": (12, 9)}, "memory": "perfect",
                  "memory_params": {}, "crop": None, "seed": 0}}
    # a model without a spec records none; a crop keeps 8 of 24 columns
    m = fit_dataset(_model(RawPixels(size=None), crop="centre-third"), ds, indices=[5, 1])
    assert m.memory.metadata["crop"] == [1 / 3, 2 / 3]
    assert m.memory.metadata["image_size"] == [8, 18] and "model" not in m.memory.metadata
    assert m.memory.metadata["stored_frames"]["index"] == [5, 1]
    np.testing.assert_array_equal(m.memory.vectors_, RawPixels(size=None).encode(images[[5, 1], :, 8:16]))


def test_load_model_takes_the_recorded_dictionary_only(tmp_path, small_dataset):
    from famcli.model import load_model

    _, images = small_dataset
    d = TextonDictionary.from_textons(np.random.default_rng(0).random((10, 25)), patch_size=5)
    tex = FamiliarityModel(TextonHistogram(d), PerfectMemory()).fit(images[:4])
    tex.memory.save(tmp_path / "t.npz")
    loaded = load_model(tmp_path / "t.npz", textons=d)
    np.testing.assert_array_equal(loaded.score(images), PerfectMemory().fit(TextonHistogram(d).encode(images[:4]))
                                  .score_samples(TextonHistogram(d).encode(images)))
    raw = FamiliarityModel(RawPixels(size=(12, 9)), PerfectMemory()).fit(images[:4])
    raw.memory.save(tmp_path / "r.npz")
    with pytest.raises(ParameterError, match="does not apply") as err:
        load_model(tmp_path / "r.npz", textons=d)
    assert err.value.param == "textons"
