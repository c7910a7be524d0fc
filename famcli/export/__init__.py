"""famcli's models for an autopilot: a fitted familiarity model as dependency-free C99 (``famcli export c``)."""

from famcli.export.c import SUPPORTED, c_sources, check_prefix, quantise_uint8, write_c_model

__all__ = ["SUPPORTED", "c_sources", "check_prefix", "quantise_uint8", "write_c_model"]
