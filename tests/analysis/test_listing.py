"""`dxnn list`'s rows read with sqlite3 alone (analysis/listing.quick_rows) are the rows the store
gives, and every case but the common one is left to the store."""

from __future__ import annotations

import os
import socket
import sqlite3
from datetime import timedelta

import pytest
from sqlalchemy import update

from dxnn_db.analysis.listing import quick_rows
from dxnn_db.analysis.status import population_rows
from dxnn_db.config import resolve
from dxnn_db.evolution.initialize import new_population
from dxnn_db.evolution.runs import make_driver
from dxnn_db.leasing import utcnow
from dxnn_db.models import Population
from dxnn_db.store import SCHEMA_HEAD, VERSION_TABLE, open_store
from dxnn_db.store_names import SCHEMA_HEAD as NAMED_HEAD


@pytest.fixture(scope="module")
def listed(tmp_path_factory):
    """A finished XOR run, an unstarted one held by this process, a predators-and-prey run."""
    path = tmp_path_factory.mktemp("listing") / "runs.sqlite"
    store = open_store(f"sqlite:///{path}")
    done, _ = new_population(store, "xor", resolve("xor", sets=["max_generations=3"]), seed=1)
    make_driver(store, done).run()
    held, _ = new_population(store, "xor", resolve("xor"), seed=2)
    small = ["population_size=3", "scape.world={max_age = 800}", "max_evaluations=600"]
    steady, _ = new_population(store, "flatland-predprey", resolve("flatland-predprey", sets=small))
    make_driver(store, steady).run()
    with store.transaction() as session:
        session.execute(
            update(Population)
            .where(Population.name == held)
            .values(
                lease_token="t",
                lease_host=socket.gethostname(),
                lease_pid=os.getpid(),
                lease_expires_at=utcnow() + timedelta(hours=1),
            )
        )
    yield store, path, {"done": done, "held": held, "steady": steady}
    store.dispose()


def _copy(path, to):
    """The database as it stands (its write-ahead log included: a file copy would miss it)."""
    with sqlite3.connect(path) as source, sqlite3.connect(to) as copy:
        source.backup(copy)
    return to


def _store_rows(store, name=None):
    with store.read() as session:
        return population_rows(session, name)


def test_the_fast_rows_are_the_stores(listed):
    store, path, names = listed
    fast = quick_rows(f"sqlite:///{path}")
    assert fast == _store_rows(store)
    by_name = {row["name"]: row for row in fast}
    assert by_name[names["done"]]["champion"] is not None
    assert by_name[names["done"]]["best_fitness"] is not None
    assert by_name[names["held"]]["running"] == f"pid {os.getpid()} on {socket.gethostname()}"
    assert by_name[names["done"]]["running"] is None
    species = [c["species"] for c in by_name[names["steady"]]["species_champions"]]
    assert species == ["prey", "predator"]
    assert quick_rows(str(path)) == fast  # a bare path is that file, as for the store


def test_a_bare_path_and_the_environment_name_the_same_file(listed, monkeypatch):
    store, path, _ = listed
    monkeypatch.setenv("DXNN_DB", f"sqlite:///{path}")
    assert quick_rows(None) == _store_rows(store)


def test_the_schema_head_is_named_once():
    assert SCHEMA_HEAD == NAMED_HEAD


@pytest.mark.parametrize(
    "case",
    ["postgresql", "query", "missing", "foreign", "not a database", "old schema", "damaged row"],
)
def test_every_other_case_is_left_to_the_store(listed, tmp_path, case):
    _, path, _ = listed
    copy = _copy(path, tmp_path / "copy.sqlite")
    url = f"sqlite:///{copy}"
    if case == "postgresql":
        url = "postgresql://nobody@127.0.0.1:1/none"
    elif case == "query":
        url += "?mode=ro"
    elif case == "missing":
        url = f"sqlite:///{tmp_path / 'none.sqlite'}"
    elif case == "foreign":
        copy.unlink()
        with sqlite3.connect(copy) as connection:
            connection.execute("CREATE TABLE notes (text TEXT)")
    elif case == "not a database":
        copy.write_bytes(b"not a database at all" * 100)
    elif case == "damaged row":  # the store names it (tests/robustness/test_damaged.py)
        with sqlite3.connect(copy) as connection:
            connection.execute("UPDATE population SET config = substr(config, 1, 30) || 'zz'")
    elif case == "old schema":
        with sqlite3.connect(copy) as connection:
            connection.execute(f"UPDATE {VERSION_TABLE} SET version_num = '0001'")
    assert quick_rows(url) is None


def test_the_named_population_alone(listed):
    store, _, names = listed
    assert len(_store_rows(store, names["held"])) == 1
    assert _store_rows(store, names["held"])[0]["name"] == names["held"]


def test_a_read_only_file_is_read(listed, tmp_path):
    store, path, _ = listed
    copy = _copy(path, tmp_path / "ro.sqlite")
    copy.chmod(0o444)
    try:
        rows = quick_rows(f"sqlite:///{copy}")
    finally:
        copy.chmod(0o644)
    assert rows == _store_rows(store)
