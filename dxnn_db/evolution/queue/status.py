"""A population's jobs and the live workers, for `dxnn status NAME`: plain SQL on procrastinate's
tables (docs/distributed.md has more), no procrastinate import."""

from __future__ import annotations

from typing import Any

from sqlalchemy import text
from sqlalchemy.engine import Connection

from . import SCHEMA, queue_installed, run_key, settings, tune_prefix

_COUNTS = text(
    f"""SELECT status, count(*) AS n FROM {SCHEMA}.procrastinate_jobs
        WHERE lock LIKE :tune OR lock = :run GROUP BY status"""
)
_RUNNING = text(
    f"""SELECT j.id, j.task_name, j.args, j.attempts, j.worker_id,
               extract(epoch FROM now() - (SELECT max(e.at) FROM {SCHEMA}.procrastinate_events e
                                           WHERE e.job_id = j.id AND e.type = 'started')) AS seconds
        FROM {SCHEMA}.procrastinate_jobs j
        WHERE j.status = 'doing' AND (j.lock LIKE :tune OR j.lock = :run) ORDER BY j.id"""
)
_FAILED = text(
    f"""SELECT id, args->>'dxnn_failure' AS reason FROM {SCHEMA}.procrastinate_jobs
        WHERE status = 'failed' AND (lock LIKE :tune OR lock = :run) ORDER BY id DESC LIMIT 5"""
)
_WORKERS = text(
    f"""SELECT count(*) FILTER (WHERE last_heartbeat > now() - make_interval(secs => :stall)),
               count(*) FROM {SCHEMA}.procrastinate_workers"""
)
# Every connection a worker opens names its host (app.connection_kwargs).
_HOSTS = text(
    """SELECT DISTINCT substr(application_name, 13) FROM pg_stat_activity
       WHERE application_name LIKE 'dxnn worker %' ORDER BY 1"""
)
_WORDS = {
    "todo": "waiting",
    "doing": "running",
    "succeeded": "done",
    "failed": "failed",
    "cancelled": "cancelled",
    "aborted": "aborted",
}


def queue_status(connection: Connection, population_id: int) -> dict[str, Any] | None:
    """The population's jobs by state, the running ones, and the workers; None without a queue."""
    if not queue_installed(connection):
        return None
    keys = {"tune": f"{tune_prefix(population_id)}%", "run": run_key(population_id)}
    counts = {word: 0 for word in _WORDS.values()}
    for row in connection.execute(_COUNTS, keys):
        counts[_WORDS.get(row.status, row.status)] = row.n
    running = [
        {
            "job": row.id,
            "task": row.task_name,
            "generation": row.args.get("generation"),
            "agents": row.args.get("serials"),
            "attempts": row.attempts,
            "worker": row.worker_id,
            "seconds": float(row.seconds) if row.seconds is not None else None,
        }
        for row in connection.execute(_RUNNING, keys)
    ]
    failed = [{"job": row.id, "reason": row.reason} for row in connection.execute(_FAILED, keys)]
    stall = settings().stall_seconds
    live, registered = connection.execute(_WORKERS, {"stall": stall}).one()
    hosts = list(connection.execute(_HOSTS).scalars())
    return {
        "jobs": counts,
        "running": running,
        "failed": failed,
        "workers": {"live": live, "registered": registered, "stall_seconds": stall},
        "hosts": hosts,
    }


def describe(status: dict[str, Any]) -> list[str]:
    """The lines `dxnn status NAME` prints."""
    jobs = status["jobs"]
    if not any(jobs.values()):
        lines = ["queue: no jobs of this population"]
    else:
        lines = ["queue: " + ", ".join(f"{n} {word}" for word, n in jobs.items() if n)]
    for job in status["running"][:10]:
        what = (
            f"generation {job['generation']} agents {job['agents']}"
            if job["agents"] is not None
            else "the whole run"
        )
        since = f" for {job['seconds']:.0f} s" if job["seconds"] is not None else ""
        lines.append(f"  running: job {job['job']} ({what}) on worker {job['worker']}{since}")
    for job in status.get("failed", []):
        why = job["reason"] or "its worker's log says why"
        lines.append(f"  failed: job {job['job']}: {why}")
    workers = status["workers"]
    hosts = f" (connected from {', '.join(status['hosts'])})" if status["hosts"] else ""
    lines.append(
        f"workers: {workers['live']} live on this database{hosts}"
        + (
            f"; {workers['registered'] - workers['live']} silent for over "
            f"{workers['stall_seconds']:g} s"
            if workers["registered"] > workers["live"]
            else ""
        )
    )
    return lines
