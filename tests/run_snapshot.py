"""What must be identical between two runs with the same seed (wall times and ids aside)."""

from __future__ import annotations

import json

from sqlalchemy import select
from sqlalchemy.orm import aliased

from dxnn_db.models import Agent, GenerationStat, Mutation, Population, Tuning
from dxnn_db.models.convert import load_genotype, load_genotypes


def snapshot(store, name: str) -> dict:
    with store.read() as session:
        population = session.scalars(select(Population).where(Population.name == name)).one()
        parent = aliased(Agent)
        agents = [
            (
                a.serial,
                p_serial,
                a.born_generation,
                a.died_generation,
                a.status,
                a.fitness,
                a.evaluations,
                a.neuron_count,
                a.fingerprint,
            )
            for a, p_serial in session.execute(
                select(Agent, parent.serial)
                .outerjoin(parent, parent.id == Agent.parent_id)
                .where(Agent.population_id == population.id)
                .order_by(Agent.serial)
            )
        ]
        tunings = session.execute(
            select(
                Agent.serial,
                Tuning.generation,
                Tuning.fitness,
                Tuning.evaluations,
                Tuning.goal_evaluation,
                Tuning.max_mistakes,
                Tuning.champion_test,
            )
            .join(Agent, Agent.id == Tuning.agent_id)
            .where(Agent.population_id == population.id)
            .order_by(Tuning.generation, Agent.serial)
        ).all()
        mutations = session.execute(
            select(
                Agent.serial,
                Mutation.seq,
                Mutation.generation,
                Mutation.operator,
                Mutation.element,
                Mutation.info,
            )
            .join(Agent, Agent.id == Mutation.agent_id)
            .where(Agent.population_id == population.id)
            .order_by(Agent.serial, Mutation.seq)
        ).all()
        stats = [
            (
                s.generation,
                s.evaluations,
                s.population_size,
                s.best_fitness,
                s.mean_fitness,
                s.min_fitness,
                s.mean_neurons,
                s.diversity,
                s.champion_serial,
                s.solved,
            )
            for s in session.scalars(
                select(GenerationStat)
                .where(GenerationStat.population_id == population.id)
                .order_by(GenerationStat.generation)
            )
        ]
        champion = None
        if population.champion_serial is not None:
            agent_id = session.scalar(
                select(Agent.id).where(
                    Agent.population_id == population.id, Agent.serial == population.champion_serial
                )
            )
            champion = load_genotype(session, agent_id, "champion")
        # Every kept genotype, by serial (its core type, substrate and CPPN included).
        serial_of = dict(
            session.execute(
                select(Agent.id, Agent.serial).where(Agent.population_id == population.id)
            ).all()
        )
        loaded = load_genotypes(session.connection(), {i: str(s) for i, s in serial_of.items()})
        genotypes = {serial_of[i]: genotype for i, (_, genotype) in loaded.items()}
        return {
            "population": (
                population.stage,
                population.outcome,
                population.generation,
                population.evaluations,
                population.champion_serial,
                population.next_serial,
            ),
            "stats": stats,
            "agents": agents,
            "tunings": [tuple(t) for t in tunings],
            "mutations": [tuple(m) for m in mutations],
            "champion": champion,
            "genotypes": genotypes,
        }


def world_snapshot(store, name: str) -> dict:
    """A steady-state run's rows beside `snapshot`'s: lives, the dead pool over time, statistics
    (wall times aside) and checkpoints — by serial and evaluation, never by database id."""
    from sqlalchemy import text

    base = snapshot(store, name)
    with store.read() as session:
        population = session.scalars(select(Population).where(Population.name == name)).one()

        def rows(query: str) -> list[tuple]:
            return [tuple(r) for r in session.execute(text(query), {"p": population.id})]

        base["species"] = rows(
            "SELECT serial, species FROM agent WHERE population_id = :p ORDER BY serial"
        )
        base["lives"] = rows(
            "SELECT l.evaluation, a.serial, l.species, l.phase, l.start_step, l.end_step, "
            "l.fitness, l.plants, l.poison, l.prey, l.cause FROM life l JOIN agent a "
            "ON a.id = l.agent_id WHERE l.population_id = :p ORDER BY l.evaluation"
        )
        base["pool"] = rows(
            "SELECT a.serial, d.species, d.fitness, d.entered_at, d.left_at, d.left_reason "
            "FROM dead_pool d JOIN agent a ON a.id = d.agent_id WHERE d.population_id = :p "
            "ORDER BY d.entered_at, a.serial"
        )
        base["stats"] = rows(
            "SELECT species, evaluations, step, living, pool_size, mean_fitness, max_fitness, "
            "pool_best, mean_neurons, diversity, mean_life_fitness FROM world_stat "
            "WHERE population_id = :p ORDER BY evaluations, species"
        )
        base["checkpoints"] = [
            (evaluations, step, json.dumps(json.loads(state) if isinstance(state, str) else state))
            for evaluations, step, state in session.execute(
                text(
                    "SELECT evaluations, step, state FROM world_checkpoint "
                    "WHERE population_id = :p ORDER BY evaluations"
                ),
                {"p": population.id},
            )
        ]
    return base
