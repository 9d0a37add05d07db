"""Registries of compiled scalar functions keyed by the tag stored in a neuron row.

A registry implements a catalogue of tags (dxnn_db/catalog.py): a tag must be listed there, and its
integer code is its position in the catalogue. Compiled code dispatches on that code (see
dispatch.py), because numba cannot cache calls through first-class function values.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ..jit import njit


@dataclass(frozen=True)
class Entry:
    tag: str
    code: int
    function: Callable  # the compiled function
    meta: dict[str, Any] = field(default_factory=dict)


class Registry:
    def __init__(self, kind: str, catalogue: tuple[str, ...]):
        self.kind = kind
        self.catalogue = catalogue
        self._entries: dict[str, Entry] = {}

    def register(self, tag: str, **meta: Any) -> Callable[[Callable], Callable]:
        """Decorator: compile the function and register it under `tag`."""

        def decorate(function: Callable) -> Callable:
            if tag in self._entries:
                raise ValueError(f"{self.kind} {tag!r} is registered twice")
            if tag not in self.catalogue:
                raise ValueError(f"{self.kind} {tag!r} is not in dxnn_db/catalog.py")
            compiled = njit(inline="always")(function)
            self._entries[tag] = Entry(tag, self.catalogue.index(tag), compiled, meta)
            return compiled

        return decorate

    def __contains__(self, tag: object) -> bool:
        return tag in self._entries

    def __getitem__(self, tag: str) -> Entry:
        return self._entries[tag]

    @property
    def tags(self) -> tuple[str, ...]:
        return tuple(entry.tag for entry in self.entries())

    def entries(self) -> tuple[Entry, ...]:
        """In code order."""
        return tuple(sorted(self._entries.values(), key=lambda entry: entry.code))

    def code(self, tag: str) -> int:
        return self._entries[tag].code
