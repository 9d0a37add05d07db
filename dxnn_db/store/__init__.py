"""The database connection: URL resolution, engine set-up, transactions and the schema version.

This module is the face (`Store`, `open_store`); its rooms: urls.py (which database, parsed),
engines.py (SQLite and PostgreSQL set-up), schema.py (the schema version), faults.py (faults of
the machine as one line).

Transactions are short and explicit (`Store.transaction()`), as in Optuna's RDB storage. A new
database is created at the head revision; a database at any other revision is refused with a line
that names the command to run, never migrated silently. Opening a database at head reads the
version table with one query: Alembic is imported only to create or migrate a schema.

A store is opened for one of three uses (`READ`, `WRITE`, `CREATE`; cli/common.py says which
command is which): only `CREATE` makes a database that does not exist; `READ` opens SQLite
read-only, so a reading command changes nothing and works on a read-only file or filesystem. Faults
of the machine (a read-only or full disk, a server gone away) become one line each
(`fault_of`, docs/reliability.md).
"""

from __future__ import annotations

import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from sqlalchemy import Insert, Table, insert, select, text
from sqlalchemy.engine import Connection
from sqlalchemy.exc import DBAPIError
from sqlalchemy.orm import Session, sessionmaker

from ..errors import FaultError, SchemaError, UserError
from .engines import (
    CREATE,
    READ,
    SQLITE_PAGE_BYTES,
    WAL_FOLD_PAGES,
    WRITE,
    _unwritable,
    _wal,
    make_engine,
    read_only_connection,
    wal_fold_pages,
)
from .faults import _SQLITE_CORRUPT, _first_line, _sqlite_code, damaged, damaged_json, fault_of
from .schema import (
    _SCHEMA_LOCK_KEY,
    SCHEMA_HEAD,
    SCHEMA_TABLES,
    VERSION_TABLE,
    _our_tables_exist,
    alembic_config,
    current_revision,
    known_revisions,
    migrations_dir,
)
from .urls import DEFAULT_URL, ENV_VAR, _masked, parse_url, resolve_url, sqlite_path

__all__ = [
    "CREATE",
    "DEFAULT_URL",
    "ENV_VAR",
    "READ",
    "SCHEMA_HEAD",
    "SCHEMA_TABLES",
    "VERSION_TABLE",
    "WRITE",
    "Store",
    "alembic_config",
    "current_revision",
    "damaged",
    "damaged_json",
    "fault_of",
    "known_revisions",
    "migrations_dir",
    "open_store",
    "parse_url",
    "pipelined",
    "pipelined_insert",
    "read_only_connection",
    "resolve_url",
]


class Store:
    """One database: an engine and its session factories."""

    def __init__(self, url: str | None = None, mode: str = CREATE):
        self.url = resolve_url(url)
        self.mode = mode
        self._made_file = False  # check_connection: did connecting create the SQLite file?
        self.engine = make_engine(self.url, mode)
        self._write = sessionmaker(self.engine, expire_on_commit=False)
        # Reads begin DEFERRED on SQLite: they never wait for, or block, a writer.
        self.reader = self.engine.execution_options(sqlite_begin="DEFERRED")
        self._read = sessionmaker(self.reader, expire_on_commit=False)

    @property
    def backend(self) -> str:
        return self.engine.dialect.name

    @property
    def display_url(self) -> str:
        return _masked(self.engine.url.difference_update_query(["connect_timeout"]))

    @contextmanager
    def transaction(self) -> Iterator[Session]:
        """A write transaction: committed when the block ends, rolled back if it raises."""
        with self._write() as session, session.begin():
            yield session

    @contextmanager
    def read(self) -> Iterator[Session]:
        """A read-only transaction (never takes SQLite's write lock)."""
        with self._read() as session, session.begin():
            yield session

    @property
    def path(self) -> Path | None:
        """The SQLite file (None on PostgreSQL)."""
        return sqlite_path(self.engine.url) if self.backend == "sqlite" else None

    def check_connection(self) -> None:
        """Connect once, so a bad or unreachable URL fails here with one clear line; a database
        that this store's mode may not create, or may not write, is refused before any work."""
        path = self.path
        if path is not None:
            self._made_file = not path.exists()  # connecting creates it (CREATE only)
            if self.mode != CREATE and self._made_file:
                raise UserError(
                    f"cannot open SQLite database {path}: there is no such file (only run, init, "
                    "import, bench and db upgrade create a database): check the path, --db or "
                    f"$DXNN_DB, or create it with `dxnn db upgrade --db {self.display_url}` or by "
                    "`dxnn run`"
                )
            if not self._made_file:
                # Before the first connection, which (as a writer's) switches the file to WAL.
                self._refuse_a_foreign_file(path)
            reason = None if self.mode == READ else _unwritable(path)
            if reason is not None:
                raise FaultError(
                    f"cannot write SQLite database {path}: {reason}; nothing was changed. Make "
                    "it writable, or copy it somewhere writable; reading commands (list, status, "
                    "show, export, sql) work on it as it is"
                )
        try:
            with self.reader.connect() as connection:
                connection.exec_driver_sql("SELECT 1")
        except DBAPIError as err:
            detail = str(err.orig).strip().splitlines()[0] if err.orig else str(err)
            if _sqlite_code(err) == _SQLITE_CORRUPT:
                raise damaged(path, detail) from None
            if self.backend == "sqlite":
                hint = (
                    "is it a dxnn database?"
                    if self.mode == READ
                    else "does its directory exist, and is it writable?"
                )
                raise UserError(
                    f"cannot open SQLite database {self.display_url}: {detail} ({hint})"
                ) from None
            raise UserError(
                f"cannot connect to {self.display_url}: {detail} "
                "(check host, port, user, password and database name, and that the server runs)"
            ) from None
        if path is not None and self.mode != READ and not self._made_file:
            # Before anything writes: a write into a damaged file may spread the damage.
            problem = self.damage()
            if problem is not None:
                raise damaged(path, problem)
            self._fold_a_left_wal(path)

    def _fold_a_left_wal(self, path: Path) -> None:
        """On a small disk, a WAL larger than the disk lets SQLite keep (one a disk-full fault
        left behind, its last commits inside) is folded into the main file and cut to nothing
        before this command writes, giving its space back: otherwise the log only grows, and the
        disk fills again however much space was freed. Where the disk has room nothing is done
        (SQLite folds it at its own pace, never waiting for other processes)."""
        wal = _wal(path)
        pages = wal_fold_pages(path)
        if pages >= WAL_FOLD_PAGES or not wal.is_file():
            return
        if wal.stat().st_size <= pages * SQLITE_PAGE_BYTES:
            return
        try:
            with self.engine.connect() as connection:
                connection.exec_driver_sql("PRAGMA wal_checkpoint(TRUNCATE)")
        except DBAPIError as err:
            fault = fault_of(err, self)
            if fault is None:
                raise
            raise fault from None

    def damage(self) -> str | None:
        """What SQLite's `PRAGMA quick_check` finds wrong with the file (its first problem), or
        None when it is sound (and on PostgreSQL). It reads every page: about 6 ms per MB."""
        if self.backend != "sqlite":
            return None
        try:
            with self.reader.connect() as connection:
                answer = connection.exec_driver_sql("PRAGMA quick_check(1)").scalar()
        except DBAPIError as err:
            if _sqlite_code(err) != _SQLITE_CORRUPT:
                raise
            return _first_line(err.orig)
        if answer == "ok":
            return None
        lines = [line for line in str(answer).splitlines() if not line.startswith("***")]
        return "; ".join(lines) or str(answer)

    # --- schema -----------------------------------------------------------------------------

    def ensure_schema(self) -> None:
        """Create a new database at head (CREATE only); refuse one at any other revision."""
        with self.reader.begin() as connection:  # the common case takes no write lock
            revision = current_revision(connection)
        if revision is None and self.mode != CREATE:
            raise UserError(
                f"{self.display_url} holds no dxnn database (no {VERSION_TABLE} table): check "
                f"the URL, or create one with `dxnn db upgrade --db {self.display_url}` or by "
                "`dxnn run`"
            )
        if revision is None:
            created = self._made_file and self._empty_file()
            try:
                with self.engine.begin() as connection:
                    self._lock_schema(connection)
                    revision = current_revision(connection)  # another process may have made it
                    if revision is None:
                        if _our_tables_exist(connection):
                            raise SchemaError(
                                f"database {self.display_url} has dxnn tables but no "
                                f"{VERSION_TABLE} table: it was not made by dxnn_db; use an "
                                "empty database"
                            )
                        self._upgrade(connection, "head")
                        self._install_reader(connection)
                        return
            except DBAPIError:
                # e.g. a full disk: leave no empty file behind, as before (but never one another
                # process has filled meanwhile)
                if created and self._empty_file():
                    self._remove_empty_file()
                raise
        head = SCHEMA_HEAD
        if revision == head:
            return
        if revision in known_revisions():
            raise SchemaError(
                f"database schema is at revision {revision}, older than this dxnn_db "
                f"({head}): run `dxnn db upgrade --db {self.display_url}` (back it up first)"
            )
        raise SchemaError(
            f"database schema revision {revision} is unknown to this dxnn_db (head {head}): "
            "it was written by a newer dxnn_db; upgrade dxnn_db (pip install -U dxnn_db)"
        )

    def upgrade(self, revision: str = "head") -> tuple[str | None, str | None]:
        """Migrate to `revision`; returns (before, after)."""
        with self.engine.begin() as connection:
            self._lock_schema(connection)
            before = current_revision(connection)
            if before is not None and before not in known_revisions():
                raise SchemaError(
                    f"database schema revision {before} is unknown to this dxnn_db: it was "
                    "written by a newer dxnn_db; upgrade dxnn_db instead"
                )
            self._upgrade(connection, revision)
            after = current_revision(connection)
            if after == SCHEMA_HEAD:
                # A database an ordinary role made lacks `dxnn sql`'s reader (migration 0008),
                # one set up by an earlier dxnn_db granted it too much: a superuser's upgrade
                # adds it or narrows it, even at head.
                self._install_reader(connection)
            return before, after

    def _install_reader(self, connection: Connection) -> None:
        """`dxnn sql`'s read-only role on PostgreSQL, granted the tables and views of the schema
        as it now is (the migrations after 0008 made some); a superuser's only, else nothing."""
        if self.backend == "postgresql":
            from .. import sql_reader as reader

            reader.install(connection)

    def downgrade(self, revision: str) -> tuple[str | None, str | None]:
        from alembic import command

        with self.engine.begin() as connection:
            self._lock_schema(connection)
            before = current_revision(connection)
            command.downgrade(alembic_config(connection), revision)
            return before, current_revision(connection)

    def _refuse_a_foreign_file(self, path: Path) -> None:
        """A SQLite file of another program (tables, and no dxnn version table) is refused before
        anything touches it: dxnn's tables go only into a new or empty database. Read through a
        read-only connection of its own; a file SQLite cannot read is for connecting to say."""
        try:
            connection = read_only_connection(path)
        except (sqlite3.Error, FaultError):
            return
        try:
            names = [
                row[0]
                for row in connection.execute(
                    "SELECT name FROM sqlite_master WHERE type IN ('table', 'view') ORDER BY name"
                )
            ]
        except sqlite3.Error:
            return
        finally:
            connection.close()
        if not names or VERSION_TABLE in names:
            return
        shown = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        raise UserError(
            f"{path} is a SQLite database of another program, not dxnn's (it has {shown}, and "
            f"no {VERSION_TABLE} table); nothing was changed: give a dxnn database, or a new file "
            "name (dxnn_db adds its tables only to a new or empty database)"
        )

    def _empty_file(self) -> bool:
        """A SQLite file without a single table: one this store has just made (or an empty one)."""
        with self.reader.begin() as connection:
            return connection.exec_driver_sql("SELECT count(*) FROM sqlite_master").scalar() == 0

    def _remove_empty_file(self) -> None:
        self.engine.dispose()
        path = self.path
        for leftover in (path, _wal(path), path.with_name(path.name + "-shm")):
            leftover.unlink(missing_ok=True)

    def revision(self) -> str | None:
        with self.reader.connect() as connection:
            return current_revision(connection)

    def _upgrade(self, connection: Connection, revision: str) -> None:
        from alembic import command

        command.upgrade(alembic_config(connection), revision)

    def _lock_schema(self, connection: Connection) -> None:
        # SQLite: the write transaction (BEGIN IMMEDIATE) already serialises processes.
        if self.backend == "postgresql":
            connection.execute(select(text(f"pg_advisory_xact_lock({_SCHEMA_LOCK_KEY})")))

    def dispose(self) -> None:
        self.engine.dispose()


def open_store(url: str | None = None, mode: str = CREATE) -> Store:
    """Open a database for use: connect, create it at head if new (CREATE), check its schema
    version."""
    store = Store(url, mode)
    store.check_connection()
    store.ensure_schema()
    return store


def pipelined_insert(table: Table) -> Insert:
    """An INSERT that returns nothing, not even the new row's id (which SQLAlchemy otherwise asks
    PostgreSQL for, and there is no answer to read inside a pipeline): the kind `pipelined`
    blocks hold."""
    return insert(table).inline()


@contextmanager
def pipelined(connection: Connection) -> Iterator[None]:
    """Writes whose results nobody reads (no RETURNING, no SELECT inside; INSERTs made by
    `pipelined_insert`), sent without waiting for each answer: on PostgreSQL in psycopg's
    pipeline mode, one round trip for the block instead of one a statement; elsewhere one after
    the other, as always. A statement that fails
    raises at the end of the block, as the SQLAlchemy error its own execution would have raised
    (the server gone invalidates the connection)."""
    if connection.dialect.name != "postgresql":
        yield
        return
    raw = connection.connection.driver_connection
    dbapi = connection.dialect.loaded_dbapi
    try:
        with raw.pipeline():
            yield
    except dbapi.Error as err:
        gone = connection.dialect.is_disconnect(err, raw, None)
        if gone:
            connection.invalidate(err)
        raise DBAPIError.instance(
            None, None, err, dbapi.Error, connection_invalidated=gone, dialect=connection.dialect
        ) from err
