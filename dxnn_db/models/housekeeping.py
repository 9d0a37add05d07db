"""Deleting and renaming a population: every row that belongs to it, in one transaction.

A population owns its agents; an agent owns its core, mutations, tuning phases, lives and dead-pool
stays; a core owns its genome elements; the population also owns its offspring plans, generation
and world statistics, world checkpoints and, on PostgreSQL, its finished or waiting jobs in the
job queue. The foreign keys cascade too, but the deletes are explicit, children first, so neither
back end depends on cascades (SQLite enforces them only with its pragma) and the counts can be
reported. Nothing outside the population is touched. A population whose lease a live process
holds is refused: its driver would go on writing to rows that no longer exist.
"""

from __future__ import annotations

import socket
from dataclasses import dataclass

from sqlalchemy import delete, func, select, text, update
from sqlalchemy.engine import Connection

from ..errors import UserError
from .base import utcnow
from .genome import GENOME_TABLES, Core
from .history import GenerationStat, Mutation, OffspringPlan, Tuning
from .population import Agent, Population
from .world import Life, PoolEntry, WorldCheckpoint, WorldStat

# What belongs to an agent (by agent_id), and to the population directly (by population_id),
# children before parents.
_AGENT_TABLES = (Mutation, Tuning, Life, PoolEntry)
_POPULATION_TABLES = (OffspringPlan, GenerationStat, WorldStat, WorldCheckpoint)


@dataclass(frozen=True)
class Deleted:
    name: str
    rows: dict[str, int]  # table -> rows deleted

    @property
    def total(self) -> int:
        return sum(self.rows.values())


def _locked_population(connection: Connection, name: str):
    """The population row, locked against a run starting meanwhile (PostgreSQL; SQLite's write
    transaction already excludes every other writer)."""
    _population = Population.__table__
    row = connection.execute(
        select(_population).where(_population.c.name == name).with_for_update()
    ).one_or_none()
    if row is None:
        names = connection.execute(
            select(_population.c.name).order_by(_population.c.id.desc()).limit(10)
        ).scalars()
        listed = ", ".join(reversed(list(names)))
        hint = f" (populations: {listed})" if listed else " (the database is empty)"
        raise UserError(f"no population named {name!r}{hint}; `dxnn list` shows them")
    return row


def _refuse_if_running(row, what: str) -> None:
    from ..leasing import holder_description, lease_is_free

    if not lease_is_free(row, socket.gethostname()):
        until = row.lease_expires_at.isoformat(timespec="seconds")
        raise UserError(
            f"population {row.name!r} is running ({holder_description(row)}, lease until "
            f"{until} UTC): stop that process (Ctrl-C) before you {what} it"
        )


def _queue_keys(connection: Connection, population_id: int) -> dict[str, str] | None:
    from .jobs import queue_installed, run_key, tune_prefix

    if not queue_installed(connection):
        return None
    return {"tune": f"{tune_prefix(population_id)}%", "run": run_key(population_id)}


def delete_population(store, name: str) -> Deleted:
    """Delete population `name` and every row that belongs to it, in one transaction; refused
    (UserError, nothing changed) while a live process runs it."""
    with store.transaction() as session:
        connection = session.connection()
        population = _locked_population(connection, name)
        _refuse_if_running(population, "delete")
        rows = delete_rows(connection, population.id, name)
    return Deleted(name, rows)


def delete_rows(connection: Connection, population_id: int, name: str) -> dict[str, int]:
    """Inside the caller's transaction: delete every row of the population (the population row
    last); table -> rows deleted. Refused while `dxnn worker` processes run its queue jobs."""
    from .jobs import SCHEMA

    rows: dict[str, int] = {}
    keys = _queue_keys(connection, population_id)
    if keys is not None:
        running = connection.execute(
            text(
                f"SELECT count(*) FROM {SCHEMA}.procrastinate_jobs WHERE status = 'doing' "
                "AND (lock LIKE :tune OR lock = :run)"
            ),
            keys,
        ).scalar_one()
        if running:
            raise UserError(
                f"population {name!r} has {running} job(s) running on `dxnn worker` processes: "
                f"wait for them to finish (`dxnn status {name}`), then try again"
            )
    agents = select(Agent.id).where(Agent.population_id == population_id)
    cores = select(Core.id).where(Core.agent_id.in_(agents))
    for table in reversed(GENOME_TABLES):  # actuator inputs and synapses before neurons
        t = table.__table__
        rows[t.name] = connection.execute(delete(t).where(t.c.core_id.in_(cores))).rowcount
    _core = Core.__table__
    rows["core"] = connection.execute(delete(_core).where(_core.c.id.in_(cores))).rowcount
    for model in _AGENT_TABLES:
        t = model.__table__
        rows[t.name] = connection.execute(delete(t).where(t.c.agent_id.in_(agents))).rowcount
    for model in _POPULATION_TABLES:
        t = model.__table__
        rows[t.name] = connection.execute(
            delete(t).where(t.c.population_id == population_id)
        ).rowcount
    # The agents go in one statement; unlinking parents first makes the order within it free.
    _agent = Agent.__table__
    connection.execute(
        update(_agent)
        .where(_agent.c.population_id == population_id, _agent.c.parent_id.is_not(None))
        .values(parent_id=None)
    )
    rows["agent"] = connection.execute(
        delete(_agent).where(_agent.c.population_id == population_id)
    ).rowcount
    _population = Population.__table__
    rows["population"] = connection.execute(
        delete(_population).where(_population.c.id == population_id)
    ).rowcount
    if keys is not None:  # its finished and waiting jobs (their events cascade)
        # procrastinate's triggers name its tables without their schema: the queue's schema
        # goes first on the search path for this statement, then the path is as it was.
        path = connection.execute(text("SELECT current_setting('search_path')")).scalar_one()
        connection.execute(
            text("SELECT set_config('search_path', :path, true)"), {"path": f"{SCHEMA}, {path}"}
        )
        rows["procrastinate_jobs"] = connection.execute(
            text(f"DELETE FROM {SCHEMA}.procrastinate_jobs WHERE lock LIKE :tune OR lock = :run"),
            keys,
        ).rowcount
        connection.execute(text("SELECT set_config('search_path', :path, true)"), {"path": path})
    return {table: count for table, count in rows.items() if count}


def population_size_of(store, name: str) -> dict[str, int]:
    """What `delete_population` would delete, in brief: agents, generations, evaluations."""
    from .populations import find_population

    with store.read() as session:
        population = find_population(session, name)
        agents = session.scalar(
            select(func.count()).select_from(Agent).where(Agent.population_id == population.id)
        )
        return {
            "agents": agents or 0,
            "generation": population.generation,
            "evaluations": population.evaluations,
        }


def rename_population(store, old: str, new: str) -> None:
    """Rename population `old` to `new` in one transaction; refused (UserError, nothing changed)
    when `new` is taken or not a valid name, or while a live process runs `old`."""
    from .populations import check_population_name

    check_population_name(new)
    with store.transaction() as session:
        connection = session.connection()
        population = _locked_population(connection, old)
        _refuse_if_running(population, "rename")
        _population = Population.__table__
        taken = connection.execute(
            select(_population.c.id).where(_population.c.name == new)
        ).scalar_one_or_none()
        if taken is not None:
            raise UserError(
                f"population {new!r} already exists: choose another name, or delete it first "
                f"(`dxnn delete {new}`)"
            )
        connection.execute(
            update(_population)
            .where(_population.c.id == population.id)
            .values(name=new, updated_at=utcnow())
        )
