"""Plain parsers of option text the commands share (click types can wrap them; the library takes values).

They belong to the CLI, so their errors name the option the text came from.
"""

from __future__ import annotations

import math

from famcli.errors import InputError, ParameterError

__all__ = ["parse_representations", "parse_spans", "parse_crop"]


def parse_representations(text: str, option: str = "--representations") -> list[str]:
    """``raw,textons,hsv`` → names, checked against the registry (unknown names list the known ones)."""
    from famcli.features.base import representation_names

    known = representation_names()
    names = [t.strip() for t in str(text).split(",") if t.strip()]
    if not names:
        raise InputError(f"{option} is empty (choose from: {', '.join(known)})")
    bad = [n for n in names if n not in known]
    if bad:
        raise InputError(f"{option}: unknown representation {bad[0]!r} (known: {', '.join(known)})")
    if len(set(names)) != len(names):
        raise InputError(f"{option} lists a name twice: {text}")
    return names


def parse_spans(text: str, option: str = "--smoothing-spans", unit: str = "degrees") -> list[float]:
    """``0,10,20`` → [0.0, 10.0, 20.0] (finite, non-negative, in ``unit``: degrees or samples)."""
    try:
        spans = [float(t) for t in str(text).split(",") if t.strip()]
    except ValueError:
        raise InputError(f"{option} {text!r} is not a comma-separated list of {unit} (e.g. 0,10,20)") from None
    for s in spans:
        if not math.isfinite(s):
            raise InputError(f"{option}: {s} is not a finite number of {unit}")
    if not spans or any(s < 0 for s in spans):
        raise InputError(f"{option} {text!r}: spans must be {unit} ≥ 0")
    return spans


def parse_crop(text, option: str = "--crop"):
    """``centre-third``, ``full`` or ``X0,X1`` → width fractions (x0, x1) or None (the rule: famcli.features.crop)."""
    from famcli.features import crop

    try:
        return crop.parse(text)
    except ParameterError as exc:
        raise InputError(f"{option}: {exc}") from None
