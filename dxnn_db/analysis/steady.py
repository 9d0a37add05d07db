"""One steady-state (Flatland) run read back, per species: its `world_stat` curves, its lives, its
champion and its dead pool — what `dxnn report` and `dxnn status` show where a generational run
has generations. Plain data out; the experiments over many runs are analysis/flatland.py's.

The champion of a species follows the driver's rule for the run's champion (which is the first
species'): the fittest of its Total Population Set — the living agents and the dead pool — ties
to fewer neurons, then the lower serial. A living agent counts with its stored fitness (its best
so far, written when the run stops), so for a run in progress this may lag the driver's own view.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from ..models import Agent, Life, Mutation, PoolEntry, Population, Tuning, WorldStat
from .listing import fittest

STAT_COLUMNS = (
    "evaluations",
    "step",
    "living",
    "pool_size",
    "mean_fitness",
    "max_fitness",
    "pool_best",
    "mean_neurons",
    "diversity",
    "mean_life_fitness",
)


@dataclass(frozen=True)
class SpeciesData:
    species: str
    stats: list[dict[str, Any]]  # world_stat rows, by evaluations
    lives: list[tuple[int, float]]  # (evaluation, fitness) of every life, in order
    causes: dict[str, int]  # lives per cause of death
    mean_life_steps: float | None
    champion_serial: int | None
    champion_fitness: float | None
    champion_neurons: int | None
    pool: list[dict[str, Any]] = field(default_factory=list)  # the dead pool now, fittest first
    living: int = 0

    def summary(self, name: str) -> dict[str, Any]:
        """The figures a page or `dxnn status` prints for this species."""
        fitnesses = [fitness for _, fitness in self.lives]
        return {
            "lives": len(self.lives),
            "mean life fitness": sum(fitnesses) / len(fitnesses) if fitnesses else None,
            "best life fitness": max(fitnesses) if fitnesses else None,
            "deaths by": ", ".join(f"{c} {n:,}" for c, n in self.causes.items()) or None,
            "mean life (world steps)": (
                None if self.mean_life_steps is None else round(self.mean_life_steps, 1)
            ),
            "living": self.living,
            "dead pool": len(self.pool),
            "dead pool best": self.pool[0]["fitness"] if self.pool else None,
            "champion": None if self.champion_serial is None else f"{name}/{self.champion_serial}",
            "champion fitness": self.champion_fitness,
            "champion neurons": self.champion_neurons,
            "statistics rows": len(self.stats),
        }


def is_steady(session: Session, population: Population) -> bool:
    """Whether the population evolves steady-state: it has lives (or species) instead of
    generations."""
    return (
        session.scalar(
            select(func.count())
            .select_from(Agent)
            .where(Agent.population_id == population.id, Agent.species.is_not(None))
        )
        or 0
    ) > 0


def species_data(session: Session, population: Population) -> list[SpeciesData]:
    """Per species present in the run (prey first), everything the report and status show."""
    present = session.scalars(
        select(Agent.species)
        .where(Agent.population_id == population.id, Agent.species.is_not(None))
        .distinct()
    ).all()
    order = {"prey": 0, "predator": 1}
    return [
        _one_species(session, population, species)
        for species in sorted(present, key=lambda s: (order.get(s, 2), s))
    ]


def _one_species(session: Session, population: Population, species: str) -> SpeciesData:
    pid = population.id
    stats = [
        {column: getattr(row, column) for column in STAT_COLUMNS}
        for row in session.scalars(
            select(WorldStat)
            .where(WorldStat.population_id == pid, WorldStat.species == species)
            .order_by(WorldStat.evaluations)
        )
    ]
    lives = [
        (evaluation, fitness)
        for evaluation, fitness in session.execute(
            select(Life.evaluation, Life.fitness)
            .where(Life.population_id == pid, Life.species == species)
            .order_by(Life.evaluation)
        )
    ]
    causes = dict(
        session.execute(
            select(Life.cause, func.count())
            .where(Life.population_id == pid, Life.species == species)
            .group_by(Life.cause)
            .order_by(func.count().desc(), Life.cause)
        ).all()
    )
    mean_steps = session.scalar(
        select(func.avg(Life.end_step - Life.start_step)).where(
            Life.population_id == pid, Life.species == species
        )
    )
    pool = [
        {
            "agent": f"{population.name}/{serial}",
            "serial": serial,
            "fitness": fitness,
            "neurons": neurons,
            "entered at": entered,
        }
        for serial, fitness, neurons, entered in session.execute(
            select(Agent.serial, PoolEntry.fitness, Agent.neuron_count, PoolEntry.entered_at)
            .join(Agent, Agent.id == PoolEntry.agent_id)
            .where(
                PoolEntry.population_id == pid,
                PoolEntry.species == species,
                PoolEntry.left_at.is_(None),
            )
            .order_by(PoolEntry.fitness.desc(), Agent.neuron_count, Agent.serial)
        )
    ]
    living = session.execute(
        select(Agent.serial, Agent.fitness, Agent.neuron_count).where(
            Agent.population_id == pid, Agent.species == species, Agent.status == "alive"
        )
    ).all()
    candidates = [(p["serial"], p["fitness"], p["neurons"]) for p in pool]
    candidates += [(s, f, n) for s, f, n in living if f is not None]
    best = fittest(candidates)
    return SpeciesData(
        species=species,
        stats=stats,
        lives=lives,
        causes=causes,
        mean_life_steps=None if mean_steps is None else float(mean_steps),
        champion_serial=None if best is None else best[0],
        champion_fitness=None if best is None else best[1],
        champion_neurons=None if best is None else best[2],
        pool=pool,
        living=len(living),
    )


def first_phase_fitness(session: Session, population: Population) -> dict[int, float]:
    """Agent row id -> the fitness of its first tuning phase (phase 0: its first life's
    tuning), what the generational queries read as "fitness at birth" from the tuning row of
    its birth generation — here an agent is born at an evaluation count, which no phase has."""
    return dict(
        session.execute(
            select(Tuning.agent_id, Tuning.fitness)
            .join(Agent, Agent.id == Tuning.agent_id)
            .where(Agent.population_id == population.id, Tuning.generation == 0)
        ).all()
    )


def operator_gains(session: Session, population: Population) -> list[tuple[str, float | None, int]]:
    """(operator, mean gain, offspring measured) per mutation operator, the report's operator
    figure for a steady-state run, where the generational view operator_effect finds nothing
    (it pairs tuning rows by generation, and an agent here is born at an evaluation count). An
    offspring's gain: the fitness of its first tuning phase less its parent's in the dead pool
    when it was drawn (the pool stay covering the child's birth, the latest if several)."""
    pid = population.id
    stays: dict[int, list[tuple[int, int | None, float]]] = {}
    for agent_id, entered, left, fitness in session.execute(
        select(PoolEntry.agent_id, PoolEntry.entered_at, PoolEntry.left_at, PoolEntry.fitness)
        .where(PoolEntry.population_id == pid)
        .order_by(PoolEntry.entered_at)
    ):
        stays.setdefault(agent_id, []).append((entered, left, fitness))
    first_phase = first_phase_fitness(session, population)
    gains: dict[int, float] = {}
    for child, parent, born in session.execute(
        select(Agent.id, Agent.parent_id, Agent.born_generation).where(
            Agent.population_id == pid, Agent.parent_id.is_not(None)
        )
    ):
        drawn = [
            fitness
            for entered, left, fitness in stays.get(parent, [])
            if entered <= born and (left is None or left >= born)
        ]
        if drawn and first_phase.get(child) is not None:
            gains[child] = first_phase[child] - drawn[-1]
    operators: dict[str, list[float]] = {}
    for agent_id, operator in session.execute(
        select(Mutation.agent_id, Mutation.operator)
        .join(Agent, Agent.id == Mutation.agent_id)
        .where(Agent.population_id == pid)
        .distinct()
    ):
        operators.setdefault(operator, [])
        if agent_id in gains:
            operators[operator].append(gains[agent_id])
    return [
        (operator, sum(found) / len(found) if found else None, len(found))
        for operator, found in sorted(operators.items())
    ]
