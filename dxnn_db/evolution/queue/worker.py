"""The `dxnn worker` process: takes dxnn jobs from the queue and runs them, one at a time, until
stopped. Needs only the package and the database URL.

- One process per core: `--processes N` starts N single-job worker processes (each its own
  session, so a terminal's Ctrl-C reaches only this parent, which passes it on as SIGTERM) and
  starts another if one is killed.
- Ctrl-C or SIGTERM once: finish the current job, then stop. Twice: hand the current job back to
  the queue (another worker takes it at once; this one's result, if it still commits, is a no-op)
  and stop now.
- The database restarting or going away: procrastinate's worker stops or fails when its
  connections break, or a connection of this loop's own does (`_watch_connection`); the loop
  starts a new worker, 1, 2, 4 … 30 s apart, one line each time, until stopped. A job under way
  waits for the database itself (tasks.py), so its work is not lost.
"""

from __future__ import annotations

import asyncio
import contextlib
import datetime as dt
import logging
import os
import signal
import socket
import subprocess
import sys
import time

import psycopg

from ... import __version__
from ...errors import UserError
from . import QUEUE, settings, tasks
from .app import (
    WAKE_CHANNELS,
    connection_kwargs,
    conninfo,
    first_line,
    is_connection_error,
    make_app,
    message,
)

log = logging.getLogger("dxnn.worker")
PARENT_VARIABLE = "DXNN_WORKER_PARENT"  # set in the processes a `--processes N` parent starts


def serve(store, processes: int, heartbeat: float) -> int:
    """Run workers on the (checked) store's database until stopped; the exit status."""
    if processes > 1:
        store.dispose()  # the processes open their own; this one only watches them
        return _parent(store.url, processes, heartbeat)
    name = f"{socket.gethostname()}:{os.getpid()}"
    _configure_logging(name)
    return asyncio.run(_worker(store, name, heartbeat))


# --- one worker process ---------------------------------------------------------------------


async def _worker(store, name: str, heartbeat: float) -> int:
    app = make_app(store.url, role="worker")
    tasks.register(app)
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    presses = 0

    def on_signal() -> None:
        nonlocal presses
        presses += 1
        if presses == 1:
            job = tasks.current["job"]
            if job is None:
                log.info("stopping")
            else:
                log.info("stopping after job %s (press again to hand it back now)", job)
            stop.set()
        else:
            loop.create_task(_hand_back_and_exit(app))

    for number in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(number, on_signal)
    if os.environ.get(PARENT_VARIABLE):
        loop.create_task(_watch_parent(int(os.environ[PARENT_VARIABLE]), stop))
    stall = settings().stall_seconds
    delay, connected_before = 1.0, False
    while not stop.is_set():
        began = time.monotonic()
        reason = "its connection to the database broke"
        try:
            async with app.open_async():
                log.info(
                    "%s: dxnn_db %s, queue %r on %s (heartbeat %g s)",
                    "connected again" if connected_before else "ready",
                    __version__,
                    QUEUE,
                    store.display_url,
                    heartbeat,
                )
                connected_before = True
                running = asyncio.create_task(
                    app.run_worker_async(
                        queues=[QUEUE],
                        name=name,
                        concurrency=1,  # tuning is CPU-bound: one job per process and core
                        install_signal_handlers=False,  # ours (above): a second press hands back
                        update_heartbeat_interval=heartbeat,
                        stalled_worker_timeout=stall,
                        delete_jobs="never",  # every job stays visible in SQL
                        additional_context={"store": store},
                    )
                )
                stopper = asyncio.create_task(stop.wait())
                watcher = asyncio.create_task(_watch_connection(store.url, heartbeat))
                await asyncio.wait({running, stopper, watcher}, return_when=asyncio.FIRST_COMPLETED)
                stopper.cancel()
                if watcher.done():
                    reason = watcher.result()
                watcher.cancel()
                if not running.done():
                    running.cancel()  # procrastinate stops gracefully: the current job finishes
                with contextlib.suppress(asyncio.CancelledError):
                    await running
        except Exception as err:
            if not is_connection_error(err):
                raise
            reason = first_line(err)
        if stop.is_set():
            break
        if time.monotonic() - began > 60:  # it had been working: start the backoff again
            delay = 1.0
        log.warning("lost the database (%s); connecting again in %.0f s", reason, delay)
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), delay)
        delay = min(2 * delay, 30.0)
    log.info("stopped")
    return 0


async def _watch_connection(url: str, interval: float) -> str:
    """Returns (why) when a connection of its own to the database breaks. A server restart
    breaks every connection, but procrastinate's LISTEN one dies silently (its pool replaces the
    others quietly): the worker would then see new jobs only at its next poll, seconds later.
    So this side connection tells the loop above to start the worker afresh."""
    try:
        connection = await psycopg.AsyncConnection.connect(
            conninfo(url), autocommit=True, **connection_kwargs("worker")
        )
    except psycopg.Error as err:
        return first_line(err)
    try:
        while True:
            await asyncio.sleep(interval)
            await connection.execute("SELECT 1")
    except psycopg.Error as err:
        return first_line(err)
    finally:
        with contextlib.suppress(Exception):
            await connection.close()


async def _hand_back_and_exit(app) -> None:
    """Put the current job back in the queue, wake the other workers for it, and exit now."""
    job = tasks.current["job"]
    if job is not None:
        try:
            await asyncio.wait_for(
                app.job_manager.retry_job_by_id_async(job, retry_at=dt.datetime.now(dt.UTC)), 5
            )
            await app.connector.execute_query_async(
                "SELECT pg_notify(c, %(payload)s) FROM unnest(%(channels)s::text[]) AS c",
                payload=message(type="job_inserted", job_id=job),
                channels=list(WAKE_CHANNELS),
            )
            log.info("handed job %s back to the queue; stopping now", job)
        except Exception as err:  # noqa: BLE001 - the stall timeout hands it over instead
            log.warning(
                "could not hand job %s back (%s): another worker takes it after the stall "
                "timeout; stopping now",
                job,
                first_line(err),
            )
    else:
        log.info("stopping now")
    logging.shutdown()
    os._exit(130)  # the tuning thread cannot be interrupted: leave without waiting for it


async def _watch_parent(parent: int, stop: asyncio.Event) -> None:
    """A process of a `--processes N` parent stops (after its job) when the parent is gone."""
    while not stop.is_set():
        if os.getppid() != parent:
            log.info("the parent `dxnn worker` is gone; stopping after the current job")
            stop.set()
        await asyncio.sleep(2)


class _Quiet(logging.Filter):
    """One line per event: drop the tracebacks of what this module or tasks.py already said in
    a line (a refused job, a user error, a lost connection) and the connection pool's retry
    chatter."""

    def filter(self, record: logging.LogRecord) -> bool:
        if record.name.startswith("psycopg.pool"):
            return False
        error = record.exc_info[1] if record.exc_info else None
        if error is None:
            return True
        return not (isinstance(error, tasks.JobRefused | UserError) or is_connection_error(error))


def _configure_logging(name: str) -> None:
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter(f"%(asctime)s {name} %(message)s", "%H:%M:%S"))
    handler.addFilter(_Quiet())
    root = logging.getLogger()
    root.addHandler(handler)
    root.setLevel(logging.WARNING)  # procrastinate's own per-job lines are INFO: ours say it
    logging.getLogger("dxnn").setLevel(logging.INFO)


# --- a parent of N worker processes ---------------------------------------------------------


def _parent(url: str, processes: int, heartbeat: float) -> int:
    _configure_logging(f"{socket.gethostname()}:{os.getpid()}")
    # The URL goes by environment, not argv: `ps` would show its password.
    environment = {**os.environ, "DXNN_DB": url, PARENT_VARIABLE: str(os.getpid())}
    command = [sys.executable, "-m", "dxnn_db", "worker", "--processes", "1"]
    command += ["--heartbeat", repr(heartbeat)]

    def start() -> subprocess.Popen:
        return subprocess.Popen(command, env=environment, start_new_session=True)

    children = [start() for _ in range(processes)]
    stopping = 0

    def on_signal(number, frame) -> None:
        nonlocal stopping
        stopping += 1
        for child in children:
            if child.poll() is None:
                child.send_signal(signal.SIGTERM)  # each press once more: finish, then hand back

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    log.info("started %d worker processes", processes)
    while True:
        for i, child in enumerate(children):
            # Killed by a signal (out of memory, kill -9) while we were not stopping: its job
            # goes to another worker after the stall timeout; this slot gets a new process.
            if child.poll() is not None and child.returncode < 0 and not stopping:
                log.warning(
                    "worker process %d was killed (signal %d); starting another",
                    child.pid,
                    -child.returncode,
                )
                children[i] = start()
        if all(child.poll() is not None for child in children):
            break
        time.sleep(0.5)
    codes = [child.returncode for child in children]
    return 0 if all(code in (0, 130, -signal.SIGTERM) for code in codes) else 1
