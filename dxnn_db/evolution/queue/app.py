"""The procrastinate App of one database, and what a dxnn job is: its kinds, keys and messages.

Two kinds of job, each a row of dxnn_queue.procrastinate_jobs whose arguments are keys only:
- `dxnn.tune` {population, name, generation, serials, epoch, version}: the tuning phases of a
  chunk of agents of one generation (tasks.tune_agents);
- `dxnn.run` {population, name, version}: a whole run, for benchmark batches, where a run is the
  unit of work (tasks.run_population).

`lock` and `queueing_lock` are both the job's key (`tune_key`, `run_key` in __init__):
procrastinate refuses a second waiting job with the same key and never runs two with the same key
at once.

Completions and failures are announced with NOTIFY on the channel `dxnn_queue` (procrastinate
itself only announces new jobs): a result's inside its own transaction, so it arrives at commit.
"""

from __future__ import annotations

import json
import socket
from typing import Any

import procrastinate
import psycopg
import sqlalchemy.exc

from ...store import parse_url
from . import QUEUE, SCHEMA

TUNE_TASK = "dxnn.tune"
RUN_TASK = "dxnn.run"
CHANNEL = "dxnn_queue"
# What procrastinate's workers LISTEN to for new jobs; a retried job is an UPDATE, which its
# triggers do not announce, so whoever retries one announces it on these.
WAKE_CHANNELS = (f"procrastinate_queue_v1#{QUEUE}", "procrastinate_any_queue_v1")


def conninfo(url: str) -> str:
    """The libpq form of a dxnn database URL (driver name dropped, connect timeout kept)."""
    return parse_url(url).set(drivername="postgresql").render_as_string(hide_password=False)


def connection_kwargs(role: str) -> dict[str, Any]:
    """Settings of every connection procrastinate opens: its schema first on the search path
    (its SQL names its objects unqualified); a name pg_stat_activity shows."""
    return {
        "options": f"-c search_path={SCHEMA}",
        "application_name": f"dxnn {role} {socket.gethostname()}"[:63],
    }


def make_app(url: str, role: str = "coordinator") -> procrastinate.App:
    """A procrastinate App on the database at `url`. A coordinator's needs no tasks (it defers
    jobs by task name); a worker's gets them from tasks.register."""
    return procrastinate.App(
        connector=procrastinate.PsycopgConnector(
            conninfo=conninfo(url),
            kwargs=connection_kwargs(role),
            # A worker needs few connections (fetch, heartbeat, LISTEN); 100 machines with 8
            # processes each must fit the server's max_connections with room to spare.
            min_size=1,
            max_size=3,
        )
    )


def listen(url: str) -> psycopg.Connection:
    """A new connection that LISTENs to the dxnn channel (autocommit, as LISTEN needs)."""
    connection = psycopg.connect(conninfo(url), autocommit=True, **connection_kwargs("listener"))
    connection.execute(f"LISTEN {CHANNEL}")
    return connection


def message(**fields: Any) -> str:
    return json.dumps(fields, separators=(",", ":"))


def is_connection_error(error: BaseException) -> bool:
    """Whether `error` (or what caused it) is a lost or refused connection to the database, as
    opposed to a statement that failed: the one kind worth waiting out."""
    seen: BaseException | None = error
    for _ in range(5):  # procrastinate and SQLAlchemy wrap the driver's error
        if seen is None:
            return False
        if isinstance(
            seen,
            psycopg.OperationalError
            | psycopg.InterfaceError
            | sqlalchemy.exc.OperationalError
            | sqlalchemy.exc.InterfaceError,
        ):
            return True
        if isinstance(seen, sqlalchemy.exc.DBAPIError) and seen.connection_invalidated:
            return True
        seen = seen.__cause__ or seen.__context__
    return False


def first_line(error: BaseException) -> str:
    """The driver's own first line of an error, without SQLAlchemy's wrapping."""
    seen = error
    while isinstance(seen, sqlalchemy.exc.DBAPIError | procrastinate.exceptions.ConnectorException):
        cause = getattr(seen, "orig", None) or seen.__cause__
        if cause is None:
            break
        seen = cause
    lines = str(seen).strip().splitlines()
    return lines[0] if lines else type(seen).__name__
