"""The population average as Sher's benchmarker samples it (analysis/fitness_curves.py): in the
middle of a generation, agents not yet re-tuned hold the fitness they entered it with."""

from __future__ import annotations

import pytest
from sqlalchemy import select

from dxnn_db.analysis.fitness_curves import sampled_average
from dxnn_db.models import Agent, GenerationStat, Population, Tuning


@pytest.fixture
def run(sqlite_store, dxnn_inprocess, sqlite_url):
    args = ["run", "xor", "--name", "x", "--seed", "3", "--max-generations", "4"]
    result = dxnn_inprocess(*args, "--set", "population_size=6", "--db", sqlite_url)
    assert result.returncode == 0, result.stderr
    with sqlite_store.read() as session:
        population = session.scalar(select(Population).where(Population.name == "x"))
        ends = dict(
            session.execute(
                select(GenerationStat.generation, GenerationStat.evaluations).where(
                    GenerationStat.population_id == population.id
                )
            ).all()
        )
        rows = session.execute(
            select(Tuning.agent_id, Tuning.generation, Tuning.fitness, Agent.parent_id)
            .join(Agent, Agent.id == Tuning.agent_id)
            .where(Agent.population_id == population.id)
        ).all()
    yield sqlite_store, ends, rows


def _fresh(rows, g):
    values = [r.fitness for r in rows if r.generation == g]
    return sum(values) / len(values)


def test_at_a_generations_end_every_agent_holds_its_new_fitness(run):
    store, ends, rows = run
    with store.read() as session:
        for g in sorted(ends):
            assert sampled_average(session, "x", ends[g]) == pytest.approx(_fresh(rows, g))


def test_just_after_a_generation_starts_every_agent_holds_what_it_entered_with(run):
    """One evaluation into generation g: no agent has finished, so a survivor counts with its
    fitness of g - 1 and an offspring with its parent's."""
    store, ends, rows = run
    g = sorted(ends)[2]
    before = {r.agent_id: r.fitness for r in rows if r.generation == g - 1}
    entered = [before.get(r.agent_id, before.get(r.parent_id)) for r in rows if r.generation == g]
    assert None not in entered
    with store.read() as session:
        sampled = sampled_average(session, "x", ends[g - 1] + 1)
    assert sampled == pytest.approx(sum(entered) / len(entered))
    assert sampled != pytest.approx(_fresh(rows, g))  # the two samplings differ here
