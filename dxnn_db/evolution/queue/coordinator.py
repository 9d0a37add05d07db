"""The coordinator's side of the queue: defer a generation's (or a batch's) work, wait for it,
keep it moving. Used by the driver's tune stage and by batches with `--executor queue`.

Exactly once, never queued twice:
- A tuning job's key is (population, epoch, generation, first serial of its chunk); chunks cut
  the generation's living agents the same way every time. The key is the job's procrastinate
  `queueing_lock` (no second waiting job with it) and `lock` (never two running at once); jobs
  live with a key already are adopted, not deferred again.
- A coordinator that takes a run over has a new epoch: it first cancels the waiting jobs of older
  epochs (their writes would be no-ops), then defers a job for every chunk with an agent that has
  no tuning row. Work written before the take-over is kept; only missing work is deferred.
- The result itself is fenced by the worker (tasks.py): a no-op if written or the epoch moved.

Waiting: each worker NOTIFYs `dxnn_queue` after its result commits; the coordinator LISTENs, and
looks at the database at least every second anyway (a notification can be lost with a
connection). Each look reads the states of its jobs, then the tuning rows (in that order: a job
seen finished has its rows visible), and:
- a failed job stops the run with its worker's line (a version refusal, an error);
- a running job whose worker's heartbeat is older than the stall timeout (the worker was killed,
  or its machine lost) is handed back to the queue, and idle workers are woken for it; a job that
  stalled MAX_STARTS times stops the run;
- a job that ended without its result (cancelled by hand, deleted) is deferred again.
A lost database is waited out (1, 1.5, 2.2 … 15 s apart, one line when it goes and when it comes
back, for up to OUTAGE_SECONDS). Leaving early (Ctrl-C, an error) cancels this coordinator's
waiting jobs: a stopped run does not keep the cluster busy; running jobs finish and are kept.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import math
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

import procrastinate
from procrastinate import exceptions
from procrastinate.jobs import Job
from sqlalchemy import text

from ... import __version__
from ...errors import UserError
from . import QUEUE, RUN_PREFIX, SCHEMA, run_key, settings, tune_key, tune_prefix
from .app import (
    RUN_TASK,
    TUNE_TASK,
    WAKE_CHANNELS,
    first_line,
    is_connection_error,
    listen,
    make_app,
    message,
)

if TYPE_CHECKING:
    import psycopg

    from ...records import TunedAgent
    from ...store import Store
    from ..lease import Lease

T = TypeVar("T")
OUTAGE_SECONDS = 600  # how long a coordinator waits for a lost database before it gives up
MAX_STARTS = 5  # a job whose worker stopped answering this many times stops the run
MAX_REDEFERS = 3  # a chunk deferred again this many times (each ended without its result)
IDLE_HINT_SECONDS = 10  # no progress and no live worker for this long: say so, once
VERSION = __version__  # what this coordinator's jobs carry

_JOBS = f"{SCHEMA}.procrastinate_jobs"
_WORKERS = f"{SCHEMA}.procrastinate_workers"
_STATES = text(f"SELECT id, status FROM {_JOBS} WHERE id = ANY(:ids)")
_LIVE_BY_KEY = text(
    f"SELECT id, lock FROM {_JOBS} WHERE status IN ('todo', 'doing') AND lock = ANY(:keys)"
)
# A job given up on: its reason in its arguments (procrastinate's rows have no column for it; a
# failed job's arguments are never read again), then failed as procrastinate fails a job.
_NOTE_FAILURE = text(
    f"UPDATE {SCHEMA}.procrastinate_jobs SET args = args || "
    "jsonb_build_object('dxnn_failure', CAST(:reason AS text)) WHERE id = :id"
)
_FINISH_FAILED = text(f"SELECT {SCHEMA}.procrastinate_finish_job_v1(:id, 'failed', false)")
_STALLED = text(
    f"""SELECT j.id, j.attempts FROM {_JOBS} j LEFT JOIN {_WORKERS} w ON w.id = j.worker_id
        WHERE j.status = 'doing' AND j.lock LIKE :prefix
          AND (w.id IS NULL OR w.last_heartbeat < now() - make_interval(secs => :stall))"""
)
_OLDER_EPOCHS = text(
    f"""SELECT id FROM {_JOBS}
        WHERE status = 'todo' AND lock LIKE :prefix AND (args->>'epoch')::int < :epoch"""
)
_LIVE_WORKERS = text(
    f"SELECT count(*) FROM {_WORKERS} WHERE last_heartbeat > now() - make_interval(secs => :stall)"
)
_WAKE = text("SELECT pg_notify(c, :payload) FROM unnest(CAST(:channels AS text[])) AS c")
_JOB_SECONDS = text(
    f"""SELECT extract(epoch FROM max(at) FILTER (WHERE type = 'succeeded')
                                 - max(at) FILTER (WHERE type = 'started'))
       FROM {SCHEMA}.procrastinate_events WHERE job_id = :id"""
)
_FINAL = ("succeeded", "cancelled", "aborted")


class QueueError(UserError):
    """The queue cannot finish this work (a job failed or keeps stalling): one line, the run stops
    and `dxnn resume` continues it once the cause is fixed."""


def say(line: str) -> None:
    """A line for the person at the coordinator (stderr: stdout may be JSON lines)."""
    print(f"dxnn: {line}", file=sys.stderr, flush=True)


@dataclass
class _Tracked:
    """A job this coordinator waits for, and the work it stands for."""

    key: str
    what: str  # e.g. "xor-3 generation 4 agents [7, 8]", for messages
    arguments: dict[str, Any]
    task: str
    redeferred: int = 0


class _Coordinator:
    """What both kinds of coordinator share: the App, deferring with adoption, looking at job
    states, reaping stalled jobs, waiting for notifications, and riding out outages."""

    def __init__(self, store: Store, restart_hint: str):
        self.store = store
        self.settings = settings()
        self.restart_hint = restart_hint
        self.app: procrastinate.App | None = None
        self.jobs: dict[int, _Tracked] = {}
        self._adopted: set[int] = set()  # jobs an earlier command deferred, live when we came
        self.errors: dict[int, str] = {}  # job id -> its worker's line, from notifications
        self._listener: psycopg.Connection | None = None
        self._progress = time.monotonic()
        self._hinted = False

    def __enter__(self):
        self.app = make_app(self.store.url)
        self._patiently(self.app.open)
        # Listening before the first job goes out: a worker may refuse it at once.
        self._listener = self._patiently(lambda: listen(self.store.url))
        return self

    def __exit__(self, kind, error, traceback) -> None:
        try:
            if error is not None:  # leaving early: the cluster stops working for this run
                self._cancel([i for i, status in self._look().items() if status == "todo"])
        except Exception:  # noqa: BLE001 - best effort: a waiting job left behind is harmless
            pass
        finally:
            self._drop_listener()
            with contextlib.suppress(Exception):  # closing a pool on a dead server
                self.app.close()

    # --- deferring -------------------------------------------------------------------------------

    def _defer(self, work: list[_Tracked]) -> None:
        """Defer the work in one statement, adopting the jobs live with its keys already."""
        if not work:
            return
        with self.store.read() as session:
            live = dict(
                (row.lock, row.id)
                for row in session.execute(_LIVE_BY_KEY, {"keys": [w.key for w in work]})
            )
        for item in work:
            if item.key in live:
                self.jobs[live[item.key]] = item
                self._adopted.add(live[item.key])
        fresh = [w for w in work if w.key not in live]
        try:
            ids = [job.id for job in self.app.job_manager.batch_defer_jobs(self._jobs(fresh))]
        except exceptions.AlreadyEnqueued:  # one appeared since we looked: adopt it
            return self._defer_one_by_one(fresh)
        self.jobs.update(zip(ids, fresh, strict=True))

    def _defer_one_by_one(self, work: list[_Tracked]) -> None:
        for item in work:
            try:
                (job,) = self.app.job_manager.batch_defer_jobs(self._jobs([item]))
                self.jobs[job.id] = item
            except exceptions.AlreadyEnqueued:
                self._defer([item])

    @staticmethod
    def _jobs(work: list[_Tracked]) -> list[Job]:
        return [
            Job(
                queue=QUEUE,
                task_name=w.task,
                lock=w.key,
                queueing_lock=w.key,
                task_kwargs=w.arguments,
            )
            for w in work
        ]

    def _cancel(self, ids: Iterable[int]) -> None:
        for job_id in ids:
            self.app.job_manager.cancel_job_by_id(job_id)

    # --- looking ---------------------------------------------------------------------------------

    def _look(self) -> dict[int, str]:
        """The states of this coordinator's jobs (id -> status)."""
        with self.store.read() as session:
            return dict(session.execute(_STATES, {"ids": list(self.jobs)}).all())

    def _check(self, states: dict[int, str], done: Callable[[_Tracked], bool]) -> None:
        """Stop on a failed job; defer again the work of a job that ended without it."""
        redo = []
        for job_id, item in list(self.jobs.items()):
            status = states.get(job_id, "gone")
            if status == "failed":
                if job_id not in self.errors:  # its worker announced why before it failed it
                    self._hear(0.2)
                reason = self.errors.get(job_id) or "its worker's log says why"
                raise QueueError(
                    f"job {job_id} ({item.what}) failed: {reason}; {self.restart_hint}"
                )
            if (status in _FINAL or status == "gone") and not done(item):
                if item.redeferred >= MAX_REDEFERS:
                    raise QueueError(
                        f"job {job_id} ({item.what}) ended {MAX_REDEFERS + 1} times without its "
                        f"result ({status}); {self.restart_hint}"
                    )
                del self.jobs[job_id]
                item.redeferred += 1
                redo.append(item)
        self._defer(redo)

    def _reap(self, prefix: str) -> None:
        """Hand back to the queue the running jobs (any epoch) whose worker stopped beating."""
        with self.store.read() as session:
            stalled = session.execute(
                _STALLED, {"prefix": f"{prefix}%", "stall": self.settings.stall_seconds}
            ).all()
        fresh: list[_Tracked] = []
        for job_id, attempts in stalled:
            if job_id in self.jobs and attempts + 1 >= MAX_STARTS:
                reason = (
                    f"started {attempts + 1} times and each time its worker stopped answering "
                    "(killed? out of memory?)"
                )
                self._fail(job_id, reason)
                if job_id in self._adopted:  # an earlier command's: this one starts it afresh
                    say(f"job {job_id}: {reason}; marked failed, deferred again")
                    fresh.append(self.jobs.pop(job_id))
                    continue
                raise QueueError(
                    f"job {job_id} ({self.jobs[job_id].what}) was {reason}: it is marked failed "
                    f"(`dxnn status` shows it); {self.restart_hint}"
                )
            try:
                self.app.job_manager.retry_job_by_id(job_id, retry_at=dt.datetime.now(dt.UTC))
            except exceptions.ConnectorException as err:
                if is_connection_error(err):
                    raise
                continue  # it finished between our look and the retry
            say(f"job {job_id}: its worker stopped answering; handed to another worker")
        self._defer(fresh)
        if stalled:
            with self.store.transaction() as session:
                for job_id, _ in stalled:
                    payload = message(type="job_inserted", job_id=job_id)
                    session.execute(_WAKE, {"payload": payload, "channels": list(WAKE_CHANNELS)})

    def _fail(self, job_id: int, reason: str) -> None:
        """End a job that never finishes as failed, its reason kept with it (`dxnn status`
        reads it): it no longer holds its key, so the same command defers the work afresh, and
        the population can be resumed or deleted."""
        with self.store.transaction() as session:
            # procrastinate's functions and triggers name its tables without their schema
            session.execute(text(f"SET LOCAL search_path TO {SCHEMA}, public"))
            session.execute(_NOTE_FAILURE, {"id": job_id, "reason": reason})
            session.execute(_FINISH_FAILED, {"id": job_id})

    def _hint_if_idle(self, progressed: bool) -> None:
        """Say once when work waits and no worker is alive to take it. Workers seen alive are
        looked for again IDLE_HINT_SECONDS later: the last one may die while the work waits
        (e.g. killed after a lost database sent its job back to the queue)."""
        now = time.monotonic()
        if progressed:
            self._progress, self._hinted = now, False
            return
        if self._hinted or now - self._progress < IDLE_HINT_SECONDS:
            return
        with self.store.read() as session:
            live = session.execute(
                _LIVE_WORKERS, {"stall": self.settings.stall_seconds}
            ).scalar_one()
        if live:
            self._progress = now  # look again later
            return
        say(
            f"waiting for workers: no live `dxnn worker` on {self.store.display_url}; "
            f"start one on any machine with `dxnn worker --db {self.store.display_url}`"
        )
        self._hinted = True

    # --- waiting ---------------------------------------------------------------------------------

    def _wait(self) -> None:
        """Until a notification arrives or the poll interval passes."""
        if self._listener is None:
            self._listener = listen(self.store.url)
            return  # (re)connected: look at the database before sleeping
        if self._hear(self.settings.poll_seconds, stop_after=1):
            self._hear(0.01)  # and the burst that came with it

    def _hear(self, seconds: float, stop_after: int | None = None) -> int:
        """Read the notifications that arrive within `seconds`, keeping the failures' lines."""
        if self._listener is None:
            return 0
        heard = list(self._listener.notifies(timeout=seconds, stop_after=stop_after))
        for note in heard:
            try:
                fields = json.loads(note.payload)
            except ValueError:
                continue
            if "error" in fields and fields.get("job") in self.jobs:
                self.errors[fields["job"]] = fields["error"]
        return len(heard)

    def _drop_listener(self) -> None:
        if self._listener is not None:
            with contextlib.suppress(Exception):  # a broken connection
                self._listener.close()
            self._listener = None

    def _patiently(self, step: Callable[[], T]) -> T:
        """`step()`, waiting out a lost database."""
        lost = None
        delay = 1.0
        while True:
            try:
                result = step()
            except Exception as err:
                if not is_connection_error(err):
                    raise
                self._drop_listener()
                if lost is None:
                    lost = time.monotonic()
                    say(f"lost the database ({first_line(err)}); waiting for it to come back")
                elif time.monotonic() - lost > OUTAGE_SECONDS:
                    raise
                time.sleep(delay)
                delay = min(1.5 * delay, 15.0)
                continue
            if lost is not None:
                say(f"the database is back after {time.monotonic() - lost:.0f} s; carrying on")
            return result


class QueueTuning(_Coordinator):
    """The generational driver's tuning stage through the queue (driver.Driver, executor
    'queue'): a generation's agents go out as jobs; their results come back as rows."""

    def __init__(self, store: Store, name: str, population_id: int, lease: Lease, group: int):
        super().__init__(
            store,
            f"fix it, then continue with `dxnn resume {name} --executor queue` "
            "(results already written are kept)",
        )
        from ...models.storage import RunStorage

        self.name = name
        self.population_id = population_id
        self.lease = lease
        self.group = group  # the run's lockstep_group: a job takes whole groups
        self.storage = RunStorage(store, population_id)

    def tune_generation(
        self, generation: int, pending: list[tuple[int, int]]
    ) -> Iterator[TunedAgent]:
        """Defer the jobs of the agents (id, serial) still to tune in `generation`; yield each
        one's tuning row as it appears, until all have one."""
        epoch = self.lease.fence.epoch
        wanted = {agent_id for agent_id, _ in pending}
        to_tune = {serial for _, serial in pending}
        self.jobs.clear()
        self._patiently(lambda: self._take_over(epoch))
        self._patiently(lambda: self._defer(self._chunks(generation, epoch, to_tune)))
        seen: set[int] = set()
        while seen < wanted:
            fresh = self._patiently(lambda: self._step(generation, wanted, seen))
            yield from fresh
            seen.update(t.agent_id for t in fresh)

    def _take_over(self, epoch: int) -> None:
        """Cancel the waiting jobs of this run's earlier coordinators (older epochs)."""
        with self.store.read() as session:
            older = session.execute(
                _OLDER_EPOCHS, {"prefix": f"{tune_prefix(self.population_id)}%", "epoch": epoch}
            ).scalars()
            self._cancel(list(older))

    def _chunks(self, generation: int, epoch: int, to_tune: set[int]) -> list[_Tracked]:
        living = self.storage.living_serials()
        size = self.group * math.ceil(self.settings.agents_per_job / self.group)
        chunks = [living[i : i + size] for i in range(0, len(living), size)]
        return [
            _Tracked(
                key=tune_key(self.population_id, epoch, generation, chunk[0]),
                what=f"{self.name} generation {generation} agents {chunk}",
                arguments={
                    "population": self.population_id,
                    "name": self.name,
                    "generation": generation,
                    "serials": chunk,
                    "epoch": epoch,
                    "version": VERSION,
                },
                task=TUNE_TASK,
            )
            for chunk in chunks
            if to_tune.intersection(chunk)
        ]

    def _step(self, generation: int, wanted: set[int], seen: set[int]) -> list[TunedAgent]:
        """One look: the newly tuned agents; stops, reaps and re-defers as needed; then waits
        if nothing new came."""
        self.lease.check()
        look = self._look()  # the jobs first, then the rows they wrote
        tuned = self.storage.tuned(generation)
        fresh = [t for t in tuned if t.agent_id in wanted and t.agent_id not in seen]
        if len(seen) + len(fresh) < len(wanted):
            serials = {t.serial for t in tuned}
            self._check(look, lambda item: serials.issuperset(item.arguments["serials"]))
            self._reap(tune_prefix(self.population_id))
            self._hint_if_idle(bool(fresh))
            if not fresh:
                self._wait()
        return fresh


def run_batch(store: Store, names: list[str]) -> Iterator[tuple[str, float]]:
    """Every run of `names` as one job (a batch's unit of work); each (name, seconds its job
    ran) as it finishes, until all have."""
    with _BatchCoordinator(store) as coordinator:
        yield from coordinator.run(names)


class _BatchCoordinator(_Coordinator):
    def __init__(self, store: Store):
        super().__init__(store, "fix it, then give the same command again (finished runs are kept)")

    def run(self, names: list[str]) -> Iterator[tuple[str, float]]:
        populations = self._patiently(lambda: self._stages(names))
        ids = {name: population_id for name, (population_id, _) in populations.items()}
        self._patiently(
            lambda: self._defer(
                [
                    _Tracked(
                        key=run_key(ids[name]),
                        what=f"run {name}",
                        arguments={"population": ids[name], "name": name, "version": VERSION},
                        task=RUN_TASK,
                    )
                    for name, (_, stage) in populations.items()
                    if stage != "done"
                ]
            )
        )
        finished: set[str] = set()
        while len(finished) < len(names):
            done = self._patiently(lambda: self._step(names, finished))
            for name in done:
                finished.add(name)
                yield name, self._patiently(lambda n=name: self._seconds(n))

    def _stages(self, names: list[str]) -> dict[str, tuple[int, str]]:
        from sqlalchemy import select

        from ...models import Population

        with self.store.read() as session:
            rows = session.execute(
                select(Population.name, Population.id, Population.stage).where(
                    Population.name.in_(names)
                )
            )
            return {row.name: (row.id, row.stage) for row in rows}

    def _step(self, names: list[str], finished: set[str]) -> list[str]:
        look = self._look()
        stages = self._stages(names)
        done = [n for n in names if stages[n][1] == "done" and n not in finished]
        if len(finished) + len(done) < len(names):
            self._check(look, lambda item: stages[item.arguments["name"]][1] == "done")
            self._reap(RUN_PREFIX)
            self._hint_if_idle(bool(done))
            if not done:
                self._wait()
        return done

    def _seconds(self, name: str) -> float:
        job = next((i for i, item in self.jobs.items() if item.arguments["name"] == name), None)
        if job is None:
            return 0.0
        with self.store.read() as session:
            seconds = session.execute(_JOB_SECONDS, {"id": job}).scalar()
        return float(seconds or 0.0)
