"""What a worker does with a job: from its keys to its result, written exactly once.

A tuning job names a population, a generation, a chunk of agent serials and the lease epoch of the
coordinator that deferred it. The worker reads what it needs itself (the run's configuration, the
chunk's agents still without a tuning row, their genotypes, in bulk), compiles and tunes them in
the run's lockstep groups with `tuning.run_group` — whose randomness comes from (seed, generation,
serial) alone, so the result is the one the local pool would get — and writes every result in
one transaction through RunStorage, fenced by the job's epoch (`EpochFence`). That write does
nothing for an agent whose tuning row exists (another attempt of the job wrote it) and nothing
at all if the epoch moved (a new coordinator took the run over and deferred its own jobs).
Running a job twice is therefore harmless: it is only wasted work.

A job deferred by another dxnn_db version is refused, one line in the worker's log: the job fails
without retry and the coordinator stops with the same line (the versions must agree, or results
could differ). Lost database connections are waited out inside the job (`_patiently`), so a
server restart costs no work; anything else fails the job, which stops the coordinator with the
error's first line.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

import procrastinate
import psycopg
import sqlalchemy.exc
from procrastinate import JobContext, RetryStrategy
from sqlalchemy import text

from ... import __version__
from ...errors import LeaseLost, UserError
from . import PAUSE_VARIABLE, QUEUE
from .app import CHANNEL, RUN_TASK, TUNE_TASK, first_line, is_connection_error, message

if TYPE_CHECKING:
    from ...store import Store

log = logging.getLogger("dxnn.worker")
T = TypeVar("T")
# Seconds a job waits for a lost database before it gives up (and fails, to be retried).
OUTAGE_SECONDS = 600


class JobRefused(Exception):
    """A job this worker must not run (deferred by another dxnn_db version): failed, no retry."""


class RunBusy(Exception):
    """The run of a `dxnn.run` job is held by a live process: tried again later."""


# Retried by procrastinate (2, 4, 8 … s apart): a database lost for longer than a job waits, and a
# run whose previous holder's lease has not expired yet. Anything else fails the job.
RETRY = RetryStrategy(
    max_attempts=8,
    exponential_wait=2,
    retry_exceptions=[
        psycopg.OperationalError,
        psycopg.InterfaceError,
        sqlalchemy.exc.OperationalError,
        sqlalchemy.exc.InterfaceError,
        RunBusy,
    ],
)

# The job this process is running (one at a time), for the worker's second Ctrl-C.
current: dict[str, int | None] = {"job": None}


def register(app: procrastinate.App) -> None:
    """Teach a worker's App dxnn's job kinds."""
    app.task(name=TUNE_TASK, queue=QUEUE, pass_context=True, retry=RETRY)(tune_agents)
    app.task(name=RUN_TASK, queue=QUEUE, pass_context=True, retry=RETRY)(run_population)


def tune_agents(
    context: JobContext,
    population: int,
    name: str,
    generation: int,
    serials: list[int],
    epoch: int,
    version: str,
) -> str:
    """The tuning phases of `serials` in `generation`: tuned here, written in one transaction."""
    store: Store = context.additional_context["store"]
    job = context.job.id
    with _reporting(store, population, job):
        _refuse_other_version(job, version)
        started = time.perf_counter()
        jobs = _patiently(lambda: _tuning_jobs(store, population, name, generation, serials, epoch))
        if isinstance(jobs, str):  # nothing to do, and why
            log.info("job %s: %s generation %s %s: %s", job, name, generation, serials, jobs)
            return jobs
        from ..tuning import lockstep_groups, run_group, tuning_write

        writes = []
        for group in lockstep_groups(jobs, jobs[0][2].config.lockstep_group):
            results = run_group([tuning_job for _, _, tuning_job in group])
            for (agent_id, core_id, tuning_job), result in zip(group, results, strict=True):
                writes.append(tuning_write(agent_id, core_id, tuning_job.phenotype, result))
        pause = float(os.environ.get(PAUSE_VARIABLE) or 0)
        if pause:
            time.sleep(pause)
        outcome = _patiently(
            lambda: _write(store, population, name, generation, epoch, writes, job)
        )
        log.info(
            "job %s: %s generation %s %s: %s in %.2f s",
            job,
            name,
            generation,
            serials,
            outcome,
            time.perf_counter() - started,
        )
        return outcome


def _tuning_jobs(
    store: Store,
    population: int,
    name: str,
    generation: int,
    serials: list[int],
    epoch: int,
) -> list[tuple[int, int, Any]] | str:
    """(agent id, core id, TuningJob) of the chunk's agents still to tune, read in one
    transaction; or why there is nothing to do."""
    from ...config import from_stored
    from ...models.storage import RunStorage
    from ...runtime.phenotype import compile_genotype
    from ..tuning import TuningJob

    storage = RunStorage(store, population)
    with storage.read() as connection:
        row = storage.population(connection, full=True)
        if row.lease_epoch != epoch:
            return (
                f"nothing written: the run was taken over (epoch {row.lease_epoch}, job's {epoch})"
            )
        if row.stage != "tune" or row.generation != generation:
            return "nothing to do: the generation is tuned already"
        pending = storage.pending_among(generation, serials, connection)
        if not pending:
            return "nothing to do: tuned already"
        genomes = storage.genotypes({a: f"{name}/{s}" for a, s in pending}, connection)
    config = from_stored(row.scape, row.config)
    jobs = []
    for agent_id, serial in pending:
        core_id, genome = genomes[agent_id]
        jobs.append(
            (
                agent_id,
                core_id,
                TuningJob(
                    serial=serial,
                    generation=generation,
                    seed=row.seed,
                    phenotype=compile_genotype(genome, config.weight_clamp),
                    scape=row.scape,
                    scape_options=config.scape,
                    config=config,
                    budget=config.max_evaluations - row.evaluations,  # as the driver's tune stage
                ),
            )
        )
    return jobs


def _write(
    store: Store, population: int, name: str, generation: int, epoch: int, writes: list, job: int
) -> str:
    """The chunk's results in one transaction fenced by the job's epoch, announced at commit."""
    from ...models.storage import EpochFence, RunStorage

    storage = RunStorage(store, population, EpochFence(population, name, epoch))
    try:
        with storage.generation(generation) as tx:
            written = tx.write_tunings(writes, skip_written=True)
            _notify(tx.connection, message(population=population, generation=generation, job=job))
    except LeaseLost as lost:
        return f"nothing written: {lost}"
    except sqlalchemy.exc.IntegrityError:
        # Another attempt of this job (a stalled worker that woke up) wrote a row between our
        # check and our insert: the unique (agent, generation) kept it to one.
        return "nothing written: another attempt wrote it first"
    return f"{len(written)} of {len(writes)} written"


def run_population(context: JobContext, population: int, name: str, version: str) -> str:
    """A whole run (a batch's unit of work), by the driver its scape asks for, with this process
    as its only tuning worker. The run's lease keeps it to one process at a time; a finished run
    is not run again."""
    store: Store = context.additional_context["store"]
    job = context.job.id
    with _reporting(store, population, job):
        _refuse_other_version(job, version)
        if _patiently(lambda: _run_state(store, population)) == "done":
            log.info("job %s: %s: finished already", job, name)
            return "finished already"
        started = time.perf_counter()
        try:
            summary = _driver(store, name).run()
        except LeaseLost:
            raise
        except UserError:
            _run_state(store, population)  # RunBusy if claimed between our look and our claim
            raise
        _announce(store, population=population, job=job, done=True)
        log.info(
            "job %s: %s: %s in generation %s after %.1f s",
            job,
            name,
            summary.outcome,
            summary.generation,
            time.perf_counter() - started,
        )
        return summary.outcome


def _driver(store: Store, name: str):
    """The driver the run's scape asks for, with this process as its only tuning worker: a
    steady-state (Flatland) run, one shared world, is one sequential job like any other run."""
    from ..runs import make_driver

    return make_driver(store, name)


def _run_state(store: Store, population: int) -> str:
    """'done' or 'free'; RunBusy if a live process holds the run."""
    import socket

    from ...leasing import lease_is_free
    from ...models.storage import RunStorage

    row = RunStorage(store, population).population()
    if row.stage == "done":
        return "done"
    if not lease_is_free(row, socket.gethostname()):
        raise RunBusy(f"{row.name} is held by pid {row.lease_pid} on {row.lease_host}")
    return "free"


def _refuse_other_version(job: int, version: str) -> None:
    if version != __version__:
        raise JobRefused(
            f"refused job {job}: it was deferred by dxnn_db {version}, this worker runs dxnn_db "
            f"{__version__}; run one dxnn_db version on every machine"
        )


class _reporting:
    """Around a job: remembers it as this process's current job, and on failure logs one line
    and announces it (NOTIFY) so the coordinator can stop with the same line."""

    def __init__(self, store: Store, population: int, job: int):
        self.store, self.population, self.job = store, population, job

    def __enter__(self) -> None:
        current["job"] = self.job

    def __exit__(self, kind, error, traceback) -> None:
        current["job"] = None
        if error is None or not isinstance(error, Exception):
            return
        if isinstance(error, RunBusy):
            log.info("job %s: %s; trying again later", self.job, error)
            return
        if is_connection_error(error):  # retried by procrastinate; the worker's log says why
            log.warning("job %s: lost the database: %s", self.job, first_line(error))
            return
        line = str(error) if isinstance(error, JobRefused | UserError) else first_line(error)
        if isinstance(error, JobRefused):
            log.error("%s", line)
        else:
            log.error("job %s failed: %s: %s", self.job, type(error).__name__, line)
        # Best effort: the job's failed status tells the coordinator anyway.
        with contextlib.suppress(Exception):
            _announce(self.store, population=self.population, job=self.job, error=line)


def _notify(connection, payload: str) -> None:
    """Announce to the coordinators LISTENing (delivered at commit; they poll too)."""
    connection.execute(
        text("SELECT pg_notify(:channel, :payload)"), {"channel": CHANNEL, "payload": payload}
    )


def _announce(store: Store, **fields: Any) -> None:
    with store.engine.begin() as connection:
        _notify(connection, message(**fields))


def _patiently(operation: Callable[[], T]) -> T:
    """`operation()`, again and again while the database is unreachable (1, 2, 4 … 30 s apart,
    one line each), for at most OUTAGE_SECONDS."""
    deadline = time.monotonic() + OUTAGE_SECONDS
    delay = 1.0
    while True:
        try:
            return operation()
        except Exception as err:
            if not is_connection_error(err) or time.monotonic() + delay > deadline:
                raise
            log.warning("lost the database (%s); trying again in %.0f s", first_line(err), delay)
        time.sleep(delay)
        delay = min(2 * delay, 30.0)
