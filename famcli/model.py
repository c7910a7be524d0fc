"""The familiarity model: a representation, a crop and a memory, built in one place (docs/architecture.md §2).

Every command and every analysis builds its model here, from a :class:`ModelSpec`
through :func:`build_model`, so that ``build-memory``, ``score``, ``analyze``,
``simulate`` and ``sweep`` cannot disagree about a default. The one default
policy:

- **raw pixels for Infomax: 16×12** (192 inputs, the thesis's closed loop, ch. 5);
- **raw pixels and edges otherwise: the thesis's 64×36 frame** (the Cyberzoo
  rotation size); a crop keeps its own columns of that frame
  (:func:`famcli.features.crop.bounds` of 64: the centre third is 22×36);
- **one fallback texton dictionary** when none is given: K = 50 textons of 5×5
  patches, k-means (one k-means++ start) on 500 seeded random patches from each
  of at most 32 training images spread evenly over them
  (:func:`fallback_textons`);
- **one crop rule**, :mod:`famcli.features.crop`;
- Infomax: M = 200 units, 500 epochs, η = 10⁻³ (the memory's own defaults); the
  spec's ``seed`` seeds the weights, the texton subsample and the fallback
  dictionary.

Reading datasets to encode, train and score also lives here: :mod:`famcli.features`
and :mod:`famcli.memory` work on arrays only.
"""

from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from famcli.infra.errors import InputError, ParameterError
from famcli.features import crop as crops
from famcli.features.base import Representation, check_normalise, make_representation, representation_from_params, representation_names
from famcli.memory.base import Memory, describe_representation, make_memory, memory_kinds

__all__ = [
    "ModelSpec", "FamiliarityModel", "build_model", "load_model", "fallback_textons", "texton_training_images",
    "representation_params", "memory_params", "frame_size", "INFOMAX_RAW_SIZE", "MB_RAW_SIZE", "FRAME_SIZE", "FALLBACK_TEXTONS",
    "FALLBACK_TEXTON_IMAGES", "NORMALISED_REPRESENTATIONS", "check_normalise_applies", "vector_length",
    "check_representation_size",
]

#: Raw-pixel size (width, height) for Infomax: 192 inputs (thesis ch. 5).
INFOMAX_RAW_SIZE = (16, 12)
#: Raw-pixel size (width, height) for the mushroom body: its 360 projection neurons (Ardin et al. 2016).
MB_RAW_SIZE = (36, 10)
#: Raw-pixel and edge size (width, height) of a whole frame otherwise (thesis Cyberzoo rotation).
FRAME_SIZE = (64, 36)
#: The fallback texton dictionary's parameters (K = 50, 5×5, thesis; sampling kept to seconds).
FALLBACK_TEXTONS = {"n_textons": 50, "patch_size": 5, "patches_per_image": 500, "n_init": 1}
#: At most this many training images (spread evenly) train the fallback dictionary.
FALLBACK_TEXTON_IMAGES = 32

#: The representation parameters each representation takes (``dictionary``/``random_state`` come from the spec).
_REPRESENTATION_PARAMS = {
    "raw": ("size", "normalise"),
    "edges": ("size", "normalise"),
    "hsv": ("bins", "min_saturation"),
    "textons": ("patches_per_image",),
}
_SEEDED_MEMORIES = ("infomax", "mb")
#: The representations ``normalise`` applies to (texton and HSV histograms are counts, not intensities).
NORMALISED_REPRESENTATIONS = tuple(n for n, ps in _REPRESENTATION_PARAMS.items() if "normalise" in ps)


def check_normalise_applies(names: Sequence[str], normalise) -> None:
    """Refuse a normalisation none of ``names`` takes (in a list, it applies to the raw and edges ones only)."""
    if check_normalise(normalise) != "none" and not any(n in NORMALISED_REPRESENTATIONS for n in names):
        raise ParameterError("normalise", f"normalise {normalise} applies to the "
                                          f"{' and '.join(NORMALISED_REPRESENTATIONS)} representations, "
                                          f"not {', '.join(names)}")


@dataclass(frozen=True)
class ModelSpec:
    """How to build one familiarity model (JSON-serialisable; see :meth:`to_dict`).

    Parameters
    ----------
    representation : str
        A registered representation (``raw``, ``textons``, ``hsv``, ``edges``).
    memory : str
        A memory kind (``perfect``, ``infomax``, ``mb``).
    representation_params : mapping
        Parameters of the representation beyond the defaults (e.g. ``size``,
        ``patches_per_image``); the texton dictionary is given to :func:`build_model`.
    memory_params : mapping
        Constructor parameters of the memory (e.g. ``n_novelty``, ``epochs``, ``learning_rate``).
    crop : None, str or (x0, x1)
        Columns kept of every image before encoding (:mod:`famcli.features.crop`).
    seed : int
        Seeds the texton subsample, the Infomax weights and the fallback dictionary.
    normalise : None, "none" or "zscore"
        Per-image normalisation of the raw and edges vectors (after resize and
        crop, inside the representation, so the memory's header records it);
        ``zscore`` for another representation is a :class:`ParameterError`.
    """

    representation: str
    memory: str = "perfect"
    representation_params: Mapping[str, Any] = field(default_factory=dict)
    memory_params: Mapping[str, Any] = field(default_factory=dict)
    crop: Any = None
    seed: int = 0
    normalise: str | None = None

    def __post_init__(self) -> None:
        if self.representation not in representation_names():
            raise ParameterError("representation", f"unknown representation {self.representation!r} "
                                                   f"(known: {', '.join(representation_names())})")
        if self.memory not in memory_kinds():
            raise ParameterError("memory", f"unknown memory kind {self.memory!r} (known: {', '.join(memory_kinds())})")
        object.__setattr__(self, "crop", crops.parse(self.crop))
        object.__setattr__(self, "representation_params", dict(self.representation_params or {}))
        object.__setattr__(self, "memory_params", dict(self.memory_params or {}))
        # One spelling for "as encoded" (None), whether given here or in representation_params.
        normalise = check_normalise(self.representation_params.get("normalise") or self.normalise)
        object.__setattr__(self, "normalise", None if normalise == "none" else normalise)
        self.representation_params["normalise"] = self.normalise
        representation_params(self)  # refuse parameters the representation does not take
        memory_params(self)

    def for_frames(self, width_px: int, height_px: int) -> "ModelSpec":
        """The spec with a width-only ``size`` (``(w, None)``) given the height that keeps the aspect ratio.

        The ratio is that of the images the representation resizes: frames ``width_px`` × ``height_px``
        after the crop (:func:`famcli.features.crop.bounds`). A spec with a whole size (or none) is returned as it is.
        """
        size = self.representation_params.get("size")
        if size is None or size[1] is not None:
            return self
        from famcli.camera import size_keeping_aspect

        c0, c1 = crops.bounds(int(width_px), self.crop)
        resolved = size_keeping_aspect((int(size[0]), None), (c1 - c0, int(height_px)))
        return dataclasses.replace(self, representation_params={**self.representation_params, "size": resolved})

    def to_dict(self) -> dict[str, Any]:
        """The spec with every default resolved (what a model records about itself)."""
        return {"representation": self.representation, "representation_params": representation_params(self),
                "memory": self.memory, "memory_params": memory_params(self),
                "crop": None if self.crop is None else list(self.crop), "seed": self.seed}


def representation_params(spec: ModelSpec) -> dict[str, Any]:
    """The representation parameters of a spec: the defaults of the policy, then the spec's own."""
    name = spec.representation
    allowed = _REPRESENTATION_PARAMS.get(name, ())
    for key, value in spec.representation_params.items():
        if key not in allowed and value is not None:
            takers = sorted(r for r, ps in _REPRESENTATION_PARAMS.items() if key in ps)
            where = f"the {' and '.join(takers)} representation{'s' if len(takers) > 1 else ''}" if takers else "no representation"
            raise ParameterError(key, f"{key} applies to {where}, not {name}")
    params = {k: v for k, v in spec.representation_params.items() if v is not None}
    if "size" in allowed and "size" not in params:
        params["size"] = _default_size(spec)
    if name == "textons":
        params.setdefault("patches_per_image", None)
        params["random_state"] = spec.seed
    return params


def _default_size(spec: ModelSpec) -> tuple[int, int]:
    if spec.representation == "raw" and spec.memory in ("infomax", "mb"):
        return INFOMAX_RAW_SIZE if spec.memory == "infomax" else MB_RAW_SIZE
    c0, c1 = crops.bounds(FRAME_SIZE[0], spec.crop)
    return (c1 - c0, FRAME_SIZE[1])


def memory_params(spec: ModelSpec) -> dict[str, Any]:
    """The memory's constructor parameters for a spec (the memory's defaults, the spec's, the seed)."""
    params = dict(spec.memory_params)
    if spec.memory in _SEEDED_MEMORIES:
        params.setdefault("random_state", spec.seed)
    probe = make_memory(spec.memory)
    unknown = [k for k in params if k not in probe.param_names]
    if unknown:
        takers = [k for k in memory_kinds() if unknown[0] in make_memory(k).param_names]
        where = f"{' and '.join(takers)} memories" if takers else "no memory"
        raise ParameterError(unknown[0], f"{unknown[0]} applies to {where}, not {spec.memory}")
    return {**probe.get_params(), **params}


def frame_size(dataset) -> tuple[int, int]:
    """(width, height) in pixels of a dataset's frames: the camera its dataset.yaml records, else its first frame."""
    camera = dataset.camera
    if camera is not None:
        return int(camera.width), int(camera.height)
    first = dataset.read_image(0)
    return int(first.shape[1]), int(first.shape[0])


def texton_training_images(dataset, n_images: int = FALLBACK_TEXTON_IMAGES) -> np.ndarray:
    """At most ``n_images`` frames spread evenly over a dataset (the fallback dictionary's training set)."""
    pick = _spread(len(dataset), n_images)
    return np.concatenate([imgs for _, imgs in dataset.iter_images(pick)])


def _spread(n: int, k: int) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(k, n)).round().astype(np.int64))


def vector_length(representation: Representation, frame_size: Sequence[int] | None = None) -> int | None:
    """Values per vector ``representation`` gives for frames of ``frame_size`` (width, height, after the crop).

    raw: width × height of its size (of the frame without one); edges: its width; hsv: 2 × bins;
    textons: K. None where that is not known (another representation, no size and no frame size).
    """
    name = representation.name
    size = getattr(representation, "size", None) or (tuple(frame_size) if frame_size else None)
    if name == "raw":
        return None if size is None else int(size[0]) * int(size[1])
    if name == "edges":
        return None if size is None else int(size[0])
    if name == "hsv":
        return 2 * int(representation.bins)
    if name == "textons":
        return int(representation.n_textons)
    return None


def check_representation_size(representation: Representation, param: str = "size") -> None:
    """Refuse a raw or edges size above the frame cap (:data:`famcli.infra.limits.MAX_FRAME_PIXELS`)."""
    from famcli.infra.limits import MAX_FRAME_PIXELS

    size = getattr(representation, "size", None)
    if representation.name in ("raw", "edges") and size is not None and size[1] is not None \
            and size[0] * size[1] > MAX_FRAME_PIXELS:
        raise ParameterError(param, f"`{param}` {size[0]}x{size[1]} ({size[0] * size[1]:,} pixels per view) is "
                                    f"above the limit of {MAX_FRAME_PIXELS:,} pixels a frame may have: choose a "
                                    "smaller one")


def _is_whole(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


#: What a memory's recorded representation parameters must be (a header is never trusted).
_RECORDED_REPRESENTATION = {
    "name": (lambda v: isinstance(v, str), "a representation name"),
    "size": (lambda v: v is None or (isinstance(v, list) and len(v) == 2 and all(_is_whole(x) and x > 0 for x in v)),
             "null or [width, height] in whole pixels"),
    "bins": (lambda v: _is_whole(v) and v > 0, "a whole number of bins"),
    "patches_per_image": (lambda v: v is None or (_is_whole(v) and v > 0), "null or a whole number of patches"),
    "random_state": (_is_whole, "a whole number"),
    "n_textons": (lambda v: _is_whole(v) and v > 0, "a whole number of textons"),
    "patch_size": (lambda v: _is_whole(v) and v > 0, "a whole number of pixels"),
    "dictionary_checksum": (lambda v: v is None or isinstance(v, str), "a checksum"),
    "normalise": (lambda v: v is None or isinstance(v, str), "a normalisation name"),
    "min_saturation": (lambda v: isinstance(v, (int, float)) and not isinstance(v, bool), "a number"),
}


def fallback_textons(images, seed: int = 0):
    """The one fallback texton dictionary: :data:`FALLBACK_TEXTONS` on at most 32 of ``images`` (evenly spread)."""
    from famcli.features.textons import TextonDictionary

    images = np.asarray(images)
    chosen = images[_spread(len(images), FALLBACK_TEXTON_IMAGES)] if len(images) else images
    return TextonDictionary(random_state=seed, **FALLBACK_TEXTONS).fit(chosen)


def build_model(spec: ModelSpec, textons=None, training_images=None) -> "FamiliarityModel":
    """An unfitted :class:`FamiliarityModel` for a spec.

    Parameters
    ----------
    spec : ModelSpec
    textons : TextonDictionary or path, optional
        The dictionary of a ``textons`` spec; without one, :func:`fallback_textons`
        learns one from ``training_images`` (after the spec's crop) and the
        model's ``notes`` say so.
    training_images : array (n, h, w[, 3]), optional
        Images to learn the fallback dictionary from.
    """
    params = representation_params(spec)
    size = params.get("size")
    if size is not None and len(size) == 2 and size[1] is None:
        raise ParameterError("size", f"a size of width {size[0]} only ({size[0]}x) takes its height from the frames' "
                                     "aspect ratio: resolve it first (ModelSpec.for_frames)")
    notes: dict[str, Any] = {}
    if spec.representation == "textons":
        if textons is None:
            if training_images is None:
                raise ParameterError("textons", "the textons representation needs a texton dictionary "
                                                "(made by famcli train-textons)")
            textons = fallback_textons(crops.apply(training_images, spec.crop), seed=spec.seed)
            notes["textons"] = {"dictionary": "fallback", "images": int(min(len(training_images),
                                                                             FALLBACK_TEXTON_IMAGES)),
                                "seed": spec.seed, **FALLBACK_TEXTONS}
        else:
            notes["textons"] = {"dictionary": str(textons) if isinstance(textons, (str, os.PathLike)) else "given"}
        params["dictionary"] = textons
    representation = make_representation(spec.representation, **params)
    check_representation_size(representation)
    memory = make_memory(spec.memory, representation=representation.get_params(), **memory_params(spec))
    return FamiliarityModel(representation, memory, crop=spec.crop, spec=spec, notes=notes)


def load_model(memory: "Memory | os.PathLike | str", textons=None, path=None) -> "FamiliarityModel":
    """A fitted model from a memory (or its file): the memory, the representation it records, its crop.

    ``textons`` (dictionary or path) is needed for a texton memory and must be the recorded one;
    ``path`` names the file in errors when ``memory`` is already loaded.
    """
    if not isinstance(memory, Memory):
        path = memory if path is None else path
        memory = Memory.load(memory)
    if not memory.representation:
        raise InputError(f"{path} does not record its representation; rebuild it with famcli build-memory")
    from famcli.infra.npzfile import check_header

    recorded = {f"representation.{k}": v for k, v in memory.representation.items()}
    check_header(path, recorded, {f"representation.{k}": c for k, c in _RECORDED_REPRESENTATION.items()
                                  if f"representation.{k}" in recorded})
    if textons is not None and memory.representation.get("name") != "textons":
        raise ParameterError("textons", f"{path} is a memory of {describe_representation(memory.representation)} "
                                        "vectors: a texton dictionary does not apply to it")
    try:
        representation = representation_from_params(memory.representation, dictionary=textons)
    except ParameterError as exc:
        if exc.param == "dictionary":
            raise ParameterError("textons", str(exc)) from None
        raise InputError(f"{path}: header field representation cannot be used: {exc}") from None
    except (TypeError, ValueError, OverflowError) as exc:
        raise InputError(f"{path}: header field representation cannot be used: {exc}") from None
    try:
        crop = crops.parse((memory.metadata or {}).get("crop"))
    except ParameterError as exc:
        raise InputError(f"{path}: header field metadata.crop: {exc}") from None
    try:
        check_representation_size(representation)
    except ParameterError:
        from famcli.infra.limits import MAX_FRAME_PIXELS

        w, h = representation.size
        raise InputError(f"{path} is a damaged {memory.kind} memory: header field representation.size is {w}x{h} "
                         f"({w * h:,} pixels), above the limit of {MAX_FRAME_PIXELS:,} pixels a frame may have") from None
    # The header's sizes must give vectors as long as the stored ones: a header that says 32x18 over
    # vectors of 64x36 would encode views another way (and the exported C would read past its arrays).
    want = vector_length(representation, (memory.metadata or {}).get("image_size"))
    if want is not None and memory.is_fitted and want != memory.n_features_in_:
        raise InputError(f"{path} is a damaged {memory.kind} memory: its header's {representation.describe()} gives "
                         f"vectors of {want:,} values, but the stored ones have {memory.n_features_in_:,}")
    return FamiliarityModel(representation, memory, crop=crop)


class FamiliarityModel:
    """A representation, a crop and a memory: ``fit(images)`` then ``score(images)`` (higher = more familiar).

    Parameters
    ----------
    representation : famcli.features.base.Representation
    memory : famcli.memory.base.Memory
        Fitted or not; :meth:`new_memory` makes unfitted copies (one per place in the analyses).
    crop : None, str or (x0, x1)
        Columns kept of every image before encoding (not of :meth:`score_windows`' windows).
    spec : ModelSpec, optional
        The spec the model was built from (recorded by :meth:`get_params`).
    notes : dict, optional
        How defaults were filled in (e.g. the fallback dictionary).

    ``timings_s`` accumulates the encode and score times of the scoring calls.
    """

    def __init__(self, representation: Representation, memory: Memory, crop=None, spec: ModelSpec | None = None,
                 notes: dict[str, Any] | None = None):
        self.representation = representation
        self.memory = memory
        self.crop = crops.parse(crop)
        self.spec = spec
        self.notes = dict(notes or {})
        if not self.memory.representation:
            self.memory.representation = representation.get_params()
        self.reset_timings()

    # -- description ---------------------------------------------------------
    def get_params(self) -> dict[str, Any]:
        """What determines the model's scores: representation and memory parameters, the crop."""
        return {"representation": self.representation.get_params(),
                "memory": {"kind": self.memory.kind, **self.memory.get_params()},
                "crop": None if self.crop is None else list(self.crop)}

    def describe(self) -> str:
        return f"{self.representation.describe()} / {self.memory.kind}"

    def crop_bounds(self, width_px: int) -> tuple[int, int]:
        """Columns ``[c0, c1)`` the model keeps of an image ``width_px`` wide."""
        return crops.bounds(width_px, self.crop)

    def new_memory(self) -> Memory:
        """An unfitted memory of the same kind and parameters (scikit-learn's ``clone``)."""
        return type(self.memory)(representation=self.representation.get_params(), **self.memory.get_params())

    # -- arrays --------------------------------------------------------------
    def encode(self, images: np.ndarray, first_index: int = 0) -> np.ndarray:
        """Vectors (n, d) float32 of a batch (n, h, w[, 3]) after the crop."""
        batch = np.ascontiguousarray(crops.apply(images, self.crop))
        return np.asarray(self.representation.encode(batch, first_index=first_index), dtype=np.float32)

    def fit(self, images: np.ndarray) -> "FamiliarityModel":
        """Crop, encode and learn a batch of training images (route order)."""
        self.memory.fit(self.encode(images))
        return self

    def score(self, images: np.ndarray) -> np.ndarray:
        """Familiarity of each image (n,) after the crop; adds the encode and score times to ``timings_s``."""
        t0 = time.perf_counter()
        return self._score_vectors(self.encode(images), t0)

    def score_windows(self, image: np.ndarray, starts: np.ndarray, width_px: int) -> np.ndarray:
        """Familiarity of the windows ``image[:, x0:x0 + width_px]`` for every x0 in ``starts`` (no crop).

        Uses the representation's ``encode_windows`` (shared-work fast paths for textons, HSV and raw pixels).
        """
        t0 = time.perf_counter()
        X = self.representation.encode_windows(np.asarray(image), np.asarray(starts, dtype=np.int64), int(width_px))
        return self._score_vectors(np.asarray(X, dtype=np.float32), t0)

    def _score_vectors(self, X: np.ndarray, t_encode_start: float) -> np.ndarray:
        t1 = time.perf_counter()
        f = np.asarray(self.memory.score_samples(X), dtype=float)
        t2 = time.perf_counter()
        self.timings_s["encode"] += t1 - t_encode_start
        self.timings_s["score"] += t2 - t1
        self.calls += 1
        return f

    def reset_timings(self) -> None:
        self.timings_s = {"encode": 0.0, "score": 0.0}
        self.calls = 0

    def __repr__(self) -> str:
        return f"FamiliarityModel({self.representation!r}, {type(self.memory).__name__}, crop={self.crop})"
