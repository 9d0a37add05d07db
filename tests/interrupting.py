"""The one seam for stopping a `dxnn` command at a moment of its own choosing.

The command runs as a subprocess printing its events (`--progress jsonl`) with the drivers' test
hook set (DXNN_EVENT_PAUSE: after each event emitted inside a write transaction, just before its
commit, the driver sleeps that long), so "at the nth `selected` event" is a moment inside that
transaction. `watch` reads the events as they come and calls `then` (a SIGKILL, a server stop, a
full disk …) at the first moment `at(event)` says so — or once `poll()` says so, or
`after_seconds` after the first event — then reads the rest, so the run is never blocked on its
pipe; a watchdog ends a run that hangs.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

PAUSE_VARIABLE = "DXNN_EVENT_PAUSE"
WATCHDOG_SECONDS = 600


def start(arguments: list[str], *, pause: str = "0.05") -> subprocess.Popen:
    """`dxnn ARGUMENTS --progress jsonl` in its own process group, pausing in transactions."""
    return subprocess.Popen(
        [sys.executable, "-m", "dxnn_db", *arguments, "--progress", "jsonl"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, PAUSE_VARIABLE: pause},
        start_new_session=True,  # its own process group: the watchdog ends it with its helpers
    )


@dataclass
class Watched:
    fired: bool  # whether `then` was called
    returncode: int
    stderr: str
    events: list[dict] = field(default_factory=list)  # every event the command printed

    @property
    def killed(self) -> bool:
        return self.returncode == -signal.SIGKILL


def kill(process: subprocess.Popen) -> Callable[[], None]:
    return lambda: process.send_signal(signal.SIGKILL)


def nth(
    kind: str,
    n: int,
    *,
    after: str | None = None,
    where: Callable[[dict], bool] | None = None,
) -> Callable[[dict], bool]:
    """The moment of the nth `kind` event (counted once an `after` event was seen, if given, and
    only the events `where` accepts)."""
    seen, started = 0, after is None

    def at(event: dict) -> bool:
        nonlocal seen, started
        started = started or event["event"] == after
        if started and event["event"] == kind and (where is None or where(event)):
            seen += 1
        return seen == n

    return at


def watch(
    process: subprocess.Popen,
    then: Callable[[], None],
    *,
    at: Callable[[dict], bool] | None = None,
    poll: Callable[[], bool] | None = None,
    after_seconds: float | None = None,
    watchdog: float = WATCHDOG_SECONDS,
) -> Watched:
    """Call `then` once, at the first event `at` accepts (or when `poll()` turns true, or
    `after_seconds` after the first event); wait for the command to end."""
    fired = threading.Event()

    def fire() -> None:
        if not fired.is_set():
            fired.set()
            then()

    def end_group() -> None:  # a hung run (or a helper holding its pipes) fails, never hangs
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)

    guard = threading.Timer(watchdog, end_group)
    guard.start()
    timers: list[threading.Timer] = []
    if poll is not None:

        def polling() -> None:
            while process.poll() is None and not fired.is_set():
                if poll():
                    fire()
                time.sleep(0.05)

        threading.Thread(target=polling, daemon=True).start()
    events: list[dict] = []
    try:
        for line in process.stdout:
            if after_seconds is not None and not timers:
                timers.append(threading.Timer(after_seconds, fire))
                timers[0].start()
            try:
                event = json.loads(line)
            except ValueError:  # not an event (e.g. a command's own JSON document at its end)
                continue
            events.append(event)
            if at is not None and not fired.is_set() and at(event):
                fire()
        stderr = process.stderr.read()
        process.wait()
    finally:
        guard.cancel()
        for timer in timers:
            timer.cancel()
        if process.poll() is None:
            end_group()
            process.wait()
        process.stdout.close()
        process.stderr.close()
    return Watched(fired.is_set(), process.returncode, stderr, events)
