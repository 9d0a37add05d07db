"""Where populations are: one row per population (`dxnn list` / `status`), and one population's
configuration and generations (`dxnn status NAME`). A constant number of queries, whatever the
number of populations."""

from __future__ import annotations

import socket
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from ..evolution.lease import holder_description, lease_is_free
from ..models import Agent, GenerationStat, Population


def population_rows(session: Session, name: str | None = None) -> list[dict[str, Any]]:
    """Every population (or the one named), oldest first, with its latest generation's figures."""
    latest = (
        select(GenerationStat.population_id, func.max(GenerationStat.generation).label("g"))
        .group_by(GenerationStat.population_id)
        .subquery()
    )
    alive = (
        select(Agent.population_id, func.count().label("n"))
        .where(Agent.status == "alive")
        .group_by(Agent.population_id)
        .subquery()
    )
    query = (
        select(Population, GenerationStat.best_fitness, GenerationStat.diversity, alive.c.n)
        .outerjoin(latest, latest.c.population_id == Population.id)
        .outerjoin(
            GenerationStat,
            (GenerationStat.population_id == Population.id)
            & (GenerationStat.generation == latest.c.g),
        )
        .outerjoin(alive, alive.c.population_id == Population.id)
        .order_by(Population.id)
    )
    if name is not None:
        query = query.where(Population.name == name)
    host = socket.gethostname()
    return [
        {
            "name": population.name,
            "scape": population.scape,
            "seed": population.seed,
            "generation": population.generation,
            "stage": population.stage,
            "outcome": population.outcome,
            "evaluations": population.evaluations,
            "alive": alive_count or 0,
            "champion": (
                f"{population.name}/{population.champion_serial}"
                if population.champion_serial is not None
                else None
            ),
            "best_fitness": best,
            "diversity": diversity,
            "running": None if lease_is_free(population, host) else holder_description(population),
            "created_at": population.created_at.isoformat(timespec="seconds"),
        }
        for population, best, diversity, alive_count in session.execute(query)
    ]


def population_detail(session: Session, population: Population) -> dict[str, Any]:
    """The population's row, its stored configuration and every generation's statistics."""
    row = population_rows(session, population.name)[0]
    row["config"] = population.config
    row["generations"] = [
        {
            "generation": s.generation,
            "evaluations": s.evaluations,
            "best_fitness": s.best_fitness,
            "mean_fitness": s.mean_fitness,
            "min_fitness": s.min_fitness,
            "mean_neurons": s.mean_neurons,
            "diversity": s.diversity,
            "population_size": s.population_size,
            "champion": s.champion_serial,
            "solved": s.solved,
            "wall_time": s.wall_time,
        }
        for s in session.scalars(
            select(GenerationStat)
            .where(GenerationStat.population_id == population.id)
            .order_by(GenerationStat.generation)
        )
    ]
    return row


def diversity_by_generation(session: Session, names: list[str]) -> dict[int, float]:
    """Mean Minimum Diversity per generation over the named runs (those that reached it)."""
    rows = session.execute(
        select(GenerationStat.generation, func.avg(GenerationStat.diversity))
        .join(Population, Population.id == GenerationStat.population_id)
        .where(Population.name.in_(names))
        .group_by(GenerationStat.generation)
        .order_by(GenerationStat.generation)
    )
    return {generation: float(mean) for generation, mean in rows}
