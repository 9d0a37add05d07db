"""Faults of the machine (a full or read-only disk, a damaged file, a server gone away) as one
line each (docs/reliability.md)."""

from __future__ import annotations

import errno
import json
import re
import sqlite3
from pathlib import Path
from typing import Any

from sqlalchemy.engine import Connection
from sqlalchemy.exc import DBAPIError

from ..errors import FaultError
from . import engines  # its limits read at the time of the fault (tests change them)
from .engines import _unwritable
from .schema import SCHEMA_TABLES, VERSION_TABLE
from .urls import sqlite_path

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


def damaged_json(store: Any) -> str | None:  # a Store
    """Which stored JSON value cannot be read (SQLite keeps whatever bytes a column is given;
    PostgreSQL's jsonb cannot hold invalid JSON), e.g. "population 3's config"."""
    if store.backend != "sqlite":
        return None
    try:
        with store.reader.connect() as connection:
            for table in sorted(SCHEMA_TABLES):
                # (cid, name, declared type, …): the tables' JSON columns as SQLite declares them
                columns = connection.exec_driver_sql(f'PRAGMA table_info("{table}")').all()
                key = _row_key({c[1] for c in columns})
                for column in (c[1] for c in columns if str(c[2]).upper() == "JSON"):
                    row = connection.exec_driver_sql(
                        f'SELECT {key} FROM "{table}" WHERE "{column}" IS NOT NULL '
                        f'AND NOT json_valid("{column}") LIMIT 1'
                    ).scalar()
                    if row is not None:
                        return f"{_row_name(table, key, row)}'s {column}"
    except DBAPIError:
        return None
    return None


# SQLite's own words when a TEXT value's bytes are not UTF-8 (Python's sqlite3 cannot decode it).
NOT_UTF8 = "Could not decode to UTF-8"
_UTF8_CHECK = "dxnn_is_utf8"


def damaged_text(connection: Connection) -> str | None:
    """Which stored text value is not UTF-8 (bytes a hand edit or a bad disk put in a TEXT
    column: SQLite stores them, Python's sqlite3 cannot read them back), e.g. "population 3's
    config"; None when every value is (and on PostgreSQL, which refuses such bytes). One scan of
    each table; the values are looked at as bytes."""
    if connection.dialect.name != "sqlite":
        return None
    raw = connection.connection.driver_connection
    raw.create_function(_UTF8_CHECK, 1, _is_utf8, deterministic=True)
    for table in sorted(SCHEMA_TABLES | {VERSION_TABLE}):
        columns = [c[1] for c in connection.exec_driver_sql(f'PRAGMA table_info("{table}")')]
        if not columns:
            continue
        key = _row_key(set(columns))
        # Any column may hold text in SQLite, whatever its declared type.
        bad = [
            f'(typeof("{c}") = \'text\' AND NOT {_UTF8_CHECK}(CAST("{c}" AS BLOB)))'
            for c in columns
        ]
        found = connection.exec_driver_sql(
            f'SELECT {key}, {", ".join(bad)} FROM "{table}" WHERE {" OR ".join(bad)} LIMIT 1'
        ).first()
        if found is not None:
            column = next(c for c, is_bad in zip(columns, found[1:], strict=True) if is_bad)
            return f"{_row_name(table, key, found[0])}'s {column}"
    return None


def _is_utf8(value: bytes | None) -> bool:
    try:
        value.decode("utf-8") if value is not None else None
    except UnicodeDecodeError:
        return False
    return True


def not_utf8(
    store: Any = None, connection: Connection | None = None, path: Path | None = None
) -> FaultError:
    """The one line for a stored text value that is not UTF-8, naming it when it can (looked
    up on `connection`, else on a connection of the store's own)."""
    which = None
    try:
        if connection is not None:
            which = damaged_text(connection)
        elif store is not None:
            with store.reader.connect() as own:
                which = damaged_text(own)
    except DBAPIError:
        which = None
    url = store.engine.url if store is not None else connection.engine.url if connection else None
    if path is None and url is not None and url.get_backend_name() == "sqlite" and url.database:
        path = sqlite_path(url)
    named = f"the SQLite database {path}" if path is not None else "the SQLite database"
    return FaultError(
        f"{named} is damaged: {which or 'a stored text value'} is not valid UTF-8 text; nothing "
        "was written: restore a backup, or repair the value with SQL (sqlite3 "
        f"{path or 'PATH'}: CAST(column AS BLOB) shows its bytes)"
    )


def _row_key(columns: set[str]) -> str:
    """A row named by its id, or by its core (the substrate tables' key), else its rowid."""
    return "id" if "id" in columns else "core_id" if "core_id" in columns else "rowid"


def _row_name(table: str, key: str, value: Any) -> str:
    if key == "id":
        return f"{table} {value}"
    if key == "core_id":
        return f"core {value}'s {table}"
    return f"{table} row {value}"


_DISK_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EIO}


def fault_of(
    error: BaseException, store: Any = None, again: str = "give the same command again"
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
                target = re.sub(r"(\.\d+)?\.tmp$", "", target)  # TARGET.PID.tmp: TARGET
            return FaultError(
                (f"cannot write {target}" if target else "a write failed")
                + f": {seen.strerror}; nothing stored is lost or changed: free space (or fix the "
                f"disk), then {again}"
            )
        seen = seen.__cause__ or seen.__context__
    return None


def _database_fault(error: DBAPIError, store: Any, where: str, again: str) -> FaultError | None:
    detail = _first_line(error.orig) if error.orig is not None else type(error).__name__
    if isinstance(error.orig, sqlite3.Error):
        code = _sqlite_code(error)
        if NOT_UTF8 in detail:
            return not_utf8(store)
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
                f"{where} stayed locked by another process for "
                f"{engines.SQLITE_BUSY_TIMEOUT_MS // 1000} s "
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
    if state == "55P03":  # lock_not_available: lock_timeout passed (engines.LOCK_WAIT_S)
        return FaultError(
            f"{where} stayed locked by another session for {engines.LOCK_WAIT_S:g} s ({detail}); "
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
