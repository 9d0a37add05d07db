"""The schema version: the migrations, the revision a database is at, and the tables dxnn makes
(known by name, not as models: the store is below the models floor)."""

from __future__ import annotations

from pathlib import Path

from sqlalchemy import inspect, text
from sqlalchemy.engine import Connection

from ..store_names import SCHEMA_HEAD, VERSION_TABLE  # noqa: F401  (named there: no SQLAlchemy)

# Key of the PostgreSQL advisory lock that serialises schema creation between processes.
_SCHEMA_LOCK_KEY = 0x64786E6E  # "dxnn"


def migrations_dir() -> Path:
    """The Alembic environment: inside the installed package, else in the source tree."""
    package = Path(__file__).resolve().parent.parent  # dxnn_db/
    for candidate in (package / "migrations", package.parent / "migrations"):
        if (candidate / "env.py").is_file():
            return candidate
    raise RuntimeError("dxnn_db's migrations/ folder is missing from this installation")


def alembic_config(connection: Connection | None = None):
    from alembic.config import Config

    config = Config()
    config.set_main_option("script_location", str(migrations_dir()))
    config.attributes["connection"] = connection
    return config


def known_revisions() -> set[str]:
    from alembic.script import ScriptDirectory

    return {
        script.revision for script in ScriptDirectory.from_config(alembic_config()).walk_revisions()
    }


def current_revision(connection: Connection) -> str | None:
    if not inspect(connection).has_table(VERSION_TABLE):
        return None
    return connection.execute(text(f"SELECT version_num FROM {VERSION_TABLE}")).scalar()


# The ORM's tables (tests/store/test_migrations.py checks them against models.Base), named here so
# that the bottom floor need not import the models above it.
SCHEMA_TABLES = frozenset(
    {
        "actuator", "actuator_input", "agent", "core", "dead_pool", "generation_stat", "life",
        "mutation", "neuron", "offspring_plan", "population", "sensor", "substrate",
        "substrate_port", "synapse", "tuning", "world_checkpoint", "world_stat",
    }
)  # fmt: skip


# The views the migrations make (analysis/ready.py's VIEWS; tests/store/test_migrations.py checks
# them): with SCHEMA_TABLES, what `dxnn sql`'s reader may read on PostgreSQL (sql_reader.py).
SCHEMA_VIEWS = frozenset(
    {
        "agent_ancestry", "agent_life", "agent_overview", "champion_line", "descendant_count",
        "generation_diversity", "lineage_survival", "offspring_gain", "operator_effect",
        "operator_usage", "run_summary", "species_size", "tuning_effort", "tuning_phase",
    }
)  # fmt: skip


def _our_tables_exist(connection: Connection) -> bool:
    names = set(inspect(connection).get_table_names())
    return bool(names & SCHEMA_TABLES)
