"""Worlds to look into from any pose (DESIGN §6)."""

from famcli.worlds.base import World

__all__ = ["World"]
