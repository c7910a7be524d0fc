"""Tampered and mistaken memory files (issue 12 item 9): the header is checked field by field on load,
stored vectors must be finite, and famcli's other file kinds are recognised by their header."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import assert_user_error
from famcli.infra.errors import InputError
from famcli.features import TextonDictionary
from famcli.memory import Infomax, PerfectMemory, load_memory

REP = {"name": "raw", "size": [3, 2]}


@pytest.fixture
def good(tmp_path):
    mem = PerfectMemory(representation=REP).fit(np.random.default_rng(0).random((4, 6)).astype(np.float32))
    return mem.save(tmp_path / "good.npz")


def tamper(src, dst, header_change=None, **arrays):
    """Copy a memory file, editing its header (a function of the dict) and replacing arrays."""
    with np.load(src, allow_pickle=False) as z:
        header = json.loads(bytes(z["header"]).decode())
        stored = {k: z[k] for k in z.files if k != "header"}
    if header_change is not None:
        header_change(header)
    stored.update(arrays)
    with open(dst, "wb") as fh:
        np.savez(fh, header=np.frombuffer(json.dumps(header).encode(), np.uint8), **stored)
    return dst


CASES = {
    "size-text.npz": (lambda h: h.update(n_features="six"), {}, "header field n_features is \"six\", not a positive whole number"),
    "size-float.npz": (lambda h: h.update(n_features=6.5), {}, "header field n_features is 6.5"),
    "metadata-string.npz": (lambda h: h.update(metadata="crop=none"), {}, "header field metadata is \"crop=none\", not a mapping"),
    "version-string.npz": (lambda h: h.update(format_version="2"), {}, "header field format_version '2' is not a version"),
    "version-newer.npz": (lambda h: h.update(format_version=2), {}, "upgrade famcli"),
    "kind-unknown.npz": (lambda h: h.update(kind="hopfield"), {}, "header field kind is \"hopfield\", not a memory kind"),
    "params-list.npz": (lambda h: h.update(params=[1, 2]), {}, "header field params is [1, 2], not a mapping"),
    "params-unknown.npz": (lambda h: h.update(params={"n_novelty": 3}), {}, "unknown perfect parameter(s) n_novelty"),
    "no-kind.npz": (lambda h: h.pop("kind"), {}, "header field kind is missing"),
    "representation-text.npz": (lambda h: h.update(representation="raw"), {}, "header field representation is \"raw\""),
    "count-mismatch.npz": (lambda h: h.update(n_features=7), {}, "header field n_features says 7"),
    "nan-vectors.npz": (None, {"vectors": np.full((4, 6), np.nan, np.float32)}, "'vectors' holds NaN or infinite values"),
    "inf-vectors.npz": (None, {"vectors": np.array([[np.inf] * 6], np.float32)}, "holds NaN or infinite values"),
    "text-vectors.npz": (None, {"vectors": np.array(["a", "b"])}, "'vectors' is not numeric"),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_tampered_header_fields_are_named(good, tmp_path, name):
    change, arrays, words = CASES[name]
    path = tamper(good, tmp_path / name, change, **arrays)
    with pytest.raises(InputError) as err:
        load_memory(path)
    message = str(err.value)
    assert words in message and name in message and "\n" not in message


def test_infomax_with_non_finite_weights_or_zero_scale_is_refused(tmp_path):
    mem = Infomax(n_novelty=3, epochs=2, representation=REP).fit(np.random.default_rng(1).random((3, 6)))
    path = mem.save(tmp_path / "im.npz")
    w = np.array(mem.weights_)
    w[0, 0] = np.nan
    with pytest.raises(InputError, match="'weights' holds NaN"):
        load_memory(tamper(path, tmp_path / "nan.npz", weights=w))
    with pytest.raises(InputError, match="scale 0.0 is not positive"):
        load_memory(tamper(path, tmp_path / "scale.npz", standardization=np.array([0.0, 0.0])))


def test_infomax_init_and_standardisation_are_kept_in_the_header(tmp_path):
    X = np.random.default_rng(2).random((3, 6))
    mem = Infomax(n_novelty=3, epochs=2, init="baddeley", standardize=False, representation=REP).fit(X)
    path = mem.save(tmp_path / "im.npz")
    with np.load(path, allow_pickle=False) as z:
        params = json.loads(bytes(z["header"]).decode())["params"]
    assert params["init"] == "baddeley" and params["standardize"] is False
    back = load_memory(path)
    assert (back.init, back.standardize, back.offset_, back.scale_) == ("baddeley", False, 0.0, 1.0)
    np.testing.assert_array_equal(back.score_samples(X), mem.score_samples(X))
    # a file written before init was recorded is the thesis's initialisation (the one famcli had)
    old = load_memory(tamper(path, tmp_path / "old.npz", lambda h: h["params"].pop("init")))
    assert old.init == "thesis"
    with pytest.raises(InputError, match='header field params.init is "xavier", not one of thesis, baddeley'):
        load_memory(tamper(path, tmp_path / "init.npz", lambda h: h["params"].update(init="xavier")))
    with pytest.raises(InputError, match='header field params.standardize is "yes", not true or false'):
        load_memory(tamper(path, tmp_path / "std.npz", lambda h: h["params"].update(standardize="yes")))


def test_other_famcli_files_are_recognised_by_their_header(good, tmp_path):
    d = TextonDictionary(n_textons=3, patch_size=3, n_init=1).fit(np.random.default_rng(0).integers(0, 256, (2, 12, 12), np.uint8))
    dict_path = d.save(tmp_path / "textons.npz")
    with pytest.raises(InputError, match="textons.npz is a famcli texton dictionary, not a famcli memory"):
        load_memory(dict_path)
    with pytest.raises(InputError, match="good.npz is a famcli memory, not a famcli texton dictionary"):
        TextonDictionary.load(good)


@pytest.fixture
def tiny_dataset(tmp_path):
    from famcli.dataset import DatasetWriter

    with DatasetWriter(tmp_path / "ds", name="ds") as w:
        for i in range(3):
            w.add(np.full((2, 3, 3), 40 * i, np.uint8), sequence="s")
    return tmp_path / "ds"


def test_score_reports_tampered_memories_in_one_line(good, tmp_path, tiny_dataset, cli):
    cases = {
        "size.npz": (lambda h: h["representation"].update(size=["three", 2]), "header field representation"),
        "metadata.npz": (lambda h: h.update(metadata="none"), "header field metadata"),
        "version.npz": (lambda h: h.update(format_version="2"), "header field format_version"),
        "crop.npz": (lambda h: h["metadata"].update(crop="sideways"), "header field metadata.crop"),
    }
    for name, (change, words) in cases.items():
        path = tamper(good, tmp_path / name, change)
        assert_user_error(cli("score", path, tiny_dataset, "-o", tmp_path / "s.csv"), name, words)
    nan = tamper(good, tmp_path / "nan.npz", vectors=np.full((4, 6), np.nan, np.float32))
    assert_user_error(cli("score", nan, tiny_dataset, "-o", tmp_path / "s.csv"), "NaN")
    d = TextonDictionary(n_textons=3, patch_size=3, n_init=1).fit(np.random.default_rng(0).integers(0, 256, (2, 12, 12), np.uint8))
    assert_user_error(cli("score", d.save(tmp_path / "dict.npz"), tiny_dataset, "-o", tmp_path / "s.csv"),
                      "is a famcli texton dictionary, not a famcli memory")
    assert not (tmp_path / "s.csv").exists()


def test_a_loaded_infomax_memory_keeps_learning_where_it_stopped(tmp_path):
    from famcli.memory import save_memory

    rng = np.random.default_rng(31)
    X, more = rng.random((5, 12)), rng.random((2, 12))
    mem = Infomax(n_novelty=3, epochs=1, random_state=0).fit(X)
    path = save_memory(mem, tmp_path / "m.npz")
    loaded = load_memory(path)
    assert loaded.n_samples_seen_ == 5
    loaded.partial_fit(more)
    mem.partial_fit(more)
    assert loaded.n_samples_seen_ == mem.n_samples_seen_ == 7
    np.testing.assert_allclose(loaded.weights_, mem.weights_, rtol=1e-12)
    # overwrite=True replaces the file with the memory as it is now
    save_memory(mem, path, overwrite=True)
    np.testing.assert_allclose(load_memory(path).weights_, mem.weights_, rtol=1e-12)
