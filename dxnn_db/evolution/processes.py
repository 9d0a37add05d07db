"""Helper processes that leave interrupts to their parent.

A terminal's Ctrl-C reaches every process of the group. A spawned helper that took it would
print its own traceback (it may be importing, or waiting for work) and break the pool under
the parent, which then cannot say its one line. So helpers start with SIGINT ignored (an
ignored signal stays ignored in the new interpreter), and the parent, which does handle it,
stops them: `stop` terminates what is still running (its uncommitted work is lost; a resume
redoes it, and the run ends as an uninterrupted one).

Helpers are forked from a fork server that has imported and loaded what they need
(evolution/preload.py): a helper starts in a few milliseconds instead of paying the imports and
numba's cache loads again. The server is an interpreter started afresh (no inherited engine,
connection or thread) and started with SIGINT ignored, which its forks keep; each helper then
adopts its parent's environment of the moment (`adopt_environment`), as a spawned one had it.
Where there is no fork server (Windows), helpers are spawned.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from multiprocessing.context import BaseContext
from typing import Any

PRELOAD = "dxnn_db.evolution.preload"
WARM_VARIABLE = "DXNN_HELPER_WARM_UP"  # read by the preload module: which scapes to load


def helper_context(warm: Sequence[tuple[str, Any]] = ()) -> BaseContext:
    """The multiprocessing context helpers are started from: the fork server (started now if it
    is not running, preloaded and warmed up on `warm`'s (scape, Config) pairs), else spawn."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    from multiprocessing import forkserver

    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload([PRELOAD])
    pairs = [[scape, config.to_dict()] for scape, config in warm]
    previous = os.environ.get(WARM_VARIABLE)
    os.environ[WARM_VARIABLE] = json.dumps(pairs)
    try:
        with interrupts_ignored():  # the server's forks keep its SIGINT disposition
            forkserver.ensure_running()
    finally:
        if previous is None:
            del os.environ[WARM_VARIABLE]
        else:
            os.environ[WARM_VARIABLE] = previous
    return context


@contextmanager
def interrupts_ignored() -> Iterator[None]:
    """Start helper processes inside this block: they ignore SIGINT for their whole life."""
    if threading.current_thread() is not threading.main_thread():
        yield  # only the main thread may set handlers; its processes start the same way
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def adopt_environment(environment: dict[str, str]) -> None:
    """In a helper: take the parent's environment of now (a fork server's forks inherit the
    server's, fixed when it started; a spawned helper always had its parent's)."""
    if environment != os.environ:
        os.environ.clear()
        os.environ.update(environment)


def starting(begin: Callable[[], Any], context: BaseContext) -> threading.Thread | None:
    """Call `begin`, which starts helper processes of `context`. Forks of the fork server are
    started in a thread of its own: a start waits until the server has finished its preload,
    which this process need not wait for (the forks ignore SIGINT whichever thread asks for
    them); the thread is returned, for `stop`. Spawned ones start here, SIGINT ignored."""
    if context.get_start_method() == "forkserver":
        starter = threading.Thread(target=begin, daemon=True)
        starter.start()
        return starter
    with interrupts_ignored():
        begin()
    return None


def start(processes: Sequence, context: BaseContext) -> threading.Thread | None:
    """Start helper processes (multiprocessing.Process objects of `context`), as `starting`."""
    return starting(lambda: [process.start() for process in processes], context)


def stop(processes: Iterable, starter: threading.Thread | None = None) -> None:
    """Terminate and reap helper processes (multiprocessing.Process objects), once the thread
    that `start` returned has started them all (or failed to)."""
    if starter is not None:
        starter.join()
    processes = [process for process in processes if process.pid is not None]
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join()
