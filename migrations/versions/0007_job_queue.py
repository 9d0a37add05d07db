"""the job queue: procrastinate's tables, types and functions in their own schema, dxnn_queue

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-16 16:00:00

`--executor queue` fans tuning work out to `dxnn worker` processes through procrastinate, a task
queue whose jobs are rows of the run's own PostgreSQL database (docs/distributed.md). This
revision installs it:

- PostgreSQL only; on SQLite it does nothing (runs there use the local process pool).
- The SQL is fetched at migration time through procrastinate's own API,
  `procrastinate.schema.SchemaManager.get_schema()` (the schema file procrastinate ships), not
  embedded here: the postgres extra pins procrastinate to 3.x, whose schema this is.
  procrastinate keeps no version table of its own, so a new procrastinate major means a new dxnn
  migration running its upgrade scripts.
- The objects go into a schema of their own, `dxnn_queue`, not `public`: they stay apart from
  dxnn's tables (which `dxnn sql` and the model comparisons see) and from another application's
  procrastinate in `public`, which may be another version.
- Only if `dxnn_queue.procrastinate_jobs` does not exist yet: procrastinate's script is not
  idempotent (a second run fails on its first CREATE TYPE).

Downgrade drops the schema with its job rows (bookkeeping only: results live in dxnn's tables).
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0007"
down_revision: str | None = "0006"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

SCHEMA = "dxnn_queue"


def upgrade() -> None:
    bind = op.get_bind()
    if bind.dialect.name != "postgresql":
        return
    if bind.execute(sa.text(f"SELECT to_regclass('{SCHEMA}.procrastinate_jobs')")).scalar():
        return
    try:
        from procrastinate.schema import SchemaManager
    except ModuleNotFoundError:
        from dxnn_db.errors import UserError

        raise UserError(
            "a PostgreSQL database needs procrastinate for its job queue (migration 0007): "
            "pip install 'dxnn_db[postgres]'"
        ) from None
    bind.execute(sa.text(f"CREATE SCHEMA IF NOT EXISTS {SCHEMA}"))
    # Unqualified names in procrastinate's script land in our schema: point the search path at
    # it for this transaction only, and put it back for Alembic's own statements after.
    previous = bind.execute(sa.text("SELECT current_setting('search_path')")).scalar()
    bind.execute(sa.text(f"SELECT set_config('search_path', '{SCHEMA}', true)"))
    # The whole script in one call on the same connection and transaction; with no parameters
    # psycopg sends it as it is (its '%' are not placeholders).
    # Several commands in one string: never a prepared statement (the store prepares at once).
    bind.connection.driver_connection.execute(SchemaManager.get_schema(), prepare=False)
    bind.execute(sa.text("SELECT set_config('search_path', :p, true)"), {"p": previous})


def downgrade() -> None:
    if op.get_bind().dialect.name == "postgresql":
        op.execute(f"DROP SCHEMA IF EXISTS {SCHEMA} CASCADE")
