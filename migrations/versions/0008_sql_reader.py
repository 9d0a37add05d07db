"""the read-only role `dxnn sql` runs statements as on PostgreSQL: dxnn_reader

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-24 22:00:00

A read-only transaction still lets a statement act outside the database: a superuser's
`COPY … TO 'file'` or `TO PROGRAM`, `pg_terminate_backend`, `pg_reload_conf()`, `CHECKPOINT`; an
ordinary role may still signal its own sessions (the run's workers). So `dxnn sql` runs the
statement as a role that can do none of this, and that the statement cannot leave
(docs/queries.md, "What `dxnn sql` may do on PostgreSQL"):

- `dxnn_reader`: NOLOGIN, not a superuser, member of no role, granted only SELECT on dxnn's own
  tables and views, by name, and on the job queue's (sql_reader.py grants them again after every
  upgrade to head, so later migrations' tables are covered). Roles belong to the whole server:
  one role serves every dxnn database on it, each granting its own tables.
- `dxnn_sql_rows(statement)`: a STABLE SECURITY DEFINER function owned by dxnn_reader that returns
  the statement's rows. The server runs a STABLE function's statements read-only (anything but a
  plain query is refused: COPY, CHECKPOINT, SET, a data-modifying WITH, FOR UPDATE) and forbids
  changing `role` or `session_authorization` inside a SECURITY DEFINER function, also from SQL
  the statement runs in turn (query_to_xml): the statement cannot become the caller again. Only the tables' owner may call it (and grant
  that to other roles): PUBLIC may not.

Only a superuser can make a role another role's function belongs to: a database upgraded by an
ordinary role gets neither, and `dxnn sql` on it refuses in one line, naming the fix: a
superuser's `dxnn db upgrade`. On SQLite this revision does nothing.

The SQL is dxnn_db/sql_reader.py's (`dxnn db upgrade` by a superuser runs it again on a
database at head that lacks it). Downgrade drops the function and this schema's grants; the role
stays (other databases on the server may use it).
"""

from collections.abc import Sequence

from alembic import op

from dxnn_db import sql_reader as reader

revision: str = "0008"
down_revision: str | None = "0007"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    reader.install(op.get_bind())  # PostgreSQL and a superuser only: `dxnn sql` says the rest


def downgrade() -> None:
    reader.uninstall(op.get_bind())
