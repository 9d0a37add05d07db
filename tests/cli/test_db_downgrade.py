"""`dxnn db downgrade REV` says what it drops (rows per table, values per column) and asks before
dropping data: --yes, or a yes on a terminal; without a terminal it is refused in one line."""

from __future__ import annotations

import sys

import pytest
from sqlalchemy import inspect, text
from terminal import on_a_terminal

from dxnn_db.analysis.downgrade import downgrade_loss
from dxnn_db.store import SCHEMA_HEAD, open_store


def _seeded(dxnn_inprocess, url: str) -> dict[str, int]:
    """A database at head with one xor seed population; its row count per table."""
    made = dxnn_inprocess("init", "xor", "--name", "p", "--seed", "1", "--db", url)
    assert made.returncode == 0, made.stderr
    return _rows(url)


def _rows(url: str) -> dict[str, int]:
    from dxnn_db.store import Store

    store = Store(url)  # not open_store: it would refuse a schema behind
    try:
        with store.engine.connect() as connection:
            return {
                table: connection.execute(text(f'SELECT count(*) FROM "{table}"')).scalar_one()
                for table in sorted(inspect(connection).get_table_names())
            }
    finally:
        store.dispose()


def _revision(url: str) -> str | None:
    from dxnn_db.store import Store

    store = Store(url)
    try:
        return store.revision()
    finally:
        store.dispose()


def test_the_dry_run_counts_what_a_downgrade_drops_and_changes_nothing(db_url, dxnn_inprocess):
    rows = _seeded(dxnn_inprocess, db_url)
    store = open_store(db_url)
    try:
        to_base = downgrade_loss(store, "base")
        to_0003 = downgrade_loss(store, "0003")
    finally:
        store.dispose()
    assert (to_base.before, to_base.after) == (SCHEMA_HEAD, None)
    assert to_base.tables["agent"] == rows["agent"] > 0
    assert to_base.tables["population"] == 1 and to_base.tables["neuron"] == rows["neuron"]
    assert to_0003.after == "0003"
    assert to_0003.columns["population.lease_epoch"] == 1  # 0004's column, one population
    assert "agent" not in to_0003.tables
    if db_url.startswith("postgresql"):  # the job queue's own schema goes at 0007 -> 0006
        assert any(table.startswith("dxnn_queue.") for table in to_base.tables)
    assert _rows(db_url) == rows and _revision(db_url) == SCHEMA_HEAD


def test_without_a_terminal_a_downgrade_that_drops_data_needs_yes(db_url, dxnn):
    # a subprocess whose stdin is not a terminal, as in a script or CI
    made = dxnn("init", "xor", "--name", "p", "--seed", "1", "--db", db_url)
    assert made.returncode == 0, made.stderr
    rows = _rows(db_url)
    refused = dxnn("db", "downgrade", "base", "--db", db_url)
    assert refused.returncode == 2, refused.stderr
    line = refused.stderr.strip()
    assert line.count("\n") == 0 and line.startswith("error: "), refused.stderr
    assert f"{rows['agent']:,} agent rows" in line and "1 population rows" in line
    assert "--yes" in line and "Traceback" not in refused.stderr
    assert _rows(db_url) == rows and _revision(db_url) == SCHEMA_HEAD


def test_with_yes_it_drops_says_what_and_the_schema_is_behind(sqlite_url, dxnn_inprocess):
    rows = _seeded(dxnn_inprocess, sqlite_url)
    done = dxnn_inprocess("db", "downgrade", "0003", "--yes", "--db", sqlite_url)
    assert done.returncode == 0, done.stderr
    assert f"downgraded {SCHEMA_HEAD} -> 0003" in done.stdout
    assert "the column population.lease_epoch (1 value)" in done.stdout
    assert "dxnn db upgrade" in done.stdout
    assert _revision(sqlite_url) == "0003"
    assert _rows(sqlite_url)["agent"] == rows["agent"]  # only what it said went
    check = dxnn_inprocess("db", "check", "--db", sqlite_url)
    assert check.returncode != 0 and "invariants hold" not in check.stdout
    again = dxnn_inprocess("db", "downgrade", "0003", "--db", sqlite_url)
    assert again.returncode == 0 and "already at revision 0003" in again.stdout


def _on_a_terminal(url: str, answer: str) -> tuple[int, str]:
    """`dxnn db downgrade base` with a pseudo-terminal as stdin/stdout/stderr, answering the
    question with `answer`; (exit status, everything it wrote)."""
    answered: list[bool] = []

    def answer_the_question(seen: bytes, _process, type_in) -> None:
        if not answered and b"Downgrade?" in seen:
            type_in(answer.encode() + b"\n")
            answered.append(True)

    return on_a_terminal(["db", "downgrade", "base", "--db", url], answer_the_question, 120)


@pytest.mark.skipif(sys.platform == "win32", reason="pseudo-terminals are POSIX")
def test_on_a_terminal_it_asks_and_a_no_changes_nothing(sqlite_url, dxnn_inprocess):
    rows = _seeded(dxnn_inprocess, sqlite_url)
    status, shown = _on_a_terminal(sqlite_url, "n")
    assert status == 1, shown
    assert f"{rows['agent']:,} agent rows" in shown and "not downgraded" in shown
    assert _rows(sqlite_url) == rows and _revision(sqlite_url) == SCHEMA_HEAD
    status, shown = _on_a_terminal(sqlite_url, "y")
    assert status == 0, shown
    assert f"downgraded {SCHEMA_HEAD} -> base" in shown
    assert "agent" not in _rows(sqlite_url)
