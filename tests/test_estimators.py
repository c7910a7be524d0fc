"""Common checks over every registered representation and memory: scikit-learn's own
``check_estimator`` on every memory, and famcli's checks on top of it: parameters round-trip, use
before fit raises NotFittedError, save/load keeps every score, a seed makes runs repeat, and outputs
have the declared dtype and shape.

The registries are walked, so a newly registered representation or memory is checked too (its
factory below must then be given; the first test fails until it is).
"""

from __future__ import annotations

import numpy as np
import pytest

from famcli.infra.errors import InputError, NotFittedError, ParameterError
from famcli.features import REGISTRY, TextonDictionary, make_representation, representation_from_params
from famcli.memory import Infomax, Memory, load_memory, make_memory, memory_kinds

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
    "mb": dict(n_kcs=50, inputs_per_kc=1, active_fraction=0.1, random_state=1),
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


# --------------------------------------------------------------------------- scikit-learn's protocol
# (issue 16, item 9): clone, get_params(deep), set_params, and use inside Pipeline / GridSearchCV.

def _estimators():
    yield from ((kind, make_memory(kind, **params)) for kind, params in sorted(MEMORIES.items()))
    yield "textons", TextonDictionary(n_textons=6, patch_size=3, patches_per_image=200, n_init=1, random_state=0)


@pytest.mark.parametrize("name", [n for n, _ in _estimators()])
def test_sklearn_clone_gives_an_unfitted_copy_with_equal_params(name):
    from sklearn.base import clone

    est = dict(_estimators())[name]
    train, queries = _vectors()
    est.fit(IMAGES if name == "textons" else train)
    copy = clone(est)
    assert type(copy) is type(est) and copy is not est
    assert copy.get_params(deep=False) == est.get_params(deep=True) == est.get_params()
    with pytest.raises(NotFittedError):
        copy.transform(np.zeros((1, 9), np.float32)) if name == "textons" else copy.score_samples(queries)
    # The clone refits to the same numbers (its seed came along).
    if name == "textons":
        np.testing.assert_array_equal(copy.fit(IMAGES).textons_, est.textons_)
    else:
        np.testing.assert_array_equal(copy.fit(train).score_samples(queries), est.score_samples(queries))


@pytest.mark.parametrize("name", [n for n, _ in _estimators()])
def test_sklearn_set_params_checks_names_and_fit_checks_values(name):
    """scikit-learn's convention: set_params refuses unknown names only; a bad value is refused by fit."""
    est = dict(_estimators())[name]
    param = {"perfect": None, "infomax": "epochs", "mb": "n_kcs", "textons": "n_textons"}[name]
    train, _ = _vectors()
    if param is not None:
        assert est.set_params(**{param: 4}) is est and est.get_params()[param] == 4
        assert est.set_params(**{param: 0}).get_params()[param] == 0  # recorded as given
        with pytest.raises(ParameterError, match=f"{param} must be at least 1"):
            est.fit(IMAGES if name == "textons" else train)
        est.set_params(**{param: 2.5})
        with pytest.raises(ParameterError, match=f"{param} must be a whole number"):
            est.fit(IMAGES if name == "textons" else train)
    with pytest.raises(ParameterError, match="no parameter 'n_clusters'"):
        est.set_params(n_clusters=3)


@pytest.mark.parametrize("kind", list(MEMORIES))
def test_memories_pass_scikit_learns_own_estimator_checks(kind):
    """sklearn.utils.estimator_checks.check_estimator, all of it, on every memory: input validation in fit
    (2-D, finite, dense, numeric, non-empty, the feature count at scoring), clone, set_params, pickling,
    idempotent fits, no attributes set in __init__."""
    import warnings

    from sklearn.utils.estimator_checks import check_estimator

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "does not inherit from BaseEstimator", SkipTestWarning for array-API
        results = check_estimator(make_memory(kind, **MEMORIES[kind]), on_fail=None)
    ran = [r for r in results if r["status"] != "skipped"]
    failed = {r["check_name"]: str(r["exception"]).splitlines()[0] for r in ran if r["status"] == "failed"}
    assert len(ran) >= 35 and failed == {}


def test_grid_search_over_a_pipeline_picks_the_brute_force_best():
    """GridSearchCV(Pipeline(MinMaxScaler, Infomax)) over η and epochs, scored by how much more familiar the
    held-out route vectors are than off-route distractors; the brute force re-does every fold with the plain
    eq. 4 loop of tests/reference.py on hand-scaled vectors and must select the same parameters and score."""
    from sklearn.model_selection import GridSearchCV, KFold
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import MinMaxScaler

    from reference import infomax_scores

    rng = np.random.default_rng(7)
    route = np.cumsum(rng.normal(0, 0.3, (24, 10)), axis=0) + 5.0  # a smooth "route" of vectors
    distractors = rng.uniform(route.min(), route.max(), (12, 10))

    def scorer(estimator, X, y=None):
        return float(estimator.score_samples(X).mean() - estimator.score_samples(distractors).mean())

    grid = {"infomax__learning_rate": [1e-3, 2e-2, 1e-1], "infomax__epochs": [1, 6]}
    units = 5
    pipe = Pipeline([("scale", MinMaxScaler()), ("infomax", Infomax(n_novelty=units, random_state=3))])
    cv = KFold(n_splits=3)
    search = GridSearchCV(pipe, grid, scoring=scorer, cv=cv).fit(route)

    brute = {}
    for lr in grid["infomax__learning_rate"]:
        for epochs in grid["infomax__epochs"]:
            fold_scores = []
            for train, test in cv.split(route):
                lo, hi = route[train].min(axis=0), route[train].max(axis=0)
                scaled = lambda A: (A - lo) / (hi - lo)  # noqa: E731  (MinMaxScaler by hand)
                kw = dict(n_units=units, epochs=epochs, learning_rate=lr, seed=3)
                held = infomax_scores(scaled(route[train]), scaled(route[test]), **kw)
                novel = infomax_scores(scaled(route[train]), scaled(distractors), **kw)
                fold_scores.append(held.mean() - novel.mean())
            brute[(lr, epochs)] = float(np.mean(fold_scores))
    best = max(brute, key=brute.get)
    assert sorted(brute.values())[-1] - sorted(brute.values())[-2] > 1e-6  # one clear winner
    assert search.best_params_ == {"infomax__learning_rate": best[0], "infomax__epochs": best[1]}
    assert search.best_score_ == pytest.approx(brute[best], rel=1e-9)
    np.testing.assert_allclose(search.cv_results_["mean_test_score"],
                               [brute[(p["infomax__learning_rate"], p["infomax__epochs"])]
                                for p in search.cv_results_["params"]], rtol=1e-9)
    # The refitted best pipeline is a clone with the chosen parameters, fitted on the whole route.
    assert search.best_estimator_.named_steps["infomax"].get_params()["learning_rate"] == best[0]
    assert search.best_estimator_.named_steps["infomax"].n_samples_seen_ == len(route)
