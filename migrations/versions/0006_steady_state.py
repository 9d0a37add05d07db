"""steady-state runs: life, dead_pool, world_stat, world_checkpoint; agent.species

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-16 14:00:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0006"
down_revision: str | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "world_checkpoint",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("population_id", sa.Integer(), nullable=False),
        sa.Column("evaluations", sa.BigInteger(), nullable=False),
        sa.Column("step", sa.BigInteger(), nullable=False),
        sa.Column("state", sa.JSON(), nullable=False),
        sa.Column("created_at", sa.DateTime(), nullable=False),
        sa.ForeignKeyConstraint(
            ["population_id"],
            ["population.id"],
            name=op.f("fk_world_checkpoint_population_id_population"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_world_checkpoint")),
        sa.UniqueConstraint(
            "population_id",
            "evaluations",
            name=op.f("uq_world_checkpoint_population_id_evaluations"),
        ),
    )
    op.create_table(
        "world_stat",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("population_id", sa.Integer(), nullable=False),
        sa.Column("species", sa.String(length=16), nullable=False),
        sa.Column("evaluations", sa.BigInteger(), nullable=False),
        sa.Column("step", sa.BigInteger(), nullable=False),
        sa.Column("living", sa.Integer(), nullable=False),
        sa.Column("pool_size", sa.Integer(), nullable=False),
        sa.Column("mean_fitness", sa.Double(), nullable=False),
        sa.Column("max_fitness", sa.Double(), nullable=False),
        sa.Column("pool_best", sa.Double(), nullable=True),
        sa.Column("mean_neurons", sa.Double(), nullable=False),
        sa.Column("diversity", sa.Integer(), nullable=False),
        sa.Column("mean_life_fitness", sa.Double(), nullable=True),
        sa.Column("wall_time", sa.Double(), nullable=False),
        sa.Column("created_at", sa.DateTime(), nullable=False),
        sa.CheckConstraint("species IN ('prey', 'predator')", name=op.f("ck_world_stat_species")),
        sa.ForeignKeyConstraint(
            ["population_id"],
            ["population.id"],
            name=op.f("fk_world_stat_population_id_population"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_world_stat")),
        sa.UniqueConstraint(
            "population_id",
            "species",
            "evaluations",
            name=op.f("uq_world_stat_population_id_species_evaluations"),
        ),
    )
    op.create_table(
        "dead_pool",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("population_id", sa.Integer(), nullable=False),
        sa.Column("agent_id", sa.Integer(), nullable=False),
        sa.Column("species", sa.String(length=16), nullable=False),
        sa.Column("fitness", sa.Double(), nullable=False),
        sa.Column("entered_at", sa.Integer(), nullable=False),
        sa.Column("left_at", sa.Integer(), nullable=True),
        sa.Column("left_reason", sa.String(length=16), nullable=True),
        sa.CheckConstraint(
            "left_reason IS NULL OR left_reason IN ('dropped', 'reentered')",
            name=op.f("ck_dead_pool_exit"),
        ),
        sa.CheckConstraint("species IN ('prey', 'predator')", name=op.f("ck_dead_pool_species")),
        sa.CheckConstraint(
            "(left_at IS NULL) = (left_reason IS NULL)", name=op.f("ck_dead_pool_left_has_reason")
        ),
        sa.ForeignKeyConstraint(
            ["agent_id"], ["agent.id"], name=op.f("fk_dead_pool_agent_id_agent"), ondelete="CASCADE"
        ),
        sa.ForeignKeyConstraint(
            ["population_id"],
            ["population.id"],
            name=op.f("fk_dead_pool_population_id_population"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_dead_pool")),
        sa.UniqueConstraint(
            "population_id",
            "agent_id",
            "entered_at",
            name=op.f("uq_dead_pool_population_id_agent_id_entered_at"),
        ),
    )
    op.create_index(op.f("ix_dead_pool_agent_id"), "dead_pool", ["agent_id"], unique=False)
    op.create_table(
        "life",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("population_id", sa.Integer(), nullable=False),
        sa.Column("agent_id", sa.Integer(), nullable=False),
        sa.Column("species", sa.String(length=16), nullable=False),
        sa.Column("evaluation", sa.Integer(), nullable=False),
        sa.Column("phase", sa.Integer(), nullable=False),
        sa.Column("start_step", sa.Integer(), nullable=False),
        sa.Column("end_step", sa.Integer(), nullable=False),
        sa.Column("fitness", sa.Double(), nullable=False),
        sa.Column("plants", sa.Integer(), nullable=False),
        sa.Column("poison", sa.Integer(), nullable=False),
        sa.Column("prey", sa.Integer(), nullable=False),
        sa.Column("cause", sa.String(length=16), nullable=False),
        sa.CheckConstraint("cause IN ('energy', 'age', 'eaten')", name=op.f("ck_life_cause")),
        sa.CheckConstraint("species IN ('prey', 'predator')", name=op.f("ck_life_species")),
        sa.ForeignKeyConstraint(
            ["agent_id"], ["agent.id"], name=op.f("fk_life_agent_id_agent"), ondelete="CASCADE"
        ),
        sa.ForeignKeyConstraint(
            ["population_id"],
            ["population.id"],
            name=op.f("fk_life_population_id_population"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_life")),
        sa.UniqueConstraint(
            "population_id", "evaluation", name=op.f("uq_life_population_id_evaluation")
        ),
    )
    op.create_index(op.f("ix_life_agent_id"), "life", ["agent_id"], unique=False)
    # A plain ADD COLUMN: a batch rebuild of agent would trip over the views that read it.
    op.add_column("agent", sa.Column("species", sa.String(length=16), nullable=True))


def downgrade() -> None:
    op.execute("ALTER TABLE agent DROP COLUMN species")
    op.drop_index(op.f("ix_life_agent_id"), table_name="life")
    op.drop_table("life")
    op.drop_index(op.f("ix_dead_pool_agent_id"), table_name="dead_pool")
    op.drop_table("dead_pool")
    op.drop_table("world_stat")
    op.drop_table("world_checkpoint")
