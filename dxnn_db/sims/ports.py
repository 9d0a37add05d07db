"""What a scape's spec is made of: its ports and its options (plain data, importing nothing of
the package, so the registry and the scape base class can both use them without a loop)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Port:
    """A sensor or actuator program: its tag and the length of the vector it reads or writes."""

    name: str
    vector_length: int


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
