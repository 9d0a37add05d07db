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
import time
from datetime import timedelta
from typing import Any

from sqlalchemy import bindparam, select, update

from ..errors import LeaseLost, UserError
from ..models import Population
from ..models.base import utcnow
from ..models.storage import LEASE_SECONDS, RUN_COLUMNS, Fence, RunStorage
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


class _Heartbeat:
    """One thread per process renews every lease the process holds, every HEARTBEAT_SECONDS
    (a thread per lease would be started and joined by every run of a batch)."""

    def __init__(self) -> None:
        self._leases: set[Lease] = set()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None

    def add(self, lease: Lease) -> None:
        with self._lock:
            self._leases.add(lease)
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(target=self._beat, name="dxnn-lease", daemon=True)
                self._thread.start()

    def remove(self, lease: Lease) -> None:
        with self._lock:
            self._leases.discard(lease)

    def _beat(self) -> None:
        while True:
            time.sleep(HEARTBEAT_SECONDS)
            with self._lock:
                leases = list(self._leases)
            for lease in leases:
                lease.beat()


_heartbeat = _Heartbeat()
# A forked child holds none of its parent's leases (and has none of its threads).
os.register_at_fork(after_in_child=_heartbeat.__init__)
_RUN_FOR_UPDATE = select(*RUN_COLUMNS).where(_population.c.id == bindparam("p")).with_for_update()
_TAKE = (
    update(_population)
    .where(_population.c.id == bindparam("p"))
    .values(
        lease_host=bindparam("host"),
        lease_pid=bindparam("pid"),
        lease_token=bindparam("token"),
        lease_epoch=bindparam("epoch"),
        lease_expires_at=bindparam("until"),
    )
)
_TAKE_RETURNING = _TAKE.returning(*RUN_COLUMNS)
_RELEASE = (
    update(_population)
    .where(_population.c.id == bindparam("p"), _population.c.lease_token == bindparam("token"))
    .values(lease_host=None, lease_pid=None, lease_token=None, lease_expires_at=None)
)


class Lease:
    def __init__(self, store: Store, population_id: int, name: str):
        self.store = store
        self.population_id = population_id
        self.name = name
        self.host = socket.gethostname()
        self.pid = os.getpid()
        self.token = secrets.token_hex(16)
        self.fence: Fence | None = None
        self._renewing = threading.Lock()  # held by a renewal; release waits for it
        self.lost: LeaseLost | None = None
        self.row: Any = None  # the run's row as `acquire` left it, where the database returns it

    def acquire(self) -> Fence:
        """Take the run (a new epoch), or refuse at once if a live process holds it."""
        storage = RunStorage(self.store, self.population_id)
        with storage.read() as connection:  # refuse without waiting for a write lock
            self._refuse_if_held(storage.population(connection))
        with self.store.transaction() as session:
            connection = session.connection()
            row = connection.execute(_RUN_FOR_UPDATE, {"p": self.population_id}).one()
            self._refuse_if_held(row)
            self.fence = Fence(self.population_id, self.name, self.token, row.lease_epoch + 1)
            returning = connection.dialect.update_returning
            taken = connection.execute(
                _TAKE_RETURNING if returning else _TAKE,
                {
                    "p": self.population_id,
                    "host": self.host,
                    "pid": self.pid,
                    "token": self.token,
                    "epoch": self.fence.epoch,
                    "until": utcnow() + timedelta(seconds=LEASE_SECONDS),
                },
            )
            self.row = taken.one() if returning else None
        _heartbeat.add(self)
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

    def beat(self) -> None:
        """The heartbeat's renewal: a lost lease is reported at the run's next check."""
        with self._renewing:
            try:
                self.renew()
            except LeaseLost:
                _heartbeat.remove(self)
            except Exception:  # noqa: BLE001 - a busy database: try again at the next beat
                pass

    def release(self) -> None:
        _heartbeat.remove(self)
        with self._renewing, self.store.transaction() as session:  # after a renewal under way
            session.connection().execute(_RELEASE, {"p": self.population_id, "token": self.token})
