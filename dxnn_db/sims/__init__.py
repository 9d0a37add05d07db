"""Scapes: the simulations agents are evaluated in, and the registry that describes them."""

from .registry import Option, Port, ScapeSpec, make_scape, scape_names, scape_spec

__all__ = ["Option", "Port", "ScapeSpec", "make_scape", "scape_names", "scape_spec"]
