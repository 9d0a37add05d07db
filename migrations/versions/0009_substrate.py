"""substrate cores: substrate, substrate_port; agent_overview gets core_kind

Revision ID: 0009
Revises: 0008
Create Date: 2026-12-25 01:00:00

A substrate core (genotype.SubstrateGene, docs/substrate.md) is a core row of kind 'substrate'
whose sensors are its CPPs and whose actuator is its CEP (ordinary sensor and actuator rows), plus
one `substrate` row (densities, link form, plasticity, the weight mapping) and a `substrate_port`
row per real sensor ('input') and actuator ('output'). The CHECKs hold the catalogue of this
revision (dxnn_db/catalog.py): a new link form or plasticity mode is a new migration.

agent_overview is made again with the core's kind (a view cannot gain a column in place on
SQLite); downgrade makes 0002's again.
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0009"
down_revision: str | None = "0008"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

# 0002's agent_overview (downgrade makes it again), and this revision's: the same plus core_kind.
AGENT_OVERVIEW_0002 = """
SELECT
    a.id AS agent_id,
    p.name AS population,
    a.serial,
    a.status,
    a.parent_id,
    parent.serial AS parent_serial,
    a.born_generation,
    a.died_generation,
    a.fitness,
    a.evaluations,
    a.neuron_count,
    a.fingerprint,
    c.generation AS core_generation,
    (SELECT COUNT(*) FROM synapse s WHERE s.core_id = c.id) AS synapse_count,
    (SELECT COUNT(*) FROM mutation m WHERE m.agent_id = a.id) AS mutation_count
FROM agent a
JOIN population p ON p.id = a.population_id
LEFT JOIN agent parent ON parent.id = a.parent_id
LEFT JOIN core c ON c.agent_id = a.id
"""
AGENT_OVERVIEW = AGENT_OVERVIEW_0002.replace(
    "AS mutation_count\n", "AS mutation_count,\n    c.kind AS core_kind\n"
)


def upgrade() -> None:
    op.create_table(
        "substrate",
        sa.Column("core_id", sa.Integer(), nullable=False),
        sa.Column("densities", sa.JSON(), nullable=False),
        sa.Column("link_form", sa.String(length=32), nullable=False),
        sa.Column("plasticity", sa.String(length=32), nullable=False),
        sa.Column("weight_threshold", sa.Double(), nullable=False),
        sa.Column("weight_scale", sa.Double(), nullable=False),
        sa.Column("weight_saturation", sa.Double(), nullable=False),
        sa.CheckConstraint("link_form IN ('l2l_feedforward')", name=op.f("ck_substrate_link_form")),
        sa.CheckConstraint("plasticity IN ('none')", name=op.f("ck_substrate_plasticity")),
        sa.CheckConstraint(
            "json_array_length(densities) >= 3", name=op.f("ck_substrate_densities")
        ),
        sa.CheckConstraint(
            "weight_threshold >= 0 AND weight_threshold < 1",
            name=op.f("ck_substrate_weight_threshold"),
        ),
        sa.CheckConstraint("weight_scale > 0", name=op.f("ck_substrate_weight_scale")),
        sa.CheckConstraint("weight_saturation > 0", name=op.f("ck_substrate_weight_saturation")),
        sa.ForeignKeyConstraint(
            ["core_id"], ["core.id"], name=op.f("fk_substrate_core_id_core"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("core_id", name=op.f("pk_substrate")),
    )
    op.create_table(
        "substrate_port",
        sa.Column("core_id", sa.Integer(), nullable=False),
        sa.Column("side", sa.String(length=8), nullable=False),
        sa.Column("number", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(length=100), nullable=False),
        sa.Column("vector_length", sa.Integer(), nullable=False),
        sa.Column("geometry", sa.JSON(), nullable=False),
        sa.CheckConstraint("side IN ('input', 'output')", name=op.f("ck_substrate_port_side")),
        sa.CheckConstraint("vector_length >= 1", name=op.f("ck_substrate_port_vector_length")),
        sa.ForeignKeyConstraint(
            ["core_id"],
            ["substrate.core_id"],
            name=op.f("fk_substrate_port_core_id_substrate"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("core_id", "side", "number", name=op.f("pk_substrate_port")),
    )
    op.execute("DROP VIEW agent_overview")
    op.execute(f"CREATE VIEW agent_overview AS {AGENT_OVERVIEW.strip()}")


def downgrade() -> None:
    op.execute("DROP VIEW agent_overview")
    op.execute(f"CREATE VIEW agent_overview AS {AGENT_OVERVIEW_0002.strip()}")
    op.drop_table("substrate_port")
    op.drop_table("substrate")
