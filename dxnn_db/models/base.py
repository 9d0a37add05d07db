"""Declarative base: constraint naming (so migrations name things the same on every back end)."""

from __future__ import annotations

from typing import Any

from sqlalchemy import JSON, MetaData
from sqlalchemy.orm import DeclarativeBase

from ..leasing import utcnow  # noqa: F401  (the models' timestamps)

NAMING_CONVENTION = {
    "ix": "ix_%(table_name)s_%(column_0_N_name)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_N_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING_CONVENTION)
    type_annotation_map = {dict[str, Any]: JSON, list[Any]: JSON}


def one_of(column: str, values: tuple[str, ...]) -> str:
    """SQL text for a CHECK that a string column holds one of `values`."""
    return f"{column} IN ({', '.join(repr(v) for v in values)})"
