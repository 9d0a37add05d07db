"""What every driver shares: the run's lease around its steps, its events, its summary.

A driver (generational.py, steady.py) extends `RunDriver` with its own `_begin`, `_step` and
`_finished` (and `_end`): `run()` takes the lease, begins, steps until finished under the
lease's check, ends, releases the lease, and reports the summary as the `done` event. The
algorithm calls the storage (models/storage.py), never the reverse; `make_driver` (runs.py)
chooses the driver a population's scape asks for.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from typing import Any, ClassVar

from ..config import Config
from ..events import Done, Event
from ..models.populations import StoredRun, stored_run
from ..models.storage import RunStorage
from ..records import Summary
from ..store import Store
from .lease import Lease

PAUSE_VARIABLE = "DXNN_EVENT_PAUSE"  # test hook: seconds to sleep after in-transaction events


class RunDriver:
    """A run of population `name` in this process. `executor`: "local" (this process and
    `workers - 1` helpers) or "queue" (`dxnn worker` processes anywhere, through the job queue
    in the database: evolution/queue)."""

    kind: ClassVar[str] = ""  # "generational" or "steady"
    storage_class: ClassVar[type[RunStorage]] = RunStorage

    def __init__(
        self,
        store: Store,
        name: str,
        *,
        workers: int = 1,
        executor: str = "local",
        on_event: Callable[[Event], None] | None = None,
        stored: StoredRun | None = None,
    ):
        self.store = store
        self.name = name
        self.workers = max(1, workers)
        self.executor = executor
        self.on_event = on_event or (lambda event: None)
        run = stored or stored_run(store, name)
        self.population_id, self.scape, self.seed = run.population_id, run.scape, run.seed
        self.config: Config = run.config
        self.lease = Lease(store, self.population_id, name)
        self.storage = self.storage_class(store, self.population_id)
        self._pause = float(os.environ.get(PAUSE_VARIABLE) or 0)

    def emit(self, event: Event) -> None:
        self.on_event(event)
        if event.in_transaction and self._pause:
            time.sleep(self._pause)

    def event(self, kind: type[Event], **fields: Any) -> None:
        """Emit an event of this run."""
        self.emit(kind(population=self.name, **fields))

    def run(self) -> Summary:
        self.storage.fence = self.lease.acquire()
        try:
            with self._executing():
                self._begin()
                while not self._finished():
                    self.lease.check()
                    self._step()
                self._end()
        except BaseException:  # interrupted or failed: the reason goes on, the lease is freed
            self.lease.release(stopping=True)
            raise
        self.lease.release()
        summary = self.summary()
        self.event(Done, **summary.__dict__)
        return summary

    # --- what a driver implements ----------------------------------------------------------------

    def _executing(self) -> AbstractContextManager:
        """The context its steps run in (e.g. a pool of tuning processes)."""
        return nullcontext()

    def _begin(self) -> None:
        """Where the run stands, read once the lease is held."""

    def _finished(self) -> bool:
        raise NotImplementedError

    def _step(self) -> None:
        raise NotImplementedError

    def _end(self) -> None:
        """After the last step of a run that stepped."""

    # --- results -------------------------------------------------------------------------------

    def summary(self) -> Summary:
        with self.storage.read() as connection:
            population = self.storage.population(connection)
            champion = self.storage.champion_row(connection)
        return Summary(
            name=self.name,
            outcome=population.outcome or population.stage,
            generation=population.generation,
            evaluations=population.evaluations,
            champion_serial=population.champion_serial,
            champion_fitness=champion.fitness if champion else None,
            champion_neurons=champion.neuron_count if champion else None,
        )
