"""What `dxnn db downgrade REV` would drop, found by doing it: the migration runs in a transaction
that is rolled back, and the tables and columns it removed are counted (rows; values of a
column). Both backends' DDL is transactional (SQLite's through the store's own BEGIN), so the dry
run changes nothing; Alembic's refusal of a revision raises here as it would for the real one."""

from __future__ import annotations

from dataclasses import dataclass, field

from sqlalchemy import Connection, inspect, text

from ..store import VERSION_TABLE, Store, alembic_config, current_revision


@dataclass(frozen=True)
class DowngradeLoss:
    before: str | None  # the revisions, None for base / empty
    after: str | None
    tables: dict[str, int] = field(default_factory=dict)  # dropped table -> its rows
    columns: dict[str, int] = field(default_factory=dict)  # "table.column" -> values not NULL

    @property
    def rows(self) -> int:
        return sum(self.tables.values()) + sum(self.columns.values())

    def describe(self) -> str:
        """E.g. '12 life rows, 3 world_stat rows and the column agent.species (40 values)'."""
        parts = [f"{count:,} {table} rows" for table, count in self.tables.items()]
        parts += [
            f"the column {column} ({count:,} value{'' if count == 1 else 's'})"
            for column, count in self.columns.items()
        ]
        if not parts:
            return "no tables and no columns"
        return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]


def _columns(connection: Connection) -> dict[str, set[str]]:
    """Every table's columns, by name; a table of another schema than the default one (the
    job queue's `dxnn_queue` on PostgreSQL) as SCHEMA.TABLE."""
    inspector = inspect(connection)  # a new inspector: an old one caches the names it saw
    schemas: list[str | None] = [None]
    if connection.dialect.name == "postgresql":
        default = inspector.default_schema_name
        schemas += [
            name
            for name in inspector.get_schema_names()
            if name != default and name != "information_schema" and not name.startswith("pg_")
        ]
    found = {}
    for schema in schemas:
        for table in inspector.get_table_names(schema=schema):
            if table != VERSION_TABLE:
                columns = inspector.get_columns(table, schema=schema)
                found[table if schema is None else f"{schema}.{table}"] = {
                    c["name"] for c in columns
                }
    return found


def _quoted(table: str) -> str:
    return ".".join(f'"{part}"' for part in table.split("."))


def downgrade_loss(store: Store, revision: str) -> DowngradeLoss:
    """What downgrading `store` to `revision` drops, without dropping it."""
    from alembic import command

    with store.engine.connect() as connection:
        transaction = connection.begin()
        try:
            before, had = current_revision(connection), _columns(connection)
            command.downgrade(alembic_config(connection), revision)
            after, has = current_revision(connection), _columns(connection)
        finally:
            transaction.rollback()
        dropped = [table for table in had if table not in has]
        narrowed = [
            (table, column)
            for table in had
            if table in has
            for column in sorted(had[table] - has[table])
        ]
        with connection.begin():
            tables = {
                table: connection.execute(
                    text(f"SELECT count(*) FROM {_quoted(table)}")
                ).scalar_one()
                for table in sorted(dropped)
            }
            columns = {
                f"{table}.{column}": connection.execute(
                    text(f'SELECT count("{column}") FROM {_quoted(table)}')
                ).scalar_one()
                for table, column in narrowed
            }
    return DowngradeLoss(before, after, tables, columns)
