"""The one door to a run's rows for the evolution loop (as Optuna's RDBStorage is to a study's).

Reads are in bulk (a generation's genotypes are one query per element table) and return plain
data; writes are short transactions of Core statements, each *fenced*: it first checks that the
run's lease still carries this process's token and epoch (renewing it), and does nothing at all if
another process took the run over — the stale process gets `LeaseLost`, the new holder never sees
its rows. The finders (population by name, agent by reference, champion) live here too.
"""

from __future__ import annotations

import functools
import statistics
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import timedelta
from typing import Any

from sqlalchemy import bindparam, delete, insert, select, update
from sqlalchemy.engine import Connection
from sqlalchemy.orm import Session

from ..config import INT32_MAX, Config, from_stored
from ..errors import LeaseLost, UserError
from ..genotype import Genotype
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


@dataclass(frozen=True)
class TunedAgent:
    agent_id: int
    serial: int
    fitness: float
    evaluations: int
    goal_evaluation: int | None
    neurons: int
    fingerprint: str | None
    wall_time: float


@dataclass(frozen=True)
class Selection:
    """The Competition's plan for a generation (evolution/driver.py chooses it)."""

    removed: list[int]  # agent ids
    offspring: list[tuple[int, int]]  # (serial, parent agent id)
    next_serial: int
    survivors: int  # how many agents live on


@dataclass(frozen=True)
class Decision:
    """What a finished tuning stage counted (evolution/driver.py decides it)."""

    evaluations: int  # the run's count through this generation
    champion: TunedAgent
    solved: bool
    outcome: str | None  # set when the run ends here
    report: dict[str, Any] | None = None  # the champion's solution report, when it ends
    # The next generation's selection, stored with this record (None: the select stage decides).
    selection: Selection | None = None


@dataclass(frozen=True)
class TuningWrite:
    """One tuning phase's result, as the database stores it."""

    agent_id: int
    core_id: int
    fitness: float
    evaluations: int
    goal_evaluation: int | None
    best_evaluation: int
    max_mistakes: int
    champion_test: dict[str, Any] | None
    wall_time: float
    synapse_weights: dict[int, list[float]]  # changed synapses: number -> all its weights
    neuron_bias: dict[int, float]
    neuron_parameters: dict[int, list[float]]


# --- finders ------------------------------------------------------------------------------------


def find_population(session: Session, name: str) -> Population:
    population = session.scalars(select(Population).where(Population.name == name)).one_or_none()
    if population is None:
        names = session.scalars(select(Population.name).order_by(Population.id)).all()
        hint = f" (populations: {', '.join(names[-10:])})" if names else " (the database is empty)"
        raise UserError(f"no population named {name!r}{hint}; `dxnn list` (same --db) shows them")
    return population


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
_SERIALS = select(_agent.c.id, _agent.c.serial).where(
    _agent.c.id.in_(bindparam("agents", expanding=True))
)


class RunStorage:
    """A run's rows, for the process that holds its lease (`fence`; None only to read), or for
    a queue worker writing a job's result (an `EpochFence`)."""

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

    def write_tunings(self, generation: int, results: Sequence[TuningWrite]) -> list[TuningWrite]:
        """Write a batch of tuning phases in one transaction: weights, tuning rows, agents;
        returns those written."""
        with self.write() as session:
            return self.tunings_in(session.connection(), generation, results)

    def write_last_tunings(
        self,
        generation: int,
        results: Sequence[TuningWrite],
        decide_now: Callable[[Any, list[TunedAgent]], Decision | None],
        *,
        on_written: Callable[[list[TuningWrite]], None],
        retain_genotypes: bool = False,
        on_selected: Callable[[Selection], None] = lambda selection: None,
        breed: Callable[[Connection, Selection], None] | None = None,
    ) -> tuple[tuple[dict[str, Any], Decision] | None, tuple[Any, list[TunedAgent]]]:
        """`write_tunings` for a stage's last batch (`on_written(written)` follows it), and in
        the same transaction what the generation's decision reads: the run's row and every tuned
        agent. When `decide_now(row, tuned agents)` decides (None: it has something slow to
        measure first, and `finish_generation` records it later, from this read), the generation
        is recorded here too, as `finish_generation` records it — and with a selection, `breed
        (connection, selection)` makes its offspring in this transaction as well, so that the
        next generation's tune stage begins at its commit. Returns ((stat, decision) if
        recorded, the read)."""
        with self.write_run() as (session, population):
            connection = session.connection()
            on_written(self.tunings_in(connection, generation, results))
            tuned = self.tuned(generation, connection)
            recorded = None
            if _at_tune_stage(population, generation):
                decision = decide_now(population, tuned)
                if decision is not None:
                    recorded = self._record(
                        connection,
                        population,
                        tuned,
                        decision,
                        retain_genotypes,
                        on_selected,
                        breed,
                    )
            return recorded, (population, tuned)

    def tunings_in(
        self,
        connection: Connection,
        generation: int,
        results: Sequence[TuningWrite],
        *,
        skip_written: bool = False,
    ) -> list[TuningWrite]:
        """`write_tunings` inside the caller's (fenced) transaction. `skip_written`: leave out
        the phases whose row exists already (a queue job's second attempt); a driver writes only
        what it read as pending under its lease, so a row there is a bug, and the unique
        (agent, generation) refuses it."""
        fresh = list(results)
        if skip_written:
            done = set(
                connection.execute(
                    _ALREADY_TUNED, {"g": generation, "agents": [r.agent_id for r in results]}
                ).scalars()
            )
            fresh = [r for r in results if r.agent_id not in done]
        if not fresh:
            return []
        with pipelined(connection):  # writes only: one round trip on PostgreSQL
            self._write_tunings(connection, generation, fresh)
        return fresh

    @staticmethod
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

    def finish_generation(
        self,
        generation: int,
        decide: Callable[[Any, list[TunedAgent]], Decision],
        *,
        read: tuple[Any, list[TunedAgent]] | None = None,
        retain_genotypes: bool = False,
        on_selected: Callable[[Selection], None] = lambda selection: None,
    ) -> tuple[dict[str, Any], Decision] | None:
        """Record the generation: `decide(population row, tuned agents)` says what it counted
        (the champion's solution report may take a while: it runs between the read and the
        write, so no lock is held meanwhile, and only this lease holder writes these rows);
        then, in one transaction, its statistics row, the champion's report, the run's count and
        champion, and the outcome — or the decision's selection (as `select` stores it) and the
        mutate stage, or else the select stage. `read`: (row, tuned agents) as a transaction of
        this holder read them already. None if the generation was recorded already."""
        if read is None:
            with self.read() as connection:
                population = self.population(connection)
                self.check_holder(population)  # taken over meanwhile: stop, as the write would
                read = population, self.tuned(generation, connection)
        population, tuned = read
        if not _at_tune_stage(population, generation):
            return None
        decision = decide(population, tuned)
        with self.write_run() as (session, population):
            if not _at_tune_stage(population, generation):
                return None
            return self._record(
                session.connection(), population, tuned, decision, retain_genotypes, on_selected
            )

    def _record(
        self,
        connection: Connection,
        population: Any,
        tuned: list[TunedAgent],
        decision: Decision,
        retain_genotypes: bool,
        on_selected: Callable[[Selection], None],
        breed: Callable[[Connection, Selection], None] | None = None,
    ) -> tuple[dict[str, Any], Decision]:
        """The generation's record (see `finish_generation`), in the caller's transaction; with
        `breed`, the selection's offspring too (see `write_last_tunings`)."""
        generation = population.generation
        fitness = [t.fitness for t in tuned]
        stat = {
            "population_id": self.population_id,
            "generation": generation,
            "evaluations": decision.evaluations,
            "population_size": len(tuned),
            "best_fitness": max(fitness),
            "mean_fitness": statistics.fmean(fitness),
            "min_fitness": min(fitness),
            "mean_neurons": statistics.fmean(t.neurons for t in tuned),
            "diversity": len({t.fingerprint for t in tuned}),
            "champion_serial": decision.champion.serial,
            "solved": decision.solved,
            "wall_time": sum(t.wall_time for t in tuned),
            "created_at": utcnow(),
        }
        connection.execute(insert(_stat), stat)
        if decision.report is not None:
            stored = connection.execute(
                select(_tuning.c.champion_test).where(
                    _tuning.c.agent_id == decision.champion.agent_id,
                    _tuning.c.generation == generation,
                )
            ).scalar_one()
            connection.execute(
                _SET_TEST,
                {
                    "agent": decision.champion.agent_id,
                    "g": generation,
                    "test": {**(stored or {}), **decision.report},
                },
            )
        values = {"evaluations": decision.evaluations, "outcome": decision.outcome}
        values["champion_serial"] = decision.champion.serial
        if decision.outcome:
            values["stage"] = "done"
        elif decision.selection is not None:
            values |= self._store_selection(
                connection, population, generation, decision.selection, retain_genotypes
            )
            on_selected(decision.selection)
            if breed is not None:
                breed(connection, decision.selection)
                values |= {"generation": generation + 1, "stage": "tune"}
        else:
            values["stage"] = "select"
        self._advance(connection, **values)
        return stat, decision

    def select(
        self,
        generation: int,
        plan: Callable[[list[TunedAgent], int], Selection],
        *,
        retain_genotypes: bool,
        on_stored: Callable[[Selection], None] = lambda selection: None,
    ) -> None:
        """The select stage: the Competition's plan, in one transaction, before any offspring is
        made: `plan(tuned agents, next serial)` chooses it; the removed agents die (their
        genotypes pruned unless retained), the offspring are planned. `on_stored` runs just
        before the commit."""
        with self.write_run() as (session, population):
            connection = session.connection()
            selection = plan(self.tuned(generation, connection), population.next_serial)
            values = self._store_selection(
                connection, population, generation, selection, retain_genotypes
            )
            self._advance(connection, **values)
            on_stored(selection)

    def _store_selection(
        self,
        connection: Connection,
        population: Any,
        generation: int,
        selection: Selection,
        retain_genotypes: bool,
    ) -> dict[str, Any]:
        """Kill the removed, plan the offspring; returns the run's row values that follow."""
        _check_serials(population, selection.next_serial)
        self._kill(connection, generation, selection.removed, retain_genotypes)
        if selection.offspring:
            connection.execute(
                insert(_plan),
                [
                    {
                        "population_id": self.population_id,
                        "generation": generation,
                        "serial": serial,
                        "parent_id": parent,
                    }
                    for serial, parent in selection.offspring
                ],
            )
        return {"next_serial": selection.next_serial, "stage": "mutate"}

    def reseed(
        self,
        generation: int,
        make_seeds: Callable[[int], list[tuple[int, Genotype]]],
        *,
        retain_genotypes: bool,
        on_stored: Callable[[], None] = lambda: None,
    ) -> dict[int, tuple[int, Genotype]]:
        """A stalled population starts again, in one transaction: every living agent dies and
        `make_seeds(next serial)`'s (serial, genotype) seed agents begin the next generation.
        Returns agent id -> (core id, genotype) of the seeds."""
        with self.write_run() as (session, population):
            connection = session.connection()
            living = [t.agent_id for t in self.tuned(generation, connection)]
            seeds = make_seeds(population.next_serial)
            next_serial = seeds[-1][0] + 1
            _check_serials(population, next_serial)
            self._kill(connection, generation, living, retain_genotypes)
            born = insert_new_agents(
                session, self.population_id, generation + 1, [(s, None, g) for s, g in seeds]
            )
            made = {
                agent: (core, genotype)
                for (agent, core), (_, genotype) in zip(born, seeds, strict=True)
            }
            self._advance(
                connection, next_serial=next_serial, generation=generation + 1, stage="tune"
            )
            on_stored()
            return made

    def _kill(
        self, connection: Connection, generation: int, agents: Sequence[int], retain: bool
    ) -> None:
        if agents:
            connection.execute(_KILL, [{"agent": a, "g": generation} for a in agents])
            if not retain:
                self.delete_genotypes(connection, agents)

    def best_fitness_history(self, connection: Connection | None = None) -> list[float]:
        """The best fitness of every recorded generation, oldest first."""
        rows = self._reading(connection, _BEST_HISTORY, {"p": self.population_id})
        return [row.best_fitness for row in rows]

    @staticmethod
    def delete_genotypes(connection: Connection, agents: Sequence[int]) -> None:
        """Remove the agents' cores and elements; their agent, mutation and tuning rows stay."""
        cores = [row.id for row in connection.execute(CORE_IDS, {"agents": list(agents)})]
        for table in reversed(GENOME_TABLES):
            connection.execute(delete(table.__table__).where(table.__table__.c.core_id.in_(cores)))
        connection.execute(delete(_core).where(_core.c.id.in_(cores)))

    def next_generation(self, connection: Connection, generation: int) -> None:
        """Inside the transaction that made the generation's offspring: the next one begins."""
        self._advance(connection, generation=generation + 1, stage="tune")

    def _advance(self, connection: Connection, **values: Any) -> None:
        parameters = {f"new_{key}": value for key, value in values.items()}
        connection.execute(
            _advance_statement(tuple(sorted(values))),
            {"p": self.population_id, "now": utcnow(), **parameters},
        )

    def champion_row(self, connection: Connection | None = None) -> Any:
        """(id, serial, fitness, neuron_count) of the recorded champion, or None."""
        query = (
            select(_agent.c.id, _agent.c.serial, _agent.c.fitness, _agent.c.neuron_count)
            .join(_population, _population.c.id == _agent.c.population_id)
            .where(
                _population.c.id == bindparam("p"),
                _agent.c.serial == _population.c.champion_serial,
            )
        )
        return next(iter(self._reading(connection, query, {"p": self.population_id})), None)


@functools.cache
def _advance_statement(columns: tuple[str, ...]) -> Any:
    """UPDATE of the run's row setting these columns (bound as new_COLUMN), built once each."""
    return (
        update(_population)
        .where(_population.c.id == bindparam("p"))
        .values({column: bindparam(f"new_{column}") for column in columns})
        .values(updated_at=bindparam("now"))
    )


def _at_tune_stage(population: Any, generation: int) -> bool:
    """Whether the run's row shows `generation` still at its tune stage (not recorded yet)."""
    return population.stage == "tune" and population.generation == generation


def _check_serials(population: Any, next_serial: int) -> None:
    if next_serial - 1 > INT32_MAX:  # a stored run made before new runs were bounded
        raise UserError(
            f"population {population.name!r} has used every agent serial the database "
            f"holds (32-bit, {INT32_MAX:,}): it cannot make another generation; its "
            "rows so far are complete and can be queried"
        )
