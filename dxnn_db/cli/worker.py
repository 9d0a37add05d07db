"""`dxnn worker`: run dxnn jobs from the job queue of a PostgreSQL database until stopped."""

from __future__ import annotations

import os

import click

from .common import db_option, opened


@click.command()
@click.option(
    "--processes",
    type=click.IntRange(1, 256),
    default=None,
    help="Worker processes, one job each at a time (default: one per core).",
)
@click.option(
    "--heartbeat",
    type=click.FloatRange(0.1),
    default=None,
    help="Seconds between heartbeats (default: $DXNN_QUEUE_HEARTBEAT_SECONDS, else 10); "
    "keep it well under the coordinators' stall timeout.",
)
@db_option
def worker(processes, heartbeat, db_url) -> int:
    """Take tuning and run jobs from the queue in the database and run them, until stopped.

    Point any number of machines at one PostgreSQL URL; `dxnn run/resume/bench … --executor
    queue` defers the work. Ctrl-C finishes the current job, then stops; twice hands it back to
    the queue and stops at once.
    """
    from ..evolution.queue import require_queue, settings
    from ..evolution.queue.worker import serve

    store = opened(db_url)
    require_queue(store, "dxnn worker")
    if processes is None:
        processes = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
    return serve(store, processes, heartbeat or settings().heartbeat_seconds)
