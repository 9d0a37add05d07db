"""Clone and delete genotypes in SQL.

Elements are numbered within their core and refer to each other by number, so a clone is one
INSERT … SELECT per element table that substitutes only the core id: nothing is read into Python.
Any number of offspring are cloned with the same handful of statements: each copies the rows of
every new agent's parent (agent.parent_id leads from the new core to the one it copies).
"""

from __future__ import annotations

from collections.abc import Sequence

from sqlalchemy import bindparam, delete, insert, select
from sqlalchemy.engine import Connection
from sqlalchemy.orm import Session

from ..errors import UserError
from ..models import GENOME_TABLES, Agent, Core, Substrate, SubstratePort
from ..models.convert import core_of, insert_agents
from ..store import pipelined

_agent, _core = Agent.__table__, Core.__table__
_new = bindparam("agents", expanding=True)
_parent_core = _core.alias("parent_core")
_COPY_CORES = insert(_core).from_select(
    ["agent_id", "kind", "generation", "parameters"],
    select(_agent.c.id, _parent_core.c.kind, _parent_core.c.generation, _parent_core.c.parameters)
    .join(_parent_core, _parent_core.c.agent_id == _agent.c.parent_id)
    .where(_agent.c.id.in_(_new)),
)
# The new cores with their kinds: a substrate core's own rows are copied only when there is one
# (two statements fewer per batch of a neural population).
_COPY_CORES_RETURNING = _COPY_CORES.returning(_core.c.agent_id, _core.c.id, _core.c.kind)
_NEW_CORES = select(_core.c.agent_id, _core.c.id, _core.c.kind).where(_core.c.agent_id.in_(_new))


def _copy_elements(table):
    """Copy the rows of each new agent's parent's core into the new agent's core."""
    t = table.__table__
    columns = [c for c in t.columns if c.name not in ("id", "core_id")]
    parent, child = _core.alias("parent"), _core.alias("child")
    return insert(t).from_select(
        ["core_id", *(c.name for c in columns)],
        select(child.c.id, *columns)
        .join(parent, parent.c.id == t.c.core_id)
        .join(_agent, _agent.c.parent_id == parent.c.agent_id)
        .join(child, child.c.agent_id == _agent.c.id)
        .where(_agent.c.id.in_(_new)),
    )


_COPY_ELEMENTS = [_copy_elements(table) for table in GENOME_TABLES]  # in foreign-key order
_SUBSTRATE_TABLES = (Substrate, SubstratePort)
_COPY_NETWORK = [_copy_elements(table) for table in GENOME_TABLES if table not in _SUBSTRATE_TABLES]


def clone_offspring(
    connection: Connection,
    population_id: int,
    offspring: Sequence[tuple[int, int]],
    born_generation: int,
    species: str | None = None,
) -> dict[int, tuple[int, int]]:
    """New agents (serial, parent agent id), each an exact copy of its parent's genotype, with
    parent_id set (lineage) and no fitness until tuned; returns serial -> (agent id, core id).
    Their derived columns (neuron_count, fingerprint) are the mutation phase's to write."""
    if not offspring:
        return {}
    agents = insert_agents(
        connection,
        population_id,
        born_generation,
        [(serial, parent, species) for serial, parent in offspring],
    )
    ids = {"agents": list(agents.values())}
    if connection.dialect.insert_returning:
        made = connection.execute(_COPY_CORES_RETURNING, ids).all()
    else:
        connection.execute(_COPY_CORES, ids)
        made = connection.execute(_NEW_CORES, ids).all()
    cores = {agent: core for agent, core, _ in made}
    substrates = any(kind == "substrate" for _, _, kind in made)
    with pipelined(connection):  # writes only: one round trip on PostgreSQL
        for statement in _COPY_ELEMENTS if substrates else _COPY_NETWORK:
            connection.execute(statement, ids)
    return {serial: (agent, cores[agent]) for serial, agent in agents.items()}


def clone_agent(
    session: Session,
    agent_id: int,
    *,
    serial: int,
    born_generation: int,
    population_id: int | None = None,
) -> int:
    """A new agent whose genotype is an exact copy of `agent_id`'s; returns the new agent's id."""
    parent = session.get(Agent, agent_id)
    if parent is None:
        raise UserError(f"no agent with id {agent_id}")
    core_of(session, agent_id)  # a clear error when the parent has no genotype
    made = clone_offspring(
        session.connection(),
        population_id or parent.population_id,
        [(serial, agent_id)],
        born_generation,
    )
    return made[serial][0]


def delete_genotype(session: Session, agent_id: int) -> None:
    """Remove the agent's core and elements; its agent, mutation and tuning rows stay (lineage)."""
    core = core_of(session, agent_id).id
    for table in reversed(GENOME_TABLES):
        session.execute(delete(table).where(table.__table__.c.core_id == core))
    session.execute(delete(Core).where(Core.id == core))
