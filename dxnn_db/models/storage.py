"""The one door to a run's rows for the evolution loop (as Optuna's RDBStorage is to a study's).

Reads are in bulk (a generation's genotypes are one query per element table) and return plain
data; writes are short transactions of Core statements, each *fenced*: it first checks that the
run's lease still carries this process's token and epoch (renewing it), and does nothing at all if
another process took the run over — the stale process gets `LeaseLost`, the new holder never sees
its rows. The finders (population by name, agent by reference, champion) live here too.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import timedelta
from typing import Any

from sqlalchemy import bindparam, delete, insert, select, update
from sqlalchemy.engine import Connection
from sqlalchemy.orm import Session

from ..config import INT32_MAX
from ..errors import LeaseLost, UserError
from ..genotype import Genotype
from ..records import Decision, GenerationStatistics, Selection, TunedAgent, TuningWrite
from ..store import pipelined, pipelined_insert
from .base import utcnow
from .convert import CORE_IDS, insert_new_agents, load_genotypes
from .genome import GENOME_TABLES, Core, Neuron, Synapse
from .history import GenerationStat, OffspringPlan, Tuning
from .population import Agent, Population

LEASE_SECONDS = 90
_population, _agent, _tuning = Population.__table__, Agent.__table__, Tuning.__table__
_plan, _stat, _core = OffspringPlan.__table__, GenerationStat.__table__, Core.__table__


@dataclass(frozen=True)
class Fence:
    """What a process holds while it runs a population: the lease's token and epoch."""

    population_id: int
    name: str
    token: str
    epoch: int


@dataclass(frozen=True)
class EpochFence:
    """What a queue worker holds while it writes a job's result: the lease epoch of the
    coordinator that deferred the job (evolution/queue). A worker holds no lease token; its write
    is kept only while that coordinator still holds the run."""

    population_id: int
    name: str
    epoch: int


# --- the loop's statements, built once ------------------------------------------------------------

# The run's row as the loop reads it: its state and its lease (not the configuration, which a
# driver reads once).
RUN_COLUMNS = [
    _population.c[name]
    for name in (
        "id",
        "name",
        "generation",
        "stage",
        "outcome",
        "evaluations",
        "next_serial",
        "champion_serial",
        "lease_host",
        "lease_pid",
        "lease_token",
        "lease_epoch",
        "lease_expires_at",
    )
]
_RUN = select(*RUN_COLUMNS).where(_population.c.id == bindparam("p"))
_RUN_FULL = select(_population).where(_population.c.id == bindparam("p"))
_FENCE = (
    update(_population)
    .where(
        _population.c.id == bindparam("p"),
        _population.c.lease_token == bindparam("token"),
        _population.c.lease_epoch == bindparam("epoch"),
    )
    .values(lease_expires_at=bindparam("until"))
)
_FENCE_RETURNING = _FENCE.returning(*RUN_COLUMNS)
_PENDING = (
    select(_agent.c.id, _agent.c.serial)
    .where(
        _agent.c.population_id == bindparam("p"),
        _agent.c.status == "alive",
        _agent.c.id.not_in(
            select(_tuning.c.agent_id).where(_tuning.c.generation == bindparam("g"))
        ),
    )
    .order_by(_agent.c.serial)
)
_TUNED = (
    select(
        _agent.c.id,
        _agent.c.serial,
        _tuning.c.fitness,
        _tuning.c.evaluations,
        _tuning.c.goal_evaluation,
        _agent.c.neuron_count,
        _agent.c.fingerprint,
        _tuning.c.wall_time,
    )
    .join(_tuning, _tuning.c.agent_id == _agent.c.id)
    .where(
        _agent.c.population_id == bindparam("p"),
        _agent.c.status == "alive",
        _tuning.c.generation == bindparam("g"),
    )
    .order_by(_agent.c.serial)
)
_PENDING_AMONG = _PENDING.where(_agent.c.serial.in_(bindparam("serials", expanding=True)))
_LIVING = (
    select(_agent.c.serial)
    .where(_agent.c.population_id == bindparam("p"), _agent.c.status == "alive")
    .order_by(_agent.c.serial)
)
_ALREADY_TUNED = select(_tuning.c.agent_id).where(
    _tuning.c.generation == bindparam("g"),
    _tuning.c.agent_id.in_(bindparam("agents", expanding=True)),
)
_synapse, _neuron = Synapse.__table__, Neuron.__table__
_SET_WEIGHTS = (
    update(_synapse)
    .where(_synapse.c.core_id == bindparam("core"), _synapse.c.number == bindparam("n"))
    .values(weights=bindparam("w"))
)
_SET_BIAS = (
    update(_neuron)
    .where(_neuron.c.core_id == bindparam("core"), _neuron.c.number == bindparam("n"))
    .values(bias=bindparam("b"))
)
_SET_PARAMETERS = (
    update(_neuron)
    .where(_neuron.c.core_id == bindparam("core"), _neuron.c.number == bindparam("n"))
    .values(parameters=bindparam("lp"))
)
_INSERT_TUNING = pipelined_insert(_tuning)
_SET_AGENT = (
    update(_agent)
    .where(_agent.c.id == bindparam("agent"))
    .values(fitness=bindparam("f"), evaluations=_agent.c.evaluations + bindparam("e"))
)
_SET_TEST = (
    update(_tuning)
    .where(_tuning.c.agent_id == bindparam("agent"), _tuning.c.generation == bindparam("g"))
    .values(champion_test=bindparam("test"))
)
_KILL = (
    update(_agent)
    .where(_agent.c.id == bindparam("agent"))
    .values(status="dead", died_generation=bindparam("g"))
)
_BEST_HISTORY = (
    select(_stat.c.best_fitness)
    .where(_stat.c.population_id == bindparam("p"))
    .order_by(_stat.c.generation)
)
_PLANNED = (
    select(_plan.c.serial, _plan.c.parent_id)
    .where(
        _plan.c.population_id == bindparam("p"),
        _plan.c.generation == bindparam("g"),
        _plan.c.serial.not_in(
            select(_agent.c.serial).where(_agent.c.population_id == bindparam("p"))
        ),
    )
    .order_by(_plan.c.serial)
)
_CHAMPION = (
    select(_agent.c.id, _agent.c.serial, _agent.c.fitness, _agent.c.neuron_count)
    .join(_population, _population.c.id == _agent.c.population_id)
    .where(
        _population.c.id == bindparam("p"),
        _agent.c.serial == _population.c.champion_serial,
    )
)
_SERIALS = select(_agent.c.id, _agent.c.serial).where(
    _agent.c.id.in_(bindparam("agents", expanding=True))
)


class RunStorage:
    """A run's rows, for the process that holds its lease (`fence`; None only to read), or for
    a queue worker writing a job's result (an `EpochFence`)."""

    transaction_class: type[RunTransaction]  # what `transaction` yields (set below)

    def __init__(self, store, population_id: int, fence: Fence | EpochFence | None = None):
        self.store = store
        self.population_id = population_id
        self.fence = fence

    # --- transactions ---------------------------------------------------------------------------

    @contextmanager
    def write(self) -> Iterator[Session]:
        """A fenced write transaction: it changes nothing unless this process still holds the
        lease it acquired (token and epoch), and renews it."""
        with self.store.transaction() as session:
            self.check_fence(session.connection(), returning=False)
            yield session

    @contextmanager
    def write_run(self) -> Iterator[tuple[Session, Any]]:
        """`write`, with the run's row as the fence read it (renewed, in this transaction)."""
        with self.store.transaction() as session:
            connection = session.connection()
            row = self.check_fence(connection)
            yield session, row if row is not None else self.population(connection)

    def check_fence(self, connection: Connection, returning: bool = True) -> Any:
        """Stop (LeaseLost) unless this process still holds the run; renews the lease and, if
        `returning`, returns the run's row where the database can return it from the renewal."""
        if self.fence is None:
            raise RuntimeError("writing a run needs its lease")
        if isinstance(self.fence, EpochFence):
            self._check_epoch(connection, self.fence)
            return None
        returning = returning and connection.dialect.update_returning
        renewed = connection.execute(
            _FENCE_RETURNING if returning else _FENCE,
            {
                "p": self.population_id,
                "token": self.fence.token,
                "epoch": self.fence.epoch,
                "until": utcnow() + timedelta(seconds=LEASE_SECONDS),
            },
        )
        if returning:
            if (row := renewed.one_or_none()) is not None:
                return row
        elif renewed.rowcount == 1:
            return None
        raise self._lost(self.population(connection))

    def _check_epoch(self, connection: Connection, fence: EpochFence) -> None:
        """A worker's fence: the run's epoch is still the job's. The row stays share-locked to
        the commit, so a take-over (which bumps the epoch) waits for this write or comes first."""
        epoch = connection.execute(
            select(_population.c.lease_epoch)
            .where(_population.c.id == self.population_id)
            .with_for_update(read=True)
        ).scalar_one()
        if epoch != fence.epoch:
            raise LeaseLost(
                f"{fence.name} was taken over since this job was deferred (epoch {epoch}, the "
                f"job's {fence.epoch}): its result was not kept"
            )

    def check_holder(self, population: Any) -> None:
        """Raise LeaseLost if the population row (just read) shows another holder or epoch."""
        fence = self.fence
        if fence is None:
            return
        held = population.lease_epoch == fence.epoch and (
            isinstance(fence, EpochFence) or population.lease_token == fence.token
        )
        if not held:
            raise self._lost(population)

    def _lost(self, population: Any) -> LeaseLost:
        holder = (
            f"pid {population.lease_pid} on {population.lease_host}"
            if population.lease_token is not None
            else f"another process (epoch {population.lease_epoch}, since released)"
        )
        return LeaseLost(
            f"lost the lease on {self.fence.name} to {holder}; nothing it did after that was kept"
        )

    # --- reading --------------------------------------------------------------------------------

    @contextmanager
    def read(self) -> Iterator[Connection]:
        """One read transaction for several of the reads below (each also opens its own)."""
        with self.store.read() as session:
            yield session.connection()

    def _reading(self, connection: Connection | None, query, parameters: dict):
        if connection is not None:
            return connection.execute(query, parameters)
        with self.read() as own:
            return own.execute(query, parameters).all()

    def population(self, connection: Connection | None = None, *, full: bool = False) -> Any:
        """The run's row (RUN_COLUMNS): stage, generation, evaluations, next_serial, lease …;
        `full`: every column (the scape, seed and configuration too)."""
        query = _RUN_FULL if full else _RUN
        return next(iter(self._reading(connection, query, {"p": self.population_id})))

    def pending(
        self, generation: int, connection: Connection | None = None
    ) -> list[tuple[int, int]]:
        """(agent id, serial) of every living agent without a tuning row for `generation`, in
        serial order (the tune stage cuts them into lockstep groups)."""
        rows = self._reading(connection, _PENDING, {"p": self.population_id, "g": generation})
        return [(row.id, row.serial) for row in rows]

    def pending_among(
        self, generation: int, serials: Sequence[int], connection: Connection
    ) -> list[tuple[int, int]]:
        """`pending`, for the agents with these serials only (a queue job's chunk)."""
        rows = connection.execute(
            _PENDING_AMONG, {"p": self.population_id, "g": generation, "serials": list(serials)}
        )
        return [(row.id, row.serial) for row in rows]

    def living_serials(self, connection: Connection | None = None) -> list[int]:
        """The serials of the living agents, in order (a generation's are fixed once tuning
        starts: the queue cuts them into jobs the same way every time)."""
        return [row.serial for row in self._reading(connection, _LIVING, {"p": self.population_id})]

    def genotypes(
        self, labels: dict[int, str], connection: Connection | None = None
    ) -> dict[int, tuple[int, Genotype]]:
        """agent id -> (core id, genotype), in bulk."""
        if connection is not None:
            return load_genotypes(connection, labels)
        with self.read() as own:
            return load_genotypes(own, labels)

    def serials(self, agents: Sequence[int], connection: Connection) -> dict[int, int]:
        """agent id -> serial."""
        return dict(connection.execute(_SERIALS, {"agents": list(agents)}).all())

    def tuned(self, generation: int, connection: Connection | None = None) -> list[TunedAgent]:
        """The living agents' tuning results of `generation`, by serial."""
        rows = self._reading(connection, _TUNED, {"p": self.population_id, "g": generation})
        return [TunedAgent(*row) for row in rows]

    def planned(
        self, generation: int, connection: Connection | None = None
    ) -> list[tuple[int, int]]:
        """(serial, parent agent id) of the planned offspring that do not exist yet."""
        rows = self._reading(connection, _PLANNED, {"p": self.population_id, "g": generation})
        return [(row.serial, row.parent_id) for row in rows]

    # --- writing --------------------------------------------------------------------------------

    @contextmanager
    def transaction(self) -> Iterator[RunTransaction]:
        """One fenced write transaction (see `RunTransaction`): it changes nothing unless this
        process still holds the run, and the run's row changes it gathers are written at its
        end, in one UPDATE."""
        with self.write_run() as (session, row):
            tx = self.transaction_class(self, session, row)
            yield tx
            tx.flush()

    @contextmanager
    def generation(self, generation: int) -> Iterator[RunTransaction]:
        """`transaction`, for the writes of one generation (`tx.generation`)."""
        with self.transaction() as tx:
            tx.generation = generation
            yield tx

    def write_tunings(self, generation: int, results: Sequence[TuningWrite]) -> list[TuningWrite]:
        """A batch of tuning phases in a transaction of its own; returns those written."""
        with self.generation(generation) as tx:
            return tx.write_tunings(results)

    @staticmethod
    def delete_genotypes(connection: Connection, agents: Sequence[int]) -> None:
        """Remove the agents' cores and elements; their agent, mutation and tuning rows stay."""
        cores = [row.id for row in connection.execute(CORE_IDS, {"agents": list(agents)})]
        for table in reversed(GENOME_TABLES):
            connection.execute(delete(table.__table__).where(table.__table__.c.core_id.in_(cores)))
        connection.execute(delete(_core).where(_core.c.id.in_(cores)))

    def best_fitness_history(self, connection: Connection | None = None) -> list[float]:
        """The best fitness of every recorded generation, oldest first."""
        rows = self._reading(connection, _BEST_HISTORY, {"p": self.population_id})
        return [row.best_fitness for row in rows]

    def champion_row(self, connection: Connection | None = None) -> Any:
        """(id, serial, fitness, neuron_count) of the recorded champion, or None."""
        return next(iter(self._reading(connection, _CHAMPION, {"p": self.population_id})), None)

    def _advance(self, connection: Connection, **values: Any) -> None:
        parameters = {f"new_{key}": value for key, value in values.items()}
        connection.execute(
            _advance_statement(tuple(sorted(values))),
            {"p": self.population_id, "now": utcnow(), **parameters},
        )


class RunTransaction:
    """A unit of work on a run's rows, inside one fenced write transaction (RunStorage.transaction
    or .generation): the writes that compose are its methods, the caller decides between them.
    `run` is the run's row as the fence read it; the changes to it (`advance`) are gathered and
    written once, when the transaction ends. `connection` is for the SQL edits of mutators/."""

    def __init__(self, storage: RunStorage, session: Session, run: Any) -> None:
        self.storage = storage
        self.session = session
        self.connection = session.connection()
        self.run = run  # None in a read-only transaction (models/world_storage.py)
        self.generation: int = run.generation if run is not None else 0
        self._changes: dict[str, Any] = {}

    @property
    def population_id(self) -> int:
        return self.storage.population_id

    def at_tune_stage(self) -> bool:
        """Whether the run's row shows this generation still at its tune stage (not recorded)."""
        return self.run.stage == "tune" and self.run.generation == self.generation

    def advance(self, **values: Any) -> None:
        """Set columns of the run's row (stage, generation, evaluations …) at the commit."""
        self._changes.update(values)

    def flush(self) -> None:
        if self._changes:
            self.storage._advance(self.connection, **self._changes)
            self._changes = {}

    # --- reads inside the transaction ----------------------------------------------------------

    def tuned(self, generation: int | None = None) -> list[TunedAgent]:
        return self.storage.tuned(
            self.generation if generation is None else generation, self.connection
        )

    def pending(self, generation: int | None = None) -> list[tuple[int, int]]:
        return self.storage.pending(
            self.generation if generation is None else generation, self.connection
        )

    def planned(self) -> list[tuple[int, int]]:
        return self.storage.planned(self.generation, self.connection)

    def genotypes(self, labels: dict[int, str]) -> dict[int, tuple[int, Genotype]]:
        return self.storage.genotypes(labels, self.connection)

    def serials(self, agents: Sequence[int]) -> dict[int, int]:
        return self.storage.serials(agents, self.connection)

    # --- writes ---------------------------------------------------------------------------------

    def write_tunings(
        self,
        results: Sequence[TuningWrite],
        *,
        skip_written: bool = False,
        generation: int | None = None,
    ) -> list[TuningWrite]:
        """The tuning phases' weights, tuning rows and agents' fitness, as phases of this
        generation (or `generation`: a steady-state agent's phase); returns those written.
        `skip_written`: leave out the phases whose row exists already (a queue job's second
        attempt); a driver writes only what it read as pending under its lease, so a row there
        is a bug, and the unique (agent, generation) refuses it."""
        generation = self.generation if generation is None else generation
        fresh = list(results)
        if skip_written:
            done = set(
                self.connection.execute(
                    _ALREADY_TUNED, {"g": generation, "agents": [r.agent_id for r in results]}
                ).scalars()
            )
            fresh = [r for r in results if r.agent_id not in done]
        if fresh:
            with pipelined(self.connection):  # writes only: one round trip on PostgreSQL
                _write_tunings(self.connection, generation, fresh)
        return fresh

    def record(self, stat: GenerationStatistics, decision: Decision) -> None:
        """The generation's record: its statistics row, the champion's solution report (merged
        into its tuning row), the run's count and champion, and its outcome (stage done)."""
        connection, generation = self.connection, self.generation
        connection.execute(
            insert(_stat),
            {
                "population_id": self.population_id,
                **dataclasses.asdict(stat),
                "created_at": utcnow(),
            },
        )
        champion = decision.champion.agent_id
        if decision.report is not None:
            stored = connection.execute(
                select(_tuning.c.champion_test).where(
                    _tuning.c.agent_id == champion, _tuning.c.generation == generation
                )
            ).scalar_one()
            connection.execute(
                _SET_TEST,
                {"agent": champion, "g": generation, "test": {**(stored or {}), **decision.report}},
            )
        self.advance(
            evaluations=decision.evaluations,
            outcome=decision.outcome,
            champion_serial=decision.champion.serial,
        )
        if decision.outcome:
            self.advance(stage="done")

    def store_selection(self, selection: Selection, *, retain_genotypes: bool) -> None:
        """The Competition's plan: the removed agents die (their genotypes pruned unless
        retained), the offspring are planned; the run goes to its mutate stage."""
        _check_serials(self.run, selection.next_serial)
        self.kill(selection.removed, retain_genotypes)
        if selection.offspring:
            self.connection.execute(
                insert(_plan),
                [
                    {
                        "population_id": self.population_id,
                        "generation": self.generation,
                        "serial": serial,
                        "parent_id": parent,
                    }
                    for serial, parent in selection.offspring
                ],
            )
        self.advance(next_serial=selection.next_serial, stage="mutate")

    def next_generation(self) -> None:
        """The generation's offspring are made (in this transaction): the next one begins."""
        self.advance(generation=self.generation + 1, stage="tune")

    def reseed(
        self, seeds: Sequence[tuple[int, Genotype]], *, retain_genotypes: bool
    ) -> dict[int, tuple[int, Genotype]]:
        """A stalled population starts again: every living agent dies and the (serial,
        genotype) seed agents begin the next generation. Returns agent id -> (core id,
        genotype) of the seeds."""
        living = [t.agent_id for t in self.tuned()]
        next_serial = seeds[-1][0] + 1
        _check_serials(self.run, next_serial)
        self.kill(living, retain_genotypes)
        born = insert_new_agents(
            self.session,
            self.population_id,
            self.generation + 1,
            [(s, None, g) for s, g in seeds],
        )
        self.advance(next_serial=next_serial)
        self.next_generation()
        return {
            agent: (core, genotype)
            for (agent, core), (_, genotype) in zip(born, seeds, strict=True)
        }

    def kill(self, agents: Sequence[int], retain_genotypes: bool, at: int | None = None) -> None:
        """The agents die (at this generation, or `at`); their genotypes go unless retained."""
        if agents:
            at = self.generation if at is None else at
            self.connection.execute(_KILL, [{"agent": a, "g": at} for a in agents])
            if not retain_genotypes:
                self.storage.delete_genotypes(self.connection, agents)


def _write_tunings(connection: Connection, generation: int, fresh: list[TuningWrite]) -> None:
    for statement, key, field in (
        (_SET_WEIGHTS, "w", "synapse_weights"),
        (_SET_BIAS, "b", "neuron_bias"),
        (_SET_PARAMETERS, "lp", "neuron_parameters"),
    ):
        rows = [
            {"core": r.core_id, "n": number, key: value}
            for r in fresh
            for number, value in getattr(r, field).items()
        ]
        if rows:
            connection.execute(statement, rows)
    now = utcnow()
    connection.execute(
        _INSERT_TUNING,
        [
            {
                "agent_id": r.agent_id,
                "generation": generation,
                "fitness": r.fitness,
                "evaluations": r.evaluations,
                "goal_evaluation": r.goal_evaluation,
                "best_evaluation": r.best_evaluation,
                "max_mistakes": r.max_mistakes,
                "champion_test": r.champion_test,
                "wall_time": r.wall_time,
                "created_at": now,
            }
            for r in fresh
        ],
    )
    connection.execute(
        _SET_AGENT,
        [{"agent": r.agent_id, "f": r.fitness, "e": r.evaluations} for r in fresh],
    )


RunStorage.transaction_class = RunTransaction


@functools.cache
def _advance_statement(columns: tuple[str, ...]) -> Any:
    """UPDATE of the run's row setting these columns (bound as new_COLUMN), built once each."""
    return (
        update(_population)
        .where(_population.c.id == bindparam("p"))
        .values({column: bindparam(f"new_{column}") for column in columns})
        .values(updated_at=bindparam("now"))
    )


def _check_serials(population: Any, next_serial: int) -> None:
    if next_serial - 1 > INT32_MAX:  # a stored run made before new runs were bounded
        raise UserError(
            f"population {population.name!r} has used every agent serial the database "
            f"holds (32-bit, {INT32_MAX:,}): it cannot make another generation; its "
            "rows so far are complete and can be queried"
        )
