"""The run lease: at most one process runs a population at a time; the database is the arbiter.

The holder (host, pid, random token) renews the lease from a heartbeat thread and with every write
(models/storage.py). Another process may take it when it has expired, or at once when the holder
ran on this host and its process is gone. Each take-over bumps the lease's epoch, and every write
of a run carries the epoch its process acquired: a process that was suspended past its lease
(laptop sleep, Ctrl-Z) finds the epoch moved at its next write, writes nothing, and stops.
"""

from __future__ import annotations

import os
import secrets
import socket
import threading
from typing import Any

from sqlalchemy import select, update

from ..errors import LeaseLost, UserError
from ..models import Population
from ..models.base import utcnow
from ..models.storage import Fence, RunStorage
from ..store import Store

HEARTBEAT_SECONDS = 15
_population = Population.__table__


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, owned by someone else
        return True
    return True


def holder_description(population) -> str:
    return f"pid {population.lease_pid} on {population.lease_host}"


def lease_is_free(population, host: str) -> bool:
    if population.lease_token is None:
        return True
    if population.lease_host == host and not _process_alive(population.lease_pid or -1):
        return True
    return population.lease_expires_at is None or population.lease_expires_at <= utcnow()


class Lease:
    def __init__(self, store: Store, population_id: int, name: str):
        self.store = store
        self.population_id = population_id
        self.name = name
        self.host = socket.gethostname()
        self.pid = os.getpid()
        self.token = secrets.token_hex(16)
        self.fence: Fence | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.lost: LeaseLost | None = None
        self.row: Any = None  # the run's row as `acquire` left it, where the database returns it

    def _row(self, connection):
        return connection.execute(
            select(_population).where(_population.c.id == self.population_id)
        ).one()

    def acquire(self) -> Fence:
        """Take the run (a new epoch), or refuse at once if a live process holds it."""
        with self.store.read() as session:  # refuse without waiting for a write lock
            self._refuse_if_held(self._row(session.connection()))
        with self.store.transaction() as session:
            connection = session.connection()
            row = connection.execute(
                select(_population).where(_population.c.id == self.population_id).with_for_update()
            ).one()
            self._refuse_if_held(row)
            self.fence = Fence(self.population_id, self.name, self.token, row.lease_epoch + 1)
            connection.execute(
                update(_population)
                .where(_population.c.id == self.population_id)
                .values(
                    lease_host=self.host,
                    lease_pid=self.pid,
                    lease_token=self.token,
                    lease_epoch=self.fence.epoch,
                )
            )
            self.row = RunStorage(self.store, self.population_id, self.fence).check_fence(
                connection
            )
        self._thread = threading.Thread(target=self._beat, name="dxnn-lease", daemon=True)
        self._thread.start()
        return self.fence

    def _refuse_if_held(self, row) -> None:
        if not lease_is_free(row, self.host):
            until = row.lease_expires_at.isoformat(timespec="seconds")
            raise UserError(
                f"population {self.name!r} is already running ({holder_description(row)}, "
                f"lease until {until} UTC): wait for it to finish or stop that process"
            )

    def renew(self) -> None:
        try:
            with RunStorage(self.store, self.population_id, self.fence).write():
                pass  # the fence renews the lease
        except LeaseLost as lost:
            self.lost = lost
            raise

    def check(self) -> None:
        """Raise LeaseLost if the heartbeat found the run taken over."""
        if self.lost is not None:
            raise self.lost

    def _beat(self) -> None:
        while not self._stop.wait(HEARTBEAT_SECONDS):
            try:
                self.renew()
            except LeaseLost:
                return
            except Exception:  # noqa: BLE001 - a busy database: try again at the next beat
                continue

    def release(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        with self.store.transaction() as session:
            session.connection().execute(
                update(_population)
                .where(
                    _population.c.id == self.population_id,
                    _population.c.lease_token == self.token,
                )
                .values(lease_host=None, lease_pid=None, lease_token=None, lease_expires_at=None)
            )
