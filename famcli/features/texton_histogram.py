"""The texton histogram, a representation: each view as the share of its patches nearest each texton
(thesis §2 Fig. 5, §6-2-2; the definition is in :mod:`famcli.features.textons`)."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from famcli.infra.blas import blas_threads, one_blas_thread
from famcli.infra.errors import InputError, ParameterError
from famcli.features.base import Representation, as_batch, register
from famcli.features.sampling import SAMPLER, frame_key, sample_positions
from famcli.features.texton_labels import best_textons, chunk_scores, full_counts
from famcli.features.textons import TextonDictionary, _image_patches, _patch_grid, _prepare

__all__ = ["TextonHistogram"]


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
            counts = full_counts(img, p, self._scaled_augmented(), n_threads)
            total = hp * wp
        else:
            flat = np.sort(sample_positions(hp * wp, n, frame_key(image), self.random_state))  # sorted: a cache-friendly gather
            patches = _image_patches(img, p, flat).astype(np.float32)
            aug = self._scaled_augmented()
            scores = patches @ aug[:, :-1].T
            scores += aug[:, -1]
            B = np.vstack([patches.T, np.ones((1, len(patches)), np.float32)])
            counts = np.bincount(best_textons(scores.T, B, aug), minlength=aug.shape[0])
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
            parts = [best_textons(S, B, aug) for S, B in chunk_scores(img, p, aug)]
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
