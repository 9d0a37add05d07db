"""Waiting on another process says what it waits for within seconds and gives up at a documented
limit (issue 28): on PostgreSQL, `dxnn resume` of a run whose row another session holds locked
(a holder stopped by SIGSTOP keeps its locks) names that session after LOCK_NOTICE_S and ends in
one line, exit 3, after LOCK_WAIT_S (lock_timeout); once the lock is gone the same command works.
Reading commands (`list`, `status`, `dxnn sql`) behind a table locked ACCESS EXCLUSIVE do the
same. The limits are shortened here (60 s and 3 s by default, docs/reliability.md).
"""

from __future__ import annotations

import time

import psycopg
import pytest

from dxnn_db import store as store_module


@pytest.mark.postgres
def test_resume_behind_a_held_row_lock_says_so_and_gives_up(
    postgres_url, dxnn_inprocess, monkeypatch
):
    made = dxnn_inprocess("init", "xor", "--name", "x", "--seed", "1", "--db", postgres_url)
    assert made.returncode == 0, made.stderr
    monkeypatch.setattr(store_module.engines, "LOCK_WAIT_S", 4.0)
    monkeypatch.setattr(store_module.engines, "LOCK_NOTICE_S", 1.0)
    plain = postgres_url.replace("postgresql+psycopg://", "postgresql://")
    with psycopg.connect(plain, application_name="the holder") as holder:
        # What a process stopped inside its transaction leaves: the run's row locked.
        holder.execute("SELECT id FROM population WHERE name = 'x' FOR UPDATE")
        started = time.monotonic()
        result = dxnn_inprocess(
            "resume", "x", "--max-generations", "1", "--progress", "none", "--db", postgres_url
        )
        waited = time.monotonic() - started
        holder.rollback()
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 3, result.stderr
    assert len(lines) == 2, result.stderr
    assert lines[0].startswith("waiting: ") and "(the holder)" in lines[0], lines[0]
    assert "waiting up to 4 s" in lines[0] and "SIGSTOP" in lines[0], lines[0]
    assert lines[1].startswith("error: ") and "stayed locked by another session for 4 s" in lines[1]
    assert "give the same command again" in lines[1], lines[1]
    assert 3.5 < waited < 30, waited
    again = dxnn_inprocess(
        "resume", "x", "--max-generations", "1", "--progress", "none", "--db", postgres_url
    )
    assert again.returncode == 0, again.stderr
    assert "waiting" not in again.stderr


@pytest.mark.postgres
@pytest.mark.parametrize(
    "command",
    [
        ("list",),
        ("status", "x"),
        ("sql", "SELECT count(*) FROM population"),
        ("sql", "lineage", "-p", "population=x", "-p", "serial=0"),
    ],
    ids=["list", "status", "sql", "sql-ready-query"],
)
def test_a_reader_behind_an_exclusive_lock_says_so_and_gives_up(
    postgres_url, dxnn_inprocess, monkeypatch, command
):
    """Reading commands wait as writers do: behind a table another session locked ACCESS
    EXCLUSIVE (a migration, a LOCK TABLE, a VACUUM FULL) they used to wait silently without
    limit."""
    made = dxnn_inprocess("init", "xor", "--name", "x", "--seed", "1", "--db", postgres_url)
    assert made.returncode == 0, made.stderr
    monkeypatch.setattr(store_module.engines, "LOCK_WAIT_S", 3.0)
    monkeypatch.setattr(store_module.engines, "LOCK_NOTICE_S", 1.0)
    plain = postgres_url.replace("postgresql+psycopg://", "postgresql://")
    with psycopg.connect(plain, application_name="the holder") as holder:
        holder.execute("LOCK TABLE population, agent IN ACCESS EXCLUSIVE MODE")
        started = time.monotonic()
        result = dxnn_inprocess(*command, "--db", postgres_url)
        waited = time.monotonic() - started
        holder.rollback()
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 3, (result.stdout, result.stderr)
    assert len(lines) == 2, result.stderr
    assert lines[0].startswith("waiting: ") and "(the holder)" in lines[0], lines[0]
    assert "waiting up to 3 s" in lines[0], lines[0]
    assert lines[1].startswith("error: ") and "stayed locked by another session for 3 s" in lines[1]
    assert 2.5 < waited < 30, waited
    again = dxnn_inprocess(*command, "--db", postgres_url)
    assert again.returncode == 0, again.stderr
    assert "waiting" not in again.stderr


def test_a_held_sqlite_write_lock_is_named_within_seconds(sqlite_url, dxnn_inprocess, monkeypatch):
    import sqlite3

    made = dxnn_inprocess("init", "xor", "--name", "x", "--seed", "1", "--db", sqlite_url)
    assert made.returncode == 0, made.stderr
    monkeypatch.setattr(store_module.engines, "SQLITE_BUSY_TIMEOUT_MS", 2500)
    monkeypatch.setattr(store_module.engines, "LOCK_NOTICE_S", 0.5)
    holder = sqlite3.connect(sqlite_url.removeprefix("sqlite:///"), isolation_level=None)
    holder.execute("BEGIN IMMEDIATE")
    try:
        result = dxnn_inprocess("init", "xor", "--name", "y", "--db", sqlite_url)
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 3, result.stderr
    assert len(lines) == 2 and lines[0].startswith("waiting: "), result.stderr
    assert "locked by another process" in lines[0] and "up to 2.5 s" in lines[0], lines[0]
    assert "stayed locked by another process" in lines[1], lines[1]
    assert dxnn_inprocess("init", "xor", "--name", "y", "--db", sqlite_url).returncode == 0
