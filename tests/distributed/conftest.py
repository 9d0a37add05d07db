"""Fixtures of the job-queue tests: real `dxnn worker` processes, a database per module, and a
private PostgreSQL server that a test may stop and start (never the shared test server)."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from sqlalchemy import text

# Fast timings: a killed worker's job moves on within seconds.
QUEUE_ENV = {
    "DXNN_QUEUE_HEARTBEAT_SECONDS": "0.5",
    "DXNN_QUEUE_STALL_SECONDS": "3",
}


def _wait_until(condition: Callable[[], object], timeout: float = 60, what: str = "") -> object:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out after {timeout} s waiting for {what or condition}")


# `dxnn` as installed, but believing it is another version (argv[1]): a worker of that version.
AS_VERSION = """
import sys, dxnn_db
dxnn_db.__version__ = sys.argv[1]
from dxnn_db.cli.main import main
sys.exit(main(sys.argv[2:]))
"""


class Workers:
    """`dxnn worker` processes on one database, their log in a file."""

    def __init__(
        self,
        url: str,
        log: Path,
        processes: int = 1,
        env: dict | None = None,
        version: str | None = None,
    ):
        self.log = log
        self._file = open(log, "ab")  # noqa: SIM115 - closed in stop()
        dxnn = [sys.executable, "-c", AS_VERSION, version] if version else [sys.executable, "-m"]
        dxnn += [] if version else ["dxnn_db"]
        self.process = subprocess.Popen(
            [*dxnn, "worker", "--processes", str(processes)],
            stdout=self._file,
            stderr=subprocess.STDOUT,
            env={**os.environ, **QUEUE_ENV, "DXNN_DB": url, **(env or {})},
        )

    def text(self) -> str:
        return self.log.read_text()

    def wait_ready(self, count: int = 1, timeout: float = 60) -> None:
        _wait_until(
            lambda: (
                self.text().count(" ready: ") + self.text().count(" connected again: ") >= count
            ),
            timeout,
            f"{count} worker(s) ready; log:\n{self.text()}",
        )

    def stop(self, timeout: float = 30) -> int:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._file.close()
        return self.process.returncode


@pytest.fixture
def wait_until() -> Callable[..., object]:
    """wait_until(condition, timeout=60, what="") -> the condition's first true value."""
    return _wait_until


@pytest.fixture
def queue_env(monkeypatch) -> dict[str, str]:
    """The fast queue timings, set in this process too (an in-process coordinator reads them)."""
    for key, value in QUEUE_ENV.items():
        monkeypatch.setenv(key, value)
    return dict(QUEUE_ENV)


@pytest.fixture
def workers(tmp_path) -> Iterator[Callable[..., Workers]]:
    """workers(url, processes=1, env=None, name="w", version=None) -> started Workers (of another
    dxnn_db version if given); all stopped at the end."""
    started: list[Workers] = []

    def start(
        url: str,
        processes: int = 1,
        env: dict | None = None,
        name: str = "w",
        version: str | None = None,
    ) -> Workers:
        log = tmp_path / f"{name}-{len(started)}.log"
        started.append(Workers(url, log, processes, env, version))
        return started[-1]

    yield start
    for w in started:
        w.stop()


@pytest.fixture(scope="module")
def module_postgres_url(postgres_admin) -> Iterator[str]:
    """A fresh database shared by the tests of one module (workers serve one database)."""
    name = f"dxnn_test_{uuid.uuid4().hex[:16]}"
    with postgres_admin.connect() as connection:
        connection.execute(text(f'CREATE DATABASE "{name}"'))
    yield postgres_admin.url.set(database=name).render_as_string(hide_password=False)
    with postgres_admin.connect() as connection:
        connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))


def _postgres_binary(name: str) -> str | None:
    found = shutil.which(name)
    if found:
        return found
    candidates = sorted(Path("/usr/lib/postgresql").glob(f"*/bin/{name}"))
    return str(candidates[-1]) if candidates else None


class PrivateServer:
    """A throwaway PostgreSQL server in a temporary directory, on a free port."""

    def __init__(self) -> None:
        initdb, self.pg_ctl = _postgres_binary("initdb"), _postgres_binary("pg_ctl")
        if not initdb or not self.pg_ctl:
            message = "initdb/pg_ctl not found: the server-restart test needs PostgreSQL's tools"
            if os.environ.get("CI"):  # must run there, as the other PostgreSQL tests
                pytest.fail(message)
            pytest.skip(message)
        self.directory = Path(tempfile.mkdtemp(prefix="dxnn-queue-pg-"))
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            self.port = probe.getsockname()[1]
        self.as_postgres: list[str] = []
        if os.geteuid() == 0:  # postgres refuses to run as root
            shutil.chown(self.directory, "postgres")
            self.as_postgres = ["runuser", "-u", "postgres", "--"]
        subprocess.run(
            [*self.as_postgres, initdb, "-D", str(self.directory / "data"), "-A", "trust"]
            + ["-U", "postgres"],
            check=True,
            capture_output=True,
        )
        self.start()
        self.url = f"postgresql://postgres@127.0.0.1:{self.port}/postgres"

    def _ctl(self, *arguments: str) -> None:
        subprocess.run(
            [*self.as_postgres, self.pg_ctl, "-D", str(self.directory / "data"), *arguments],
            check=True,
            capture_output=True,
        )

    def start(self) -> None:
        options = f"-p {self.port} -k {self.directory} -c listen_addresses=127.0.0.1 -c fsync=off"
        self._ctl("-l", str(self.directory / "log"), "-w", "-o", options, "start")

    def stop(self) -> None:
        self._ctl("-m", "fast", "-w", "stop")

    def destroy(self) -> None:
        with_server = (self.directory / "data" / "postmaster.pid").exists()
        if with_server:
            self._ctl("-m", "immediate", "-w", "stop")
        shutil.rmtree(self.directory, ignore_errors=True)


@pytest.fixture
def private_server() -> Iterator[PrivateServer]:
    server = PrivateServer()
    try:
        yield server
    finally:
        server.destroy()
