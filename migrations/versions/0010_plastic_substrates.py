"""plastic and recurrent substrates: substrate.link_form and substrate.plasticity CHECKs

Revision ID: 0010
Revises: 0009
Create Date: 2026-12-25 04:00:00

The CHECKs on `substrate` hold the catalogue of this revision (dxnn_db/catalog.py): the link
forms jordan_recurrent and neuronself_recurrent, the plasticity modes iterative and abcn. (The
new CPP iow and CEPs delta_weight, set_abcn, weight_expression are sensor and actuator names,
which no CHECK lists.)

SQLite cannot alter a CHECK: batch mode rebuilds the table, and dropping the old `substrate`
with foreign keys on deletes every `substrate_port` row by its ON DELETE CASCADE. So the port
rows are kept in a temporary table meanwhile and put back (the same transaction).

Downgrade refuses while any substrate row uses a value 0009 does not know, naming how many: its
CHECKs would reject them, and deleting agents is not a migration's decision (the refusal is one
line, and its transaction leaves the database as it was).
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

from dxnn_db.errors import UserError

revision: str = "0010"
down_revision: str | None = "0009"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

LINK_FORMS_0009 = ("l2l_feedforward",)
PLASTICITY_0009 = ("none",)
LINK_FORMS = ("l2l_feedforward", "jordan_recurrent", "neuronself_recurrent")
PLASTICITY = ("none", "iterative", "abcn")
KEPT_PORTS = "dxnn_substrate_port_kept"


def _one_of(column: str, values: tuple[str, ...]) -> str:
    return f"{column} IN ({', '.join(repr(v) for v in values)})"


def _set_checks(link_forms: tuple[str, ...], plasticity: tuple[str, ...]) -> None:
    sqlite = op.get_bind().dialect.name == "sqlite"
    if sqlite:
        op.execute(f"CREATE TEMPORARY TABLE {KEPT_PORTS} AS SELECT * FROM substrate_port")
    with op.batch_alter_table("substrate") as batch:
        batch.drop_constraint(op.f("ck_substrate_link_form"), type_="check")
        batch.drop_constraint(op.f("ck_substrate_plasticity"), type_="check")
        batch.create_check_constraint(
            op.f("ck_substrate_link_form"), sa.text(_one_of("link_form", link_forms))
        )
        batch.create_check_constraint(
            op.f("ck_substrate_plasticity"), sa.text(_one_of("plasticity", plasticity))
        )
    if sqlite:
        op.execute("DELETE FROM substrate_port")  # empty after the cascade, unless keys are off
        op.execute(f"INSERT INTO substrate_port SELECT * FROM {KEPT_PORTS}")
        op.execute(f"DROP TABLE {KEPT_PORTS}")


def upgrade() -> None:
    _set_checks(LINK_FORMS, PLASTICITY)


def downgrade() -> None:
    unknown = (
        op.get_bind()
        .execute(
            sa.text(
                "SELECT count(*) FROM substrate WHERE NOT "
                f"({_one_of('link_form', LINK_FORMS_0009)} AND "
                f"{_one_of('plasticity', PLASTICITY_0009)})"
            )
        )
        .scalar()
    )
    if unknown:
        raise UserError(
            f"cannot downgrade below 0010: {unknown:,} substrate core(s) have a recurrent link "
            "form or plasticity, which 0009 does not know: `dxnn delete` their populations "
            "first (`dxnn export` keeps a copy of an agent)"
        )
    _set_checks(LINK_FORMS_0009, PLASTICITY_0009)
