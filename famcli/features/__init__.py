"""Image representations (DESIGN §4): raw, textons, hsv, edges."""

from famcli.features.base import REGISTRY, Representation, make_representation, representation_names

__all__ = ["Representation", "REGISTRY", "make_representation", "representation_names"]
