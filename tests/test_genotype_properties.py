"""Property: random sequences of construct / clone / delete / export / import keep every invariant,
and clones and file round trips are exact — on SQLite and PostgreSQL."""

from __future__ import annotations

import dataclasses
import itertools
import json

from genotype_strategies import genotypes
from hypothesis import given
from hypothesis import strategies as st
from sqlalchemy import select

from dxnn_db.analysis.check import check
from dxnn_db.config import resolve
from dxnn_db.evolution.transfer import export_agent, import_agent
from dxnn_db.models import Agent, Population
from dxnn_db.models.convert import insert_genotype, load_genotype
from dxnn_db.mutators.clone import clone_agent, delete_genotype
from dxnn_db.sims.registry import Port, ScapeSpec, register

SENSORS = [("near", 2), ("far", 3)]
ACTUATORS = [("drive", 2), ("signal", 1)]
register(
    ScapeSpec(
        "test-two-ports", tuple(Port(*p) for p in SENSORS), tuple(Port(*p) for p in ACTUATORS)
    )
)

operations = st.lists(
    st.one_of(
        st.tuples(st.just("construct"), genotypes(sensors=SENSORS, actuators=ACTUATORS)),
        st.tuples(st.sampled_from(["clone", "delete", "round_trip"]), st.integers(0, 20)),
    ),
    min_size=1,
    max_size=8,
)
_names = itertools.count()


def _same(a, b) -> bool:
    return dataclasses.replace(a, label="") == dataclasses.replace(b, label="")


@given(operations)
def test_random_operation_sequences_keep_the_store_consistent(store, steps):
    name = f"prop-{next(_names)}"
    expected: dict[int, object] = {}  # agent id -> the genotype it must hold
    with store.transaction() as session:
        population = Population(
            name=name, scape="test-two-ports", seed=0, config=resolve("xor").to_dict()
        )
        session.add(population)
        session.flush()
        serials = itertools.count()
        for action, argument in steps:
            living = sorted(expected)
            if action == "construct":
                agent = Agent(population_id=population.id, serial=next(serials))
                session.add(agent)
                session.flush()
                insert_genotype(session, agent.id, argument)
                expected[agent.id] = argument
            elif not living:
                continue
            elif action == "clone":
                source = living[argument % len(living)]
                copy = clone_agent(session, source, serial=next(serials), born_generation=1)
                expected[copy] = expected[source]
            elif action == "delete":
                victim = living[argument % len(living)]
                agent = session.get(Agent, victim)
                agent.status, agent.died_generation = "dead", 0
                session.flush()
                delete_genotype(session, victim)
                del expected[victim]
            else:
                source = session.get(Agent, living[argument % len(living)])
                document = json.loads(json.dumps(export_agent(session, population, source)))
                target, imported = import_agent(session, document, "file", f"{name}-imports")
                expected[imported.id] = expected[source.id]
                session.flush()
            assert check(session) == []
            for agent_id, genotype in expected.items():
                assert _same(load_genotype(session, agent_id), genotype)
        kept = session.scalars(select(Agent.id).where(Agent.population_id == population.id)).all()
        assert set(expected) - set(kept) <= {
            a for a in expected if session.get(Agent, a).population_id != population.id
        }
