"""The rows of a steady-state run (evolution/steady.py), beside the loop's storage it extends.

Every write is fenced like the generational loop's (models/storage.py) and keyed by what the run
determines (an agent's serial, a life's evaluation number, a tuning phase), so a run resumed from
its last checkpoint can replay what it did after it without writing anything twice: what exists
already is recognised and kept.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from sqlalchemy import bindparam, insert, select, update

from .base import utcnow
from .genome import Core
from .history import Tuning
from .population import Agent
from .storage import RunStorage, RunTransaction
from .world import Life, PoolEntry, WorldCheckpoint, WorldStat

_agent, _tuning, _core = Agent.__table__, Tuning.__table__, Core.__table__
_life, _pool, _stat, _checkpoint = (
    Life.__table__,
    PoolEntry.__table__,
    WorldStat.__table__,
    WorldCheckpoint.__table__,
)
_RETIRE = (
    update(_agent)
    .where(_agent.c.id == bindparam("agent"))
    .values(status="dead", died_generation=bindparam("at"))
)
_REVIVE = (
    update(_agent)
    .where(_agent.c.id == bindparam("agent"))
    .values(status="alive", died_generation=None)
)
_LEAVE = (
    update(_pool)
    .where(
        _pool.c.population_id == bindparam("p"),
        _pool.c.agent_id == bindparam("agent"),
        _pool.c.left_at.is_(None),
    )
    .values(left_at=bindparam("at"), left_reason=bindparam("why"))
)


class WorldTransaction(RunTransaction):
    """A steady-state run's unit of work: a retirement and its replacement, or the run's end."""

    def phase_done(self, agent_id: int, phase: int) -> bool:
        """Whether this tuning phase's retirement was written already (by this run, before a
        restart)."""
        return (
            self.connection.execute(
                select(_tuning.c.id).where(
                    _tuning.c.agent_id == agent_id, _tuning.c.generation == phase
                )
            ).first()
            is not None
        )

    def retire(self, agent_id: int, at: int) -> None:
        self.connection.execute(_RETIRE, {"agent": agent_id, "at": at})

    def revive(self, agent_id: int, at: int) -> None:
        """A dead agent re-enters the world: alive again, out of the dead pool."""
        self.connection.execute(_REVIVE, {"agent": agent_id})
        self.leave_pool(agent_id, at, "reentered")

    def enter_pool(self, agent_id: int, species: str, fitness: float, at: int) -> None:
        self.connection.execute(
            insert(_pool),
            {
                "population_id": self.population_id,
                "agent_id": agent_id,
                "species": species,
                "fitness": fitness,
                "entered_at": at,
            },
        )

    def leave_pool(self, agent_id: int, at: int, why: str) -> None:
        self.connection.execute(
            _LEAVE, {"p": self.population_id, "agent": agent_id, "at": at, "why": why}
        )

    def agents_of_serials(self, serials: Sequence[int]) -> dict[int, int]:
        """serial -> agent id."""
        rows = self.connection.execute(
            select(_agent.c.serial, _agent.c.id).where(
                _agent.c.population_id == self.population_id,
                _agent.c.serial.in_(bindparam("serials", expanding=True)),
            ),
            {"serials": list(serials)},
        )
        return dict(rows.all())

    def agent_of_serial(self, serial: int) -> tuple[int, int] | None:
        """(agent id, core id) of the agent with this serial, if it exists."""
        row = self.connection.execute(
            select(_agent.c.id, _core.c.id)
            .join(_core, _core.c.agent_id == _agent.c.id)
            .where(_agent.c.population_id == self.population_id, _agent.c.serial == serial)
        ).first()
        return None if row is None else (row[0], row[1])


class WorldStorage(RunStorage):
    transaction_class = WorldTransaction

    @contextmanager
    def reading(self) -> Iterator[WorldTransaction]:
        """A read transaction with the same reads as a `transaction` (a replay's, which writes
        nothing)."""
        with self.store.read() as session:
            yield WorldTransaction(self, session, None)

    def checkpoint(
        self,
        evaluations: int,
        step: int,
        state: dict[str, Any],
        lives: Sequence[dict[str, Any]],
        stats: Sequence[dict[str, Any]],
        progress: dict[str, Any],
        drop: int | None = None,
    ) -> None:
        """One fenced transaction: the lives and statistics rows since the last checkpoint, the
        run's progress, and the state to continue from; the checkpoint at `drop` evaluations (if
        any) is deleted, this one replacing it."""
        with self.write() as session:
            connection = session.connection()
            if drop is not None:
                connection.execute(
                    _checkpoint.delete().where(
                        _checkpoint.c.population_id == self.population_id,
                        _checkpoint.c.evaluations == drop,
                    )
                )
            if lives:
                connection.execute(
                    insert(_life), [{"population_id": self.population_id, **row} for row in lives]
                )
            if stats:
                now = utcnow()
                connection.execute(
                    insert(_stat),
                    [{"population_id": self.population_id, "created_at": now, **s} for s in stats],
                )
            connection.execute(
                insert(_checkpoint),
                {
                    "population_id": self.population_id,
                    "evaluations": evaluations,
                    "step": step,
                    "state": state,
                    "created_at": utcnow(),
                },
            )
            self._advance(connection, **progress)

    def latest_checkpoint(self, at_most: int | None = None) -> Any:
        """The newest checkpoint (at or before `at_most` evaluations, if given), or None."""
        query = select(_checkpoint).where(_checkpoint.c.population_id == self.population_id)
        if at_most is not None:
            query = query.where(_checkpoint.c.evaluations <= at_most)
        with self.read() as connection:
            return connection.execute(
                query.order_by(_checkpoint.c.evaluations.desc()).limit(1)
            ).first()

    # --- for replays (evolution/replay.py): reads only -------------------------------------------

    def kept_checkpoint(self, at_most: int) -> Any:
        """The newest checkpoint at or before `at_most` evaluations that the run keeps (state
        "prunable" None), or None. Only the run's latest checkpoint can be one it will delete
        (each checkpoint deletes its predecessor unless that one is kept), so two rows suffice."""
        query = (
            select(_checkpoint)
            .where(
                _checkpoint.c.population_id == self.population_id,
                _checkpoint.c.evaluations <= at_most,
            )
            .order_by(_checkpoint.c.evaluations.desc())
            .limit(2)
        )
        with self.read() as connection:
            rows = connection.execute(query).all()
        return next((row for row in rows if row.state.get("prunable") is None), None)

    def lives_between(self, first: int, last: int) -> list[dict[str, Any]]:
        """The stored lives of evaluations `first` … `last`, in evaluation order, as the driver
        records them (without their row's ids)."""
        columns = [c for c in _life.c if c.name not in ("id", "population_id")]
        query = (
            select(*columns)
            .where(
                _life.c.population_id == self.population_id,
                _life.c.evaluation.between(first, last),
            )
            .order_by(_life.c.evaluation)
        )
        with self.read() as connection:
            return [dict(row._mapping) for row in connection.execute(query)]
