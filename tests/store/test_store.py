"""Connection: URL resolution, engine set-up on each back end, and one-line errors for bad URLs."""

from __future__ import annotations

import time

import pytest
from sqlalchemy import text
from sqlalchemy.exc import DBAPIError

from dxnn_db.errors import FaultError, UserError
from dxnn_db.models import Population
from dxnn_db.store import DEFAULT_URL, Store, open_store, parse_url, resolve_url


def test_url_resolution_order(monkeypatch):
    monkeypatch.delenv("DXNN_DB", raising=False)
    assert resolve_url(None) == DEFAULT_URL == "sqlite:///dxnn.sqlite"
    monkeypatch.setenv("DXNN_DB", "sqlite:///from-env.sqlite")
    assert resolve_url(None) == "sqlite:///from-env.sqlite"
    assert resolve_url("sqlite:///from-flag.sqlite") == "sqlite:///from-flag.sqlite"


@pytest.mark.parametrize("url", ["postgresql://u@h/d", "postgres://u@h/d"])
def test_plain_postgres_urls_use_psycopg3(url):
    assert parse_url(url).drivername == "postgresql+psycopg"


def test_postgres_engine_has_a_connect_timeout():
    store = Store("postgresql://u@127.0.0.1:1/d")
    assert store.engine.dialect.create_connect_args(store.engine.url)[1]["connect_timeout"] == "5"
    assert "connect_timeout=20" in str(Store("postgresql://u@h/d?connect_timeout=20").engine.url)


@pytest.mark.parametrize(
    "url, words",
    [
        ("::not a url", "malformed database URL"),
        ("postgresql://u@127.0.0.1:abc/x", "malformed database URL"),
        ("mysql://u@h/d", "unsupported database 'mysql'"),
        ("sqlite://", "names no file"),
        ("sqlite:///:memory:", "names no file"),
    ],
)
def test_bad_urls_are_one_clear_error(url, words):
    with pytest.raises(UserError, match=words):
        Store(url)


def test_sqlite_pragmas(sqlite_store):
    with sqlite_store.engine.connect() as connection:
        assert connection.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
        assert connection.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert connection.exec_driver_sql("PRAGMA busy_timeout").scalar() >= 10_000


def test_savepoints_roll_back_alone(store):
    """A failed operator rolls back its savepoint only (needs the pysqlite workaround on SQLite)."""
    with store.transaction() as session:
        session.add(Population(name="kept", scape="xor", config={}, seed=1))
        session.flush()
        with pytest.raises(RuntimeError), session.begin_nested():
            session.add(Population(name="dropped", scape="xor", config={}, seed=2))
            session.flush()
            raise RuntimeError("operator failed")
    with store.read() as session:
        names = session.scalars(text("SELECT name FROM population")).all()
    assert names == ["kept"]


def test_transaction_rolls_back_on_error(store):
    with pytest.raises(ZeroDivisionError), store.transaction() as session:
        session.add(Population(name="lost", scape="xor", config={}, seed=1))
        session.flush()
        raise ZeroDivisionError
    with store.read() as session:
        assert session.scalars(text("SELECT name FROM population")).all() == []


@pytest.mark.parametrize(
    "url, words",
    [
        ("postgresql://nobody@127.0.0.1:1/nothing", "cannot connect to"),
        ("sqlite:///{tmp}/missing/dir/x.sqlite", "cannot open SQLite database"),
        ("::nonsense", "malformed database URL"),
    ],
)
def test_cli_reports_unusable_databases_in_one_line_within_seconds(dxnn, tmp_path, url, words):
    started = time.monotonic()
    result = dxnn("db", "check", "--db", url.format(tmp=tmp_path))
    assert time.monotonic() - started < 20
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0]
    assert "Traceback" not in result.stderr


def test_cli_uses_dxnn_db_variable_then_working_directory(dxnn, tmp_path):
    env_db = tmp_path / "env.sqlite"
    assert (
        dxnn("init", "xor", "--seed", "1", env={"DXNN_DB": f"sqlite:///{env_db}"}).returncode == 0
    )
    assert env_db.exists()
    result = dxnn("init", "xor", "--seed", "1", cwd=tmp_path, env={"DXNN_DB": ""})
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "dxnn.sqlite").exists()


def test_reading_commands_never_wait_for_a_writer(sqlite_store, dxnn):
    """SQLite: status, list and check read in DEFERRED transactions, beside a busy writer."""
    import sqlite3

    database = sqlite_store.url.removeprefix("sqlite:///")
    writer = sqlite3.connect(database, isolation_level=None)
    writer.execute("BEGIN IMMEDIATE")
    try:
        for command in (["list"], ["db", "check"], ["db", "current"]):
            started = time.monotonic()
            result = dxnn(*command, "--db", sqlite_store.url)
            assert result.returncode == 0, result.stderr
            assert time.monotonic() - started < 15  # the busy timeout is 60 s
    finally:
        writer.execute("ROLLBACK")
        writer.close()


@pytest.mark.parametrize("idle", [False, True])
def test_a_pooled_server_connection_is_tested_only_after_sitting_idle(
    postgres_url, postgres_admin, monkeypatch, idle
):
    """A connection the server dropped while it sat idle in the pool is replaced unseen; one
    back in use within PING_AFTER_IDLE_S is not tested (the loop's transactions are that close),
    so a drop in that moment fails the next statement."""
    import dxnn_db.store as store_module

    monkeypatch.setattr(store_module.engines, "PING_AFTER_IDLE_S", 0.0 if idle else 3600.0)
    store = open_store(postgres_url)
    try:
        with store.read() as session:
            backend = session.execute(text("SELECT pg_backend_pid()")).scalar_one()
        with postgres_admin.connect() as admin:
            admin.execute(text("SELECT pg_terminate_backend(:pid)"), {"pid": backend})
        time.sleep(0.2)  # the backend is gone
        if idle:
            with store.read() as session:
                assert session.execute(text("SELECT pg_backend_pid()")).scalar_one() != backend
        else:
            with pytest.raises((DBAPIError, FaultError)), store.read() as session:
                session.execute(text("SELECT 1"))
    finally:
        store.dispose()


@pytest.mark.parametrize(
    "query, threshold", [("", 0), ("prepare_threshold=5", 5), ("prepare_threshold=none", None)]
)
def test_statements_are_prepared_at_once_unless_the_url_says_otherwise(
    postgres_url, query, threshold
):
    separator = "&" if "?" in postgres_url else "?"
    store = open_store(postgres_url + (separator + query if query else ""))
    try:
        with store.read() as session:
            for _ in range(6):  # beyond psycopg's own default of 5: the setting is the one used
                session.execute(text("SELECT 1")).scalar_one()
            assert session.connection().connection.driver_connection.prepare_threshold == threshold
            mode = session.execute(text("SHOW plan_cache_mode")).scalar_one()
            assert mode == ("auto" if threshold is None else "force_generic_plan")
    finally:
        store.dispose()


def test_a_bad_prepare_threshold_in_the_url_is_one_line(postgres_url):
    separator = "&" if "?" in postgres_url else "?"
    with pytest.raises(UserError, match="prepare_threshold='often' in the database URL"):
        open_store(postgres_url + separator + "prepare_threshold=often")


def _write_twice_in_a_pipeline(store: Store, before_second=lambda connection: None) -> None:
    """Two populations of the same name, written in one pipelined block: the second fails."""
    from dxnn_db.store import pipelined, pipelined_insert

    row = {"name": "twice", "scape": "xor", "config": {}, "seed": 1}
    with store.transaction() as session:
        connection = session.connection()
        with pipelined(connection):
            connection.execute(pipelined_insert(Population.__table__), row)
            before_second(connection)
            connection.execute(pipelined_insert(Population.__table__), row)


def test_a_write_that_fails_in_a_pipeline_raises_as_its_own_execution_would(store):
    from sqlalchemy.exc import IntegrityError

    with pytest.raises(IntegrityError):
        _write_twice_in_a_pipeline(store)
    with store.read() as session:  # rolled back whole, and the connection serves again
        assert session.scalar(text("SELECT count(*) FROM population")) == 0


@pytest.mark.postgres
def test_the_server_gone_inside_a_pipeline_is_a_fault_and_the_pool_connects_anew(
    postgres_url, postgres_admin
):
    from dxnn_db.store import fault_of

    store = open_store(postgres_url)

    def terminate(connection) -> None:
        pid = connection.connection.driver_connection.info.backend_pid
        with postgres_admin.connect() as admin:
            admin.execute(text("SELECT pg_terminate_backend(:pid)"), {"pid": pid})

    try:
        with pytest.raises(DBAPIError) as raised:
            _write_twice_in_a_pipeline(store, terminate)
        assert raised.value.connection_invalidated
        fault = fault_of(raised.value, store)
        assert isinstance(fault, FaultError)
        with store.read() as session:
            assert session.scalar(text("SELECT count(*) FROM population")) == 0
    finally:
        store.dispose()
