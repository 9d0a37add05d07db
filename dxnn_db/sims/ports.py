"""What a scape's spec is made of: its ports and its options (plain data, importing nothing of
the package, so the registry and the scape base class can both use them without a loop)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Port:
    """A sensor or actuator program: its tag, the length of the vector it reads or writes, and
    its geometry: the resolutions of the grid its values lie on, the first varying fastest (an
    11×11 image in row-major order is (11, 11): x, then y), or () for no geometry (`no_geo`).
    A substrate core lays its neurodes out by the geometry (docs/substrate.md)."""

    name: str
    vector_length: int
    geometry: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if self.geometry and math.prod(self.geometry) != self.vector_length:
            raise ValueError(
                f"port {self.name}: geometry {self.geometry} does not hold {self.vector_length} "
                "values"
            )


@dataclass(frozen=True)
class Option:
    """A scape-specific configuration value (`[scape]` table in TOML, `--set scape.KEY=…`).

    `check(value)` returns a problem (one line) or None; `choices` is the common case of it."""

    default: Any
    doc: str
    choices: tuple[Any, ...] | None = None
    check: Callable[[Any], str | None] | None = None

    def problem(self, value: Any) -> str | None:
        if self.choices is not None and value not in self.choices:
            return f"must be one of {', '.join(map(repr, self.choices))}, got {value!r}"
        return self.check(value) if self.check is not None else None
