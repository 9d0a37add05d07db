"""What a reader without SQLAlchemy needs of the store's names: which database a command uses,
and the schema revision a current database is at (store/ imports SQLAlchemy; the fast listing of
analysis/listing.py must not)."""

from __future__ import annotations

import os

DEFAULT_URL = "sqlite:///dxnn.sqlite"
ENV_VAR = "DXNN_DB"

VERSION_TABLE = "dxnn_alembic_version"
# The newest migration in migrations/versions (tests/store/test_migrations.py checks it), so that
# opening a current database needs no Alembic.
SCHEMA_HEAD = "0011"


def resolve_url(url: str | None = None) -> str:
    """--db URL, else $DXNN_DB, else dxnn.sqlite in the working directory. A bare file path
    (no ':' anywhere, so no scheme) is that SQLite file, as `sqlite3 PATH` takes it."""
    given = url or os.environ.get(ENV_VAR) or DEFAULT_URL
    if ":" not in given:
        return f"sqlite:///{given}"  # an absolute path keeps its '/': sqlite:////abs/path
    return given
