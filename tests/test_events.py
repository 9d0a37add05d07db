"""The events are a stable interface (docs/commands.md, "Events"): the table there and the
dataclasses of dxnn_db/events.py name the same kinds with the same fields, in the same order, and
every serialised event carries its kind, population and version."""

from __future__ import annotations

import re
from dataclasses import fields
from pathlib import Path

import pytest

from dxnn_db import events

DOCS = Path(__file__).resolve().parent.parent / "docs" / "commands.md"


def documented() -> dict[str, list[str]]:
    """{kind: [field, ...]} from the docs' table (a field is the first `name` of each item)."""
    text = DOCS.read_text()
    table = text[text.index("| event | when | fields |") :].split("\n\n", 1)[0].splitlines()[2:]
    kinds = {}
    for row in table:
        kind, _, described = (cell.strip() for cell in row.strip("|").split("|"))
        items = re.split(r",\s*(?![^()]*\))", described)  # commas outside parentheses
        kinds[kind.strip("`")] = [re.match(r"`(\w+)`", item.strip())[1] for item in items]
    return kinds


def test_the_documented_events_are_the_emitted_ones():
    emitted = {
        kind: [f.name for f in fields(cls) if f.name != "population"]
        for kind, cls in events.KINDS.items()
    }
    assert documented() == emitted


@pytest.mark.parametrize("kind", sorted(events.KINDS))
def test_every_event_serialises_its_kind_population_and_version(kind):
    cls = events.KINDS[kind]
    names = [f.name for f in fields(cls)]
    event = cls(**{name: f"value of {name}" for name in names})
    line = events.to_dict(event)
    assert (line["event"], line["population"], line["version"]) == (kind, "value of population", 1)
    assert list(line) == ["population", "event", *names[1:], "version"]
    assert all(event[name] == line[name] for name in line)
