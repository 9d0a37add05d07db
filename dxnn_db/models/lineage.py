"""An agent's ancestry read from the tables: its lineage and the mutations that made it.

Reads only; they live on the models floor so that both the analysis (`analysis/queries.py`) and the
genotype export (`evolution/transfer.py`) use them without one floor climbing to the other.
"""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from .history import Mutation
from .population import Agent


def lineage(session: Session, agent_id: int) -> list[Agent]:
    """The agent and its ancestors, oldest first (a recursive CTE over parent_id)."""
    chain = select(Agent.id, Agent.parent_id, Agent.born_generation).where(Agent.id == agent_id)
    chain = chain.cte("lineage", recursive=True)
    chain = chain.union_all(
        select(Agent.id, Agent.parent_id, Agent.born_generation).join(
            chain, Agent.id == chain.c.parent_id
        )
    )
    ids = [row.id for row in session.execute(select(chain.c.id))]
    agents = {a.id: a for a in session.scalars(select(Agent).where(Agent.id.in_(ids)))}
    return [agents[i] for i in reversed(ids)]


def history(session: Session, agent_id: int) -> list[Mutation]:
    """The paper's History list: every mutation that made the agent, through its ancestors."""
    ancestors = lineage(session, agent_id)
    order = {agent.id: position for position, agent in enumerate(ancestors)}
    rows = session.scalars(select(Mutation).where(Mutation.agent_id.in_(order))).all()
    return sorted(rows, key=lambda m: (order[m.agent_id], m.seq))
