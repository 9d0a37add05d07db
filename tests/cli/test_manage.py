"""`dxnn delete` and `dxnn rename` on SQLite and PostgreSQL: every row of the population goes, in
one transaction, and every other row of the database stays exactly as it was."""

from __future__ import annotations

import io
import sys

import pytest
from sqlalchemy import select

from dxnn_db.config import resolve
from dxnn_db.evolution import lease as lease_module
from dxnn_db.evolution.initialize import new_population
from dxnn_db.evolution.lease import Lease
from dxnn_db.evolution.runs import make_driver
from dxnn_db.models import Population
from dxnn_db.models.base import Base


def _make(store, scape: str, name: str, sets: list[str]) -> None:
    config = resolve(scape, sets=sets)
    new_population(store, scape, config, name=name, seed=5)
    make_driver(store, name).run()


@pytest.fixture
def three(store):
    """A finished generational xor run, a steady-state Flatland run (lives, dead pool, world
    statistics and checkpoints), and a second xor run."""
    small = ["population_size=4", "max_generations=3"]
    _make(store, "xor", "keep-a", small)
    _make(store, "xor", "gone", small)
    flatland = ["population_size=3", "scape.world={max_age = 300}", "max_evaluations=150"]
    _make(store, "flatland-food", "world", flatland)
    return store


def _dump(store) -> dict[str, set[tuple]]:
    """Every row of every dxnn table, as text (JSON, floats and timestamps alike)."""
    with store.read() as session:
        connection = session.connection()
        return {
            table.name: {
                tuple(repr(value) for value in row) for row in connection.execute(select(table))
            }
            for table in Base.metadata.sorted_tables
        }


def _owned(store, name: str) -> dict[str, set[tuple]]:
    """The rows that belong to population `name`, found from the schema alone: by population_id,
    agent_id or core_id (whichever the table has), or the population row itself."""
    with store.read() as session:
        connection = session.connection()
        population = session.scalars(select(Population).where(Population.name == name)).one()
        tables = {t.name: t for t in Base.metadata.sorted_tables}
        agents = set(
            connection.execute(
                select(tables["agent"].c.id).where(tables["agent"].c.population_id == population.id)
            ).scalars()
        )
        cores = set(
            connection.execute(
                select(tables["core"].c.id).where(tables["core"].c.agent_id.in_(agents))
            ).scalars()
        )
        owned = {}
        for table in Base.metadata.sorted_tables:
            columns = table.c
            if table.name == "population":
                where = columns.id == population.id
            elif table.name in ("agent", "core") or "population_id" in columns:
                where = (
                    columns.population_id == population.id
                    if "population_id" in columns
                    else columns.agent_id.in_(agents)
                )
            elif "agent_id" in columns:
                where = columns.agent_id.in_(agents)
            else:
                assert "core_id" in columns, table.name  # every table is reached by one of these
                where = columns.core_id.in_(cores)
            owned[table.name] = {
                tuple(repr(value) for value in row)
                for row in connection.execute(select(table).where(where))
            }
        return owned


def test_delete_removes_every_row_of_the_population_and_no_other(three, dxnn_inprocess):
    store = three
    url = store.engine.url.render_as_string(hide_password=False)
    left = ["keep-a", "gone", "world"]
    for victim in ("gone", "world"):  # a generational run, then a steady-state one
        before, owned = _dump(store), _owned(store, victim)
        assert owned["agent"] and owned["core"] and owned["neuron"] and owned["tuning"]
        if victim == "world":
            assert owned["life"] and owned["dead_pool"] and owned["world_checkpoint"]
            assert owned["world_stat"]
        result = dxnn_inprocess("delete", victim, "--yes", "--db", url)
        assert result.returncode == 0, result.stderr
        assert result.stdout.startswith(f"deleted population {victim}: ")
        after = _dump(store)
        for table, rows in before.items():
            assert after[table] == rows - owned[table], table  # nothing else changed at all
        reported = result.stdout.split(": ")[1].split(" rows")[0].replace(",", "")
        assert sum(len(rows) for rows in owned.values()) == int(reported)
        checked = dxnn_inprocess("db", "check", "--db", url)
        assert checked.returncode == 0 and "invariants hold" in checked.stdout, checked.stdout
        if store.backend == "sqlite":
            with store.read() as session:
                foreign = session.connection().exec_driver_sql("PRAGMA foreign_key_check")
                assert foreign.all() == []
        left.remove(victim)
        assert [r["name"] for r in _listing(dxnn_inprocess, url)] == left


def _listing(dxnn_inprocess, url):
    import json

    return json.loads(dxnn_inprocess("list", "--format", "json", "--db", url).stdout)


def test_delete_asks_first_and_a_no_changes_nothing(sqlite_store, dxnn_inprocess, monkeypatch):
    _make(sqlite_store, "xor", "asked", ["population_size=3", "max_generations=1"])
    url = sqlite_store.engine.url.render_as_string()
    before = _dump(sqlite_store)
    monkeypatch.setattr(sys, "stdin", io.StringIO("n\n"))
    declined = dxnn_inprocess("delete", "asked", "--db", url)
    assert declined.returncode == 1 and "delete population asked (3 agents" in declined.stderr
    assert declined.stderr.endswith("asked not deleted\n")
    assert _dump(sqlite_store) == before
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))  # no answer at all: the same
    unanswered = dxnn_inprocess("delete", "asked", "--db", url)
    assert unanswered.returncode == 1 and "asked not deleted" in unanswered.stderr
    assert _dump(sqlite_store) == before
    monkeypatch.setattr(sys, "stdin", io.StringIO("y\n"))
    accepted = dxnn_inprocess("delete", "asked", "--db", url)
    assert accepted.returncode == 0 and "deleted population asked" in accepted.stdout
    assert _listing(dxnn_inprocess, url) == []


def test_a_running_population_is_neither_deleted_nor_renamed(store, dxnn_inprocess):
    _make(store, "xor", "busy", ["population_size=3", "max_generations=1"])
    url = store.engine.url.render_as_string(hide_password=False)
    with store.read() as session:
        population_id = session.scalar(select(Population.id).where(Population.name == "busy"))
    lease = Lease(store, population_id, "busy")
    lease.acquire()  # a live process (this one) holds the run
    # ... without renewing it: the heartbeat's renewal would change the very row compared
    lease_module._heartbeat.remove(lease)
    try:
        before = _dump(store)
        for arguments in (["delete", "busy", "--yes"], ["rename", "busy", "idle"]):
            result = dxnn_inprocess(*arguments, "--db", url)
            assert result.returncode == 2, result
            assert result.stderr.count("\n") == 1 and "is running (pid" in result.stderr
            assert "Traceback" not in result.stderr
        assert _dump(store) == before
    finally:
        lease.release()
    assert dxnn_inprocess("delete", "busy", "--yes", "--db", url).returncode == 0


def test_rename_keeps_every_row_and_refuses_a_taken_name(store, dxnn_inprocess):
    small = ["population_size=3", "max_generations=2"]
    _make(store, "xor", "old", small)
    _make(store, "xor", "other", small)
    url = store.engine.url.render_as_string(hide_password=False)
    before = _dump(store)
    for new, problem in (("other", "already exists"), ("a/b", "invalid population name")):
        refused = dxnn_inprocess("rename", "old", new, "--db", url)
        assert refused.returncode == 2 and problem in refused.stderr, refused
        assert refused.stderr.count("\n") == 1
    missing = dxnn_inprocess("rename", "nobody", "x", "--db", url)
    assert missing.returncode == 2 and "no population named 'nobody'" in missing.stderr
    assert _dump(store) == before
    renamed = dxnn_inprocess("rename", "old", "new", "--db", url)
    assert renamed.returncode == 0 and renamed.stdout == "renamed population old to new\n"
    after = _dump(store)
    for table in before:
        if table != "population":
            assert after[table] == before[table], table
    assert [r["name"] for r in _listing(dxnn_inprocess, url)] == ["new", "other"]
    shown = dxnn_inprocess("show", "new", "--db", url)
    assert shown.returncode == 0 and shown.stdout.startswith("agent new/")
    assert dxnn_inprocess("db", "check", "--db", url).returncode == 0


@pytest.mark.postgres
def test_delete_takes_the_populations_queue_jobs_and_no_others(postgres_url, dxnn_inprocess):
    from sqlalchemy import text

    from dxnn_db.evolution.queue import QUEUE, run_key, tune_key
    from dxnn_db.store import open_store

    store = open_store(postgres_url)
    try:
        small = ["population_size=3", "max_generations=1"]
        _make(store, "xor", "queued", small)
        _make(store, "xor", "neighbour", small)
        with store.read() as session:
            ids = dict(session.execute(select(Population.name, Population.id)).all())
        insert = text(
            "INSERT INTO dxnn_queue.procrastinate_jobs (queue_name, task_name, lock, args, status)"
            " VALUES (:q, 'tune', :lock, '{}', :status) RETURNING id"
        )
        queue_path = text("SET LOCAL search_path TO dxnn_queue, public")  # its triggers' tables
        with store.transaction() as session:
            connection = session.connection()
            connection.execute(queue_path)
            for name, status in (
                ("queued", "succeeded"),
                ("queued", "todo"),
                ("neighbour", "todo"),
            ):
                connection.execute(
                    insert, {"q": QUEUE, "lock": tune_key(ids[name], 1, 0, 0), "status": status}
                )
            connection.execute(
                insert, {"q": QUEUE, "lock": run_key(ids["queued"]), "status": "succeeded"}
            )

        def jobs():
            with store.read() as session:
                return session.execute(
                    text("SELECT lock, status FROM dxnn_queue.procrastinate_jobs ORDER BY id")
                ).all()

        result = dxnn_inprocess("delete", "queued", "--yes", "--db", postgres_url)
        assert result.returncode == 0 and "3 procrastinate_jobs" in result.stdout, result
        assert jobs() == [(tune_key(ids["neighbour"], 1, 0, 0), "todo")]
        with store.transaction() as session:  # a worker has taken the neighbour's job
            session.execute(queue_path)
            session.execute(text("UPDATE dxnn_queue.procrastinate_jobs SET status = 'doing'"))
        before = _dump(store)
        refused = dxnn_inprocess("delete", "neighbour", "--yes", "--db", postgres_url)
        assert refused.returncode == 2 and "1 job(s) running" in refused.stderr, refused
        assert _dump(store) == before and len(jobs()) == 1
    finally:
        store.dispose()
