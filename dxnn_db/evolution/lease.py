"""The run lease: at most one process runs a population at a time; the database is the arbiter.

The holder (host, pid, random token) renews the lease from a heartbeat thread and with every write
(models/storage.py). Another process may take it when it has expired, or at once when the holder
ran on this host and its process is gone. Each take-over bumps the lease's epoch, and every write
of a run carries the epoch its process acquired: a process that was suspended past its lease
(laptop sleep, Ctrl-Z) finds the epoch moved at its next write, writes nothing, and stops.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import socket
import threading
import time
from typing import Any

from ..errors import LeaseLost, UserError
from ..leasing import holder_description, lease_is_free
from ..models import leases
from ..models.storage import Fence, RunStorage
from ..store import Store

HEARTBEAT_SECONDS = 15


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
        # refuse without waiting for a write lock
        self._refuse_if_held(leases.row(self.store, self.population_id))
        self.fence, self.row = leases.take(
            self.store,
            self.population_id,
            self.name,
            self.host,
            self.pid,
            self.token,
            self._refuse_if_held,
        )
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

    def release(self, *, stopping: bool = False) -> None:
        """Give the run back. `stopping` (the run is being interrupted or failed): wait briefly
        for the row and give up quietly — the lease frees itself (this host sees the process
        gone; others at its expiry), and the reason the run stopped is what must be said."""
        _heartbeat.remove(self)
        with self._renewing:  # after a renewal under way
            if not stopping:
                leases.give_back(self.store, self.population_id, self.token)
                return
            with contextlib.suppress(Exception):  # best effort, see above
                leases.give_back(self.store, self.population_id, self.token, wait_ms=2000)
