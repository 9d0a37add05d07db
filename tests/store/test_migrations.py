"""Schema versions: new databases at head, older and unknown revisions refused, no model drift."""

from __future__ import annotations

import multiprocessing

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect, text

from dxnn_db.errors import SchemaError, UserError
from dxnn_db.models import Base
from dxnn_db.store import (
    SCHEMA_HEAD,
    SCHEMA_TABLES,
    VERSION_TABLE,
    Store,
    alembic_config,
    open_store,
)


def _set_revision(store: Store, revision: str) -> None:
    with store.engine.begin() as connection:
        connection.execute(text(f"UPDATE {VERSION_TABLE} SET version_num = :r"), {"r": revision})


def test_schema_head_constant_is_the_newest_migration():
    from alembic.script import ScriptDirectory

    assert ScriptDirectory.from_config(alembic_config()).get_current_head() == SCHEMA_HEAD


def test_the_stores_table_names_are_the_models_tables():
    """store.py names the tables itself (it sits below the models): a new table is named there."""
    assert set(Base.metadata.tables) == SCHEMA_TABLES


def test_the_stores_view_names_are_the_migrations_views(store):
    """`dxnn sql`'s reader on PostgreSQL may read these and the tables only (sql_reader.py)."""
    from dxnn_db.analysis.ready import VIEWS
    from dxnn_db.store.schema import SCHEMA_VIEWS

    assert set(VIEWS) == SCHEMA_VIEWS == set(inspect(store.engine).get_view_names())


def test_new_database_is_created_at_head(store):
    assert store.revision() == SCHEMA_HEAD
    tables = set(inspect(store.engine).get_table_names())
    assert set(Base.metadata.tables) <= tables
    assert VERSION_TABLE in tables


def test_models_and_migrations_do_not_drift(store):
    with store.engine.connect() as connection:
        context = MigrationContext.configure(
            connection, opts={"version_table": VERSION_TABLE, "compare_type": True}
        )
        assert compare_metadata(context, Base.metadata) == []


def test_older_revision_is_refused_with_the_upgrade_command(db_url):
    store = open_store(db_url)
    store.downgrade("0001")
    with pytest.raises(SchemaError, match=r"older than this dxnn_db .*run `dxnn db upgrade --db"):
        open_store(db_url)
    before, after = store.upgrade()
    assert (before, after) == ("0001", SCHEMA_HEAD)
    open_store(db_url).dispose()
    store.dispose()


def test_unknown_revision_is_refused(db_url):
    store = open_store(db_url)
    _set_revision(store, "ffffffffffff")
    with pytest.raises(SchemaError, match="unknown to this dxnn_db .*newer dxnn_db"):
        open_store(db_url)
    with pytest.raises(SchemaError, match="unknown to this dxnn_db"):
        store.upgrade()
    store.dispose()


def test_cli_refuses_old_and_new_schemas_in_one_line(dxnn, sqlite_url):
    store = open_store(sqlite_url)
    store.downgrade("0001")
    result = dxnn("db", "check", "--db", sqlite_url)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "dxnn db upgrade" in result.stderr
    current = dxnn("db", "current", "--db", sqlite_url)
    assert current.returncode == 0 and "not current" in current.stdout
    assert dxnn("db", "upgrade", "--db", sqlite_url).returncode == 0
    _set_revision(store, "0099")
    result = dxnn("db", "check", "--db", sqlite_url)
    assert result.returncode == 2 and "unknown to this dxnn_db" in result.stderr
    assert "Traceback" not in result.stderr
    store.dispose()


def test_upgrade_and_downgrade_round_trip(db_url):
    store = open_store(db_url)
    store.downgrade("base")
    assert store.revision() is None
    assert not set(Base.metadata.tables) & set(inspect(store.engine).get_table_names())
    store.upgrade()
    assert store.revision() == SCHEMA_HEAD
    with store.engine.connect() as connection:
        context = MigrationContext.configure(
            connection, opts={"version_table": VERSION_TABLE, "compare_type": True}
        )
        assert compare_metadata(context, Base.metadata) == []
    store.dispose()


def test_foreign_tables_are_left_alone_but_dxnn_tables_without_a_version_are_refused(db_url):
    store = Store(db_url)
    with store.engine.begin() as connection:
        connection.execute(text("CREATE TABLE someone_elses (x INTEGER)"))
    if store.backend == "sqlite":  # another program's file: refused, left as it is
        store.dispose()
        with pytest.raises(UserError, match="another program, not dxnn's"):
            open_store(db_url)
        return
    open_store(db_url).dispose()  # a server database is shared: creates ours beside it
    with store.engine.begin() as connection:
        connection.execute(text(f"DROP TABLE {VERSION_TABLE}"))
    with pytest.raises(SchemaError, match="not made by dxnn_db"):
        open_store(db_url)
    store.dispose()


def _open(url: str, barrier) -> str:
    barrier.wait()
    store = open_store(url)
    revision = store.revision()
    store.dispose()
    return revision


def test_many_processes_creating_one_new_database(db_url):
    context = multiprocessing.get_context("spawn")
    with context.Manager() as manager:
        barrier = manager.Barrier(4)
        with context.Pool(4) as pool:
            revisions = pool.starmap(_open, [(db_url, barrier)] * 4)
    assert revisions == [SCHEMA_HEAD] * 4


def test_a_database_with_data_written_at_0001_upgrades_to_head_row_for_row(db_url, tmp_path):
    """Rows of a real run, written into a database at revision 0001 with 0001's columns, come
    through the upgrade unchanged; columns added later are NULL; the database is then in use."""
    from sqlalchemy import MetaData, select

    from dxnn_db.analysis.check import check
    from dxnn_db.config import resolve
    from dxnn_db.evolution.generational import GenerationalDriver
    from dxnn_db.evolution.initialize import new_population
    from dxnn_db.models.convert import load_genotype

    source = open_store(f"sqlite:///{tmp_path / 'source.sqlite'}")
    name, _ = new_population(source, "xor", resolve("xor", sets=["max_generations=6"]), seed=4)
    GenerationalDriver(source, name).run()

    target = open_store(db_url)
    target.downgrade("0001")
    old = MetaData()
    old.reflect(target.engine)  # the tables 0001 had
    tables = [t for t in Base.metadata.sorted_tables if t.name in old.tables]
    written: dict[str, list[tuple]] = {}
    with source.engine.connect() as read, target.engine.begin() as write:
        for table in tables:  # foreign-key order
            columns = [c.name for c in old.tables[table.name].columns]
            rows = read.execute(select(*(table.c[c] for c in columns)).order_by(table.c.id)).all()
            if rows:  # the model's column types (JSON NULL stays SQL NULL), 0001's columns only
                write.execute(table.insert(), [r._asdict() for r in rows])
            written[table.name] = [tuple(r) for r in rows]
        if target.backend == "postgresql":  # the copied ids: let new rows follow them
            for table in tables:
                write.execute(
                    text(
                        f"SELECT setval(pg_get_serial_sequence('{table.name}', 'id'), "
                        f"(SELECT coalesce(max(id), 0) + 1 FROM {table.name}), false)"
                    )
                )
    assert sum(map(len, written.values())) > 100
    assert target.upgrade() == ("0001", SCHEMA_HEAD)
    with target.engine.connect() as connection:
        for table in tables:
            columns = [c.name for c in old.tables[table.name].columns]
            rows = connection.execute(
                select(*(table.c[c] for c in columns)).order_by(table.c.id)
            ).all()
            assert [tuple(r) for r in rows] == written[table.name], table.name
        assert (
            connection.execute(
                text("SELECT count(*) FROM tuning WHERE best_evaluation IS NOT NULL")
            ).scalar()
            == 0
        )
        assert connection.execute(text("SELECT count(*) FROM agent_overview")).scalar() == len(
            written["agent"]
        )
    store = open_store(db_url)
    with store.read() as session:
        assert check(session) == []
        assert len(load_genotype(session, 1).neurons) >= 1
    after, _ = new_population(store, "xor", resolve("xor", sets=["max_generations=2"]), seed=5)
    assert GenerationalDriver(store, after).run().outcome in ("solved", "max_generations")
    store.dispose()
    target.dispose()
    source.dispose()


def test_a_downgrade_below_0010_with_plastic_substrates_is_one_line(dxnn, sqlite_url):
    """0009's CHECKs cannot hold a plastic substrate: `dxnn db downgrade` refuses in one line,
    exit 2, and the database stays at head (tests/models/test_substrate_rows.py has the rest)."""
    from substrate_genotypes import add_agents, substrate_genotype, xor_population

    store = open_store(sqlite_url)
    with store.transaction() as session:
        population = xor_population(session, size=1)
        add_agents(
            session,
            population,
            [
                substrate_genotype("a", plasticity="iterative"),
                substrate_genotype("b", plasticity="abcn"),
            ],
        )
    store.dispose()
    refused = dxnn("db", "downgrade", "0009", "--yes", "--db", sqlite_url)
    assert refused.returncode == 2 and refused.stderr.count("\n") == 1, refused.stderr
    assert "cannot downgrade below 0010: 2 substrate core(s) have a recurrent" in refused.stderr
    current = dxnn("db", "current", "--db", sqlite_url)
    assert f"revision {SCHEMA_HEAD} (current)" in current.stdout


def test_the_views_of_0011_name_each_agents_core_kind_and_0010s_did_not(db_url):
    """A mixed population: each species, ancestor, generation and run says its core kind
    (migration 0011); a downgrade to 0010 makes 0005's views again, an upgrade 0011's."""
    from dxnn_db.config import resolve
    from dxnn_db.evolution.generational import GenerationalDriver
    from dxnn_db.evolution.initialize import new_population

    store = open_store(db_url)
    sets = ["population_size=6", "max_generations=3", 'core=["neural", "substrate"]']
    name, _ = new_population(store, "xor", resolve("xor", sets=sets), seed=8)
    GenerationalDriver(store, name).run()

    def rows(sql: str) -> list[tuple]:
        with store.engine.connect() as connection:
            return [tuple(r) for r in connection.execute(text(sql))]

    kind_of = dict(rows("SELECT agent_id, core_kind FROM agent_overview"))  # 0009's column
    assert set(kind_of.values()) == {"neural", "substrate"}
    species = rows("SELECT generation, fingerprint, core_kind FROM species_size")
    for _, fingerprint, kind in species:  # a substrate agent's fingerprint says so
        assert kind == ("substrate" if fingerprint.startswith("substrate ") else "neural")
    for generation, kind in rows("SELECT generation, core_kind FROM generation_diversity"):
        present = {k for g, _, k in species if g == generation}
        assert kind == (present.pop() if len(present) == 1 else "mixed"), generation
    line = rows(
        "SELECT l.depth, l.core_kind, a.id FROM champion_line l"
        " JOIN agent a ON a.population_id = l.population_id AND a.serial = l.serial"
    )
    assert line and all(kind == kind_of[agent] for _, kind, agent in line)
    champion_kind = next(kind for depth, kind, _ in line if depth == 0)
    summary = "SELECT core_kind, champion_core_kind FROM run_summary"
    assert rows(summary) == [("mixed", champion_kind)]

    store.downgrade("0010")
    for view in ("species_size", "generation_diversity", "champion_line", "run_summary"):
        with store.engine.connect() as connection:
            columns = list(connection.execute(text(f"SELECT * FROM {view}")).keys())
        assert "core_kind" not in columns and len(columns) > 5, view
    store.upgrade()
    assert rows(summary) == [("mixed", champion_kind)]
    store.dispose()
