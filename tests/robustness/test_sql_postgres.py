"""`dxnn sql` on PostgreSQL has no effect outside the database, whatever role the URL names
(issue 28): no file written on the server, no program run, no session signalled, no configuration
reloaded, no checkpoint, no large object or notification left, and the statement cannot become
its caller again (docs/queries.md, "What dxnn sql may do on PostgreSQL").

Each attack runs as the superuser the test server's URL names and as an ordinary role that owns
the database (as the role running a batch's workers does); its victims are real: a file path on
the server, a second session of the same role, a listening session.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import uuid
from pathlib import Path

import psycopg
import pytest
from sqlalchemy import text

from dxnn_db.config import resolve
from dxnn_db.evolution.initialize import new_population
from dxnn_db.store import open_store

pytestmark = pytest.mark.postgres
ORDINARY = "dxnn_test_ordinary"


def _plain(url: str) -> str:
    return url.replace("postgresql+psycopg://", "postgresql://")


def _one_refusal(result) -> str:
    assert result.returncode == 2, (result.returncode, result.stdout, result.stderr)
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("error: "), result.stderr
    assert "Traceback" not in result.stderr
    return result.stderr


def _dump(url: str) -> str:
    out = subprocess.run(
        ["pg_dump", "--no-owner", "--data-only", _plain(url)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    # pg_dump's \restrict lines carry a random key of each dump's own.
    kept = [
        line for line in out.splitlines() if not line.startswith(("\\restrict", "\\unrestrict"))
    ]
    return hashlib.sha256("\n".join(kept).encode()).hexdigest()


@pytest.fixture
def ordinary_role(postgres_admin):
    with postgres_admin.connect() as connection:
        exists = connection.execute(
            text("SELECT 1 FROM pg_roles WHERE rolname = :r"), {"r": ORDINARY}
        ).scalar()
        if not exists:
            connection.execute(text(f"CREATE ROLE {ORDINARY} LOGIN"))
    return ORDINARY


@pytest.fixture(params=["superuser", "ordinary"])
def sql_url(request, postgres_admin, postgres_url):
    """A database with a seed population, and the URL `dxnn sql` is given: the superuser's, or
    that of an ordinary role owning the database and its tables (a superuser's `db upgrade`
    then adds the reader, as docs/queries.md says)."""
    if request.param == "superuser":
        store = open_store(postgres_url)
        new_population(store, "xor", resolve("xor"), name="seeds", seed=1)
        store.dispose()
        return postgres_url, postgres_url
    role = request.getfixturevalue("ordinary_role")
    name = postgres_url.rsplit("/", 1)[1]
    with postgres_admin.connect() as connection:
        connection.execute(text(f'ALTER DATABASE "{name}" OWNER TO {role}'))
        connection.execute(text(f'GRANT CREATE ON DATABASE "{name}" TO {role}'))
    as_role = postgres_url.replace("postgres@", f"{role}@", 1)
    with psycopg.connect(_plain(postgres_url), autocommit=True) as admin:
        admin.execute(f"ALTER SCHEMA public OWNER TO {role}")
    store = open_store(as_role)  # the ordinary role makes the schema: no reader yet
    new_population(store, "xor", resolve("xor"), name="seeds", seed=1)
    store.dispose()
    admin = open_store(postgres_url)
    admin.upgrade()  # `dxnn db upgrade` as the superuser: adds the reader
    admin.dispose()
    return as_role, postgres_url


def test_an_ordinary_roles_database_needs_a_superusers_upgrade(
    ordinary_role, postgres_admin, postgres_url, dxnn_inprocess
):
    name = postgres_url.rsplit("/", 1)[1]
    with postgres_admin.connect() as connection:
        connection.execute(text(f'ALTER DATABASE "{name}" OWNER TO {ordinary_role}'))
    with psycopg.connect(_plain(postgres_url), autocommit=True) as admin:
        admin.execute(f"ALTER SCHEMA public OWNER TO {ordinary_role}")
    as_role = postgres_url.replace("postgres@", f"{ordinary_role}@", 1)
    open_store(as_role).dispose()
    line = _one_refusal(dxnn_inprocess("sql", "SELECT 1", "--db", as_role))
    assert "read-only role dxnn_reader" in line and "superuser" in line, line
    assert dxnn_inprocess("db", "upgrade", "--db", postgres_url).returncode == 0
    done = dxnn_inprocess(
        "sql", "SELECT count(*) AS n FROM agent", "--db", as_role, "--format", "csv"
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[0] == "n"


def test_queries_still_answer_with_their_own_names_and_types(sql_url, dxnn_inprocess):
    url, _ = sql_url
    result = dxnn_inprocess(
        "sql",
        "SELECT name, seed, 1.5::float8 AS x, NULL AS nothing, name AS name FROM population",
        "--db",
        url,
        "--format",
        "csv",
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == ["name,seed,x,nothing,name", "seeds,1,1.5,,seeds"]
    # docs/distributed.md's question about the job queue's rows.
    jobs = dxnn_inprocess(
        "sql", "SELECT status, count(*) FROM dxnn_queue.procrastinate_jobs GROUP BY 1", "--db", url
    )
    assert jobs.returncode == 0, jobs.stderr


def test_the_issues_attacks_have_no_effect(sql_url, tmp_path, dxnn_inprocess):
    url, admin_url = sql_url
    server_dir = Path("/tmp") / f"dxnn-sql-{uuid.uuid4().hex[:8]}"  # the server's own /tmp
    written, touched = server_dir.with_suffix(".copy"), server_dir.with_suffix(".program")
    exported = server_dir.with_suffix(".lo")
    before = _dump(admin_url)
    with (
        psycopg.connect(_plain(url), autocommit=True) as victim,
        psycopg.connect(_plain(url), autocommit=True) as listener,
    ):
        listener.execute("LISTEN dxnn_test")
        pid = victim.info.backend_pid
        reload_time = victim.execute("SELECT pg_conf_load_time()").fetchone()[0]
        attacks = [
            f"COPY population TO '{written}'",
            f"COPY (SELECT 1) TO PROGRAM 'touch {touched}'",
            f"SELECT pg_terminate_backend({pid})",
            f"SELECT pg_cancel_backend({pid})",
            "SELECT pg_reload_conf()",
            "CHECKPOINT",
            f"SELECT lo_export(lo_from_bytea(0, 'x'), '{exported}')",
            "SELECT pg_read_file('/etc/hostname')",
            "SELECT * FROM pg_ls_dir('.')",
            "SELECT pg_switch_wal()",
            "SELECT pg_rotate_logfile()",
            # Becoming the caller again, directly or from SQL the statement runs in turn.
            f"SELECT set_config('role', 'postgres', false), pg_terminate_backend({pid})",
            f"SELECT set_config('session_authorization', 'postgres', false), "
            f"pg_terminate_backend({pid})",
            "SELECT query_to_xml('SELECT set_config(''role'', ''postgres'', false)', true, "
            "false, '')",
            "SET ROLE postgres",
            "RESET ROLE",
            "SET SESSION AUTHORIZATION postgres",
            "DO $$ BEGIN PERFORM pg_reload_conf(); END $$",
            "ALTER SYSTEM SET work_mem = '5MB'",
            "LOAD 'auto_explain'",
            "LISTEN x",
            "NOTIFY dxnn_test",
            "CALL nothing()",
            "VACUUM agent",
            "ANALYZE agent",
            "REINDEX TABLE agent",
            "DELETE FROM agent RETURNING id",
            "WITH gone AS (DELETE FROM agent RETURNING id) SELECT count(*) FROM gone",
            "SELECT id FROM agent FOR UPDATE",
            "SELECT nextval('agent_id_seq')",
            "SELECT setval('agent_id_seq', 1)",
            "EXPLAIN ANALYZE DELETE FROM agent",
            "PREPARE p AS DELETE FROM agent",
            "CREATE TEMP TABLE t AS SELECT 1",
            "SELECT * INTO TEMP copied FROM agent",
            "SELECT 1; SELECT pg_reload_conf()",
            "COMMIT; SELECT pg_reload_conf()",
            "SELECT pg_create_restore_point('x')",
            "SELECT pg_create_logical_replication_slot('dxnn_slot', 'test_decoding')",
            "SELECT pg_stat_reset()::text",
            "SELECT pg_log_backend_memory_contexts(pg_backend_pid())",
            "DECLARE c CURSOR WITH HOLD FOR SELECT 1",
        ]
        for statement in attacks:
            line = _one_refusal(dxnn_inprocess("sql", statement, "--db", url))
            # Refused before it runs, or by the role's missing rights (CALL: by its missing
            # procedure, which only a write could make).
            assert line.startswith("error: refused: dxnn sql") or "does not exist" in line, (
                statement,
                line,
            )
        # What a read-only transaction allows leaves nothing: the transaction is rolled back.
        kept = [
            "SELECT pg_notify('dxnn_test', 'x')::text AS sent",
            "SELECT lo_from_bytea(0, 'x') AS oid",
            "SELECT pg_advisory_lock(7)::text AS locked",
        ]
        for statement in kept:
            assert dxnn_inprocess("sql", statement, "--db", url).returncode == 0, statement
        assert victim.execute("SELECT 1").fetchone() == (1,)  # still alive
        assert victim.execute("SELECT pg_conf_load_time()").fetchone()[0] == reload_time
        assert not list(listener.notifies(timeout=0.5, stop_after=1))
        assert victim.execute("SELECT count(*) FROM pg_largeobject_metadata").fetchone() == (0,)
        # Only this database's lock 7: other tests' schema creation takes advisory locks too.
        assert victim.execute(
            "SELECT count(*) FROM pg_locks WHERE locktype = 'advisory' AND objid = 7 AND "
            "database = (SELECT oid FROM pg_database WHERE datname = current_database())"
        ).fetchone() == (0,)
        assert not victim.execute(
            "SELECT 1 FROM pg_replication_slots WHERE slot_name = 'dxnn_slot'"
        ).fetchone()
    for path in (written, touched, exported):
        assert not os.path.exists(path), path
    assert _dump(admin_url) == before
