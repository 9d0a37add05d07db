"""The job queue's names in the database: its schema, its queue, the keys of a run's jobs.

The queue itself (procrastinate, evolution/queue/) runs the jobs; these names are what the rows
of a population's jobs are found by, so deleting a population (models/housekeeping.py) and
`dxnn status` can find them without importing the queue.
"""

from __future__ import annotations

from sqlalchemy import text

SCHEMA = "dxnn_queue"  # the PostgreSQL schema of procrastinate's tables (migration 0007)
QUEUE = "dxnn"  # the procrastinate queue every dxnn job goes to


def tune_key(population: int, epoch: int, generation: int, first_serial: int) -> str:
    """A tuning job's key (its procrastinate lock and queueing lock): one chunk of one
    generation, for the coordinator of one epoch."""
    return f"{tune_prefix(population)}{epoch}:{generation}:{first_serial}"


def tune_prefix(population: int) -> str:
    return f"dxnn:tune:{population}:"


RUN_PREFIX = "dxnn:run:"


def run_key(population: int) -> str:
    """A run job's key: one per population."""
    return f"{RUN_PREFIX}{population}"


def queue_installed(connection) -> bool:
    """Whether the database has the queue's schema (PostgreSQL at migration 0007 or later)."""
    if connection.dialect.name != "postgresql":
        return False
    found = connection.execute(text(f"SELECT to_regclass('{SCHEMA}.procrastinate_jobs')"))
    return found.scalar() is not None
