"""Image representations (docs/architecture.md §4): raw, textons, hsv, edges — arrays in, vectors out.

Importing this package registers the built-in representations, so
``make_representation("raw", size=(64, 36))`` and friends work.
:mod:`famcli.features.crop` is the one rule for which columns a crop keeps.
Reading datasets to encode them is :mod:`famcli.model`'s.
"""

from famcli.features import crop
from famcli.features.base import (
    REGISTRY, Representation, make_representation, representation_from_params, representation_names,
)
from famcli.features.edges import VerticalEdges
from famcli.features.hsv import HsvHistogram
from famcli.features.raw import RawPixels
from famcli.features.texton_histogram import TextonHistogram
from famcli.features.textons import TextonDictionary

__all__ = [
    "Representation",
    "REGISTRY",
    "make_representation",
    "representation_names",
    "representation_from_params",
    "RawPixels",
    "TextonDictionary",
    "TextonHistogram",
    "HsvHistogram",
    "VerticalEdges",
    "crop",
]
