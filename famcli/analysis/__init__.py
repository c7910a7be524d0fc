"""famcli.analysis: rotation-on-the-spot and translation evaluations (thesis §IV–VI, docs/architecture.md §5).

:mod:`famcli.analysis.rotation` — familiarity curves, basin of attraction, peak ratio,
circular correlation, smoothing; :mod:`famcli.analysis.translation` — familiarity
maps, local optima, steepest-ascent arrows. :func:`build_models` builds the models
an analysis compares, one per representation, through :func:`famcli.model.build_model`.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

from famcli.analysis.rotation import THESIS_TABLE_III

__all__ = ["build_models", "THESIS_TABLE_III"]


def build_models(names: Sequence[str], dataset=None, memory: str = "perfect",
                 representation_params: Mapping[str, Mapping[str, Any]] | None = None,
                 memory_params: Mapping[str, Any] | None = None, crop=None, textons=None,
                 seed: int = 0) -> tuple[dict[str, Any], dict[str, Any]]:
    """One model per representation name, sharing the memory kind, crop and seed.

    Parameters
    ----------
    names : representation names
    dataset : famcli.dataset.Dataset, optional
        Where the fallback texton dictionary is learned when ``textons`` is None
        (:func:`famcli.model.texton_training_images`), and whose frames give a
        width-only size its height (:meth:`famcli.model.ModelSpec.for_frames`).
    memory, memory_params, crop, seed
        As :class:`famcli.model.ModelSpec`.
    representation_params : mapping name → parameters, optional
        Per representation (e.g. ``{"raw": {"size": (48, 32)}}``); missing ones take the defaults.
    textons : TextonDictionary or path, optional

    Returns
    -------
    models : dict name → FamiliarityModel
    notes : dict
        How defaults were filled in (``{"textons": {...}}``), for run.json and stderr.
    """
    from famcli.model import ModelSpec, build_model, frame_size, texton_training_images

    models: dict[str, Any] = {}
    notes: dict[str, Any] = {}
    for name in names:
        spec = ModelSpec(name, memory, representation_params=dict((representation_params or {}).get(name) or {}),
                         memory_params=dict(memory_params or {}), crop=crop, seed=seed)
        if dataset is not None:
            spec = spec.for_frames(*frame_size(dataset))  # a width-only size keeps the frames' aspect
        training = None
        if name == "textons" and textons is None and dataset is not None:
            training = texton_training_images(dataset)
        models[name] = build_model(spec, textons=textons, training_images=training)
        notes.update(models[name].notes)
    return models, notes
