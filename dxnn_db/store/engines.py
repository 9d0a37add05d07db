"""SQLAlchemy engines set up for dxnn: SQLite pragmas and its write-ahead log, PostgreSQL's
session settings and lock waits, pings of idle connections, read-only SQLite connections."""

from __future__ import annotations

import os
import sqlite3
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import Connection
from sqlalchemy.engine.url import URL
from sqlalchemy.exc import DisconnectionError, NoSuchModuleError

from ..errors import FaultError, UserError
from .urls import _URL_HINT, _masked, parse_url, sqlite_path

PING_AFTER_IDLE_S = 1.0  # a pooled connection idle this long is tested before use
SQLITE_BUSY_TIMEOUT_MS = 60_000
# PostgreSQL readers and writers: the longest wait for a lock another session holds (lock_timeout),
# and when to say what they wait for.
LOCK_WAIT_S = 60.0
LOCK_NOTICE_S = 3.0
# SQLite's automatic checkpoint folds the WAL into the main file at this many pages (its default);
# on a small disk at fewer (wal_fold_pages), never below the minimum.
WAL_FOLD_PAGES, WAL_MIN_FOLD_PAGES = 1000, 16
SQLITE_PAGE_BYTES = 4096  # SQLite's default page size, which dxnn's files keep
# What a store is opened for: only CREATE makes a database (a SQLite file, or the schema in an
# empty PostgreSQL database); READ never writes (SQLite opens the file read-only).
READ, WRITE, CREATE = "read", "write", "create"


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
            # READ: the server refuses any write a reading command might attempt. Readers and
            # writers alike wait for a lock at most LOCK_WAIT_S, as SQLite's busy timeout (a
            # holder stopped by SIGSTOP keeps its locks; a reader waits behind an ACCESS
            # EXCLUSIVE lock, e.g. a migration's or a LOCK TABLE), and say what they wait for
            # after LOCK_NOTICE_S.
            engine = create_engine(parsed, connect_args={"options": postgres_options(mode)})
            _configure_postgresql(engine, threshold)
            postgres_wait_notice(engine).watch_statements(engine)
    except NoSuchModuleError:
        raise UserError(f"no driver for {_masked(parsed)}: {_URL_HINT}") from None
    except ModuleNotFoundError as err:
        raise UserError(
            f"the PostgreSQL driver is not installed ({err.name}): pip install 'dxnn_db[postgres]'"
        ) from None
    return engine


def postgres_options(mode: str) -> str:
    """The session settings of a PostgreSQL connection (libpq's `options`): the lock wait's
    limit, and for READ a server that refuses every write."""
    options = f"-c lock_timeout={int(LOCK_WAIT_S * 1000)}"
    return f"-c default_transaction_read_only=on {options}" if mode == READ else options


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

    @contextmanager
    def watching(self, dbapi_connection: Any) -> Iterator[None]:
        """Statements sent on `dbapi_connection` past SQLAlchemy (its own driver calls) are
        watched while the block runs."""
        self.running[dbapi_connection] = time.monotonic()
        self.wake()
        try:
            yield
        finally:
            self.running.pop(dbapi_connection, None)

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


def postgres_wait_notice(engine: Engine) -> _WaitNotice:
    """The `waiting:` notice of a PostgreSQL engine's statements (make_engine watches its own;
    `dxnn sql`, which sends its statement past SQLAlchemy, asks for one)."""
    return _WaitNotice(lambda slow: _postgres_lock_waits(engine, slow))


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
