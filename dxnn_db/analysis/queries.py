"""Ready queries: walk lineage, read a population's history (the ancestry reads live on the models
floor, models/lineage.py, and the finders in models/populations.py: population by name, agent
by reference, champion)."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from ..models import Tuning
from ..models.lineage import history, lineage
from ..models.populations import champion, find_agent, find_population

__all__ = ["champion", "find_agent", "find_population", "history", "lineage", "tunings"]


def tunings(session: Session, agent_id: int) -> list[Tuning]:
    return list(
        session.scalars(
            select(Tuning).where(Tuning.agent_id == agent_id).order_by(Tuning.generation)
        )
    )
