"""Image representations (DESIGN §4): raw, textons, hsv, edges.

Importing this package registers the built-in representations, so
``make_representation("raw", size=(64, 36))`` and friends work.
"""

from famcli.features.base import REGISTRY, Representation, make_representation, representation_names
from famcli.features.edges import VerticalEdges
from famcli.features.encode import crop_images, encode_dataset, representation_from_params
from famcli.features.hsv import HsvHistogram
from famcli.features.raw import RawPixels
from famcli.features.textons import TextonDictionary, TextonHistogram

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
    "encode_dataset",
    "crop_images",
]
