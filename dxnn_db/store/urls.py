"""Database URLs: the one a command uses, parsed and checked, shown with the password hidden."""

from __future__ import annotations

from pathlib import Path

from sqlalchemy.engine import make_url
from sqlalchemy.engine.url import URL
from sqlalchemy.exc import ArgumentError

from ..errors import UserError
from ..store_names import DEFAULT_URL, ENV_VAR, resolve_url  # noqa: F401  (the store's face)

CONNECT_TIMEOUT_S = 5
_URL_HINT = "expected e.g. sqlite:///dxnn.sqlite or postgresql://user:password@host:5432/dbname"


def parse_url(url: str) -> URL:
    """Parse and normalise a database URL: plain PostgreSQL URLs get the psycopg 3 driver."""
    try:
        parsed = make_url(url)
    except (ArgumentError, ValueError) as err:  # ValueError: a port that is not a number
        why = "" if isinstance(err, ArgumentError) else " (its host or port cannot be read)"
        shown = _hide_password(url)
        raise UserError(f"malformed database URL {shown!r}{why}: {_URL_HINT}") from None
    parts = [parsed.username, parsed.password, parsed.host, parsed.database]
    parts += [str(value) for value in parsed.query.values()]
    if any("\x00" in part for part in parts if isinstance(part, str)):
        # libpq reads a NUL as the end of its settings: the rest of the URL would be dropped.
        shown = _hide_password(url)
        raise UserError(
            f"malformed database URL {shown!r} (it holds a NUL character, %00): {_URL_HINT}"
        )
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
    if parsed.get_backend_name() == "sqlite" and parsed.query:
        # SQLAlchemy would warn and drop most (mode=, cache=, …): dxnn_db opens the file itself
        # (read-only for reading commands, in WAL mode for writers).
        raise UserError(
            f"SQLite URL {_masked(parsed)} has query arguments ({', '.join(sorted(parsed.query))})"
            ", which dxnn_db does not take: it opens the file itself; give "
            f"sqlite:///{parsed.database or 'PATH'}"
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


def sqlite_path(url: URL) -> Path:
    return Path(url.database).expanduser()
