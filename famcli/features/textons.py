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

import contextlib
import hashlib
import io
import json
import os
import re
import threading
from pathlib import Path
from typing import Any, Iterable

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from famcli.infra.blas import blas_threads, one_blas_thread
from famcli.infra.threads import thread_pool
from famcli.infra.atomic import atomic_file
from famcli.infra.errors import InputError, NotFittedError, ParameterError
from famcli.features.base import Representation, as_batch, check_uint8, register
from famcli.features.raw import gray_batch
from famcli.features.sampling import SAMPLER, frame_key, sample_positions
from famcli.infra.progress import is_quiet, progress

__all__ = [
    "TextonDictionary",
    "TextonHistogram",
    "DICTIONARY_FORMAT",
    "texton_mosaic",
    "mosaic_shape_px",
    "save_texton_mosaic",
    "save_histogram_figure",
]

#: Value of the ``format`` field in a saved dictionary's JSON header.
DICTIONARY_FORMAT = "famcli-texton-dictionary"
_FORMAT_VERSION = 1
#: Above this many patches ``fit`` uses MiniBatchKMeans (``minibatch=None``).
_MINIBATCH_ABOVE = 100_000
#: Patches per chunk in the full-patch histogram (working set ≈ 1 MB, in cache).
_CHUNK_PATCHES = 8192


class _KMeansProgress(io.TextIOBase):
    """A progress bar for a scikit-learn k-means fit, fed by its verbose log.

    KMeans and MiniBatchKMeans have no callback; with ``verbose=1`` they print one line per
    iteration (``Iteration i, inertia …``; ``Minibatch step i/n: …``) from Python, which this
    reads from stdout while ``fit`` runs. The fit computes what it would without the log, so
    the textons are the same; when famcli is quiet, no log is asked for at all.
    """

    _STEP = re.compile(r"(?:Iteration \d+,|Minibatch step \d+/(\d+):)")

    def __init__(self, estimator, n_init: int):
        self.estimator, self.n_init = estimator, int(n_init)
        self.bar = None
        self.run = 0
        self._line = ""
        self._redirect = contextlib.redirect_stdout(self)

    def __enter__(self) -> "_KMeansProgress":
        if not is_quiet():
            self.estimator.set_params(verbose=1)
            self.bar = progress(desc="k-means iterations", unit="it")
            self._redirect.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self._redirect.__exit__(*exc)
            self.bar.close()
            self.estimator.set_params(verbose=0)

    def writable(self) -> bool:
        return True

    def write(self, text: str) -> int:
        self._line += text
        *lines, self._line = self._line.split("\n")
        for line in lines:
            self._read(line)
        return len(text)

    def _read(self, line: str) -> None:
        if line.startswith("Initialization complete"):  # KMeans: one per restart
            self.run += 1
            self.bar.set_description_str(f"k-means iterations, run {self.run}/{self.n_init}")
        step = self._STEP.match(line)
        if step:
            if step.group(1) and self.bar.total is None:  # MiniBatchKMeans: one run of a known number of steps
                self.bar.total = int(step.group(1))
            self.bar.update(1)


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
        self.n_textons = int(n_textons)
        self.patch_size = int(patch_size)
        self.gray = bool(gray)
        self.patches_per_image = None if patches_per_image is None else int(patches_per_image)
        self.n_init = int(n_init)
        self.minibatch = minibatch
        self.max_patches = None if max_patches is None else int(max_patches)
        self.max_iter = int(max_iter)
        self.random_state = int(random_state)
        if self.n_textons < 1:
            raise ParameterError("n_textons", f"n_textons (the number of textons) must be at least 1, got {self.n_textons}")
        if self.patch_size < 1:
            raise ParameterError("patch_size", f"patch_size must be at least 1 pixel, got {self.patch_size}")
        if self.patches_per_image is not None and self.patches_per_image < 1:
            raise ParameterError("patches_per_image", f"patches_per_image must be at least 1, got {self.patches_per_image}")
        if self.n_init < 1:
            raise ParameterError("n_init", f"n_init must be at least 1, got {self.n_init}")
        self.textons_: np.ndarray | None = None
        self._aug_cache: tuple[np.ndarray, np.ndarray] | None = None  # (textons_, [t, −½‖t‖²]) once computed
        self.n_patches_ = 0
        self.n_images_ = 0
        self.inertia_: float | None = None
        self.n_iter_: int | None = None
        self.algorithm_: str | None = None

    @classmethod
    def from_textons(cls, textons: np.ndarray, patch_size: int, gray: bool = True, **params: Any) -> "TextonDictionary":
        """A dictionary with given textons (K, p·p[·3]) on a 0–1 scale (e.g. from another tool)."""
        T = np.asarray(textons, dtype=np.float32)
        T = T.reshape(len(T), -1) if T.ndim > 2 else T
        obj = cls(n_textons=len(T), patch_size=patch_size, gray=gray, **params)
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
        """Set constructor parameters (checked as the constructor checks them); returns self.

        Unknown names are a :class:`ParameterError`. The fitted textons are kept: refit to use the new values.
        """
        known = self.get_params()
        for name in params:
            if name not in known:
                raise ParameterError(name, f"texton dictionaries have no parameter {name!r} "
                                           f"(parameters: {', '.join(known)})")
        checked = type(self)(**{**known, **params})  # the constructor's checks and conversions
        for name in params:
            setattr(self, name, getattr(checked, name))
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
        X = self._as_patch_matrix(patches)
        k = self.n_textons
        if len(X) < k:
            raise InputError(f"{len(X)} patches are too few for {k} textons (sample more patches or images)")
        use_minibatch = self.minibatch if self.minibatch is not None else len(X) > _MINIBATCH_ABOVE
        import warnings

        from sklearn.cluster import KMeans, MiniBatchKMeans
        from sklearn.exceptions import ConvergenceWarning

        if use_minibatch:
            km = MiniBatchKMeans(n_clusters=k, init="k-means++", n_init=self.n_init, max_iter=self.max_iter,
                                 batch_size=4096, random_state=self.random_state)
        else:
            km = KMeans(n_clusters=k, init="k-means++", n_init=self.n_init, max_iter=self.max_iter,
                        random_state=self.random_state)
        with warnings.catch_warnings(), _KMeansProgress(km, self.n_init):
            # Fewer distinct patches than K (flat images) leaves duplicate textons; that is legal.
            warnings.simplefilter("ignore", ConvergenceWarning)
            km.fit(X)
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


@register
class TextonHistogram(Representation):
    """Normalised histogram of nearest textons over the patches of each image.

    Parameters
    ----------
    dictionary : TextonDictionary or path
        A fitted dictionary, or the path of one saved by ``famcli train-textons``.
    patches_per_image : int or None
        None (thesis) uses all (H − p + 1)(W − p + 1) patches; n uses a random
        sample of n patches without replacement (thesis §6-2-2 recommendation),
        drawn by :mod:`famcli.features.sampling` (PCG32, the first n distinct
        positions), which the C of ``famcli export c`` repeats exactly.
    random_state : int
        Seed of the subsample: an image's sample is seeded by (the sum of its
        bytes mod 2³², random_state), so repeated runs give equal vectors and
        an image gets the same sample wherever it is in a batch.

    ``encode`` returns (n, K) float32 histograms that sum to 1.
    """

    name = "textons"

    def __init__(self, dictionary: "TextonDictionary | os.PathLike | str | None" = None,
                 patches_per_image: int | None = None, random_state: int = 0):
        if dictionary is None:
            raise ParameterError("dictionary", "the textons representation needs a texton dictionary "
                                               "(made by famcli train-textons)")
        if isinstance(dictionary, (str, os.PathLike)):
            dictionary = TextonDictionary.load(dictionary)
        if not isinstance(dictionary, TextonDictionary):
            raise ParameterError("dictionary", f"dictionary must be a TextonDictionary or a path, "
                                               f"got {type(dictionary).__name__}")
        dictionary._fitted()
        if patches_per_image is not None and int(patches_per_image) < 1:
            raise ParameterError("patches_per_image", f"patches_per_image must be at least 1, got {patches_per_image}")
        self.dictionary = dictionary
        self.patches_per_image = None if patches_per_image is None else int(patches_per_image)
        self.random_state = int(random_state)
        self._scaled_cache: tuple[np.ndarray, np.ndarray] | None = None  # (augmented, scaled copy)

    @property
    def n_textons(self) -> int:
        return int(self.dictionary.textons_.shape[0])

    def encode(self, images, first_index: int = 0) -> np.ndarray:
        """Histograms (n, K) float32 of a batch (n, h, w[, 3]) uint8 (or a list of images).

        ``first_index`` is not used: a subsample is seeded by each image's content
        (:mod:`famcli.features.sampling`), so chunking does not change the vectors.
        """
        if isinstance(images, np.ndarray):
            images = as_batch(images)
        out = np.empty((len(images), self.n_textons), dtype=np.float32)
        threads = blas_threads()
        with one_blas_thread():
            for i, image in enumerate(images):
                out[i] = self._histogram(image, first_index + i, threads)
        return out

    def histogram(self, image: np.ndarray, image_index: int = 0) -> np.ndarray:
        """The normalised texton histogram (K,) float32 of one image (``image_index`` is not used).

        All-patch histograms of large images use as many threads as BLAS is
        configured for (one in a worker that limits BLAS, as ``--jobs`` workers do);
        each thread's products run on one BLAS thread.
        """
        threads = blas_threads()
        with one_blas_thread():
            return self._histogram(image, image_index, threads)

    def _histogram(self, image: np.ndarray, image_index: int, n_threads: int = 1) -> np.ndarray:
        d = self.dictionary
        img = _prepare(image, d.gray)
        p = d.patch_size
        hp, wp = _patch_grid(img, p)
        n = self.patches_per_image
        if n is None or n >= hp * wp:
            counts = _full_counts(img, p, self._scaled_augmented(), n_threads)
            total = hp * wp
        else:
            flat = np.sort(sample_positions(hp * wp, n, frame_key(image), self.random_state))  # sorted: a cache-friendly gather
            patches = _image_patches(img, p, flat).astype(np.float32)
            aug = self._scaled_augmented()
            scores = patches @ aug[:, :-1].T
            scores += aug[:, -1]
            B = np.vstack([patches.T, np.ones((1, len(patches)), np.float32)])
            counts = np.bincount(_best_textons(scores.T, B, aug), minlength=aug.shape[0])
            total = len(flat)
        return (counts / float(total)).astype(np.float32)

    def encode_windows(self, image: np.ndarray, starts: np.ndarray, width_px: int) -> np.ndarray:
        """Histograms (n, K) of the windows ``image[:, x0:x0 + width_px]``, sharing patch labels.

        Every p × p patch of the image is labelled once (:meth:`labels`); a
        window holds the patches whose corner column lies in
        ``[x0, x0 + width_px − p]``. With all patches (``patches_per_image``
        None or at least the patches of a window) the counts come from column
        cumulative sums and equal :meth:`encode` of the window crops. With
        fewer, one random pattern of ``patches_per_image`` positions of a
        window's patch grid (drawn as :meth:`encode` draws them, seeded by the
        image's content and ``random_state``, so runs repeat) is laid over every
        window: each window's histogram is then a uniform random subsample of
        its own patches, and a window as wide as the image gets :meth:`encode`'s.
        """
        labels = self.labels(image)  # (hp, wp) int
        p = self.dictionary.patch_size
        K = self.n_textons
        hp, wp = labels.shape
        wwp = width_px - p + 1
        if wwp < 1:
            raise ParameterError("width_px", f"a window {width_px} px wide is narrower than a {p}x{p} patch")
        starts = np.asarray(starts, dtype=np.int64)
        n = self.patches_per_image
        if n is None or n >= hp * wwp:
            # Per-column one-hot counts, cumulated over columns: window counts by one subtraction.
            cols = np.broadcast_to(np.arange(1, wp + 1), (hp, wp))
            col_counts = np.bincount((cols * K + labels).ravel(), minlength=(wp + 1) * K).reshape(wp + 1, K)
            cum = np.cumsum(col_counts, axis=0)
            counts = cum[starts + wwp] - cum[starts]
            return (counts / float(hp * wwp)).astype(np.float32)
        flat = sample_positions(hp * wwp, n, frame_key(image), self.random_state)
        r, c = np.divmod(flat, wwp)
        # One flat gather: the sample pattern (n,) shifted to every window's first column.
        idx = (r * wp + c)[None, :] + starts[:, None]  # (n_windows, n)
        lab = np.take(labels.ravel(), idx)
        lab += (np.arange(len(starts)) * K)[:, None]
        counts = np.bincount(lab.ravel(), minlength=len(starts) * K).reshape(len(starts), K)
        return (counts / float(n)).astype(np.float32)

    def labels(self, image: np.ndarray) -> np.ndarray:
        """Nearest-texton index of every patch (H − p + 1, W − p + 1) int64, as the full histogram counts them."""
        d = self.dictionary
        img = _prepare(image, d.gray)
        p = d.patch_size
        hp, wp = _patch_grid(img, p)
        with one_blas_thread():
            aug = self._scaled_augmented()
            parts = [_best_textons(S, B, aug) for S, B in _chunk_scores(img, p, aug)]
        return np.concatenate(parts).astype(np.int64).reshape(hp, wp)

    def _scaled_augmented(self) -> np.ndarray:
        """[t_k / 255, −½‖t_k‖²]: patches stay in 0–255 and skip a scaling pass."""
        aug = self.dictionary._augmented()
        cached = self._scaled_cache
        if cached is not None and cached[0] is aug:
            return cached[1]
        scaled = aug.copy()
        scaled[:, :-1] /= np.float32(255.0)
        self._scaled_cache = (aug, scaled)
        return scaled

    def get_params(self) -> dict[str, Any]:
        d = self.dictionary
        return {
            "name": self.name,
            "dictionary_checksum": d.checksum(),
            "n_textons": self.n_textons,
            "patch_size": d.patch_size,
            "gray": d.gray,
            "patches_per_image": self.patches_per_image,
            "random_state": self.random_state,
            # the sampler is recorded only when patches are sampled, so all-patch memories built before it still match
            **({} if self.patches_per_image is None else {"sampler": SAMPLER}),
        }

    @classmethod
    def from_params(cls, params: dict[str, Any], dictionary=None) -> "TextonHistogram":
        if params.get("patches_per_image") is not None and params.get("sampler") != SAMPLER:
            was = params.get("sampler") or "NumPy's generator (famcli before the PCG32 sampler)"
            raise InputError(f"the vectors were encoded with {params['patches_per_image']} sampled texton patches "
                             f"drawn by {was}; famcli now draws them with {SAMPLER} "
                             f"(famcli.features.sampling): rebuild the memory with famcli build-memory")
        if dictionary is None:
            raise ParameterError("dictionary", "the vectors were encoded with texton histograms: give the texton "
                                               "dictionary they were encoded with")
        rep = cls(dictionary, patches_per_image=params.get("patches_per_image"),
                  random_state=params.get("random_state", 0))
        want = params.get("dictionary_checksum")
        if want and want != rep.dictionary.checksum():
            where = f" {dictionary}" if isinstance(dictionary, (str, os.PathLike)) else ""
            raise ParameterError("dictionary", f"the texton dictionary{where} (checksum {rep.dictionary.checksum()[:12]}…) "
                                               f"is not the one the vectors were encoded with (checksum {want[:12]}…)")
        return rep

    def describe(self) -> str:
        n = "all" if self.patches_per_image is None else str(self.patches_per_image)
        return f"textons K={self.n_textons} {self.dictionary.patch_size}x{self.dictionary.patch_size} ({n} patches)"

    def __repr__(self) -> str:
        return f"TextonHistogram({self.dictionary!r}, patches_per_image={self.patches_per_image})"


def _tie_gap(aug: np.ndarray) -> float:
    """A bound on how far a float32 score difference can be from the exact one (patches 0–255).

    A dot product of n = d + 1 terms rounds by at most n·2⁻²⁴·Σ|terms| (Higham's γₙ); with
    patch values ≤ 255 a texton's Σ|terms| ≤ 255·Σ|t/255| + |−½‖t‖²|. Twice that (two scores)
    is the bound, doubled again for safety.
    """
    n = aug.shape[1]
    terms = 255.0 * np.abs(aug[:, :-1].astype(np.float64)).sum(axis=1) + np.abs(aug[:, -1].astype(np.float64))
    return 4.0 * n * 2.0 ** -24 * float(terms.max()) if len(terms) else 0.0


def _best_textons(S: np.ndarray, B: np.ndarray, aug: np.ndarray) -> np.ndarray:
    """The nearest texton of each patch: the argmax (first on ties) of the scores S (K, n) = aug @ B.

    ``B`` (d + 1, n) holds the patches (0–255, float32) and a row of ones; ``S`` is overwritten. Where the
    two best float32 scores lie within :func:`_tie_gap` of each other the float32 rounding could decide, so
    those patches are scored again in float64: every label is the float64 argmax, which the exported C
    (famcli export c) computes too.
    """
    best = S.argmax(axis=0)
    K, n = S.shape
    if K > 1 and n:
        cols = np.arange(n)
        first = S[best, cols]
        S[best, cols] = -np.inf  # S is scratch: the runner-up is the next maximum
        close = np.flatnonzero(first - S.max(axis=0) <= _tie_gap(aug))
        if len(close):
            best[close] = (aug.astype(np.float64) @ B[:, close].astype(np.float64)).argmax(axis=0)
    return best


class _Scratch(threading.local):
    """Per-thread scratch arrays of the all-patch counts, kept between frames.

    A fresh (K, 8192) score matrix per chunk costs more in page faults than its
    float32 product does (measured: 4.7 → 2.2 ms per 240×160 frame), so each
    thread reuses its buffers; they are at most a few MB.
    """

    def take(self, name: str, shape: tuple[int, ...], dtype) -> np.ndarray:
        """A C-contiguous array of ``shape`` over this thread's buffer ``name`` (contents undefined)."""
        size = int(np.prod(shape))
        buf = getattr(self, name, None)
        if buf is None or buf.dtype != dtype or buf.size < size:
            buf = np.empty(size, dtype=dtype)
            setattr(self, name, buf)
        return buf[:size].reshape(shape)


_scratch = _Scratch()


def _chunk_scores(img: np.ndarray, p: int, aug: np.ndarray, rows: tuple[int, int] | None = None,
                  f: np.ndarray | None = None):
    """Scores (K, n_chunk) = aug @ [patches; 1] for every p × p patch, in chunks of image rows, with the patches.

    The patch matrix B is built transposed — one row per (dy, dx[, c]) offset, a
    contiguous slice copy of the image, plus a row of ones — so each chunk's
    scores come from one float32 product. Patches are in row-major corner order.
    ``rows`` = (first, end) limits the patch rows (default all); ``f`` is the
    image as float32 if already converted. Yields (scores, B); both are this
    thread's scratch, overwritten by the next chunk.
    """
    K, d1 = aug.shape
    f = img.astype(np.float32) if f is None else f
    hp, wp = img.shape[0] - p + 1, img.shape[1] - p + 1
    first, end = (0, hp) if rows is None else rows
    rows_per_chunk = max(1, _CHUNK_PATCHES // wp)
    colour = img.ndim == 3
    for r0 in range(first, end, rows_per_chunk):
        r1 = min(end, r0 + rows_per_chunk)
        n = (r1 - r0) * wp
        B = _scratch.take("patches", (d1, n), np.float32)
        B[-1] = 1.0
        Bv = B[:-1].reshape(d1 - 1, r1 - r0, wp)
        k = 0
        for dy in range(p):
            for dx in range(p):
                if colour:
                    for c in range(3):
                        Bv[k] = f[r0 + dy : r1 + dy, dx : dx + wp, c]
                        k += 1
                else:
                    Bv[k] = f[r0 + dy : r1 + dy, dx : dx + wp]
                    k += 1
        yield np.matmul(aug, B, out=_scratch.take("scores", (K, n), np.float32)), B


def _full_counts(img: np.ndarray, p: int, aug: np.ndarray, n_threads: int = 1) -> np.ndarray:
    """Texton counts (K,) over every p × p patch of one image (labels as :func:`_best_textons` gives them).

    Each patch's best texton is found with a column maximum and, per texton, a count of the patches
    whose score lies within :func:`_tie_gap` of it (faster than an argmax); patches with two such
    candidates (a tie, or a gap float32 could get wrong) are recounted with the float64 argmax, which
    picks the lowest index — the labels of :func:`_best_textons`.
    With ``n_threads`` > 1 the image's patch rows are split into that many bands
    counted in threads (the one-thread BLAS products and numpy's reductions
    release the GIL); the counts are integers, so the sum is the same.
    """
    hp, wp = img.shape[0] - p + 1, img.shape[1] - p + 1
    bands = max(1, min(int(n_threads), hp * wp // (2 * _CHUNK_PATCHES)))
    if bands == 1:
        return _band_counts(img, p, aug, (0, hp), None)
    f = img.astype(np.float32)
    rows_per_chunk = max(1, _CHUNK_PATCHES // wp)
    per = -(-hp // (bands * rows_per_chunk)) * rows_per_chunk  # whole chunks per band
    jobs = [thread_pool("textons", bands).submit(_band_counts, img, p, aug, (r, min(hp, r + per)), f) for r in range(0, hp, per)]
    return sum(job.result() for job in jobs)


def _band_counts(img: np.ndarray, p: int, aug: np.ndarray, rows: tuple[int, int], f: np.ndarray | None) -> np.ndarray:
    K = aug.shape[0]
    counts = np.zeros(K, dtype=np.int64)
    gap, aug64T = _tie_gap(aug), None
    # Candidates per column are summed as bytes (a tenth of an int32 sum's time) when K fits.
    count_dtype = np.uint8 if K < 256 else np.int32
    for S, B in _chunk_scores(img, p, aug, rows, f):
        n = S.shape[1]
        # A texton is a candidate for a patch when its score is within the tie gap of the best one
        # (the threshold one float32 step lower, so it is never above first − gap exactly). A patch
        # with one candidate has its label; with more, float32 could decide it, and it is recounted.
        threshold = np.max(S, axis=0, out=_scratch.take("threshold", (n,), np.float32))
        threshold -= np.float32(gap)
        np.nextafter(threshold, np.float32(-np.inf), out=threshold)
        candidate = np.greater_equal(S, threshold, out=_scratch.take("candidate", (K, n), np.bool_))
        # One 1-D count per texton row is several times faster than count_nonzero(axis=1).
        c = np.array([np.count_nonzero(row) for row in candidate], dtype=np.int64)
        if int(c.sum()) != n:  # some patch has two candidates
            close = np.flatnonzero(candidate.view(np.uint8).sum(axis=0, dtype=count_dtype) > 1)
            aug64T = aug.T.astype(np.float64) if aug64T is None else aug64T
            c -= candidate[:, close].sum(axis=1)
            # (patches × K) scores: the argmax runs along contiguous rows (several times a column argmax's speed).
            c += np.bincount((B[:, close].T.astype(np.float64) @ aug64T).argmax(axis=1), minlength=K)
        counts += c
    return counts


# -- figures (thesis Fig. 5b, 5c) ------------------------------------------------
#: Mosaic figure layout: textons per row, inches per texton cell, title band, dots per inch.
MOSAIC_COLUMNS = 10
MOSAIC_CELL_IN = 0.75
MOSAIC_TITLE_IN = 0.5
FIGURE_DPI = 100
#: Example-histogram figure size in inches (width, height).
HISTOGRAM_FIGSIZE_IN = (10.0, 3.5)


def mosaic_shape_px(n_textons: int) -> tuple[int, int]:
    """(width, height) in pixels of the PNG written by :func:`save_texton_mosaic` for K textons.

    Columns = min(K, 10), rows = ⌈K / columns⌉; each texton cell is 0.75 in and
    the title band 0.5 in, at 100 dpi: K = 50 gives 750 × 425 pixels.
    """
    cols = min(int(n_textons), MOSAIC_COLUMNS)
    rows = -(-int(n_textons) // cols)
    return int(round(cols * MOSAIC_CELL_IN * FIGURE_DPI)), int(round((rows * MOSAIC_CELL_IN + MOSAIC_TITLE_IN) * FIGURE_DPI))


def texton_mosaic(dictionary: TextonDictionary, cell_px: int = 15, gap_px: int = 2) -> np.ndarray:
    """The textons as one uint8 image (rows of up to 10), each enlarged to ``cell_px`` (nearest).

    Values keep the dictionary's absolute 0–1 scale (0 black, 1 white); gaps are white.
    """
    T = dictionary._fitted()
    k = T.shape[0]
    cols = min(k, MOSAIC_COLUMNS)
    rows = -(-k // cols)
    p = dictionary.patch_size
    rep = max(1, cell_px // p)
    cell = p * rep
    ch = 1 if dictionary.gray else 3
    out = np.full((rows * (cell + gap_px) + gap_px, cols * (cell + gap_px) + gap_px, ch), 255, dtype=np.uint8)
    tiles = np.clip(np.rint(T * 255.0), 0, 255).astype(np.uint8).reshape(k, p, p, ch)
    tiles = tiles.repeat(rep, axis=1).repeat(rep, axis=2)
    for i in range(k):  # K tiles (50), not pixels
        r, c = divmod(i, cols)
        y, x = gap_px + r * (cell + gap_px), gap_px + c * (cell + gap_px)
        out[y : y + cell, x : x + cell] = tiles[i]
    return out[..., 0] if dictionary.gray else out


def save_texton_mosaic(dictionary: TextonDictionary, path: os.PathLike | str, title: str | None = None,
                       dpi: float | None = None, figure_format: str = "png") -> None:
    """Write the textons as a mosaic (thesis Fig. 5b): PNG by default, else ``figure_format`` (svg, pdf).

    At the default ``dpi`` (:data:`FIGURE_DPI`) the PNG's size is :func:`mosaic_shape_px`; other
    resolutions scale it.

    The grey levels are stretched from the darkest to the brightest texton value for display.
    """
    from matplotlib.figure import Figure  # no pyplot: Agg renders the PNG, no global backend change

    k = dictionary._fitted().shape[0]
    w_px, h_px = mosaic_shape_px(k)
    fig = Figure(figsize=(w_px / FIGURE_DPI, h_px / FIGURE_DPI), dpi=FIGURE_DPI)
    top = 1.0 - MOSAIC_TITLE_IN * FIGURE_DPI / h_px
    ax = fig.add_axes((0.0, 0.0, 1.0, top))
    img = texton_mosaic(dictionary)
    # Stretch the textons' own range to black..white (they are means of patches: low contrast).
    lo, hi = (float(dictionary.textons_.min()) * 255.0, float(dictionary.textons_.max()) * 255.0)
    if hi - lo < 1.0:
        lo, hi = 0.0, 255.0
    shown = img.astype(np.float32) if dictionary.gray else np.clip((img.astype(np.float32) - lo) / (hi - lo), 0, 1)
    ax.imshow(shown, cmap="gray" if dictionary.gray else None, vmin=lo if dictionary.gray else None,
              vmax=hi if dictionary.gray else None, interpolation="nearest", aspect="auto")
    ax.set_axis_off()
    p = dictionary.patch_size
    fig.suptitle(title or f"{k} textons of {p}x{p} pixels ({'greyscale' if dictionary.gray else 'colour'})",
                 y=1.0 - 0.5 * (1.0 - top), va="center", fontsize=10)
    fig.savefig(path, dpi=FIGURE_DPI if dpi is None else dpi, format=figure_format)


def save_histogram_figure(representation: TextonHistogram, image: np.ndarray, path: os.PathLike | str,
                          title: str | None = None, dpi: float | None = None, figure_format: str = "png") -> np.ndarray:
    """Write one image beside its texton histogram (thesis Fig. 5a, 5c); returns the histogram.

    PNG at :data:`FIGURE_DPI` by default (``dpi``, ``figure_format`` as :func:`save_texton_mosaic`'s).
    """
    from matplotlib.figure import Figure  # no pyplot: Agg renders the PNG, no global backend change

    hist = representation.histogram(image)
    d = representation.dictionary
    shown = _prepare(image, d.gray)
    fig = Figure(figsize=HISTOGRAM_FIGSIZE_IN, dpi=FIGURE_DPI)
    ax_img = fig.add_axes((0.02, 0.12, 0.36, 0.76))
    ax_img.imshow(shown, cmap="gray" if shown.ndim == 2 else None, vmin=0, vmax=255)
    ax_img.set_axis_off()
    ax = fig.add_axes((0.45, 0.16, 0.53, 0.72))
    ax.bar(np.arange(1, len(hist) + 1), hist, width=0.8, color="0.3")
    ax.set_xlim(0.3, len(hist) + 0.7)
    ax.set_xlabel("texton")
    ax.set_ylabel("fraction of patches")
    p = d.patch_size
    n = representation.patches_per_image
    npatch = (shown.shape[0] - p + 1) * (shown.shape[1] - p + 1) if n is None else min(n, (shown.shape[0] - p + 1) * (shown.shape[1] - p + 1))
    fig.suptitle(title or f"texton histogram ({npatch} patches of {p}x{p})", fontsize=10)
    fig.savefig(path, dpi=FIGURE_DPI if dpi is None else dpi, format=figure_format)
    return hist
