"""The job queue: a run's work fanned out to `dxnn worker` processes on any number of machines,
through procrastinate, a task queue whose jobs are rows of the run's own PostgreSQL database
(schema `dxnn_queue`, migration 0007; docs/distributed.md).

The modules, one job each:
- app: the procrastinate App for a database URL, the job kinds, their keys and notifications;
- tasks: what a worker does with a job (load the genotypes, tune, write the result: exactly once);
- coordinator: what `dxnn run/resume/bench --executor queue` does instead of the local pool
  (defer with queueing locks, wait on LISTEN/NOTIFY and polling, retry stalled jobs);
- worker: the `dxnn worker` process (signals, reconnecting when the database restarts);
- status: job counts and live workers for `dxnn status`.

This module and `status` import neither procrastinate nor psycopg: SQLite runs never load them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ...errors import UserError

if TYPE_CHECKING:
    from ...store import Store

from ...models.jobs import (  # the job keys and schema, beside the rows that name them
    QUEUE,
    RUN_PREFIX,
    SCHEMA,
    queue_installed,
    run_key,
    tune_key,
    tune_prefix,
)

__all__ = ["QUEUE", "RUN_PREFIX", "SCHEMA", "queue_installed", "run_key", "tune_key", "tune_prefix"]
# Seconds a worker sleeps after tuning, before writing (test hook: a kill lands "mid-job").
PAUSE_VARIABLE = "DXNN_QUEUE_JOB_PAUSE"


@dataclass(frozen=True)
class Settings:
    """The queue's timings, from the environment (docs/distributed.md, "Settings")."""

    # A running job whose worker has not beaten for this long is handed to another worker.
    stall_seconds: float
    # How often a worker says it is alive; keep it well under stall_seconds.
    heartbeat_seconds: float
    # Agents per tuning job: 1 is one job per tuning phase; more amortise the per-job overhead.
    agents_per_job: int
    # The coordinator looks at the database at least this often (NOTIFY usually wakes it first).
    poll_seconds: float = 1.0


def settings() -> Settings:
    def number(variable: str, default: float, minimum: float) -> float:
        text = os.environ.get(variable)
        try:
            value = float(text) if text else default
        except ValueError:
            raise UserError(f"${variable} must be a number of seconds, not {text!r}") from None
        if value < minimum:
            raise UserError(f"${variable} must be at least {minimum:g}, not {text}")
        return value

    return Settings(
        stall_seconds=number("DXNN_QUEUE_STALL_SECONDS", 60.0, 1.0),
        heartbeat_seconds=number("DXNN_QUEUE_HEARTBEAT_SECONDS", 10.0, 0.1),
        agents_per_job=int(number("DXNN_QUEUE_AGENTS_PER_JOB", 1, 1)),
    )


def require_queue(store: Store, asked_by: str = "--executor queue") -> None:
    """Refuse, in one line, a database or an installation that cannot hold a job queue."""
    if store.backend != "postgresql":
        raise UserError(
            f"{asked_by} needs a PostgreSQL database (the job queue lives in it), not "
            f"{store.display_url}: use --db postgresql://user@host/dbname"
            + (", or --executor local" if asked_by.startswith("--executor") else "")
        )
    try:
        import procrastinate  # noqa: F401 - only whether it is there
    except ModuleNotFoundError:
        raise UserError(
            "the job queue needs procrastinate: pip install 'dxnn_db[postgres]'"
        ) from None
    with store.read() as session:
        if not queue_installed(session.connection()):
            raise UserError(
                f"database {store.display_url} has no job queue schema ({SCHEMA}): "
                f"run `dxnn db upgrade --db {store.display_url}`"
            )
