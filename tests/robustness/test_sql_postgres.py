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


NOBODY = "dxnn_test_nobody"
# What dxnn_db set up before the grants were narrowed: every table of the schema, and those made
# later, for the reader; the function callable by every role (PostgreSQL's default).
OLD_GRANTS = """
GRANT SELECT ON ALL TABLES IN SCHEMA public TO dxnn_reader;
ALTER DEFAULT PRIVILEGES IN SCHEMA public GRANT SELECT ON TABLES TO dxnn_reader;
GRANT EXECUTE ON FUNCTION dxnn_sql_rows(text) TO PUBLIC;
"""


@pytest.fixture
def nobody_url(postgres_admin, postgres_url):
    """The URL of a login role with no rights of its own in the database (CONNECT, as every
    role has by default), beside a table that is not dxnn's."""
    with postgres_admin.connect() as connection:
        if not connection.execute(
            text("SELECT 1 FROM pg_roles WHERE rolname = :r"), {"r": NOBODY}
        ).scalar():
            connection.execute(text(f"CREATE ROLE {NOBODY} LOGIN"))
    store = open_store(postgres_url)
    new_population(store, "xor", resolve("xor"), name="seeds", seed=1)
    store.dispose()
    with psycopg.connect(_plain(postgres_url), autocommit=True) as admin:
        admin.execute("CREATE TABLE not_dxnns (secret text)")
        admin.execute("INSERT INTO not_dxnns VALUES ('hunter2')")
    return postgres_url.replace("postgres@", f"{NOBODY}@", 1)


def _through_the_function(url: str, statement: str) -> str:
    """What a role gets calling dxnn_sql_rows itself, as anyone may try."""
    with psycopg.connect(_plain(url), autocommit=True) as connection:
        try:
            rows = connection.execute(
                "SELECT * FROM dxnn_sql_rows(%s) AS r(c text)", (statement,)
            ).fetchall()
        except psycopg.errors.InsufficientPrivilege as err:
            return f"denied: {err}"
    return str(rows)


def test_only_the_tables_owner_reads_through_the_function_and_only_dxnns_rows(
    nobody_url, postgres_url, dxnn_inprocess
):
    # Before the fix any role that could connect read every table, dxnn's or not, through it.
    answer = _through_the_function(nobody_url, "SELECT count(*)::text FROM agent")
    assert answer.startswith("denied: permission denied for function dxnn_sql_rows"), answer
    line = _one_refusal(dxnn_inprocess("sql", "SELECT count(*) FROM agent", "--db", nobody_url))
    assert "GRANT EXECUTE ON FUNCTION dxnn_sql_rows(text) TO" in line, line
    # The owner (here the superuser) reads dxnn's rows, never another table of the schema.
    owner = dxnn_inprocess("sql", "SELECT count(*) AS n FROM agent", "--db", postgres_url)
    assert owner.returncode == 0, owner.stderr
    line = _one_refusal(dxnn_inprocess("sql", "SELECT * FROM not_dxnns", "--db", postgres_url))
    assert "permission denied for table not_dxnns" in line and "hunter2" not in line, line
    # Let another role, as docs/queries.md says: it reads dxnn's rows, and only those.
    with psycopg.connect(_plain(postgres_url), autocommit=True) as admin:
        admin.execute(f"GRANT EXECUTE ON FUNCTION dxnn_sql_rows(text) TO {NOBODY}")
    done = dxnn_inprocess(
        "sql", "SELECT count(*) AS n FROM agent", "--db", nobody_url, "--format", "csv"
    )
    assert done.returncode == 0 and done.stdout.splitlines()[0] == "n", done.stderr
    assert "hunter2" not in _through_the_function(nobody_url, "SELECT secret FROM not_dxnns")


def test_an_upgrade_narrows_the_grants_an_earlier_set_up_made(
    nobody_url, postgres_url, dxnn_inprocess
):
    with psycopg.connect(_plain(postgres_url), autocommit=True) as admin:
        admin.execute(OLD_GRANTS)
    assert "hunter2" in _through_the_function(nobody_url, "SELECT secret FROM not_dxnns")
    line = _one_refusal(dxnn_inprocess("sql", "SELECT 1", "--db", postgres_url))
    assert "every role may call dxnn_sql_rows" in line and "dxnn db upgrade" in line, line
    upgraded = dxnn_inprocess("db", "upgrade", "--db", postgres_url)
    assert upgraded.returncode == 0, upgraded.stderr
    answer = _through_the_function(nobody_url, "SELECT secret FROM not_dxnns")
    assert answer.startswith("denied: permission denied for function"), answer
    assert "hunter2" not in _through_the_function(postgres_url, "SELECT secret FROM not_dxnns")
    done = dxnn_inprocess("sql", "SELECT count(*) AS n FROM agent", "--db", postgres_url)
    assert done.returncode == 0, done.stderr
    # Nothing but the function's own grants is left to widen: the reader's default privileges
    # are gone too (a table the owner makes later is not the reader's).
    with psycopg.connect(_plain(postgres_url), autocommit=True) as admin:
        admin.execute("CREATE TABLE made_later (secret text)")
        admin.execute("INSERT INTO made_later VALUES ('hunter3')")
    assert "hunter3" not in _through_the_function(postgres_url, "SELECT secret FROM made_later")
