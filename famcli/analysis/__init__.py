"""famcli.analysis: rotation-on-the-spot and translation evaluations (thesis §IV–VI, DESIGN §5).

:mod:`famcli.analysis.rotation` — familiarity curves, basin of attraction, peak ratio,
circular correlation, smoothing; :mod:`famcli.analysis.translation` — familiarity
maps, local optima, steepest-ascent arrows. :func:`build_representations` builds
the representations an analysis compares from command-line style options.
"""

from __future__ import annotations

import os
from typing import Any, Sequence

import numpy as np

from famcli.errors import InputError

__all__ = ["build_representations", "parse_representations", "parse_spans", "TEXTON_TRAINING_FRAMES",
           "TEXTON_TRAINING"]

#: Frames (evenly spaced over the dataset) a texton dictionary is trained on when none is given.
TEXTON_TRAINING_FRAMES = 32
#: k-means settings of that dictionary (K = 50 textons of 5×5 patches, the thesis's): 500 random
#: patches per frame (16,000 in all) and one k-means++ run keep it to a few seconds.
TEXTON_TRAINING = {"patches_per_image": 500, "n_init": 1}


def parse_representations(text: str) -> list[str]:
    """``raw,textons,hsv`` → names, checked against the registry (unknown names list the known ones)."""
    from famcli.features.base import representation_names

    names = [t.strip() for t in str(text).split(",") if t.strip()]
    if not names:
        raise InputError("--representations is empty (choose from: " + ", ".join(representation_names()) + ")")
    known = representation_names()
    bad = [n for n in names if n not in known]
    if bad:
        raise InputError(f"--representations: unknown representation {bad[0]!r} (known: {', '.join(known)})")
    if len(set(names)) != len(names):
        raise InputError(f"--representations lists a name twice: {text}")
    return names


def parse_spans(text: str) -> list[float]:
    """``0,10,20`` → [0.0, 10.0, 20.0] (degrees, non-negative)."""
    try:
        spans = [float(t) for t in str(text).split(",") if t.strip()]
    except ValueError:
        raise InputError(f"--smoothing-spans {text!r} is not a comma-separated list of degrees (e.g. 0,10,20)") from None
    if any(s < 0 for s in spans) or not spans:
        raise InputError(f"--smoothing-spans {text!r}: spans must be degrees ≥ 0")
    return spans


def build_representations(
    names: Sequence[str],
    dataset=None,
    raw_size: tuple[int, int] | None = (64, 36),
    edges_size: tuple[int, int] | None = (64, 36),
    textons: str | os.PathLike | Any | None = None,
    patches_per_image: int | None = None,
    seed: int = 0,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Representations by name, with the options of ``famcli analyze``.

    When ``textons`` is needed but not given, a dictionary is trained on
    :data:`TEXTON_TRAINING_FRAMES` frames spread evenly over ``dataset``
    (k-means with ``random_state=seed`` and :data:`TEXTON_TRAINING`); the
    returned notes say so.

    Returns
    -------
    representations : dict name → Representation
    notes : dict
        ``{"textons": {"dictionary": path | "trained", ...}}`` for run.json and stderr.
    """
    from famcli.features.base import make_representation

    reps: dict[str, Any] = {}
    notes: dict[str, Any] = {}
    for name in names:
        if name == "raw":
            reps[name] = make_representation("raw", size=raw_size)
        elif name == "edges":
            reps[name] = make_representation("edges", size=edges_size)
        elif name == "textons":
            dictionary = textons
            if dictionary is None:
                if dataset is None:
                    raise InputError("textons need a dictionary (--textons DICT.npz)")
                from famcli.features.textons import TextonDictionary

                n = len(dataset)
                pick = np.unique(np.linspace(0, n - 1, min(TEXTON_TRAINING_FRAMES, n)).round().astype(np.int64))
                images = np.concatenate([imgs for _, imgs in dataset.iter_images(pick)])
                dictionary = TextonDictionary(random_state=seed, **TEXTON_TRAINING).fit(images)
                notes["textons"] = {"dictionary": "trained on this dataset", "frames": pick.tolist(), "seed": seed,
                                    **TEXTON_TRAINING}
            else:
                notes["textons"] = {"dictionary": str(dictionary) if isinstance(dictionary, (str, os.PathLike)) else "given"}
            reps[name] = make_representation("textons", dictionary=dictionary, patches_per_image=patches_per_image,
                                             random_state=seed)
        else:
            reps[name] = make_representation(name)
    return reps, notes
