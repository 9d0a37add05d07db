"""population.lease_epoch: a counter bumped at each take-over of a run, fencing stale writers

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-16 09:00:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    # A plain ADD COLUMN (no batch rebuild): SQLite supports it, and a rebuild of population would
    # trip over the agent_overview view that reads it.
    op.add_column(
        "population", sa.Column("lease_epoch", sa.Integer(), nullable=False, server_default="0")
    )


def downgrade() -> None:
    op.execute("ALTER TABLE population DROP COLUMN lease_epoch")
