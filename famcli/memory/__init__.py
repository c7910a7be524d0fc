"""Familiarity memories (docs/architecture.md §4): perfect memory, Infomax and the mushroom body, rotation scans,
.npz files — arrays only."""

from famcli.memory.base import (
    Memory, check_compatible, describe_representation, load_memory, make_memory, memory_kinds, save_memory,
)
from famcli.memory.infomax import Infomax
from famcli.memory.mushroom_body import MushroomBody
from famcli.memory.perfect import PerfectMemory
from famcli.memory.rotation import RotationScanner, best_rotation, rotational_scan

__all__ = [
    "Memory",
    "PerfectMemory",
    "Infomax",
    "MushroomBody",
    "save_memory",
    "load_memory",
    "check_compatible",
    "describe_representation",
    "make_memory",
    "memory_kinds",
    "RotationScanner",
    "rotational_scan",
    "best_rotation",
]
