"""Helper processes that leave interrupts to their parent.

A terminal's Ctrl-C reaches every process of the group. A spawned helper that took it would
print its own traceback (it may be importing, or waiting for work) and break the pool under
the parent, which then cannot say its one line. So helpers start with SIGINT ignored (an
ignored signal stays ignored in the new interpreter), and the parent, which does handle it,
stops them: `stop` terminates what is still running (its uncommitted work is lost; a resume
redoes it, and the run ends as an uninterrupted one).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterable, Iterator
from contextlib import contextmanager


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


def stop(processes: Iterable) -> None:
    """Terminate and reap helper processes (multiprocessing.Process objects)."""
    processes = list(processes)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join()
