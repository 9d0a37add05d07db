"""`dxnn sql`: read-only on both back ends, one-line refusals, no new files, three formats.

The databases hold a seed population (`dxnn init`): the statements need rows, not a run.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import sqlite3
from pathlib import Path

import pytest
from sqlalchemy import func, select

from dxnn_db.analysis.ready import QUERIES, VIEWS
from dxnn_db.config import resolve
from dxnn_db.evolution.initialize import new_population
from dxnn_db.models import Agent
from dxnn_db.store import open_store

WRITES = [
    "DELETE FROM agent",
    "UPDATE agent SET fitness = 1",
    "INSERT INTO population (name) VALUES ('x')",
    "WITH doomed AS (SELECT id FROM agent) DELETE FROM agent WHERE id IN (SELECT id FROM doomed)",
    "DROP VIEW run_summary",
    "DROP TABLE synapse",
    "CREATE TABLE notes (x INTEGER)",
    "CREATE TEMP TABLE notes (x INTEGER)",
    "SELECT 1; DELETE FROM agent",
    "COMMIT; DELETE FROM agent",
]
SQLITE_ONLY_WRITES = [
    "ATTACH 'other.sqlite' AS other",  # would create the file
    "VACUUM INTO 'copy.sqlite'",  # likewise
    "PRAGMA user_version = 7",
    "PRAGMA query_only = OFF",
    "BEGIN IMMEDIATE",
]
POSTGRES_ONLY_WRITES = [
    "WITH gone AS (DELETE FROM agent RETURNING id) SELECT count(*) FROM gone",
    "SELECT nextval('agent_id_seq')",
]


@pytest.fixture
def seeded(db_url):
    store = open_store(db_url)
    name, _ = new_population(store, "xor", resolve("xor"), name="seeds", seed=1)
    yield store, db_url
    store.dispose()


def agent_count(store) -> int:
    with store.read() as session:
        return session.scalar(select(func.count(Agent.id)))


def one_error_line(result) -> str:
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("error: "), result.stderr
    assert "Traceback" not in result.stderr
    return result.stderr


def _backend_writes(url: str) -> list[str]:
    return WRITES + (SQLITE_ONLY_WRITES if url.startswith("sqlite") else POSTGRES_ONLY_WRITES)


def test_writes_are_refused_with_one_line_and_change_nothing(seeded, dxnn_inprocess):
    store, url = seeded
    before = agent_count(store)
    for statement in _backend_writes(url):
        line = one_error_line(dxnn_inprocess("sql", statement, "--db", url))
        assert line.startswith("error: refused: dxnn sql"), (statement, line)
    assert agent_count(store) == before
    still = dxnn_inprocess("sql", "SELECT population FROM run_summary", "--format=csv", "--db", url)
    assert still.stdout == "population\nseeds\n"  # the view that DROP VIEW named is still there


def _digest(path: Path) -> str | None:
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.exists() else None


def test_the_sqlite_file_and_its_wal_stay_byte_identical(sqlite_url, tmp_path, dxnn_inprocess):
    store = open_store(sqlite_url)
    new_population(store, "xor", resolve("xor"), name="seeds", seed=1)
    store.dispose()
    path = Path(sqlite_url.removeprefix("sqlite:///"))
    # A writer that stays connected keeps committed pages in the -wal (as a running population
    # does): the read-only connection must neither write them back nor change them.
    writer = sqlite3.connect(path, isolation_level=None)
    writer.execute("PRAGMA wal_autocheckpoint = 0")
    writer.execute("UPDATE population SET seed = seed + 1")
    wal = path.with_name(path.name + "-wal")
    assert wal.stat().st_size > 0
    files_before = sorted(p.name for p in tmp_path.iterdir())
    digests = (_digest(path), _digest(wal))
    for statement in [*_backend_writes(sqlite_url), "SELECT * FROM agent_overview"]:
        dxnn_inprocess("sql", statement, "--db", sqlite_url)
    assert (_digest(path), _digest(wal)) == digests
    assert sorted(p.name for p in tmp_path.iterdir()) == files_before  # no ATTACH/VACUUM target
    seen = dxnn_inprocess(
        "sql", "SELECT seed FROM population", "--db", sqlite_url, "--format", "csv"
    )
    assert seen.stdout == "seed\n2\n"  # it reads the committed state, -wal included
    writer.close()


def test_a_missing_sqlite_file_is_one_line_and_never_created(tmp_path, dxnn_inprocess):
    for missing in (tmp_path / "typo.sqlite", tmp_path / "no-such-dir" / "x.sqlite"):
        line = one_error_line(dxnn_inprocess("sql", "SELECT 1", "--db", f"sqlite:///{missing}"))
        assert "no SQLite database at" in line
        assert not missing.exists() and not missing.with_name(missing.name + "-wal").exists()
    assert list(tmp_path.iterdir()) == []


def test_a_file_that_is_not_a_dxnn_database_is_one_line(tmp_path, dxnn_inprocess):
    junk, empty = tmp_path / "junk.sqlite", tmp_path / "empty.sqlite"
    junk.write_bytes(b"not a database " * 20)
    empty.touch()
    line = one_error_line(dxnn_inprocess("sql", "SELECT 1", "--db", f"sqlite:///{junk}"))
    assert "cannot read" in line and "not a database" in line
    line = one_error_line(dxnn_inprocess("sql", "SELECT 1", "--db", f"sqlite:///{empty}"))
    assert "not a dxnn database" in line
    assert junk.read_bytes() == b"not a database " * 20 and empty.stat().st_size == 0


def test_a_database_at_an_older_schema_is_one_line_naming_the_upgrade(sqlite_url, dxnn_inprocess):
    store = open_store(sqlite_url)
    store.downgrade("0004")
    store.dispose()
    line = one_error_line(dxnn_inprocess("sql", "SELECT 1", "--db", sqlite_url))
    assert "dxnn db upgrade" in line


def test_sql_errors_are_one_line(seeded, dxnn_inprocess):
    _, url = seeded
    for statement, words in (
        ("SELEC serial FROM agent", "syntax error"),
        ("SELECT * FROM no_such_table", "no_such_table"),
    ):
        line = one_error_line(dxnn_inprocess("sql", statement, "--db", url))
        assert line.startswith("error: SQL error:") and words in line


def test_table_csv_and_json_give_the_same_rows(seeded, dxnn_inprocess):
    store, url = seeded
    statement = (
        "SELECT serial, neuron_count, fingerprint, fitness FROM agent_overview "
        "WHERE population = 'seeds' ORDER BY serial"
    )
    with store.read() as session:
        agents = session.scalars(select(Agent).order_by(Agent.serial)).all()
    expected = [[a.serial, a.neuron_count, a.fingerprint, None] for a in agents]

    as_json = json.loads(dxnn_inprocess("sql", statement, "--db", url, "--format", "json").stdout)
    assert [list(row.values()) for row in as_json] == expected
    assert list(as_json[0]) == ["serial", "neuron_count", "fingerprint", "fitness"]

    as_csv = list(
        csv.reader(
            io.StringIO(dxnn_inprocess("sql", statement, "--db", url, "--format", "csv").stdout)
        )
    )
    assert as_csv[0] == ["serial", "neuron_count", "fingerprint", "fitness"]
    assert as_csv[1:] == [[str(s), str(n), f, ""] for s, n, f, _ in expected]

    table = dxnn_inprocess("sql", statement, "--db", url).stdout.splitlines()
    assert table[0].split() == ["serial", "neuron_count", "fingerprint", "fitness"]
    assert len(table) == len(expected) + 2 and table[-1] == f"({len(expected)} rows)"
    assert table[1].split()[-1] == "NULL" and agents[0].fingerprint in table[1]


def test_numbers_stay_numbers_in_json(seeded, dxnn_inprocess):
    _, url = seeded  # PostgreSQL's AVG of integers is NUMERIC: JSON gets a number, not text
    result = dxnn_inprocess(
        "sql", "SELECT AVG(neuron_count) AS mean FROM agent", "--db", url, "--format", "json"
    )
    assert json.loads(result.stdout) == [{"mean": 1.0}]


def test_ready_queries_run_by_name_with_parameters(seeded, dxnn_inprocess):
    _, url = seeded
    result = dxnn_inprocess(
        "sql",
        "lineage",
        "-p",
        "population=seeds",
        "-p",
        "serial=3",
        "--db",
        url,
        "--format",
        "json",
    )
    assert result.returncode == 0, result.stderr
    (step,) = json.loads(result.stdout)
    assert (step["serial"], step["depth"], step["parent_serial"]) == (3, 0, None)
    line = one_error_line(dxnn_inprocess("sql", "lineage", "-p", "population=seeds", "--db", url))
    assert "-p population=… -p serial=…" in line
    line = one_error_line(dxnn_inprocess("sql", "SELECT 1", "-p", "x=1", "--db", url))
    assert "not one of" in line


def test_list_names_every_view_and_ready_query(dxnn_inprocess, tmp_path):
    # needs no database at all
    result = dxnn_inprocess("sql", "--list", "--db", f"sqlite:///{tmp_path / 'none.sqlite'}")
    assert result.returncode == 0
    lines = result.stdout.splitlines()
    for name, description in [*VIEWS.items(), *((q.name, q.description) for q in QUERIES.values())]:
        assert any(line.startswith(f"{name} ") and description in line for line in lines), name
    assert list(tmp_path.iterdir()) == []


def test_the_command_runs_as_a_user_would_run_it(seeded, dxnn):
    _, url = seeded  # the real console entry point, in a subprocess
    result = dxnn("sql", "DELETE FROM agent", "--db", url)
    assert result.returncode == 2 and result.stderr.startswith("error: refused")
    result = dxnn("sql", "SELECT COUNT(*) AS n FROM agent", "--db", url, "--format", "csv")
    assert result.returncode == 0 and result.stdout == "n\n10\n"
