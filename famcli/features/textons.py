"""Texton dictionaries and texton histograms (thesis §2 Fig. 5, §6-2-2).

A *texton dictionary* is K cluster centres ("textons", thesis: K = 50) of
p × p image patches (thesis: p = 5, greyscale), found by k-means on patches
sampled from many images. Patches and textons are vectors on a 0–1 scale
(pixel / 255), row-major over (dy, dx) — and the channel last for colour.

A *texton histogram* assigns every patch x of an image (all
(H − p + 1)(W − p + 1) of them, or a seeded random sample of n, :mod:`famcli.features.sampling`) to its nearest
texton by squared Euclidean distance (the SSD),

    k*(x) = argmin_k ‖x − t_k‖² = argmin_k (‖x‖² − 2 x·t_k + ‖t_k‖²),

and counts them, normalised by the number of patches (thesis: "each cluster is
divided by the total number of patches extracted"), so it sums to 1:

    h_k = #{x : k*(x) = k} / #patches.

For the assignment ‖x‖² is the same for every k and drops out, so the
histogram is computed as argmax_k (x·t_k − ½‖t_k‖²): one float32 BLAS product
of the textons (augmented with −½‖t_k‖²) with the patch matrix (augmented with
a row of ones), in chunks of image rows that stay in cache; ties go to the
lowest texton index, as ``argmin`` does.
"""

from __future__ import annotations

import hashlib
import json
import numbers
import os
from pathlib import Path
from typing import Any, Iterable

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from famcli.infra.atomic import atomic_file
from famcli.infra.errors import InputError, NotFittedError, ParameterError
from famcli.features.base import as_batch, check_uint8
from famcli.features.raw import gray_batch
from famcli.infra.progress import progress, running

# The histogram (a representation) is in texton_histogram, its kernels in texton_labels, the figures in
# texton_figures: each imports this module, never the reverse.
__all__ = ["TextonDictionary", "DICTIONARY_FORMAT"]

#: Value of the ``format`` field in a saved dictionary's JSON header.
DICTIONARY_FORMAT = "famcli-texton-dictionary"
_FORMAT_VERSION = 1
#: Above this many patches ``fit`` uses MiniBatchKMeans (``minibatch=None``).
_MINIBATCH_ABOVE = 100_000


def _same_clustering(labels: np.ndarray, best: np.ndarray) -> bool:
    """Whether ``best`` is a function of ``labels`` (one partition, relabelled): scikit-learn's rule for
    not replacing the best restart by a rounding-error twin of it."""
    return len(np.unique(np.stack([labels, best], axis=1), axis=0)) == len(np.unique(labels))


def _lloyd_restarts(X: np.ndarray, k: int, n_init: int, max_iter: int, random_state: int):
    """KMeans(n_init=n_init) as n_init fits of one restart each, so a bar can count restarts.

    Every fit draws its k-means++ seeds from one shared RandomState, in the order scikit-learn's own
    restart loop draws them, and the best is chosen by its rule (lower inertia, and not the same
    clustering): the centres are those of ``KMeans(n_init=n_init, random_state=random_state)``,
    bit for bit (a test compares them).
    """
    from sklearn.cluster import KMeans

    seeds = np.random.RandomState(random_state)
    best = None
    for _ in progress(range(n_init), desc="k-means restarts", total=n_init, unit="restart"):
        km = KMeans(n_clusters=k, init="k-means++", n_init=1, max_iter=max_iter, random_state=seeds).fit(X)
        if best is None or (km.inertia_ < best.inertia_ and not _same_clustering(km.labels_, best.labels_)):
            best = km
    return best


def _prepare(image: np.ndarray, gray: bool) -> np.ndarray:
    """One image as the array patches are cut from: (H, W) greyscale or (H, W, 3) RGB uint8."""
    img = check_uint8(np.asarray(image))
    if gray:
        if img.ndim == 3 and img.shape[-1] == 3:
            return gray_batch(img[None])[0]
        if img.ndim == 2:
            return img
    elif img.ndim == 3 and img.shape[-1] == 3:
        return img
    want = "greyscale or RGB" if gray else "RGB (this dictionary has colour textons)"
    raise InputError(f"texton patches need {want} images, got an image of shape {img.shape}")


def _patch_grid(img: np.ndarray, p: int) -> tuple[int, int]:
    """Rows and columns of p × p patch corners in an image; an image smaller than a patch is an InputError."""
    hp, wp = img.shape[0] - p + 1, img.shape[1] - p + 1
    if hp < 1 or wp < 1:
        raise InputError(f"an image of {img.shape[1]}x{img.shape[0]} pixels is smaller than a {p}x{p} patch")
    return hp, wp


def _patch_positions(n_rows: int, n_cols: int, n: int | None, rng: np.random.Generator | None) -> np.ndarray | None:
    """Flat indices (into the (n_rows, n_cols) grid of patch corners) of n patches without replacement.

    None means all patches (n is None or n ≥ the number of patches).
    """
    total = n_rows * n_cols
    if n is None or n >= total:
        return None
    assert rng is not None
    return np.sort(rng.choice(total, size=int(n), replace=False, shuffle=False))


def _image_patches(img: np.ndarray, p: int, flat: np.ndarray | None) -> np.ndarray:
    """Patches (n, p·p[·3]) uint8 at the given flat corner indices (None: all, row-major)."""
    win = sliding_window_view(img, (p, p), axis=(0, 1))  # (Hp, Wp[, 3], p, p)
    if img.ndim == 3:
        win = np.moveaxis(win, 2, -1)  # (Hp, Wp, p, p, 3): channel last in each patch
    hp, wp = win.shape[:2]
    if flat is None:
        return win.reshape(hp * wp, -1)
    rows, cols = np.divmod(flat, wp)
    if img.ndim == 2 and img.flags.c_contiguous:
        # One gather from the flat image: corner offset + the p·p offsets of a patch (row-major).
        w = img.shape[1]
        offsets = (np.arange(p)[:, None] * w + np.arange(p)[None, :]).ravel()
        return np.take(img.reshape(-1), (rows * w + cols)[:, None] + offsets[None, :])
    return win[rows, cols].reshape(len(flat), -1)


class TextonDictionary:
    """K textons (p × p patches) found by k-means on patches sampled from images.

    Parameters
    ----------
    n_textons : int
        K, the number of clusters (thesis: 50).
    patch_size : int
        p, the side of the square patches in pixels (thesis: 5).
    gray : bool
        Greyscale patches (p·p values; thesis) or RGB patches (p·p·3 values).
    patches_per_image : int or None
        Patches sampled at random (without replacement, seeded) from each
        training image; None takes every patch.
    n_init : int
        k-means++ restarts; the run with the lowest inertia is kept.
    minibatch : bool or None
        Use scikit-learn's MiniBatchKMeans; None chooses it when more than
        100,000 patches are clustered, else KMeans (Lloyd).
    max_patches : int or None
        At most this many patches are kept for clustering (a uniform sample of
        all sampled patches, drawn by bottom-k on seeded random keys while
        images stream in, so memory stays bounded); None keeps all.
    max_iter : int
        k-means iterations per run.
    random_state : int
        Seed of the patch sampling and of k-means.

    Attributes
    ----------
    textons_ : ndarray (K, p·p[·3]) float32
        The textons on a 0–1 scale.
    n_patches_, n_images_, inertia_, n_iter_, algorithm_
        What the fit used and found.
    """

    def __init__(
        self,
        n_textons: int = 50,
        patch_size: int = 5,
        gray: bool = True,
        patches_per_image: int | None = 2000,
        n_init: int = 3,
        minibatch: bool | None = None,
        max_patches: int | None = 1_000_000,
        max_iter: int = 300,
        random_state: int = 0,
    ):
        # Recorded as given; fit checks them (scikit-learn's convention: clone and set_params never fail).
        self.n_textons = n_textons
        self.patch_size = patch_size
        self.gray = gray
        self.patches_per_image = patches_per_image
        self.n_init = n_init
        self.minibatch = minibatch
        self.max_patches = max_patches
        self.max_iter = max_iter
        self.random_state = random_state
        self.textons_: np.ndarray | None = None
        self._aug_cache: tuple[np.ndarray, np.ndarray] | None = None  # (textons_, [t, −½‖t‖²]) once computed
        self.n_patches_ = 0
        self.n_images_ = 0
        self.inertia_: float | None = None
        self.n_iter_: int | None = None
        self.algorithm_: str | None = None

    def _check_params(self) -> None:
        """The parameters' types and ranges, checked where they are used (fit, sampling), not at construction."""
        def whole(name: str, low: int, optional: bool = False) -> None:
            value = getattr(self, name)
            if optional and value is None:
                return
            if not isinstance(value, numbers.Integral) or isinstance(value, bool):
                raise ParameterError(name, f"{name} must be a whole number{' or None' if optional else ''}, got {value!r}")
            if value < low:
                raise ParameterError(name, f"{name} must be at least {low}, got {value!r}")

        whole("n_textons", 1)
        whole("patch_size", 1)
        whole("patches_per_image", 1, optional=True)
        whole("n_init", 1)
        whole("max_patches", 1, optional=True)
        whole("max_iter", 1)
        whole("random_state", 0)
        for name in ("gray", "minibatch"):
            value = getattr(self, name)
            if not (isinstance(value, (bool, np.bool_)) or (name == "minibatch" and value is None)):
                raise ParameterError(name, f"{name} must be True or False{' or None' if name == 'minibatch' else ''}, "
                                           f"got {value!r}")

    @classmethod
    def from_textons(cls, textons: np.ndarray, patch_size: int, gray: bool = True, **params: Any) -> "TextonDictionary":
        """A dictionary with given textons (K, p·p[·3]) on a 0–1 scale (e.g. from another tool)."""
        T = np.asarray(textons, dtype=np.float32)
        T = T.reshape(len(T), -1) if T.ndim > 2 else T
        obj = cls(n_textons=len(T), patch_size=patch_size, gray=gray, **params)
        obj._check_params()
        if T.ndim != 2 or T.shape[1] != obj.n_features:
            raise ParameterError("textons", f"textons must be (K, {obj.n_features}) for {patch_size}x{patch_size} "
                             f"{'greyscale' if gray else 'colour'} patches, got {np.shape(textons)}")
        obj.textons_ = np.ascontiguousarray(T)
        obj.algorithm_ = "given"
        return obj

    # -- parameters ----------------------------------------------------------
    @property
    def n_features(self) -> int:
        """Values per patch: p·p (greyscale) or p·p·3 (colour)."""
        return self.patch_size * self.patch_size * (1 if self.gray else 3)

    @property
    def patch_shape(self) -> tuple[int, ...]:
        """Shape of one texton as an image: (p, p) or (p, p, 3)."""
        p = self.patch_size
        return (p, p) if self.gray else (p, p, 3)

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Constructor parameters (JSON-serialisable); ``deep`` as scikit-learn's (no sub-estimators)."""
        return {
            "n_textons": self.n_textons,
            "patch_size": self.patch_size,
            "gray": self.gray,
            "patches_per_image": self.patches_per_image,
            "n_init": self.n_init,
            "minibatch": self.minibatch,
            "max_patches": self.max_patches,
            "max_iter": self.max_iter,
            "random_state": self.random_state,
        }

    def set_params(self, **params: Any) -> "TextonDictionary":
        """Set constructor parameters; returns self.

        Unknown names are a :class:`ParameterError`; values are checked by ``fit``, as scikit-learn's
        estimators do. The fitted textons are kept: refit to use the new values.
        """
        known = self.get_params()
        for name in params:
            if name not in known:
                raise ParameterError(name, f"texton dictionaries have no parameter {name!r} "
                                           f"(parameters: {', '.join(known)})")
        for name, value in params.items():
            setattr(self, name, value)
        return self

    def __sklearn_tags__(self):
        """scikit-learn's estimator tags: an unsupervised transformer of patches."""
        from sklearn.utils import Tags, TargetTags, TransformerTags

        return Tags(estimator_type=None, target_tags=TargetTags(required=False),
                    transformer_tags=TransformerTags(), requires_fit=True)

    def _fitted(self) -> np.ndarray:
        if self.textons_ is None:
            raise NotFittedError("the texton dictionary is not fitted: call fit(images) or load(path) first")
        return self.textons_

    def checksum(self) -> str:
        """Hex SHA-256 of the textons (float32 bytes) and the parameters that give them meaning.

        Two dictionaries with equal checksums assign every patch alike.
        """
        t = np.ascontiguousarray(self._fitted(), dtype="<f4")
        meaning = {"n_textons": int(t.shape[0]), "patch_size": self.patch_size, "gray": self.gray, "scale": "0-1"}
        digest = hashlib.sha256(json.dumps(meaning, sort_keys=True).encode())
        digest.update(t.tobytes())
        return digest.hexdigest()

    # -- fitting -------------------------------------------------------------
    def sample_patches(self, image: np.ndarray, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
        """``n`` random patches (default ``patches_per_image``) of one image, (n, d) float32 on 0–1."""
        self._check_params()
        img = _prepare(image, self.gray)
        p = self.patch_size
        hp, wp = _patch_grid(img, p)
        flat = _patch_positions(hp, wp, self.patches_per_image if n is None else n, rng)
        patches = _image_patches(img, p, flat).astype(np.float32)
        patches /= np.float32(255.0)
        return patches

    def fit(self, images: Iterable[np.ndarray] | np.ndarray, y: None = None) -> "TextonDictionary":
        """Sample patches from each image (streamed) and cluster them with k-means.

        Parameters
        ----------
        images : iterable of uint8 images (h, w[, 3]) or an array (n, h, w[, 3])
            Images may differ in size. Colour images are converted to greyscale
            for a greyscale dictionary. Image i is sampled with the generator
            seeded by (random_state, i), so runs repeat exactly.
        y : None
            Ignored (scikit-learn's signature).
        """
        self._check_params()
        if isinstance(images, np.ndarray):
            images = as_batch(images)  # 2-D: one image; 3-D: greyscale batch; 4-D: colour batch
        keep = self.max_patches
        chunks: list[np.ndarray] = []
        keys: list[np.ndarray] = []
        buffered = 0
        n_images = 0
        key_rng = np.random.default_rng([self.random_state, 0x7E7])
        for i, image in enumerate(images):
            rng = np.random.default_rng([self.random_state, i])
            patches = self.sample_patches(image, rng)
            chunks.append(patches)
            keys.append(key_rng.random(len(patches)))
            buffered += len(patches)
            n_images += 1
            if keep is not None and buffered > 2 * keep:
                chunks, keys = _bottom_k(chunks, keys, keep)
                buffered = keep
        if n_images == 0:
            raise InputError("no images to train textons on (the selection is empty)")
        if keep is not None and buffered > keep:
            chunks, keys = _bottom_k(chunks, keys, keep)
        self.fit_patches(np.concatenate(chunks))
        self.n_images_ = n_images
        return self

    def fit_patches(self, patches: np.ndarray) -> "TextonDictionary":
        """Cluster patches (n, d) on a 0–1 scale (uint8 patches are divided by 255)."""
        self._check_params()
        X = self._as_patch_matrix(patches)
        k = self.n_textons
        if len(X) < k:
            raise InputError(f"{len(X)} patches are too few for {k} textons (sample more patches or images)")
        use_minibatch = self.minibatch if self.minibatch is not None else len(X) > _MINIBATCH_ABOVE
        import warnings

        from sklearn.cluster import MiniBatchKMeans
        from sklearn.exceptions import ConvergenceWarning

        with warnings.catch_warnings():
            # Fewer distinct patches than K (flat images) leaves duplicate textons; that is legal.
            warnings.simplefilter("ignore", ConvergenceWarning)
            if use_minibatch:
                # One call with no hook (its restarts only pick an initialisation): the bar shows its time.
                km = MiniBatchKMeans(n_clusters=k, init="k-means++", n_init=self.n_init, max_iter=self.max_iter,
                                     batch_size=4096, random_state=self.random_state)
                with running("k-means (mini-batch)"):
                    km.fit(X)
            else:
                km = _lloyd_restarts(X, k, self.n_init, self.max_iter, self.random_state)
        self.textons_ = np.ascontiguousarray(km.cluster_centers_, dtype=np.float32)
        self.n_patches_ = int(len(X))
        self.n_images_ = 0
        self.inertia_ = float(km.inertia_)
        self.n_iter_ = int(km.n_iter_)
        self.algorithm_ = "MiniBatchKMeans" if use_minibatch else "KMeans"
        return self

    def _as_patch_matrix(self, patches: np.ndarray) -> np.ndarray:
        P = np.asarray(patches)
        if P.ndim >= 2 and P.shape[1:] == self.patch_shape:
            P = P.reshape(len(P), -1)
        if P.ndim != 2 or P.shape[1] != self.n_features:
            raise ParameterError("patches", f"patches must be (n, {self.n_features}) or (n, {', '.join(map(str, self.patch_shape))}), got {P.shape}")
        if P.dtype == np.uint8:
            return P.astype(np.float32) / np.float32(255.0)
        return np.ascontiguousarray(P, dtype=np.float32)

    # -- assignment ----------------------------------------------------------
    def distances(self, patches: np.ndarray) -> np.ndarray:
        """Squared Euclidean distances (n, K) = ‖x‖² − 2 x·t + ‖t‖² (float32, one BLAS product)."""
        X = self._as_patch_matrix(patches)
        T = self._fitted()
        d = X @ (-2.0 * T).T
        d += np.einsum("ij,ij->i", X, X)[:, None]
        d += np.einsum("ij,ij->i", T, T)[None, :]
        np.maximum(d, 0.0, out=d)
        return d

    def transform(self, patches: np.ndarray) -> np.ndarray:
        """Index of the nearest texton (n,) int64 for patches (n, d) (or (n, p, p[, 3]))."""
        X = self._as_patch_matrix(patches)
        scores = X @ self._augmented()[:, :-1].T
        scores += self._augmented()[:, -1]
        return scores.argmax(axis=1).astype(np.int64)

    def _augmented(self) -> np.ndarray:
        """[t_k, −½‖t_k‖²] (K, d + 1) float32: argmax of x·t − ½‖t‖² is the nearest texton."""
        T = self._fitted()
        cached = self._aug_cache
        if cached is not None and cached[0] is T:
            return cached[1]
        aug = np.empty((T.shape[0], T.shape[1] + 1), dtype=np.float32)
        aug[:, :-1] = T
        aug[:, -1] = -0.5 * np.einsum("ij,ij->i", T.astype(np.float64), T.astype(np.float64))
        self._aug_cache = (T, aug)
        return aug

    # -- files ---------------------------------------------------------------
    def header(self) -> dict[str, Any]:
        """The JSON header stored with the textons."""
        from famcli.infra.npzfile import provenance_fields

        return {
            "format": DICTIONARY_FORMAT,
            "format_version": _FORMAT_VERSION,
            **provenance_fields(),
            "params": self.get_params(),
            "checksum": self.checksum(),
            "textons_shape": list(self._fitted().shape),
            "scale": "0-1 (pixel / 255)",
            "layout": "row-major (dy, dx" + (")" if self.gray else ", channel RGB)"),
            "training": {"n_patches": self.n_patches_, "n_images": self.n_images_, "inertia": self.inertia_,
                         "n_iter": self.n_iter_, "algorithm": self.algorithm_},
        }

    def save(self, path: os.PathLike | str, overwrite: bool = False) -> Path:
        """Write the dictionary as ``.npz`` (``textons`` float32 + ``header`` JSON), atomically."""
        path = Path(path)
        header = json.dumps(self.header(), sort_keys=True)
        with atomic_file(path, overwrite=overwrite) as tmp:
            self.write_npz(tmp, header)
        return path

    def write_npz(self, path: os.PathLike | str, header: str | None = None) -> None:
        """Write the ``.npz`` to ``path`` as is (no atomic rename; :meth:`save` uses this)."""
        header = header if header is not None else json.dumps(self.header(), sort_keys=True)
        with open(path, "wb") as fh:  # a file object: np.savez must not append ".npz"
            np.savez(fh, textons=self._fitted(), header=np.array(header))

    @classmethod
    def load(cls, path: os.PathLike | str) -> "TextonDictionary":
        """Read a dictionary written by :meth:`save` (``allow_pickle=False``).

        Raises :class:`InputError` naming the file when it is missing, not an
        ``.npz``, or not a famcli texton dictionary, or when its checksum does
        not match its contents.
        """
        from famcli.infra.npzfile import check_header, is_count, is_mapping, is_optional_mapping, is_string, read_npz

        path = Path(path)
        header, arrays = read_npz(path, DICTIONARY_FORMAT, _FORMAT_VERSION)
        if "textons" not in arrays:
            raise InputError(f"{path} is a damaged texton dictionary: it holds no textons array")
        textons = arrays["textons"]
        # The checksum is what ties a memory to its dictionary: a file without one cannot be checked (damaged).
        check_header(path, header, {"params": (is_mapping, "a mapping of dictionary parameters"),
                                    "training": (is_optional_mapping, "a mapping (or null)"),
                                    "checksum": (is_string, "the SHA-256 of the textons (the file is damaged)")})
        params = {k: v for k, v in header["params"].items() if k in cls().get_params()}
        whole = (lambda v: is_count(v) and v > 0, "a whole number, at least 1")
        optional = (lambda v: v is None or (is_count(v) and v > 0), "null or a whole number, at least 1")
        check_header(path, {f"params.{k}": v for k, v in params.items()},
                     {f"params.{k}": check for k, check in {
                         "n_textons": whole, "patch_size": whole, "n_init": whole, "max_iter": whole,
                         "random_state": (lambda v: isinstance(v, int) and not isinstance(v, bool), "a whole number"),
                         "gray": (lambda v: isinstance(v, bool), "true or false"),
                         "minibatch": (lambda v: v is None or isinstance(v, bool), "true, false or null"),
                         "patches_per_image": optional, "max_patches": optional}.items() if k in params})
        training = header.get("training") or {}
        check_header(path, {f"training.{k}": v for k, v in training.items()},
                     {f"training.{k}": (lambda v: v is None or is_count(v), "a whole number (or null)")
                      for k in ("n_patches", "n_images", "n_iter") if k in training})
        try:
            obj = cls(**params)
        except (TypeError, ValueError, OverflowError) as exc:
            raise InputError(f"{path}: bad dictionary parameters ({exc})") from None
        if textons.dtype != np.float32 or textons.ndim != 2 or textons.shape != (obj.n_textons, obj.n_features):
            raise InputError(
                f"{path}: textons of shape {textons.shape} ({textons.dtype}) do not match the header "
                f"({obj.n_textons} textons of {obj.n_features} float32 values)"
            )
        obj.textons_ = np.ascontiguousarray(textons)
        obj.n_patches_ = int(training.get("n_patches") or 0)
        obj.n_images_ = int(training.get("n_images") or 0)
        obj.inertia_ = training.get("inertia")
        obj.n_iter_ = training.get("n_iter")
        obj.algorithm_ = training.get("algorithm")
        if header["checksum"] != obj.checksum():
            raise InputError(f"{path}: the textons do not match the checksum in its header (the file was altered)")
        return obj

    def __repr__(self) -> str:
        state = "fitted" if self.textons_ is not None else "not fitted"
        return (f"TextonDictionary(n_textons={self.n_textons}, patch_size={self.patch_size}, gray={self.gray}, "
                f"{state})")


def _bottom_k(chunks: list[np.ndarray], keys: list[np.ndarray], k: int) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Keep the k patches with the smallest random keys (a uniform sample without replacement)."""
    all_keys = np.concatenate(keys)
    if len(all_keys) <= k:
        return chunks, keys
    keep = np.sort(np.argpartition(all_keys, k - 1)[:k])
    return [np.concatenate(chunks)[keep]], [all_keys[keep]]
