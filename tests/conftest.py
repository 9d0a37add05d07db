"""Shared fixtures: a fresh database per test on SQLite and, when a server is given, PostgreSQL.

PostgreSQL tests need DXNN_TEST_POSTGRES_URL (an account allowed to CREATE DATABASE); each test gets
its own database. Where the CI variable is set they must run: a missing server is a failure there.
"""

from __future__ import annotations

import contextlib
import io
import os
import signal
import subprocess
import sys
import uuid
from collections.abc import Iterator

import pytest
from hypothesis import HealthCheck, settings
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url

# A suite started in the background (`nohup … &`, a non-interactive shell's job) inherits an
# ignored SIGINT, and so would every command the tests start: the tests that interrupt a command
# with Ctrl-C need it to hear one, whoever launched pytest.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

settings.register_profile(
    "ci",
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
settings.register_profile(
    "dev",
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
settings.load_profile("ci" if os.environ.get("CI") else os.environ.get("HYPOTHESIS_PROFILE", "dev"))

POSTGRES_URL = os.environ.get("DXNN_TEST_POSTGRES_URL")
IN_CI = bool(os.environ.get("CI"))


def _unavailable(reason: str):
    if IN_CI:
        pytest.fail(f"PostgreSQL tests must run in CI: {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def postgres_admin():
    if not POSTGRES_URL:
        _unavailable("set DXNN_TEST_POSTGRES_URL to run the PostgreSQL tests")
    url = make_url(POSTGRES_URL).set(drivername="postgresql+psycopg")
    engine = create_engine(url, isolation_level="AUTOCOMMIT", connect_args={"connect_timeout": 5})
    try:
        with engine.connect() as connection:
            connection.execute(text("SELECT 1"))
    except Exception as err:  # noqa: BLE001 - any failure means no server
        _unavailable(f"cannot reach {url.render_as_string(hide_password=True)}: {err}")
    yield engine
    engine.dispose()


@pytest.fixture
def postgres_url(postgres_admin) -> Iterator[str]:
    name = f"dxnn_test_{uuid.uuid4().hex[:16]}"
    with postgres_admin.connect() as connection:
        connection.execute(text(f'CREATE DATABASE "{name}"'))
    url = postgres_admin.url.set(database=name)
    yield url.render_as_string(hide_password=False)
    with postgres_admin.connect() as connection:
        connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))


@pytest.fixture
def sqlite_url(tmp_path) -> str:
    return f"sqlite:///{tmp_path / 'test.sqlite'}"


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def db_url(request) -> str:
    """A URL of a fresh, empty database: once per back end."""
    return request.getfixturevalue("sqlite_url" if request.param == "sqlite" else "postgres_url")


@pytest.fixture
def store(db_url):
    from dxnn_db.store import open_store

    opened = open_store(db_url)
    yield opened
    opened.dispose()


@pytest.fixture
def sqlite_store(sqlite_url):
    from dxnn_db.store import open_store

    opened = open_store(sqlite_url)
    yield opened
    opened.dispose()


def _run_dxnn(*args: str, env: dict | None = None, timeout: float = 300, cwd=None):
    """Run the real `dxnn` command in a subprocess, as a user would."""
    return subprocess.run(
        [sys.executable, "-m", "dxnn_db", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        env={**os.environ, **(env or {})},
    )


@pytest.fixture
def dxnn():
    """dxnn(*args) -> CompletedProcess of the `dxnn` command run in a subprocess."""
    return _run_dxnn


dxnn_subprocess = dxnn  # for modules that override `dxnn` with the in-process runner


def _run_in_process(*args: str) -> subprocess.CompletedProcess:
    from dxnn_db.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return subprocess.CompletedProcess(["dxnn", *args], code, out.getvalue(), err.getvalue())


@pytest.fixture
def dxnn_inprocess():
    """Like `dxnn`, but in this process: for tests that run the command hundreds of times."""
    return _run_in_process
