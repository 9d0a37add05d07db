"""The database connection: URL resolution, engine set-up, transactions and the schema version.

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

import errno
import json
import os
import sqlite3
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, Insert, Table, create_engine, event, insert, inspect, select, text
from sqlalchemy.engine import Connection, make_url
from sqlalchemy.engine.url import URL
from sqlalchemy.exc import ArgumentError, DBAPIError, DisconnectionError, NoSuchModuleError
from sqlalchemy.orm import Session, sessionmaker

from .errors import FaultError, SchemaError, UserError

DEFAULT_URL = "sqlite:///dxnn.sqlite"
ENV_VAR = "DXNN_DB"
VERSION_TABLE = "dxnn_alembic_version"
# The newest migration in migrations/versions (tests/store/test_migrations.py checks it), so that
# opening a current database needs no Alembic.
SCHEMA_HEAD = "0008"
CONNECT_TIMEOUT_S = 5
PING_AFTER_IDLE_S = 1.0  # a pooled connection idle this long is tested before use
SQLITE_BUSY_TIMEOUT_MS = 60_000
# PostgreSQL writers: the longest wait for a lock another session holds (lock_timeout), and when
# to say what they wait for.
LOCK_WAIT_S = 60.0
LOCK_NOTICE_S = 3.0
# SQLite's automatic checkpoint folds the WAL into the main file at this many pages (its default);
# on a small disk at fewer (wal_fold_pages), never below the minimum.
WAL_FOLD_PAGES, WAL_MIN_FOLD_PAGES = 1000, 16
SQLITE_PAGE_BYTES = 4096  # SQLite's default page size, which dxnn's files keep
# Key of the PostgreSQL advisory lock that serialises schema creation between processes.
_SCHEMA_LOCK_KEY = 0x64786E6E  # "dxnn"
_URL_HINT = "expected e.g. sqlite:///dxnn.sqlite or postgresql://user:password@host:5432/dbname"
# What a store is opened for: only CREATE makes a database (a SQLite file, or the schema in an
# empty PostgreSQL database); READ never writes (SQLite opens the file read-only).
READ, WRITE, CREATE = "read", "write", "create"


def resolve_url(url: str | None = None) -> str:
    """--db URL, else $DXNN_DB, else dxnn.sqlite in the working directory. A bare file path
    (no ':' anywhere, so no scheme) is that SQLite file, as `sqlite3 PATH` takes it."""
    given = url or os.environ.get(ENV_VAR) or DEFAULT_URL
    if ":" not in given:
        return f"sqlite:///{given}"  # an absolute path keeps its '/': sqlite:////abs/path
    return given


def parse_url(url: str) -> URL:
    """Parse and normalise a database URL: plain PostgreSQL URLs get the psycopg 3 driver."""
    try:
        parsed = make_url(url)
    except (ArgumentError, ValueError) as err:  # ValueError: a port that is not a number
        why = "" if isinstance(err, ArgumentError) else " (its host or port cannot be read)"
        shown = _hide_password(url)
        raise UserError(f"malformed database URL {shown!r}{why}: {_URL_HINT}") from None
    if parsed.port is not None and not 0 < parsed.port < 65536:
        shown = _hide_password(url)
        raise UserError(f"malformed database URL {shown!r} (its port must be 1-65535): {_URL_HINT}")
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


def _hide_password(url: str) -> str:
    """The URL as given, with a password (between `user:` and `@`) replaced by ***."""
    import re

    return re.sub(r"(://[^:/@]*:)[^@/]*@", r"\1***@", url)


def _masked(url: URL) -> str:
    return url.render_as_string(hide_password=True)


def make_engine(url: str, mode: str = CREATE) -> Engine:
    """An engine with the pragmas and timeouts this project relies on (DESIGN.md, "Traps");
    for READ, one that cannot write."""
    parsed = parse_url(url)
    try:
        if parsed.get_backend_name() == "sqlite":
            if mode == READ:
                path = sqlite_path(parsed)
                engine = create_engine(parsed, creator=lambda: read_only_connection(path))
            else:
                engine = create_engine(parsed)
            _configure_sqlite(engine, read_only=mode == READ)
        else:
            parsed, threshold = _prepare_threshold(parsed)
            # READ: the server refuses any write a reading command might attempt. Writers wait
            # for a row lock at most LOCK_WAIT_S, as SQLite's busy timeout (a holder stopped by
            # SIGSTOP keeps its locks), and say what they wait for after LOCK_NOTICE_S.
            options = (
                "-c default_transaction_read_only=on"
                if mode == READ
                else f"-c lock_timeout={int(LOCK_WAIT_S * 1000)}"
            )
            engine = create_engine(parsed, connect_args={"options": options})
            _configure_postgresql(engine, threshold)
            if mode != READ:
                _WaitNotice(lambda slow: _postgres_lock_waits(engine, slow)).watch_statements(
                    engine
                )
    except NoSuchModuleError:
        raise UserError(f"no driver for {_masked(parsed)}: {_URL_HINT}") from None
    except ModuleNotFoundError as err:
        raise UserError(
            f"the PostgreSQL driver is not installed ({err.name}): pip install 'dxnn_db[postgres]'"
        ) from None
    return engine


def _prepare_threshold(url: URL) -> tuple[URL, int | None]:
    """The URL without its `prepare_threshold` query parameter, and the value: psycopg prepares a
    statement at this execution (0: at once, the default here; `none`: never, e.g. behind a
    pooler that cannot keep prepared statements)."""
    given = url.query.get("prepare_threshold")
    if given is None:
        return url, 0
    url = url.difference_update_query(["prepare_threshold"])
    value = given[-1] if isinstance(given, tuple) else given
    if value.lower() == "none":
        return url, None
    if not value.isdigit():
        raise UserError(
            f"prepare_threshold={value!r} in the database URL: give a count of executions "
            "(0 prepares every statement at once) or none"
        )
    return url, int(value)


def _configure_postgresql(engine: Engine, threshold: int | None) -> None:
    _ping_when_idle(engine)

    @event.listens_for(engine, "connect")
    def _prepare(dbapi_connection, _record) -> None:
        # The loop repeats a few hundred statements: prepared once each on the server instead of
        # from their sixth execution (psycopg's default); about 8% of a dpb-nv batch's wall.
        dbapi_connection.prepare_threshold = threshold
        dbapi_connection.prepared_max = 500
        if threshold is not None:
            # And planned once: the loop's statements look rows up by key, so the plan does not
            # depend on the values; the server's default plans each of the first five executions
            # again (5-7% of a dpb-nv batch's wall).
            autocommit, dbapi_connection.autocommit = dbapi_connection.autocommit, True
            dbapi_connection.execute("SET plan_cache_mode = force_generic_plan")
            dbapi_connection.autocommit = autocommit


class _WaitNotice:
    """One line on stderr when a statement has waited LOCK_NOTICE_S for another process, saying
    what it waits for (`describe` of the slow DBAPI connections: the lines to print); the
    statement itself gives up at the back end's limit (SQLite's busy timeout, PostgreSQL's
    lock_timeout), a fault (fault_of). What a statement costs: two dictionary writes. A thread
    looks at them twice a second while statements run, and ends when none has for 10 s."""

    def __init__(self, describe: Callable[[list[Any]], list[str]]):
        self.describe = describe
        self.running: dict[Any, float] = {}  # DBAPI connection -> when its statement started
        self._told: set[tuple[int, float]] = set()
        self._thread: threading.Thread | None = None

    def watch_statements(self, engine: Engine) -> None:
        @event.listens_for(engine, "before_cursor_execute")
        def _started(connection, *_args) -> None:
            self.running[connection.connection.dbapi_connection] = time.monotonic()
            self.wake()

        @event.listens_for(engine, "after_cursor_execute")
        def _ended(connection, *_args) -> None:
            self.running.pop(connection.connection.dbapi_connection, None)

    def wake(self) -> None:
        if self._thread is None or not self._thread.is_alive():
            self._thread = threading.Thread(target=self._poll, name="dxnn-waits", daemon=True)
            self._thread.start()

    def _poll(self) -> None:
        import sys

        idle_since = time.monotonic()
        while True:
            time.sleep(min(0.5, LOCK_NOTICE_S / 2))
            now = time.monotonic()
            if self.running:
                idle_since = now
            elif now - idle_since > 10:  # no statement for a while: the next one starts anew
                return
            slow = [
                (raw, started)
                for raw, started in list(self.running.items())
                if now - started >= LOCK_NOTICE_S and (id(raw), started) not in self._told
            ]
            if not slow:
                continue
            self._told.update((id(raw), started) for raw, started in slow)
            with suppress(Exception):  # a notice must never break the command
                for line in self.describe([raw for raw, _ in slow]):
                    print(line, file=sys.stderr, flush=True)


def _postgres_lock_waits(engine: Engine, slow: list[Any]) -> list[str]:
    """For the slow statements that wait for a lock: which session holds it (asked on a
    connection of its own: the waiting one is busy)."""
    import psycopg

    pids = []
    for raw in slow:
        with suppress(Exception):  # closed meanwhile
            pids.append(raw.info.backend_pid)
    url = engine.url.set(drivername="postgresql")
    with psycopg.connect(url.render_as_string(hide_password=False), autocommit=True) as side:
        rows = side.execute(
            "SELECT b.pid, b.application_name, host(b.client_addr), b.state, left(b.query, 60) "
            "  FROM pg_stat_activity w, unnest(pg_blocking_pids(w.pid)) AS blocker(pid) "
            "  JOIN pg_stat_activity b ON b.pid = blocker.pid "
            " WHERE w.pid = ANY(%s) AND w.wait_event_type = 'Lock'",
            (pids,),
        ).fetchall()
    lines = []
    for holder, application, address, state, query in rows:
        who = " ".join(
            part
            for part in (
                f"session {holder}",
                f"({application})" if application else "",
                f"from {address}" if address else "",
                f"{state}: {query!r}" if state else "",
            )
            if part
        )
        lines.append(
            f"waiting: {_masked(engine.url)} is locked by another {who}; waiting up to "
            f"{LOCK_WAIT_S:g} s (a process stopped with SIGSTOP or Ctrl-Z keeps its locks until "
            "it is continued or ended)"
        )
    return lines


def _ping_when_idle(engine: Engine) -> None:
    """Test a pooled server connection before use only if it sat idle (pool_pre_ping tests it at
    every checkout: one more round trip per transaction of the evolution loop, whose
    transactions follow each other within milliseconds). A dead one is replaced, as with
    pool_pre_ping; the server lost mid-run fails the next statement, which says so in one line."""

    @event.listens_for(engine, "checkin")
    def _checkin(_dbapi_connection, record) -> None:
        record.info["idle_since"] = time.monotonic()

    @event.listens_for(engine, "checkout")
    def _checkout(dbapi_connection, record, _proxy) -> None:
        idle_since = record.info.get("idle_since")
        if idle_since is None or time.monotonic() - idle_since < PING_AFTER_IDLE_S:
            return
        try:
            engine.dialect.do_ping(dbapi_connection)
        except engine.dialect.loaded_dbapi.Error as err:
            if engine.dialect.is_disconnect(err, dbapi_connection, None):
                raise DisconnectionError(str(err)) from err  # the pool connects anew
            raise


def _configure_sqlite(engine: Engine, read_only: bool = False) -> None:
    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection, _record) -> None:
        # Take transaction control away from pysqlite so SAVEPOINT and transactional DDL work.
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        cursor.execute(f"PRAGMA busy_timeout = {SQLITE_BUSY_TIMEOUT_MS}")  # before WAL: it waits
        if read_only:
            cursor.execute("PRAGMA query_only = ON")
        # Switching the journal mode needs the write lock; a file already in WAL mode stays there,
        # so only a new database pays that (and other readers never wait on a busy writer).
        elif cursor.execute("PRAGMA journal_mode").fetchone()[0].lower() != "wal":
            _switch_to_wal(cursor)
        if not read_only:
            _fold_early_on_a_small_disk(cursor, sqlite_path(engine.url))
        cursor.execute("PRAGMA foreign_keys = ON")
        cursor.execute("PRAGMA synchronous = NORMAL")  # safe with WAL; a crash loses no commit
        cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(connection: Connection) -> None:
        # A WAL read transaction that later writes fails at once with SQLITE_BUSY, whatever the
        # timeout, so writers take the write lock up front. Readers ask for DEFERRED.
        mode = connection.get_execution_options().get("sqlite_begin", "IMMEDIATE")
        if read_only or mode != "IMMEDIATE":
            connection.exec_driver_sql(f"BEGIN {'DEFERRED' if read_only else mode}")
            return
        # The write lock may be another process's for up to the busy timeout: said after
        # LOCK_NOTICE_S by the notice's thread (the wait itself is SQLite's, GIL released).
        raw = connection.connection.dbapi_connection
        notice.running[raw] = time.monotonic()
        notice.wake()
        try:
            connection.exec_driver_sql("BEGIN IMMEDIATE")
        finally:
            notice.running.pop(raw, None)

    notice = _WaitNotice(
        lambda _slow: [
            f"waiting: {sqlite_path(engine.url)} is locked by another process writing it; "
            f"waiting up to {SQLITE_BUSY_TIMEOUT_MS / 1000:g} s (a process stopped with SIGSTOP "
            "or Ctrl-Z keeps the lock until it is continued or ended)"
        ]
    )


def wal_fold_pages(path: Path) -> int:
    """How many pages the write-ahead log may hold before SQLite folds it into the main file
    (wal_autocheckpoint): SQLite's 1000 (4 MB) where the disk has room, fewer on a small disk,
    an eighth of its free space, so that the log never takes the space the main file needs."""
    directory = path.parent if str(path.parent) else Path(".")
    try:
        stats = os.statvfs(directory)
    except OSError:
        return WAL_FOLD_PAGES
    free = stats.f_bavail * stats.f_frsize
    return max(WAL_MIN_FOLD_PAGES, min(WAL_FOLD_PAGES, free // 8 // SQLITE_PAGE_BYTES))


def _fold_early_on_a_small_disk(cursor, path: Path) -> None:
    pages = wal_fold_pages(path)
    if pages < WAL_FOLD_PAGES:
        cursor.execute(f"PRAGMA wal_autocheckpoint = {pages}")
        # And give the space back: a folded log is cut to this size, not kept at its largest.
        cursor.execute(f"PRAGMA journal_size_limit = {pages * SQLITE_PAGE_BYTES}")


def _switch_to_wal(cursor) -> None:
    """`PRAGMA journal_mode = WAL` on a new file. SQLite answers "database is locked" at once,
    without its busy handler, while another process is making the same file: wait and retry,
    for as long as the busy timeout would have."""
    deadline = time.monotonic() + SQLITE_BUSY_TIMEOUT_MS / 1000
    while True:
        try:
            cursor.execute("PRAGMA journal_mode = WAL")
            return
        except sqlite3.OperationalError as err:
            if "locked" not in str(err) or time.monotonic() > deadline:
                raise
            time.sleep(0.01)


def sqlite_path(url: URL) -> Path:
    return Path(url.database).expanduser()


def _wal(path: Path) -> Path:
    return path.with_name(path.name + "-wal")


def read_only_connection(path: Path) -> sqlite3.Connection:
    """A connection to an existing SQLite file that SQLite itself keeps from writing (mode=ro).

    A WAL database needs its -shm file, which a read-only directory or filesystem cannot hold,
    so mode=ro cannot open it there; then nothing can be writing the file either, and
    `immutable=1` reads it exactly as it is, unless its -wal holds commits (immutable would
    ignore them): that is refused rather than showing a stale database."""
    uri = path.resolve().as_uri()
    connection = sqlite3.connect(f"{uri}?mode=ro", uri=True, check_same_thread=False)
    try:
        connection.execute("SELECT count(*) FROM sqlite_master").fetchone()  # opens the WAL
        return connection
    except sqlite3.Error as err:
        # Any other error (not a database, locked) is the caller's to see at its first query.
        if getattr(err, "sqlite_errorcode", 0) & 0xFF != sqlite3.SQLITE_CANTOPEN:
            return connection
        connection.close()
        if not path.is_file():
            raise
    wal = _wal(path)
    if wal.is_file() and wal.stat().st_size > 0:
        raise FaultError(
            f"cannot read SQLite database {path}: its write-ahead log {wal.name} holds commits, "
            f"and SQLite cannot make the {path.name}-shm file it needs to read them (the "
            "directory or filesystem is read-only); copy the database with its -wal file to a "
            "writable directory, or make this one writable"
        )
    return sqlite3.connect(f"{uri}?immutable=1", uri=True, check_same_thread=False)


def _unwritable(path: Path) -> str | None:
    """Why SQLite could not write the database at `path` (and its -wal and -shm beside it)."""
    directory = path.parent if str(path.parent) else Path(".")
    try:
        if os.statvfs(directory).f_flag & os.ST_RDONLY:
            return f"its directory {directory} is on a read-only filesystem"
    except OSError:
        return None  # a missing directory: connecting says so
    if path.exists() and not os.access(path, os.W_OK):
        return "the file is read-only (chmod u+w, or chattr -i, makes it writable)"
    for beside in (_wal(path), path.with_name(path.name + "-shm")):
        if beside.exists() and not os.access(beside, os.W_OK):
            return f"{beside.name} beside it is read-only"
    if not os.access(directory, os.W_OK | os.X_OK):
        return f"its directory {directory} is not writable (SQLite keeps its -wal and -shm there)"
    return None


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


# The ORM's tables (tests/store/test_migrations.py checks them against models.Base), named here so
# that the bottom floor need not import the models above it.
SCHEMA_TABLES = frozenset(
    {
        "actuator", "actuator_input", "agent", "core", "dead_pool", "generation_stat", "life",
        "mutation", "neuron", "offspring_plan", "population", "sensor", "synapse", "tuning",
        "world_checkpoint", "world_stat",
    }
)  # fmt: skip


def _our_tables_exist(connection: Connection) -> bool:
    names = set(inspect(connection).get_table_names())
    return bool(names & SCHEMA_TABLES)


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
            if self.backend == "postgresql" and after == SCHEMA_HEAD:
                # A database an ordinary role made lacks `dxnn sql`'s reader (migration 0008):
                # a superuser's upgrade adds it, even at head.
                from . import sql_reader as reader

                if not reader.installed(connection):
                    reader.install(connection)
            return before, after

    def downgrade(self, revision: str) -> tuple[str | None, str | None]:
        from alembic import command

        with self.engine.begin() as connection:
            self._lock_schema(connection)
            before = current_revision(connection)
            command.downgrade(alembic_config(connection), revision)
            return before, current_revision(connection)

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


# --- faults of the machine ------------------------------------------------------------------------

# SQLite's primary result codes that are faults of the machine, not of the input.
_SQLITE_FULL, _SQLITE_READONLY, _SQLITE_IOERR, _SQLITE_BUSY = 13, 8, 10, 5
_SQLITE_CORRUPT, _SQLITE_NOTADB = 11, 26


def _sqlite_code(error: DBAPIError) -> int:
    return getattr(error.orig, "sqlite_errorcode", 0) & 0xFF


def damaged(path: Path | None, detail: str) -> FaultError:
    """The one line for a damaged SQLite file (found by quick_check, or by a statement)."""
    where = path if path is not None else "the SQLite database"
    recover = (
        f"`sqlite3 {path} .recover | sqlite3 recovered.sqlite`" if path else "sqlite3's .recover"
    )
    return FaultError(
        f"the SQLite database {where} is damaged ({detail}); nothing was written to it: keep a "
        f"copy of it, then restore a backup, or save what can be read with {recover}"
    )


def damaged_json(store: Store) -> str | None:
    """Which stored JSON value cannot be read (SQLite keeps whatever bytes a column is given;
    PostgreSQL's jsonb cannot hold invalid JSON), e.g. "population 3's config"."""
    if store.backend != "sqlite":
        return None
    try:
        with store.reader.connect() as connection:
            for table in sorted(SCHEMA_TABLES):
                # (cid, name, declared type, …): the tables' JSON columns as SQLite declares them
                columns = connection.exec_driver_sql(f'PRAGMA table_info("{table}")').all()
                names = {c[1] for c in columns}
                for column in (c[1] for c in columns if str(c[2]).upper() == "JSON"):
                    if "id" not in names:
                        continue
                    row = connection.exec_driver_sql(
                        f'SELECT id FROM "{table}" WHERE "{column}" IS NOT NULL '
                        f'AND NOT json_valid("{column}") LIMIT 1'
                    ).scalar()
                    if row is not None:
                        return f"{table} {row}'s {column}"
    except DBAPIError:
        return None
    return None


_DISK_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EIO}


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


def fault_of(
    error: BaseException, store: Store | None = None, again: str = "give the same command again"
) -> FaultError | None:
    """The one-line FaultError for an exception that is a fault of the machine (a full or
    read-only disk, an I/O error, the PostgreSQL server gone), else None. `again` says how to
    carry on once the fault is cleared (e.g. "continue with `dxnn resume NAME`")."""
    where = store.display_url if store is not None else "the database"
    seen: BaseException | None = error
    while seen is not None:
        if isinstance(seen, DBAPIError):
            fault = _database_fault(seen, store, where, again)
            if fault is not None:
                return fault
        elif isinstance(seen, json.JSONDecodeError) and store is not None:
            which = damaged_json(store) or "a stored JSON value"
            return FaultError(
                f"the database {where} is damaged: {which} is not valid JSON ({seen.msg}, "
                f"character {seen.pos}); nothing was written: restore a backup, or repair the "
                "value with SQL (sqlite3 PATH: json_valid(column) finds such rows)"
            )
        elif isinstance(seen, OSError) and seen.errno in _DISK_ERRNOS:
            target = seen.filename
            if isinstance(target, str) and target.endswith(".tmp"):  # written whole, then renamed
                target = target.removesuffix(".tmp")
            return FaultError(
                (f"cannot write {target}" if target else "a write failed")
                + f": {seen.strerror}; nothing stored is lost or changed: free space (or fix the "
                f"disk), then {again}"
            )
        seen = seen.__cause__ or seen.__context__
    return None


def _database_fault(
    error: DBAPIError, store: Store | None, where: str, again: str
) -> FaultError | None:
    detail = _first_line(error.orig) if error.orig is not None else type(error).__name__
    if isinstance(error.orig, sqlite3.Error):
        code = _sqlite_code(error)
        if code in (_SQLITE_CORRUPT, _SQLITE_NOTADB) and store is not None:
            return damaged(store.path, detail)
        if code == _SQLITE_FULL:
            return FaultError(
                f"the disk is full ({detail}) writing {where}; the database is consistent and "
                f"nothing committed is lost: free some space, then {again}"
            )
        if code == _SQLITE_READONLY:
            reason = _unwritable(store.path) if store is not None and store.path else None
            return FaultError(
                f"cannot write {where}: {reason or detail}; nothing committed is lost: make it "
                f"writable, then {again}"
            )
        if code == _SQLITE_BUSY:  # after the busy timeout: another process kept the write lock
            return FaultError(
                f"{where} stayed locked by another process for {SQLITE_BUSY_TIMEOUT_MS // 1000} s "
                f"({detail}); nothing committed is lost: when that process is done, {again}"
            )
        if code == _SQLITE_IOERR:
            return FaultError(
                f"disk I/O error ({detail}) on {where}; nothing committed is lost: check the "
                f"disk (is it full, or gone?), then {again}"
            )
        return None
    from sqlalchemy.exc import InterfaceError, OperationalError

    # PostgreSQL: SQLSTATE class 08 is a broken connection, 57P01-57P03 a server shutting down
    # or starting; a connection that failed before the server said anything has no SQLSTATE.
    # Class 53 is the server out of resources (disk full, memory, connections).
    state = getattr(error.orig, "sqlstate", None) or ""
    if state == "55P03":  # lock_not_available: lock_timeout passed (LOCK_WAIT_S)
        return FaultError(
            f"{where} stayed locked by another session for {LOCK_WAIT_S:g} s ({detail}); "
            "nothing committed is lost: when that process is done (a process stopped with "
            f"SIGSTOP or Ctrl-Z keeps its locks: continue or end it), {again}"
        )
    if state.startswith("53"):
        return FaultError(
            f"the database server is out of resources ({detail}) on {where}; nothing committed "
            f"is lost: free them (disk space, memory, connections), then {again}"
        )
    lost = state.startswith("08") or state in ("57P01", "57P02", "57P03")
    if error.connection_invalidated or (
        isinstance(error, OperationalError | InterfaceError) and (lost or not state)
    ):
        return FaultError(
            f"lost the database {where} ({detail}); nothing committed is lost: when it is back, "
            f"{again}"
        )
    return None


def _first_line(error: BaseException) -> str:
    lines = str(error).strip().splitlines()
    return lines[0] if lines else type(error).__name__
