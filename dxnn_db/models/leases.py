"""A run's lease in its row: taking it and giving it back.

When a lease is free is dxnn_db/leasing.py's rule; evolution/lease.py keeps the holder's side
(the heartbeat, renewal, checks). Taking it bumps the epoch that every write of the run carries
(models/storage.py).
"""

from __future__ import annotations

from datetime import timedelta
from typing import Any

from sqlalchemy import bindparam, select, update

from ..leasing import utcnow
from .population import Population
from .storage import LEASE_SECONDS, RUN_COLUMNS, Fence

_population = Population.__table__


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


def take(store, population_id: int, name: str, host: str, pid: int, token: str, refuse) -> tuple:
    """Take the run in one transaction (its row locked): `refuse(row)` raises if it is held;
    returns (the fence with the new epoch, the run's row after the take where the database
    returns it, else None)."""
    with store.transaction() as session:
        connection = session.connection()
        row = connection.execute(_RUN_FOR_UPDATE, {"p": population_id}).one()
        refuse(row)
        fence = Fence(population_id, name, token, row.lease_epoch + 1)
        returning = connection.dialect.update_returning
        taken = connection.execute(
            _TAKE_RETURNING if returning else _TAKE,
            {
                "p": population_id,
                "host": host,
                "pid": pid,
                "token": token,
                "epoch": fence.epoch,
                "until": utcnow() + timedelta(seconds=LEASE_SECONDS),
            },
        )
        return fence, taken.one() if returning else None


def give_back(store, population_id: int, token: str, *, wait_ms: int | None = None) -> None:
    """Release the lease this token holds (nothing if another holds it now). `wait_ms`: wait at
    most this long for the row's write lock (default: the store's own limit)."""
    with store.transaction() as session:
        connection = session.connection()
        if wait_ms is not None and connection.dialect.name == "postgresql":
            connection.exec_driver_sql(f"SET LOCAL lock_timeout = {int(wait_ms)}")
        elif wait_ms is not None:  # SQLite: this connection's busy handler, for this statement
            before = connection.exec_driver_sql("PRAGMA busy_timeout").scalar()
            connection.exec_driver_sql(f"PRAGMA busy_timeout = {int(wait_ms)}")
            try:
                connection.execute(_RELEASE, {"p": population_id, "token": token})
            finally:
                connection.exec_driver_sql(f"PRAGMA busy_timeout = {int(before)}")
            return
        connection.execute(_RELEASE, {"p": population_id, "token": token})


def row(store, population_id: int) -> Any:
    from .storage import RunStorage

    return RunStorage(store, population_id).population()
