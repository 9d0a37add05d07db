"""A population's family tree in the ALife Data Standards phylogeny format (one CSV row per agent).

The standard (alife-data-standards, phylogeny.md) requires `id` (a non-negative integer: the
agent's serial) and `ancestor_list` (`[12]`, or `[]` for an agent without a parent: the standard
deprecates `[none]` for new data); it names `origin_time` and `destruction_time` as conventional.
Times are generations: an agent originates in the generation it was born in and is destroyed at
the first generation it is no longer in (`died_generation + 1`); a living agent's destruction time
is `inf`, as other producers of the format (Empirical, phylotrackpy) write it. Extra columns:
`fitness` (of its latest tuning phase), `neurons` and `species` (its fingerprint, spec §7).
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

from sqlalchemy import and_, select
from sqlalchemy.orm import Session, aliased

from ..errors import UserError
from ..models import Agent
from .queries import find_population

COLUMNS = (
    "id",
    "ancestor_list",
    "origin_time",
    "destruction_time",
    "fitness",
    "neurons",
    "species",
)
EXTANT = "inf"


def phylogeny_rows(session: Session, name: str) -> list[dict[str, Any]]:
    """One row per agent of the population, by serial, in the standard's columns."""
    population = find_population(session, name)
    parent = aliased(Agent)
    query = (
        select(Agent, parent.serial)
        # a parent outside the population (never made by dxnn itself) is not in the file
        .outerjoin(
            parent, and_(parent.id == Agent.parent_id, parent.population_id == population.id)
        )
        .where(Agent.population_id == population.id)
        .order_by(Agent.serial)
    )
    return [
        {
            "id": agent.serial,
            "ancestor_list": "[]" if parent_serial is None else f"[{parent_serial}]",
            "origin_time": agent.born_generation,
            "destruction_time": (
                EXTANT if agent.died_generation is None else agent.died_generation + 1
            ),
            "fitness": agent.fitness,
            "neurons": agent.neuron_count,
            "species": agent.fingerprint,
        }
        for agent, parent_serial in session.execute(query)
    ]


def write_phylogeny(session: Session, name: str, path: str | Path) -> int:
    """Write the population's phylogeny CSV (RFC 4180 quoting); returns the number of rows."""
    rows = phylogeny_rows(session, name)
    try:
        with open(path, "w", newline="", encoding="utf-8") as file:
            writer = csv.DictWriter(file, fieldnames=COLUMNS)
            writer.writeheader()
            writer.writerows(rows)
    except OSError as err:
        raise UserError(f"cannot write {path}: {err.strerror or err}") from None
    return len(rows)
