"""The catalogue of populations: find, name, create and list them, and the rows a command reads
or edits of one run outside its loop (new limits, import, batches).

The loop's own door is models/storage.py; both return plain data or ORM objects of the caller's
session, and every statement lives here or there, never above the models floor.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import func, insert, select
from sqlalchemy.orm import Session

from ..config import Config, from_stored
from ..errors import UserError
from .history import GenerationStat, Mutation, Tuning
from .population import Agent, Population


def find_population(session: Session, name: str) -> Population:
    population = session.scalars(select(Population).where(Population.name == name)).one_or_none()
    if population is None:
        names = session.scalars(select(Population.name).order_by(Population.id)).all()
        hint = f" (populations: {', '.join(names[-10:])})" if names else " (the database is empty)"
        raise UserError(f"no population named {name!r}{hint}; `dxnn list` (same --db) shows them")
    return population


def population_named(session: Session, name: str) -> Population | None:
    return session.scalars(select(Population).where(Population.name == name)).one_or_none()


_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.:+-]{0,99}$")


def check_population_name(name: str) -> None:
    if not _NAME.match(name):
        raise UserError(
            f"invalid population name {name!r}: use up to 100 letters, digits and _ . : + - "
            "(no spaces or slashes), starting with a letter or digit"
        )


def add_population(
    session: Session, *, name: str, scape: str, config: dict[str, Any], seed: int, next_serial: int
) -> Population:
    """A new population row (at generation 0, stage "tune"); UserError if the name is taken."""
    if session.scalar(select(Population.id).where(Population.name == name)) is not None:
        raise UserError(f"population {name!r} already exists: choose another --name, or resume it")
    population = Population(
        name=name, scape=scape, config=config, seed=seed, next_serial=next_serial
    )
    session.add(population)
    session.flush()
    return population


def populations_starting(session: Session, prefix: str) -> list[Population]:
    """The populations whose name starts with `prefix` (a literal: no LIKE wildcards)."""
    escaped = prefix.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_")
    return list(
        session.scalars(select(Population).where(Population.name.like(f"{escaped}%", escape="\\")))
    )


def names_starting(session: Session, prefix: str) -> set[str]:
    return {population.name for population in populations_starting(session, prefix)}


def populations_named(session: Session, names: Sequence[str]) -> dict[str, Population]:
    return {
        p.name: p for p in session.scalars(select(Population).where(Population.name.in_(names)))
    }


def evaluations_of(store, names: Sequence[str]) -> int:
    """The evaluations these populations have counted, together."""
    with store.read() as session:
        return session.scalar(
            select(func.coalesce(func.sum(Population.evaluations), 0)).where(
                Population.name.in_(names)
            )
        )


def last_serial(session: Session, population_id: int) -> int:
    """The highest serial of the population's agents, -1 if it has none."""
    last = session.scalar(
        select(func.max(Agent.serial)).where(Agent.population_id == population_id)
    )
    return -1 if last is None else last


def add_agent(session: Session, population_id: int, serial: int, born_generation: int) -> Agent:
    agent = Agent(population_id=population_id, serial=serial, born_generation=born_generation)
    session.add(agent)
    session.flush()
    return agent


def add_history(session: Session, agent_id: int, entries: Sequence[dict[str, Any]]) -> None:
    """The agent's mutation history rows (generation, operator, element, info), in order."""
    rows = [dict(agent_id=agent_id, seq=seq, **entry) for seq, entry in enumerate(entries)]
    if rows:
        session.execute(insert(Mutation), rows)


def population_by_id(session: Session, population_id: int) -> Population:
    return session.get(Population, population_id)


def stat_row(session: Session, population_id: int, generation: int) -> GenerationStat:
    """A generation's statistics row (an ORM object: changes to it are written at commit)."""
    return session.scalars(
        select(GenerationStat).where(
            GenerationStat.population_id == population_id,
            GenerationStat.generation == generation,
        )
    ).one()


def tuning_row(session: Session, agent_id: int, generation: int) -> Tuning:
    """An agent's tuning row of a generation (an ORM object, as `stat_row`)."""
    return session.scalars(
        select(Tuning).where(Tuning.agent_id == agent_id, Tuning.generation == generation)
    ).one()


def serials_tuned_at_least(
    session: Session, population_id: int, generation: int, evaluations: int
) -> list[int]:
    """The serials whose tuning phase of `generation` used at least `evaluations`."""
    return list(
        session.scalars(
            select(Agent.serial)
            .join(Tuning, Tuning.agent_id == Agent.id)
            .where(
                Agent.population_id == population_id,
                Tuning.generation == generation,
                Tuning.evaluations >= evaluations,
            )
            .order_by(Agent.serial)
        )
    )


@dataclass(frozen=True)
class StoredRun:
    """What a driver needs to know of its population before it starts."""

    population_id: int
    scape: str
    seed: int
    config: Config  # validated again by the rules of a new run's (config.from_stored)


def stored_run(store, name: str) -> StoredRun:
    with store.read() as session:
        population = find_population(session, name)
        return StoredRun(
            population.id,
            population.scape,
            population.seed,
            from_stored(population.scape, population.config),
        )


def find_agent(session: Session, reference: str) -> tuple[Population, Agent]:
    """'POPULATION/SERIAL', or 'POPULATION' for its champion (or else its best agent)."""
    name, slash, serial_text = reference.rpartition("/")
    if not slash:
        population = find_population(session, reference)
        agent = champion(session, population)
        if agent is None:
            raise UserError(f"population {reference!r} has no agents")
        return population, agent
    if not (serial_text.isascii() and serial_text.isdigit()):
        raise UserError(
            f"agent reference {reference!r} must look like POPULATION/SERIAL, e.g. xor-1/7"
        )
    population = find_population(session, name)
    if int(serial_text) > 2**31 - 1:  # beyond the serial column (PostgreSQL: out of range)
        raise UserError(f"population {name!r} has no agent with serial {serial_text}")
    agent = session.scalars(
        select(Agent).where(Agent.population_id == population.id, Agent.serial == int(serial_text))
    ).one_or_none()
    if agent is None:
        raise UserError(f"population {name!r} has no agent with serial {serial_text}")
    return population, agent


def champion(session: Session, population: Population) -> Agent | None:
    """The recorded champion, else the best agent by fitness (fewer neurons, then serial)."""
    if population.champion_serial is not None:
        agent = session.scalars(
            select(Agent).where(
                Agent.population_id == population.id, Agent.serial == population.champion_serial
            )
        ).one_or_none()
        if agent is not None:
            return agent
    return session.scalars(
        select(Agent)
        .where(Agent.population_id == population.id)
        .order_by(
            (Agent.status == "alive").desc(),
            Agent.fitness.desc().nulls_last(),
            Agent.neuron_count,
            Agent.serial,
        )
        .limit(1)
    ).first()
