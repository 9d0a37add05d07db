"""What the Flatland world reports: events of a step, finished lives, robots as read, step reports.

Plain frozen records, no geometry: the world's readers (the steady-state driver, replays, the
Gymnasium environment) import these without caring how the world computes them.
"""

from __future__ import annotations

from dataclasses import dataclass

from .config import PREY

DEATH_CAUSES = ("energy", "age", "eaten")


def life_fitness(
    species: str, steps: int, plants: int, prey: int, alive_steps: int = 1000
) -> float:
    """AlivePoints = min(steps, alive_steps)/alive_steps; + plants eaten (prey) or + prey eaten
    (predators) (paper)."""
    alive = min(steps, alive_steps) / alive_steps
    return alive + (plants if species == PREY else prey)


@dataclass(frozen=True)
class Event:
    """Something that happened to robot (species, serial) during a step.

    kind: "ate_plant", "ate_poison" (other = the item kind, other_id = its index, value = the
    energy change), "ate_prey" (other/other_id = the prey, value = energy gained), "eaten"
    (other/other_id = the predator), "pushed" (the mover pushed a robot or, as a predator, a
    plant or poison), "blocked" (the mover was stopped by that robot), "died" (cause = "energy",
    "age" or "eaten").
    """

    kind: str
    species: str
    serial: int
    other: str | None = None
    other_id: int | None = None
    value: float = 0.0
    cause: str | None = None


@dataclass(frozen=True)
class Life:
    """A finished life: the robot's final counters and its fitness (one evaluation)."""

    species: str
    serial: int
    steps: int  # steps lived, the step of death included
    plants: int
    poison: int
    prey: int
    energy: float  # at death (an eaten prey: what the predator gained)
    cause: str
    fitness: float
    died_at: int  # the world step (1-based) in which it died


@dataclass(frozen=True)
class RobotInfo:
    species: str
    serial: int
    x: float
    y: float
    heading: float  # radians modulo 2π, counter-clockwise from +x (y points up)
    energy: float
    age: int  # steps lived
    plants: int
    poison: int
    prey: int
    fitness: float  # of the life so far
    radius: float
    sensors: tuple[str, ...]


@dataclass(frozen=True)
class StepReport:
    step: int  # the number of the step just taken (1-based)
    events: tuple[Event, ...]
    deaths: tuple[Life, ...]  # ascending (species, serial)
