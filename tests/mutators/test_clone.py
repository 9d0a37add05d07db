"""Clone in SQL, delete keeping lineage, load as plain data."""

from __future__ import annotations

import dataclasses

from sqlalchemy import func, insert, select

from dxnn_db.analysis.check import check
from dxnn_db.config import resolve
from dxnn_db.evolution.initialize import create_population
from dxnn_db.models import Agent, Core, Mutation, Neuron, Synapse
from dxnn_db.models.convert import load_genotype, write_topology
from dxnn_db.mutators.clone import clone_agent, delete_genotype


def _population(session, size=2):
    config = resolve("dpb-v", sets=[f"population_size={size}"])
    return create_population(session, name="p", scape="dpb-v", config=config, seed=3)


def test_clone_is_exact_and_records_lineage(store):
    with store.transaction() as session:
        population = _population(session)
        parent = session.scalars(select(Agent).where(Agent.serial == 0)).one()
        child_id = clone_agent(session, parent.id, serial=7, born_generation=1)
        original = load_genotype(session, parent.id, "x")
        copy = load_genotype(session, child_id, "x")
        assert copy == original
        child = session.get(Agent, child_id)
        assert (child.parent_id, child.serial, child.born_generation) == (parent.id, 7, 1)
        assert child.population_id == population.id and child.fitness is None
        assert child.neuron_count == 0 and child.fingerprint is None  # the mutation phase's job
        write_topology(session.connection(), [(child_id, copy)])
        session.refresh(child)
        assert (child.neuron_count, child.fingerprint) == (parent.neuron_count, parent.fingerprint)
        assert check(session) == []


def test_clone_copies_rows_without_touching_the_original(store):
    with store.transaction() as session:
        _population(session, size=1)
        parent = session.scalars(select(Agent)).one()
        child_id = clone_agent(session, parent.id, serial=1, born_generation=1)
        child_core = session.scalars(select(Core.id).where(Core.agent_id == child_id)).one()
        session.execute(
            Synapse.__table__.update()
            .where(Synapse.core_id == child_core)
            .values(weights=[0.0] * 6)
        )
        assert load_genotype(session, parent.id, "x").synapses[0].weights != (0.0,) * 6
        assert session.scalar(select(func.count()).select_from(Core)) == 2


def test_delete_keeps_agent_and_mutation_rows(store):
    with store.transaction() as session:
        _population(session, size=1)
        agent = session.scalars(select(Agent)).one()
        session.execute(
            insert(Mutation).values(
                agent_id=agent.id,
                generation=1,
                seq=0,
                operator="add_bias",
                element="neuron 0",
                info={},
            )
        )
        agent.status, agent.died_generation = "dead", 0
        session.flush()
        delete_genotype(session, agent.id)
        assert session.scalar(select(func.count()).select_from(Neuron)) == 0
        assert session.scalar(select(func.count()).select_from(Core)) == 0
        assert session.get(Agent, agent.id) is not None
        assert session.scalar(select(func.count()).select_from(Mutation)) == 1
        assert check(session) == []


def test_loaded_genotype_is_immutable_plain_data(store):
    with store.transaction() as session:
        _population(session, size=1)
        agent = session.scalars(select(Agent)).one()
        genotype = load_genotype(session, agent.id)
    assert genotype.label == "p/0"
    try:
        genotype.neurons[0].layer = 0.5
    except dataclasses.FrozenInstanceError:
        pass
    else:
        raise AssertionError("a loaded genotype must be frozen")
    assert isinstance(genotype.synapses, tuple) and isinstance(genotype.synapses[0].weights, tuple)
