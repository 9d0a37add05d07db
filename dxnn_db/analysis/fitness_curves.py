"""Fitness per generation of a batch of runs, read back for curves against evaluations (the
T-maze benchmark's best-run and population-average curves, docs/tmaze.md)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from ..models import GenerationStat, Population
from ..models.populations import champion


def generation_histories(session: Session, names: Sequence[str]) -> list[dict[str, Any]]:
    """Per run, in the order of `names`: name, seed, evaluations, its champion's agent id (None
    without agents) and per generation its cumulative evaluations, best and mean fitness."""
    populations = session.scalars(select(Population).where(Population.name.in_(names))).all()
    order = {name: i for i, name in enumerate(names)}
    histories = []
    for population in sorted(populations, key=lambda p: order[p.name]):
        stats = session.execute(
            select(
                GenerationStat.evaluations, GenerationStat.best_fitness, GenerationStat.mean_fitness
            )
            .where(GenerationStat.population_id == population.id)
            .order_by(GenerationStat.generation)
        ).all()
        agent = champion(session, population)
        histories.append(
            {
                "name": population.name,
                "seed": population.seed,
                "evaluations": population.evaluations,
                "champion_id": agent.id if agent is not None else None,
                "generations": [
                    {"evaluations": int(e), "best": float(b), "mean": float(m)} for e, b, m in stats
                ],
            }
        )
    return histories
