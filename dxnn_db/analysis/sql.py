"""Read-only SQL on a dxnn database (`dxnn sql`): one query, no effect anywhere, never a new file.

Layers, so that no single mistake lets a statement write or act outside the database:

- SQLite: the file is opened through a `file:…?mode=ro` URI (SQLite itself refuses every write;
  `immutable=1` on a read-only filesystem, store.read_only_connection),
  with `PRAGMA query_only = ON`, and an authorizer that allows only reading: ATTACH (which would
  create a file, as would VACUUM INTO), transaction control and pragmas that set something are
  refused before they run. A missing file is an error, not a new empty database.
- PostgreSQL: a read-only transaction, always rolled back, in which the statement runs as the
  role `dxnn_reader` (migration 0008) through its function `dxnn_sql_rows`: that role holds only
  SELECT on dxnn's tables, the server runs the function's statement read-only (a query, nothing
  else) and forbids it to become the caller again. Its columns are first described (parsed, not
  run) so that the function's rows can be typed as the statement's own. docs/queries.md says
  exactly what this allows.

Both run exactly one statement. A refused statement and an SQL error are UserErrors (one line).
"""

from __future__ import annotations

import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sqlalchemy import Connection, create_engine, text
from sqlalchemy.exc import DBAPIError
from sqlalchemy.pool import NullPool

from .. import sql_reader as reader
from ..errors import FaultError, UserError
from ..store import (
    SCHEMA_HEAD,
    VERSION_TABLE,
    current_revision,
    engines,
    parse_url,
    read_only_connection,
    resolve_url,
)
from ..store.engines import READ, postgres_options, postgres_wait_notice
from ..store.faults import NOT_UTF8, _sqlite_code, damaged, not_utf8
from ..store.urls import _masked

SQLITE_BUSY_TIMEOUT_MS = 10_000
# Pragmas that read something about a named table or index (their argument is a name).
READING_PRAGMAS = {
    "table_info",
    "table_xinfo",
    "table_list",
    "index_list",
    "index_info",
    "index_xinfo",
    "foreign_key_list",
}
# Pragmas that act even without a value: refused (wal_checkpoint on a read-only file is
# otherwise SQLite's "disk I/O error", which reads like a fault of the disk).
ACTING_PRAGMAS = {"wal_checkpoint", "optimize", "incremental_vacuum", "shrink_memory"}
_READING_ACTIONS = {
    sqlite3.SQLITE_SELECT,
    sqlite3.SQLITE_READ,
    sqlite3.SQLITE_FUNCTION,
    sqlite3.SQLITE_RECURSIVE,
}
# What the back ends say when they refuse: SQLite's messages (mode=ro, the authorizer), and
# PostgreSQL's for SQLSTATE 25006 (read_only_sql_transaction) and for a prepared statement that
# holds more than one command.
_WRITE_REFUSALS = ("readonly database", "not authorized", "authorization denied", "read-only")
_SECOND_STATEMENT = ("one statement at a time", "multiple commands")
# PostgreSQL's refusals of what the role and the function do not allow (migration 0008).
_READER_REFUSALS = (
    "is not allowed in a non-volatile function",  # not a plain query (DELETE … RETURNING, EXPLAIN)
    "does not return tuples",  # COPY, CHECKPOINT, SET …
    "permission denied",  # a function or table dxnn_reader may not use
    "must be a superuser",
    "must be superuser",
    "must be a member of the role",
    "within security-definer function",  # set_config('role', …)
)
READER_DOCS = 'docs/queries.md, "What dxnn sql may do on PostgreSQL"'


@dataclass(frozen=True)
class Result:
    columns: list[str]
    rows: list[tuple[Any, ...]]


def _authorize(action: int, first: str | None, second: str | None, *_: Any) -> int:
    if action in _READING_ACTIONS:
        return sqlite3.SQLITE_OK
    if action == sqlite3.SQLITE_PRAGMA and (first or "").lower() in ACTING_PRAGMAS:
        return sqlite3.SQLITE_DENY
    if action == sqlite3.SQLITE_PRAGMA and (second is None or first in READING_PRAGMAS):
        return sqlite3.SQLITE_OK  # `PRAGMA name` reads; `PRAGMA name = value` sets
    return sqlite3.SQLITE_DENY


def _sqlite_engine(database: str):
    path = Path(database).expanduser()
    if not path.is_file():
        raise UserError(
            f"no SQLite database at {path}: dxnn sql reads existing databases only "
            "(check the path, or --db / $DXNN_DB)"
        )

    def connect() -> sqlite3.Connection:
        connection = read_only_connection(path)  # mode=ro; immutable on a read-only filesystem
        connection.isolation_level = None
        connection.execute(f"PRAGMA busy_timeout = {SQLITE_BUSY_TIMEOUT_MS}")
        connection.execute("PRAGMA query_only = ON")
        return connection

    return create_engine("sqlite://", creator=connect, poolclass=NullPool)


@contextmanager
def read_only(url: str | None) -> Iterator[Connection]:
    """A connection to an existing dxnn database at the current schema that cannot write."""
    parsed = parse_url(resolve_url(url))
    shown = parsed.difference_update_query(["connect_timeout"]).render_as_string(hide_password=True)
    sqlite = parsed.get_backend_name() == "sqlite"
    if sqlite:
        engine = _sqlite_engine(parsed.database)
    else:
        engine = create_engine(  # read-only, and a lock waited for LOCK_WAIT_S at most
            parsed, poolclass=NullPool, connect_args={"options": postgres_options(READ)}
        )
        postgres_wait_notice(engine).watch_statements(engine)  # `waiting:` after LOCK_NOTICE_S
    try:
        try:
            connection = engine.connect()
        except DBAPIError as err:
            raise UserError(f"cannot open {shown}: {_first_line(err.orig or err)}") from None
        with connection:
            try:
                if not sqlite:
                    connection.exec_driver_sql("SET TRANSACTION READ ONLY")
                _check_schema(connection, shown)
            except DBAPIError as err:  # e.g. a file that is not an SQLite database
                if sqlite and _sqlite_code(err) == sqlite3.SQLITE_CORRUPT:  # but was one
                    path = Path(parsed.database).expanduser()
                    raise damaged(path, _first_line(err.orig)) from None
                raise UserError(f"cannot read {shown}: {_first_line(err.orig or err)}") from None
            if sqlite:  # after the schema check, which reads pragmas with arguments
                connection.connection.driver_connection.set_authorizer(_authorize)
            yield connection
    finally:
        engine.dispose()


def _not_granted() -> UserError:
    return UserError(
        f"dxnn sql on PostgreSQL runs statements through {reader.FUNCTION}, which only the "
        "owner of this database's tables may call: they (or a superuser) may let this role, "
        f"with `GRANT EXECUTE ON FUNCTION {reader.FUNCTION}(text) TO ROLE`; see {READER_DOCS}"
    )


def _check_schema(connection: Connection, shown: str) -> None:
    revision = _revision(connection)
    if revision is None:
        raise UserError(f"{shown} is not a dxnn database (it has no dxnn tables)")
    if revision != SCHEMA_HEAD:
        raise UserError(
            f"database schema is at revision {revision}, this dxnn_db expects {SCHEMA_HEAD}: "
            f"run `dxnn db upgrade --db {shown}` (back it up first)"
        )


def _revision(connection: Connection) -> str | None:
    """The schema's revision; on PostgreSQL, for a role that may only call dxnn sql's function
    (granted it, and no table), read through it."""
    if connection.dialect.name == "sqlite" or connection.exec_driver_sql(
        f"SELECT has_table_privilege(to_regclass('{VERSION_TABLE}'), 'SELECT') "
        f"WHERE to_regclass('{VERSION_TABLE}') IS NOT NULL"
    ).scalar() in (True, None):
        return current_revision(connection)
    allowed = reader.may_call(connection)
    if allowed is False:
        raise _not_granted()
    return reader.revision(connection) if allowed else current_revision(connection)


def _first_line(error: BaseException) -> str:
    return (str(error).strip().splitlines() or [type(error).__name__])[0]


def _explain(error: BaseException | str) -> str:
    """One line: a refused statement, or an SQL error."""
    detail = error if isinstance(error, str) else _first_line(error)
    if any(marker in detail for marker in _SECOND_STATEMENT):
        return f"refused: dxnn sql runs one statement at a time ({detail})"
    if any(marker in detail for marker in _WRITE_REFUSALS):
        return f"refused: dxnn sql only reads; this statement would change something ({detail})"
    if any(marker in detail for marker in _READER_REFUSALS):
        return (
            f"refused: dxnn sql runs one query as the read-only role {reader.ROLE}, and this "
            f"statement would do more ({detail}); see {READER_DOCS}"
        )
    return f"SQL error: {detail}"


def _damaged_file(
    err: Exception, connection: Connection, database: str | None
) -> FaultError | None:
    """A statement that met a damaged SQLite file (a malformed b-tree, a page that is not the
    database's, text that is not UTF-8): a fault of the machine, the one line every command
    gives (store.damaged), not an SQL error. The file was a database when opened: its schema was
    read."""
    if not isinstance(err, sqlite3.Error):
        return None
    detail = _first_line(err)
    path = Path(database).expanduser() if database else None
    if NOT_UTF8 in detail:
        return not_utf8(None, connection, path)
    if getattr(err, "sqlite_errorcode", 0) & 0xFF in (
        sqlite3.SQLITE_CORRUPT,
        sqlite3.SQLITE_NOTADB,
    ):
        return damaged(path, detail)
    return None


LOCK_NOT_AVAILABLE = "55P03"  # PostgreSQL's SQLSTATE when lock_timeout has passed


def _locked(connection: Connection, detail: str) -> FaultError:
    """The one line when another session held a lock the statement needed for LOCK_WAIT_S, as
    the store's commands say it (store.faults)."""
    where = _masked(connection.engine.url) if connection is not None else "the database"
    return FaultError(
        f"{where} stayed locked by another session for {engines.LOCK_WAIT_S:g} s ({detail}); "
        "nothing was changed: when that process is done (a process stopped with SIGSTOP or "
        "Ctrl-Z keeps its locks: continue or end it), give the same command again"
    )


def _rows(cursor) -> Result:
    if cursor.description is None:  # a statement without a result (e.g. an empty one)
        return Result([], [])
    return Result([column[0] for column in cursor.description], [tuple(r) for r in cursor])


def run_sql(url: str | None, statement: str) -> Result:
    """Run one read-only statement and return its columns and rows."""
    if not statement.strip():
        raise UserError('no SQL given: dxnn sql "SELECT …" (or `dxnn sql --list`)')
    with read_only(url) as connection:
        raw = connection.connection.driver_connection
        cursor = raw.cursor()
        try:
            if connection.dialect.name == "sqlite":
                cursor.execute(statement)
                return _rows(cursor)
            with postgres_wait_notice(connection.engine).watching(raw):
                return _postgres_rows(connection, raw, cursor, statement)
        except Exception as err:  # the driver's own error classes (sqlite3, psycopg)
            if not _is_driver_error(err):
                raise
            damage = _damaged_file(err, connection, parse_url(resolve_url(url)).database)
            if damage is not None:
                raise damage from None
            if getattr(err, "sqlstate", None) == LOCK_NOT_AVAILABLE:
                raise _locked(connection, _first_line(err)) from None
            raise UserError(_explain(err)) from None
        finally:
            cursor.close()


def _postgres_rows(connection: Connection, raw, cursor, statement: str) -> Result:
    """The statement's rows, run as dxnn_reader inside a read-only transaction that is then
    rolled back (so that even what a read-only transaction allows, a NOTIFY or a large object,
    leaves nothing)."""
    if not reader.installed(connection):
        raise UserError(
            f"dxnn sql on PostgreSQL runs statements as the read-only role {reader.ROLE}, which "
            f"this database lacks (or which has more rights than reading): upgrade it as a "
            f"superuser (`dxnn db upgrade`), or see {READER_DOCS}"
        )
    if not reader.may_call(connection):
        raise _not_granted()
    widened = reader.widened(connection)
    if widened is not None:
        raise UserError(
            f"this database's set-up of dxnn sql lets more than dxnn's rows through ({widened}): "
            f"a superuser's `dxnn db upgrade` narrows it; see {READER_DOCS}"
        )
    names, types = _describe(connection, raw, cursor, statement)
    if not names:
        raise UserError(
            f"refused: dxnn sql runs one query (SELECT, WITH …, VALUES, TABLE) as the read-only "
            f"role {reader.ROLE}; this statement returns no rows: it would change something or "
            f"act outside the database; see {READER_DOCS}"
        )
    for name, kind in zip(names, types, strict=True):
        if kind == "void":  # the function's rows cannot hold a column of no type
            raise UserError(
                f"SQL error: column {name!r} is of type void (a function that returns nothing): "
                f"select it cast, e.g. {name}(…)::text"
            )
    columns = ", ".join(f"c{i} {kind}" for i, kind in enumerate(types))
    # The statement is a parameter of the function, never part of this query's text.
    cursor.execute(
        f"SELECT * FROM {reader.FUNCTION}(%s) AS r({columns})", (statement,), prepare=False
    )
    rows = [tuple(r) for r in cursor]
    raw.rollback()
    return Result(names, rows)


def _describe(connection: Connection, raw, cursor, statement: str) -> tuple[list[str], list[str]]:
    """The statement's column names and SQL types, from the server's parse of it (nothing is
    run: the protocol's Parse and Describe; a prepared statement holds one command only)."""
    pgconn = raw.pgconn
    encoding = raw.info.encoding
    from psycopg import pq

    result = pgconn.prepare(b"", statement.encode(encoding))  # parsing locks the tables it names
    if result.status != pq.ExecStatus.COMMAND_OK:
        if result.error_field(pq.DiagnosticField.SQLSTATE) == LOCK_NOT_AVAILABLE.encode():
            raise _locked(connection, _message(result, encoding))
        raise UserError(_explain(_message(result, encoding)))
    result = pgconn.describe_prepared(b"")
    if result.status != pq.ExecStatus.COMMAND_OK:
        raise UserError(_explain(_message(result, encoding)))
    names = [result.fname(i).decode(encoding) for i in range(result.nfields)]
    if not names:
        return [], []
    cursor.execute(
        "SELECT format_type(t.oid, t.mod) FROM unnest(%s::oid[], %s::int[]) WITH ORDINALITY "
        "AS t(oid, mod, n) ORDER BY t.n",
        (
            [result.ftype(i) for i in range(result.nfields)],
            [result.fmod(i) for i in range(result.nfields)],
        ),
        prepare=False,
    )
    return names, [row[0] for row in cursor]


def _message(result, encoding: str) -> str:
    text_ = (result.error_message or b"").decode(encoding, "replace")
    detail = (text_.strip().splitlines() or ["the server refused the statement"])[0]
    return detail.removeprefix("ERROR:").strip()


def _is_driver_error(err: Exception) -> bool:
    if isinstance(err, sqlite3.Error):
        return True
    try:
        import psycopg
    except ImportError:
        return False
    return isinstance(err, psycopg.Error)


def run_ready_query(url: str | None, name: str, values: dict[str, Any]) -> Result:
    """Run a ready query (analysis/ready.py) with its parameters, read-only."""
    from .ready import bind, ready_query

    query = ready_query(name)
    parameters = bind(query, values)
    with read_only(url) as connection:
        try:
            result = connection.execute(text(query.sql), parameters)
        except DBAPIError as err:
            if getattr(err.orig, "sqlstate", None) == LOCK_NOT_AVAILABLE:
                raise _locked(connection, _first_line(err.orig)) from None
            raise UserError(_explain(err.orig or err)) from None
        return Result(list(result.keys()), [tuple(row) for row in result])
