"""Familiarity memories (DESIGN §4): perfect memory and Infomax."""

from famcli.memory.base import Memory

__all__ = ["Memory"]
