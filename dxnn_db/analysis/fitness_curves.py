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


def sampled_average(session: Session, name: str, evaluations: int) -> float | None:
    """The population's average fitness at `evaluations` as Sher's benchmarker samples it
    (`population_monitor:gather_STATS`, every 500 evaluations, in the middle of a generation):
    the mean over the agents of the generation being tuned of the fitness their records hold at
    that moment — a finished tuning phase's, else the one it entered the generation with: a
    survivor its last phase's, an offspring its parent's (DXNN2 clones an agent with its
    fitness), a seed 0 (the record's default). Its agents tune concurrently at one rate, as
    Sher's exoselves run in parallel: after e evaluations of the generation each agent has spent
    min(n_i, t) of its n_i, with t such that these sum to e, and the agents with n_i <= t have
    finished. None before the first generation ends."""
    from ..models import Agent, Tuning

    population = session.scalar(select(Population).where(Population.name == name))
    ends = dict(
        session.execute(
            select(GenerationStat.generation, GenerationStat.evaluations).where(
                GenerationStat.population_id == population.id
            )
        ).all()
    )
    if not ends:
        return None
    generation = next((g for g in sorted(ends) if ends[g] >= evaluations), max(ends))
    elapsed = evaluations - ends.get(generation - 1, 0)
    rows = session.execute(
        select(
            Tuning.agent_id, Tuning.generation, Tuning.fitness, Tuning.evaluations, Agent.parent_id
        )
        .join(Agent, Agent.id == Tuning.agent_id)
        .where(
            Agent.population_id == population.id,
            Tuning.generation.in_((generation - 1, generation)),
        )
    ).all()
    before = {r.agent_id: r.fitness for r in rows if r.generation == generation - 1}
    tuned = [r for r in rows if r.generation == generation]
    spent = sorted(r.evaluations for r in tuned)
    t, used, left = 0.0, 0, len(spent)  # the evaluations each unfinished agent has spent
    for n in spent:
        if used + n * left > elapsed:
            break
        used += n
        left -= 1
        t = n
    if left:
        t = max(t, (elapsed - used) / left)
    values = [
        r.fitness if r.evaluations <= t else before.get(r.agent_id, before.get(r.parent_id, 0.0))
        for r in tuned
    ]
    return sum(values) / len(values)
