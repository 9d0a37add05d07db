"""The database connection: URL resolution, engine set-up, transactions and the schema version.

Transactions are short and explicit (`Store.transaction()`), as in Optuna's RDB storage. A new
database is created at the head revision; a database at any other revision is refused with a line
that names the command to run, never migrated silently. Opening a database at head reads the
version table with one query: Alembic is imported only to create or migrate a schema.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from sqlalchemy import Engine, create_engine, event, inspect, select, text
from sqlalchemy.engine import Connection, make_url
from sqlalchemy.engine.url import URL
from sqlalchemy.exc import ArgumentError, DBAPIError, NoSuchModuleError
from sqlalchemy.orm import Session, sessionmaker

from .errors import SchemaError, UserError

DEFAULT_URL = "sqlite:///dxnn.sqlite"
ENV_VAR = "DXNN_DB"
VERSION_TABLE = "dxnn_alembic_version"
# The newest migration in migrations/versions (tests/store/test_migrations.py checks it), so that
# opening a current database needs no Alembic.
SCHEMA_HEAD = "0007"
CONNECT_TIMEOUT_S = 5
SQLITE_BUSY_TIMEOUT_MS = 60_000
# Key of the PostgreSQL advisory lock that serialises schema creation between processes.
_SCHEMA_LOCK_KEY = 0x64786E6E  # "dxnn"
_URL_HINT = "expected e.g. sqlite:///dxnn.sqlite or postgresql://user:password@host:5432/dbname"


def resolve_url(url: str | None = None) -> str:
    """--db URL, else $DXNN_DB, else dxnn.sqlite in the working directory."""
    return url or os.environ.get(ENV_VAR) or DEFAULT_URL


def parse_url(url: str) -> URL:
    """Parse and normalise a database URL: plain PostgreSQL URLs get the psycopg 3 driver."""
    try:
        parsed = make_url(url)
    except ArgumentError:
        raise UserError(f"malformed database URL {url!r}: {_URL_HINT}") from None
    if parsed.drivername in ("postgresql", "postgres"):
        parsed = parsed.set(drivername="postgresql+psycopg")
    if parsed.get_backend_name() == "postgresql" and "connect_timeout" not in parsed.query:
        # An unreachable host must fail in seconds, not after the OS's TCP timeout.
        parsed = parsed.update_query_dict({"connect_timeout": str(CONNECT_TIMEOUT_S)})
    if parsed.get_backend_name() not in ("sqlite", "postgresql"):
        raise UserError(
            f"unsupported database {parsed.get_backend_name()!r} in URL {_masked(parsed)}: "
            "dxnn_db supports SQLite and PostgreSQL"
        )
    if parsed.get_backend_name() == "sqlite" and parsed.database in (None, "", ":memory:"):
        raise UserError(
            f"SQLite URL {url!r} names no file: an in-memory database would lose the run; "
            "use sqlite:///path/to/file.sqlite"
        )
    return parsed


def _masked(url: URL) -> str:
    return url.render_as_string(hide_password=True)


def make_engine(url: str) -> Engine:
    """An engine with the pragmas and timeouts this project relies on (DESIGN.md, "Traps")."""
    parsed = parse_url(url)
    try:
        if parsed.get_backend_name() == "sqlite":
            engine = create_engine(parsed)
            _configure_sqlite(engine)
        else:
            engine = create_engine(parsed, pool_pre_ping=True)
    except NoSuchModuleError:
        raise UserError(f"no driver for {_masked(parsed)}: {_URL_HINT}") from None
    except ModuleNotFoundError as err:
        raise UserError(
            f"the PostgreSQL driver is not installed ({err.name}): pip install 'dxnn_db[postgres]'"
        ) from None
    return engine


def _configure_sqlite(engine: Engine) -> None:
    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection, _record) -> None:
        # Take transaction control away from pysqlite so SAVEPOINT and transactional DDL work.
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        cursor.execute(f"PRAGMA busy_timeout = {SQLITE_BUSY_TIMEOUT_MS}")  # before WAL: it waits
        # Switching the journal mode needs the write lock; a file already in WAL mode stays there,
        # so only a new database pays that (and other readers never wait on a busy writer).
        if cursor.execute("PRAGMA journal_mode").fetchone()[0].lower() != "wal":
            cursor.execute("PRAGMA journal_mode = WAL")
        cursor.execute("PRAGMA foreign_keys = ON")
        cursor.execute("PRAGMA synchronous = NORMAL")  # safe with WAL; a crash loses no commit
        cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(connection: Connection) -> None:
        # A WAL read transaction that later writes fails at once with SQLITE_BUSY, whatever the
        # timeout, so writers take the write lock up front. Readers ask for DEFERRED.
        mode = connection.get_execution_options().get("sqlite_begin", "IMMEDIATE")
        connection.exec_driver_sql(f"BEGIN {mode}")


def migrations_dir() -> Path:
    """The Alembic environment: inside the installed package, else in the source tree."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "migrations", here.parent / "migrations"):
        if (candidate / "env.py").is_file():
            return candidate
    raise RuntimeError("dxnn_db's migrations/ folder is missing from this installation")


def alembic_config(connection: Connection | None = None):
    from alembic.config import Config

    config = Config()
    config.set_main_option("script_location", str(migrations_dir()))
    config.attributes["connection"] = connection
    return config


def known_revisions() -> set[str]:
    from alembic.script import ScriptDirectory

    return {
        script.revision for script in ScriptDirectory.from_config(alembic_config()).walk_revisions()
    }


def current_revision(connection: Connection) -> str | None:
    if not inspect(connection).has_table(VERSION_TABLE):
        return None
    return connection.execute(text(f"SELECT version_num FROM {VERSION_TABLE}")).scalar()


def _our_tables_exist(connection: Connection) -> bool:
    from .models import Base

    names = set(inspect(connection).get_table_names())
    return bool(names & set(Base.metadata.tables))


class Store:
    """One database: an engine and its session factories."""

    def __init__(self, url: str | None = None):
        self.url = resolve_url(url)
        self.engine = make_engine(self.url)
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

    def check_connection(self) -> None:
        """Connect once, so a bad or unreachable URL fails here with one clear line."""
        try:
            with self.reader.connect() as connection:
                connection.exec_driver_sql("SELECT 1")
        except DBAPIError as err:
            detail = str(err.orig).strip().splitlines()[0] if err.orig else str(err)
            if self.backend == "sqlite":
                raise UserError(
                    f"cannot open SQLite database {self.display_url}: {detail} "
                    "(does its directory exist, and is it writable?)"
                ) from None
            raise UserError(
                f"cannot connect to {self.display_url}: {detail} "
                "(check host, port, user, password and database name, and that the server runs)"
            ) from None

    # --- schema -----------------------------------------------------------------------------

    def ensure_schema(self) -> None:
        """Create a new database at head; refuse one at any other revision."""
        with self.reader.begin() as connection:  # the common case takes no write lock
            revision = current_revision(connection)
        if revision is None:
            with self.engine.begin() as connection:
                self._lock_schema(connection)
                revision = current_revision(connection)  # another process may have made it
                if revision is None:
                    if _our_tables_exist(connection):
                        raise SchemaError(
                            f"database {self.display_url} has dxnn tables but no "
                            f"{VERSION_TABLE} table: it was not made by dxnn_db; use an empty "
                            "database"
                        )
                    self._upgrade(connection, "head")
                    return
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
            return before, current_revision(connection)

    def downgrade(self, revision: str) -> tuple[str | None, str | None]:
        from alembic import command

        with self.engine.begin() as connection:
            self._lock_schema(connection)
            before = current_revision(connection)
            command.downgrade(alembic_config(connection), revision)
            return before, current_revision(connection)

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


def open_store(url: str | None = None) -> Store:
    """Open a database for use: connect, create it at head if new, check its schema version."""
    store = Store(url)
    store.check_connection()
    store.ensure_schema()
    return store
