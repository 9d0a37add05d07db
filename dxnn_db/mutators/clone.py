"""Clone and delete genotypes in SQL.

Elements are numbered within their core and refer to each other by number, so a clone is one
INSERT … SELECT per element table that substitutes only the core id: nothing is read into Python.
"""

from __future__ import annotations

from sqlalchemy import bindparam, delete, insert, select
from sqlalchemy.orm import Session

from ..errors import UserError
from ..models import GENOME_TABLES, Agent, Core
from ..models.convert import core_of


def _copy_elements(table):
    t = table.__table__
    columns = [c for c in t.columns if c.name not in ("id", "core_id")]
    return insert(t).from_select(
        ["core_id", *(c.name for c in columns)],
        select(bindparam("new"), *columns).where(t.c.core_id == bindparam("old")),
    )


_core = Core.__table__
_COPY_CORE = (
    insert(_core)
    .from_select(
        ["agent_id", "kind", "generation", "parameters"],
        select(bindparam("agent"), _core.c.kind, _core.c.generation, _core.c.parameters).where(
            _core.c.id == bindparam("old")
        ),
    )
    .returning(_core.c.id)
)
# Built once: the statements are the same for every clone, only the two core ids change.
_COPY_ELEMENTS = [_copy_elements(table) for table in GENOME_TABLES]
_agent = Agent.__table__
_INSERT_AGENT = (
    insert(_agent)
    .values(
        **{c: bindparam(c) for c in ("population_id", "serial", "parent_id", "born_generation")}
    )
    .returning(_agent.c.id)
)


def clone_agent(
    session: Session,
    agent_id: int,
    *,
    serial: int,
    born_generation: int,
    population_id: int | None = None,
) -> int:
    """A new agent whose genotype is an exact copy of `agent_id`'s; returns the new agent's id.

    The copy gets parent_id = the original (lineage) and no fitness until it is tuned; its
    derived columns (neuron_count, fingerprint) are written by the mutation phase that follows
    (models/convert.write_topology)."""
    parent = session.get(Agent, agent_id)
    if parent is None:
        raise UserError(f"no agent with id {agent_id}")
    return clone(
        session,
        agent_id,
        core_of(session, agent_id).id,
        serial=serial,
        born_generation=born_generation,
        population_id=population_id or parent.population_id,
    )[0]


def clone(
    session: Session,
    parent_id: int,
    parent_core: int,
    *,
    serial: int,
    born_generation: int,
    population_id: int,
) -> tuple[int, int]:
    """`clone_agent` for a caller that knows the parent's core: (new agent id, new core id)."""
    connection = session.connection()
    new_agent = connection.execute(
        _INSERT_AGENT,
        {
            "population_id": population_id,
            "serial": serial,
            "parent_id": parent_id,
            "born_generation": born_generation,
        },
    ).scalar_one()
    new_core = connection.execute(_COPY_CORE, {"agent": new_agent, "old": parent_core}).scalar_one()
    for statement in _COPY_ELEMENTS:  # in foreign-key order
        connection.execute(statement, {"new": new_core, "old": parent_core})
    return new_agent, new_core


def delete_genotype(session: Session, agent_id: int) -> None:
    """Remove the agent's core and elements; its agent, mutation and tuning rows stay (lineage)."""
    core = core_of(session, agent_id).id
    for table in reversed(GENOME_TABLES):
        session.execute(delete(table).where(table.__table__.c.core_id == core))
    session.execute(delete(Core).where(Core.id == core))
