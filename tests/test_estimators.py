"""Common checks over every registered representation and memory (in the spirit of scikit-learn's
``check_estimator``): parameters round-trip, use before fit raises NotFittedError, save/load keeps
every score, a seed makes runs repeat, and outputs have the declared dtype and shape.

The registries are walked, so a newly registered representation or memory is checked too (its
factory below must then be given; the first test fails until it is).
"""

from __future__ import annotations

import numpy as np
import pytest

from famcli.errors import InputError, NotFittedError
from famcli.features import REGISTRY, TextonDictionary, make_representation, representation_from_params
from famcli.memory import Memory, load_memory, make_memory, memory_kinds

RNG = np.random.default_rng(42)
IMAGES = RNG.integers(0, 256, (5, 24, 40, 3), dtype=np.uint8)
DICTIONARY = TextonDictionary(n_textons=6, patch_size=3, patches_per_image=200, n_init=1, random_state=0).fit(IMAGES)

#: How to build each registered representation for the checks (and the dictionary it needs).
REPRESENTATIONS = {
    "raw": dict(size=(10, 6)),
    "edges": dict(size=(10, 6)),
    "hsv": dict(bins=8),
    "textons": dict(dictionary=DICTIONARY, patches_per_image=50, random_state=3),
}
MEMORIES = {
    "perfect": dict(),
    "infomax": dict(n_novelty=7, epochs=3, random_state=1),
}


def test_every_registered_estimator_has_a_factory():
    assert set(REGISTRY) == set(REPRESENTATIONS)
    assert set(memory_kinds()) == set(MEMORIES)


def _rep(name):
    return make_representation(name, **REPRESENTATIONS[name])


@pytest.mark.parametrize("name", sorted(REPRESENTATIONS))
def test_representation_params_round_trip(name):
    rep = _rep(name)
    params = rep.get_params()
    assert params["name"] == name
    again = representation_from_params(params, dictionary=DICTIONARY if name == "textons" else None)
    assert type(again) is type(rep) and again.get_params() == params
    np.testing.assert_array_equal(again.encode(IMAGES), rep.encode(IMAGES))


@pytest.mark.parametrize("name", sorted(REPRESENTATIONS))
def test_representation_output_dtype_shape_and_determinism(name):
    X = _rep(name).encode(IMAGES)
    assert X.dtype == np.float32 and X.ndim == 2 and len(X) == len(IMAGES) and np.isfinite(X).all()
    np.testing.assert_array_equal(_rep(name).encode(IMAGES), X)  # a fresh instance with the same seed
    np.testing.assert_array_equal(_rep(name).encode(IMAGES[2:3], first_index=2)[0], X[2])
    # first_index is declared by every representation: chunks numbered by their position repeat one batch
    rep = _rep(name)
    parts = np.concatenate([rep.encode(IMAGES[:2], first_index=0), rep.encode(IMAGES[2:], first_index=2)])
    np.testing.assert_array_equal(parts, X)


@pytest.mark.parametrize("name", sorted(REPRESENTATIONS))
def test_representation_windows_equal_encoding_each_window(name):
    rep = _rep(name)
    image = IMAGES[0]
    starts = np.array([0, 3, 11, 26])
    crops = np.stack([image[:, s : s + 14] for s in starts])
    fast = rep.encode_windows(image, starts, 14)
    assert fast.dtype == np.float32 and fast.shape == (len(starts), rep.encode(crops).shape[1])
    if name == "textons":  # a subsample shares one pattern over the windows: same counts, other draws
        np.testing.assert_allclose(fast.sum(axis=1), 1.0, rtol=1e-6)
        full = make_representation("textons", dictionary=DICTIONARY)  # all patches: exact
        np.testing.assert_allclose(full.encode_windows(image, starts, 14), full.encode(crops), atol=1e-6)
    else:
        np.testing.assert_allclose(fast, rep.encode(crops), rtol=1e-6, atol=1e-7)


def test_texton_estimators_refuse_use_before_fit(tmp_path):
    unfitted = TextonDictionary(n_textons=4, patch_size=3)
    for use in (lambda: unfitted.transform(np.zeros((1, 9))), unfitted.checksum,
                lambda: unfitted.save(tmp_path / "d.npz"),
                lambda: make_representation("textons", dictionary=unfitted)):
        with pytest.raises(NotFittedError, match="not fitted"):
            use()
    assert not (tmp_path / "d.npz").exists()


def test_texton_dictionary_save_load_keeps_every_vector(tmp_path):
    path = DICTIONARY.save(tmp_path / "d.npz")
    back = TextonDictionary.load(path)
    assert back.checksum() == DICTIONARY.checksum() and back.get_params() == DICTIONARY.get_params()
    rep = make_representation("textons", dictionary=path, patches_per_image=50, random_state=3)
    np.testing.assert_array_equal(rep.encode(IMAGES), _rep("textons").encode(IMAGES))


def _vectors(d=12, n=9, seed=0):
    rng = np.random.default_rng(seed)
    return rng.random((n, d)).astype(np.float32), rng.random((4, d)).astype(np.float32)


@pytest.mark.parametrize("kind", sorted(MEMORIES))
def test_memory_params_round_trip(kind):
    mem = make_memory(kind, **MEMORIES[kind])
    params = mem.get_params()
    assert set(params) == set(type(mem).param_names)
    assert type(mem)(**params).get_params() == params  # a clone from its parameters
    assert mem.set_params(**params) is mem and mem.get_params() == params
    with pytest.raises(InputError, match="no parameter 'colour'"):
        mem.set_params(colour=1)


@pytest.mark.parametrize("kind", sorted(MEMORIES))
def test_memory_use_before_fit_raises_not_fitted(kind, tmp_path):
    mem = make_memory(kind, **MEMORIES[kind])
    assert not mem.is_fitted
    for use in (lambda: mem.score_samples(np.zeros((1, 12))), lambda: mem.save(tmp_path / "m.npz")):
        with pytest.raises(NotFittedError, match="not fitted"):
            use()
    assert not (tmp_path / "m.npz").exists()


@pytest.mark.parametrize("kind", sorted(MEMORIES))
def test_memory_save_load_scores_identically_and_output_shape(kind, tmp_path):
    X, Q = _vectors()
    mem = make_memory(kind, representation={"name": "raw", "size": [4, 3]}, **MEMORIES[kind]).fit(X)
    s = mem.score_samples(Q)
    assert s.dtype == np.float64 and s.shape == (len(Q),) and np.isfinite(s).all()
    back = load_memory(mem.save(tmp_path / "m.npz"))
    assert type(back) is type(mem) and back.get_params() == mem.get_params()
    np.testing.assert_array_equal(back.score_samples(Q), s)
    assert type(mem).load(tmp_path / "m.npz").get_params() == mem.get_params()
    assert Memory.load(tmp_path / "m.npz").kind == kind
    with pytest.raises(InputError, match="length 5"):
        mem.score_samples(np.zeros((2, 5)))


@pytest.mark.parametrize("kind", sorted(MEMORIES))
def test_memory_is_deterministic_under_its_seed(kind):
    X, Q = _vectors(seed=3)
    a = make_memory(kind, **MEMORIES[kind]).fit(X).score_samples(Q)
    b = make_memory(kind, **MEMORIES[kind]).fit(X).score_samples(Q)
    np.testing.assert_array_equal(a, b)
