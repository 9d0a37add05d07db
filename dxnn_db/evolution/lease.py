"""The run lease: at most one process runs a population at a time; the database is the arbiter.

The holder (host, pid, random token) renews the lease from a heartbeat thread. Another process may
take it when it has expired, or at once when the holder ran on this host and its process is gone.
"""

from __future__ import annotations

import os
import secrets
import socket
import threading
from datetime import timedelta

from sqlalchemy import update

from ..errors import UserError
from ..models import Population
from ..models.base import utcnow
from ..store import Store

LEASE_SECONDS = 90
HEARTBEAT_SECONDS = 15


class LeaseLost(UserError):
    """Another process took the population over (our lease had expired): this one must stop."""


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, owned by someone else
        return True
    return True


def holder_description(population: Population) -> str:
    return f"pid {population.lease_pid} on {population.lease_host}"


def lease_is_free(population: Population, host: str) -> bool:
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
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.lost = False

    def acquire(self) -> None:
        with self.store.read() as session:  # refuse at once, without waiting for a write lock
            self._refuse_if_held(session.get(Population, self.population_id))
        with self.store.transaction() as session:
            population = session.get(Population, self.population_id, with_for_update=True)
            self._refuse_if_held(population)
            self._write(population)
        self._thread = threading.Thread(target=self._beat, name="dxnn-lease", daemon=True)
        self._thread.start()

    def _refuse_if_held(self, population: Population) -> None:
        if not lease_is_free(population, self.host):
            until = population.lease_expires_at.isoformat(timespec="seconds")
            raise UserError(
                f"population {self.name!r} is already running ({holder_description(population)}, "
                f"lease until {until} UTC): wait for it to finish or stop that process"
            )

    def _write(self, population: Population) -> None:
        population.lease_host = self.host
        population.lease_pid = self.pid
        population.lease_token = self.token
        population.lease_expires_at = utcnow() + timedelta(seconds=LEASE_SECONDS)

    def renew(self) -> None:
        with self.store.transaction() as session:
            result = session.execute(
                update(Population)
                .where(Population.id == self.population_id, Population.lease_token == self.token)
                .values(lease_expires_at=utcnow() + timedelta(seconds=LEASE_SECONDS))
            )
            if result.rowcount != 1:
                self.lost = True
                raise self._lost()

    def check(self) -> None:
        if self.lost:
            raise self._lost()

    def _lost(self) -> LeaseLost:
        return LeaseLost(
            f"population {self.name!r} was taken over by another process after this one's lease "
            f"expired: this process stops; `dxnn status {self.name}` shows who runs it"
        )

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
            session.execute(
                update(Population)
                .where(Population.id == self.population_id, Population.lease_token == self.token)
                .values(lease_host=None, lease_pid=None, lease_token=None, lease_expires_at=None)
            )
