"""What a running driver reports: one frozen dataclass per kind of event, serialised by `to_dict`.

The events are a stable interface (docs/commands.md, "Events"): `evolve(on_event=…)` receives
these objects and `--progress jsonl` prints `to_dict(event)`, one JSON object a line, with the
fields named here, plus `"event"` (the kind), `"population"` and `"version"` (EVENTS_VERSION,
raised only when a field changes meaning or goes away; new fields may be added). An event also
reads as a mapping of those keys (`event["fitness"]`), as the dictionaries before it did.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, ClassVar

EVENTS_VERSION = 1


@dataclass(frozen=True)
class Event:
    population: str
    kind: ClassVar[str] = ""
    # Emitted inside a write transaction, just before its commit (the interruption tests stop a
    # run there: tests/interrupting.py).
    in_transaction: ClassVar[bool] = False

    def __getitem__(self, key: str) -> Any:
        return to_dict(self)[key]

    def get(self, key: str, default: Any = None) -> Any:
        return to_dict(self).get(key, default)

    def keys(self):
        return to_dict(self).keys()


def to_dict(event: Event) -> dict[str, Any]:
    """The event as its JSON line writes it: population, event (the kind), its fields, version."""
    values = {f.name: getattr(event, f.name) for f in fields(event) if f.name != "population"}
    return {
        "population": event.population,
        "event": event.kind,
        **values,
        "version": EVENTS_VERSION,
    }


# --- the generational driver ---------------------------------------------------------------------


@dataclass(frozen=True)
class Tuning(Event):
    """A generation's tuning stage begins with `agents` agents to tune."""

    kind: ClassVar[str] = "tuning"
    generation: int
    agents: int


@dataclass(frozen=True)
class Tuned(Event):
    """One agent's tuning phase is written."""

    kind: ClassVar[str] = "tuned"
    generation: int
    serial: int
    fitness: float
    evaluations: int
    goal: bool


@dataclass(frozen=True)
class Selected(Event):
    """The Competition's plan for the next generation (in the transaction that stores it)."""

    kind: ClassVar[str] = "selected"
    in_transaction: ClassVar[bool] = True
    generation: int
    survivors: int
    removed: int
    offspring: int


@dataclass(frozen=True)
class Offspring(Event):
    """An offspring was made with its mutation phase (in the transaction that makes it)."""

    kind: ClassVar[str] = "offspring"
    in_transaction: ClassVar[bool] = True
    generation: int
    serial: int
    operators: list[str]


@dataclass(frozen=True)
class Generation(Event):
    """A generation is recorded."""

    kind: ClassVar[str] = "generation"
    generation: int
    evaluations: int
    best_fitness: float
    mean_fitness: float
    champion: int
    champion_neurons: int
    mean_neurons: float
    diversity: int
    solved: bool
    outcome: str | None


@dataclass(frozen=True)
class Reseeded(Event):
    """A stalled population starts again from `seeds` new seed agents (in its transaction)."""

    kind: ClassVar[str] = "reseeded"
    in_transaction: ClassVar[bool] = True
    generation: int
    seeds: int


# --- the steady-state driver ---------------------------------------------------------------------


@dataclass(frozen=True)
class Replacement(Event):
    """An agent died for good and its species' dead pool sent `serial` in (in its transaction)."""

    kind: ClassVar[str] = "replacement"
    in_transaction: ClassVar[bool] = True
    evaluations: int
    died: int
    fitness: float
    parent: int
    serial: int
    reentry: bool


@dataclass(frozen=True)
class Period(Event):
    """A species' statistics row over its Total Population Set (every 500 evaluations)."""

    kind: ClassVar[str] = "period"
    species: str
    evaluations: int
    step: int
    living: int
    pool_size: int
    mean_fitness: float
    max_fitness: float
    pool_best: float | None
    mean_neurons: float
    diversity: int
    mean_life_fitness: float | None
    wall_time: float


@dataclass(frozen=True)
class Checkpoint(Event):
    """The world, the tuners and the driver's state are stored (every 100 evaluations)."""

    kind: ClassVar[str] = "checkpoint"
    evaluations: int
    step: int


# --- both -----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Done(Event):
    """The driver stopped: the run's summary (records.Summary's fields)."""

    kind: ClassVar[str] = "done"
    name: str
    outcome: str
    generation: int
    evaluations: int
    champion_serial: int | None
    champion_fitness: float | None
    champion_neurons: int | None


def describe(event: Event) -> str | None:
    """The event as the line `--progress lines` prints (None for the kinds it does not print):
    a generation, a restart, a steady-state statistics row, the end."""
    e = event
    if isinstance(e, Generation):
        return (
            f"generation {e.generation:>3}  evaluations {e.evaluations:>7,}  "
            f"best {e.best_fitness:.6g}  neurons {e.champion_neurons}  diversity {e.diversity}"
            + ("  solved" if e.solved else "")
        )
    if isinstance(e, Reseeded):
        return (
            f"generation {e.generation:>3}  stalled: the population starts again from "
            f"{e.seeds} new seed agents"
        )
    if isinstance(e, Period):
        best = "-" if e.pool_best is None else f"{e.pool_best:.4g}"
        return (
            f"evaluations {e.evaluations:>7,}  {e.species:<8}  mean {e.mean_fitness:.4g}  "
            f"max {e.max_fitness:.4g}  neurons {e.mean_neurons:.2f}  diversity {e.diversity}  "
            f"living {e.living}  dead-pool best {best}"
        )
    if isinstance(e, Done):
        fitness = "-" if e.champion_fitness is None else f"{e.champion_fitness:.6g}"
        return (
            f"{e.name}: {e.outcome} after {e.evaluations:,} evaluations; champion "
            f"{e.name}/{e.champion_serial} (fitness {fitness})"
        )
    return None


KINDS: dict[str, type[Event]] = {
    cls.kind: cls
    for cls in (
        Tuning,
        Tuned,
        Selected,
        Offspring,
        Generation,
        Reseeded,
        Replacement,
        Period,
        Checkpoint,
        Done,
    )
}
