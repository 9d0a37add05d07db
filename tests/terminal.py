"""A `dxnn` command on a pseudo-terminal (stdin, stdout and stderr), answered as a person would."""

from __future__ import annotations

import os
import pty
import select
import subprocess
import sys
import time
from collections.abc import Callable


def on_a_terminal(
    arguments: list[str],
    react: Callable[[bytes, subprocess.Popen, Callable[[bytes], object]], None],
    timeout: float = 240,
) -> tuple[int, str]:
    """Run `dxnn ARGUMENTS` in its own session on a pseudo-terminal; `react(everything shown so
    far, process, type)` is called after each read (to answer a question with `type(bytes)`, to
    send Ctrl-C …). Returns
    (exit status, everything it wrote)."""
    leader, follower = pty.openpty()
    process = subprocess.Popen(
        [sys.executable, "-m", "dxnn_db", *arguments],
        stdin=follower,
        stdout=follower,
        stderr=follower,
        close_fds=True,
        start_new_session=True,  # its own group: a terminal's Ctrl-C signals the whole group
    )
    os.close(follower)
    seen, deadline = b"", time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([leader], [], [], 0.5)
        if ready:
            try:
                chunk = os.read(leader, 65536)
            except OSError:  # the command ended and closed the terminal
                break
            if not chunk:
                break
            seen += chunk
        react(seen, process, lambda data: os.write(leader, data))
        if process.poll() is not None and not ready:
            break
    os.close(leader)
    return process.wait(timeout=60), seen.decode(errors="replace")
