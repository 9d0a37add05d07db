"""The database itself enforces the schema's rules, on SQLite and PostgreSQL alike.

Alembic's autogenerate cannot see CHECK constraints, so each one is tested here against the migrated
database: a valid statement is accepted first (so no test passes because the row was broken in some
other way), then a statement that breaks exactly that constraint raises IntegrityError naming it.
Every statement runs in its own transaction; accepted ones are rolled back.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pytest
from sqlalchemy import (
    CheckConstraint,
    PrimaryKeyConstraint,
    UniqueConstraint,
    insert,
    inspect,
    select,
    update,
)
from sqlalchemy.exc import DataError, IntegrityError

from dxnn_db.config import resolve
from dxnn_db.evolution.initialize import create_population
from dxnn_db.models import (
    Actuator,
    ActuatorInput,
    Agent,
    Base,
    Core,
    Neuron,
    Population,
    Sensor,
    Substrate,
    SubstratePort,
    Synapse,
)
from dxnn_db.models.world import Life, PoolEntry, WorldStat
from dxnn_db.store import VERSION_TABLE


@pytest.fixture
def seeded(store):
    """Population xor-1 with two seed agents: each core has sensor 0 (2 values), neuron 0, block
    synapse 0 from the sensor into the neuron, and actuator 0 (1 value) reading neuron 0."""
    with store.transaction() as session:
        config = resolve("xor", sets=["population_size=2"])
        create_population(session, name="xor-1", scape="xor", config=config, seed=1)
    return store


def core_ids(store) -> list[int]:
    with store.read() as session:
        return list(session.scalars(select(Core.id).order_by(Core.id)))


def accepts(store, statement) -> None:
    with store.transaction() as session:
        session.execute(statement)
        session.flush()
        session.rollback()


def rejects(store, statement) -> IntegrityError:
    with pytest.raises(IntegrityError) as raised, store.transaction() as session:
        session.execute(statement)
    return raised.value


# --- CHECK constraints ----------------------------------------------------------------------------


def synapse(core_id: int, **fields: Any):
    """INSERT of a synapse into neuron 0; by default a valid link from neuron 0 to itself."""
    row = dict(
        core_id=core_id,
        number=10,
        to_neuron=0,
        link_type="neuron",
        from_neuron=0,
        vector_length=1,
        weights=[0.5],
        modulatory=False,
    )
    return insert(Synapse).values(**{**row, **fields})


SINGLE = dict(link_type="single", from_neuron=None, from_sensor=0, sensor_index=1)
BLOCK = dict(link_type="block", from_neuron=None, from_sensor=0, vector_length=2, weights=[1, 2])
ALL = dict(link_type="all", from_neuron=None, sensor_list=[0], vector_length=2, weights=[1, 2])


@dataclass(frozen=True)
class Check:
    constraint: str
    valid: Any  # core id -> statement
    invalid: Any
    # Names the database may report: a bogus link type also breaks one_source, which implies it.
    also: tuple[str, ...] = ()
    setup: Any = None  # core id -> a statement committed first (a row the case's row needs)


def _update(model, **values):
    return lambda core_id: update(model).values(**values)


def _element(model, **values):
    return lambda core_id: update(model).where(model.core_id == core_id).values(**values)


def _core(**values):
    return lambda core_id: update(Core).where(Core.id == core_id).values(**values)


def _synapse(**fields):
    return lambda core_id: synapse(core_id, **fields)


def _owner(core_id: int) -> dict:
    """The agent and population of the core, as subqueries (for the steady-state rows)."""
    agent = select(Core.agent_id).where(Core.id == core_id).scalar_subquery()
    population = (
        select(Agent.population_id).join(Core, Core.agent_id == Agent.id).where(Core.id == core_id)
    ).scalar_subquery()
    return {"agent_id": agent, "population_id": population}


def _life(**fields):
    row = dict(
        species="prey", evaluation=1, phase=0, start_step=0, end_step=9, fitness=1.0,
        plants=1, poison=0, prey=0, cause="energy",
    )  # fmt: skip
    return lambda core_id: insert(Life).values(**_owner(core_id), **{**row, **fields})


def _pool(**fields):
    row = dict(species="prey", fitness=1.0, entered_at=5, left_at=None, left_reason=None)
    return lambda core_id: insert(PoolEntry).values(**_owner(core_id), **{**row, **fields})


def _world_stat(**fields):
    row = dict(
        species="prey", evaluations=500, step=99, living=10, pool_size=3, mean_fitness=1.0,
        max_fitness=2.0, pool_best=None, mean_neurons=2.0, diversity=4, mean_life_fitness=None,
        wall_time=0.1,
    )  # fmt: skip
    return lambda core_id: insert(WorldStat).values(
        population_id=_owner(core_id)["population_id"], **{**row, **fields}
    )


def _substrate(**fields):
    """INSERT of a substrate row for the core; by default a valid one (DXNN2's mapping)."""
    row = dict(
        densities=[1, 1, 3], link_form="l2l_feedforward", plasticity="none",
        weight_threshold=0.33, weight_scale=1.0, weight_saturation=3.1415,
    )  # fmt: skip
    return lambda core_id: insert(Substrate).values(core_id=core_id, **{**row, **fields})


def _port(**fields):
    row = dict(side="input", number=0, name="xor_input", vector_length=2, geometry=[])
    return lambda core_id: insert(SubstratePort).values(core_id=core_id, **{**row, **fields})


CHECKS = {
    "stage": Check(
        "ck_population_stage", _update(Population, stage="select"), _update(Population, stage="x")
    ),
    "outcome": Check(
        "ck_population_outcome",
        _update(Population, stage="done", outcome="solved"),
        _update(Population, stage="done", outcome="bogus"),
    ),
    "done-without-outcome": Check(
        "ck_population_done_has_outcome",
        _update(Population, stage="done", outcome="max_generations"),
        _update(Population, stage="done", outcome=None),
    ),
    "outcome-before-done": Check(
        "ck_population_done_has_outcome",
        _update(Population, stage="mutate", outcome=None),
        _update(Population, stage="mutate", outcome="solved"),
    ),
    "status": Check(
        "ck_agent_status",
        _update(Agent, status="dead", died_generation=0),
        _update(Agent, status="zombie", died_generation=0),
    ),
    "dead-without-generation": Check(
        "ck_agent_dead_has_generation",
        _update(Agent, status="dead", died_generation=3),
        _update(Agent, status="dead", died_generation=None),
    ),
    "alive-with-death": Check(
        "ck_agent_dead_has_generation",
        _update(Agent, status="alive", died_generation=None),
        _update(Agent, status="alive", died_generation=3),
    ),
    "core-kind": Check(
        "ck_core_kind", _update(Core, kind="substrate"), _update(Core, kind="hyperneat")
    ),
    "sensor-vector-length": Check(
        "ck_sensor_vector_length",
        _element(Sensor, vector_length=1),
        _element(Sensor, vector_length=0),
    ),
    "actuator-vector-length": Check(
        "ck_actuator_vector_length",
        _element(Actuator, vector_length=1),
        _element(Actuator, vector_length=-1),
    ),
    "layer-1": Check("ck_neuron_layer", _element(Neuron, layer=0.999), _element(Neuron, layer=1.0)),
    "layer-negative": Check(
        "ck_neuron_layer", _element(Neuron, layer=0.0), _element(Neuron, layer=-0.1)
    ),
    "actuator-input-position": Check(
        "ck_actuator_input_position",
        _element(ActuatorInput, position=4),
        _element(ActuatorInput, position=-1),
    ),
    "link-type": Check(
        "ck_synapse_link_type",
        _synapse(),
        _synapse(link_type="recurrent"),
        also=("ck_synapse_one_source",),
    ),
    "neuron-link-with-sensor": Check("ck_synapse_one_source", _synapse(), _synapse(from_sensor=0)),
    "block-link-from-neuron": Check(
        "ck_synapse_one_source",
        _synapse(**BLOCK),
        _synapse(**{**BLOCK, "from_sensor": None, "from_neuron": 0}),
    ),
    "all-link-without-list": Check(
        "ck_synapse_one_source", _synapse(**ALL), _synapse(**{**ALL, "sensor_list": None})
    ),
    "single-without-index": Check(
        "ck_synapse_index_iff_single",
        _synapse(**SINGLE),
        _synapse(**{**SINGLE, "sensor_index": None}),
    ),
    "block-with-index": Check(
        "ck_synapse_index_iff_single", _synapse(**BLOCK), _synapse(**BLOCK, sensor_index=0)
    ),
    "negative-index": Check(
        "ck_synapse_sensor_index",
        _synapse(**{**SINGLE, "sensor_index": 0}),
        _synapse(**{**SINGLE, "sensor_index": -1}),
    ),
    "empty-block": Check(
        "ck_synapse_vector_length",
        _synapse(**BLOCK),
        _synapse(**{**BLOCK, "vector_length": 0, "weights": []}),
    ),
    "wide-neuron-link": Check(
        "ck_synapse_vector_length", _synapse(), _synapse(vector_length=2, weights=[1, 2])
    ),
    "wide-single-link": Check(
        "ck_synapse_vector_length",
        _synapse(**SINGLE),
        _synapse(**SINGLE, vector_length=2, weights=[1, 2]),
    ),
    "weight-count": Check(
        "ck_synapse_weight_count", _synapse(**BLOCK), _synapse(**{**BLOCK, "weights": [1]})
    ),
    "life-species": Check("ck_life_species", _life(species="predator"), _life(species="plant")),
    "life-cause": Check("ck_life_cause", _life(cause="eaten"), _life(cause="boredom")),
    "pool-species": Check("ck_dead_pool_species", _pool(), _pool(species="plant")),
    "pool-exit": Check(
        "ck_dead_pool_exit",
        _pool(left_at=9, left_reason="dropped"),
        _pool(left_at=9, left_reason="escaped"),
    ),
    "pool-left-without-reason": Check(
        "ck_dead_pool_left_has_reason",
        _pool(left_at=9, left_reason="reentered"),
        _pool(left_at=9, left_reason=None),
    ),
    "substrate-link-form": Check(
        "ck_substrate_link_form", _substrate(), _substrate(link_form="l2l_recurrent")
    ),
    "substrate-plasticity": Check(
        "ck_substrate_plasticity", _substrate(), _substrate(plasticity="hebbian")
    ),
    "substrate-densities": Check(
        "ck_substrate_densities",
        _substrate(densities=[0, 1, 11, 11]),
        _substrate(densities=[1, 1]),
    ),
    "substrate-threshold-1": Check(
        "ck_substrate_weight_threshold",
        _substrate(weight_threshold=0.0),
        _substrate(weight_threshold=1.0),
    ),
    "substrate-threshold-negative": Check(
        "ck_substrate_weight_threshold",
        _substrate(weight_threshold=0.99),
        _substrate(weight_threshold=-0.1),
    ),
    "substrate-scale": Check(
        "ck_substrate_weight_scale", _substrate(weight_scale=3.0), _substrate(weight_scale=0.0)
    ),
    "substrate-saturation": Check(
        "ck_substrate_weight_saturation",
        _substrate(weight_saturation=0.1),
        _substrate(weight_saturation=-1.0),
    ),
    "port-side": Check(
        "ck_substrate_port_side", _port(side="output"), _port(side="hidden"), setup=_substrate()
    ),
    "port-vector-length": Check(
        "ck_substrate_port_vector_length",
        _port(vector_length=1),
        _port(vector_length=0),
        setup=_substrate(),
    ),
    "stat-species": Check(
        "ck_world_stat_species", _world_stat(species="predator"), _world_stat(species="x")
    ),
}


def _check_names() -> set[str]:
    return {
        constraint.name
        for table in Base.metadata.tables.values()
        for constraint in table.constraints
        if isinstance(constraint, CheckConstraint)
    }


def test_every_check_constraint_has_a_case():
    assert {case.constraint for case in CHECKS.values()} == _check_names()


def test_migrated_database_has_every_check_constraint(store):
    inspector = inspect(store.engine)
    migrated = {
        check["name"]
        for table in Base.metadata.tables
        for check in inspector.get_check_constraints(table)
    }
    assert migrated == _check_names()


@pytest.mark.parametrize("case", CHECKS.values(), ids=CHECKS.keys())
def test_check_constraint_is_enforced(seeded, case):
    core_id = core_ids(seeded)[0]
    if case.setup is not None:
        with seeded.transaction() as session:
            session.execute(case.setup(core_id))
    accepts(seeded, case.valid(core_id))
    error = rejects(seeded, case.invalid(core_id))
    reported = [name for name in (case.constraint, *case.also) if name in str(error.orig)]
    assert reported, f"{case.constraint} not named in: {error.orig}"


@pytest.mark.parametrize("weights", [{"w": 1}, 0.5], ids=["object", "number"])
def test_weights_that_are_not_an_array_are_rejected(seeded, weights):
    """SQLite fails the CHECK; PostgreSQL's json_array_length raises on a non-array (DataError)
    before the CHECK can fail. Either way the row is not stored."""
    core_id = core_ids(seeded)[0]
    accepts(seeded, synapse(core_id))
    expected = DataError if seeded.backend == "postgresql" else IntegrityError
    with pytest.raises(expected) as raised, seeded.transaction() as session:
        session.execute(synapse(core_id, weights=weights))
    if expected is IntegrityError:
        assert "ck_synapse_weight_count" in str(raised.value.orig)
    else:
        assert "array length of a" in str(raised.value.orig)


# --- foreign keys and unique constraints ----------------------------------------------------------


FOREIGN_KEYS = {
    "synapse-to-missing-neuron": (_synapse(), _synapse(to_neuron=9)),
    "synapse-from-missing-neuron": (_synapse(), _synapse(from_neuron=9)),
    "synapse-from-missing-sensor": (_synapse(**BLOCK), _synapse(**{**BLOCK, "from_sensor": 9})),
    "synapse-of-missing-core": (_synapse(), lambda core_id: synapse(999)),
    "actuator-input-reads-missing-neuron": (
        _element(ActuatorInput, neuron_number=0),
        _element(ActuatorInput, neuron_number=9),
    ),
    "actuator-input-of-missing-actuator": (
        _element(ActuatorInput, actuator_number=0),
        _element(ActuatorInput, actuator_number=9),
    ),
    "core-of-missing-agent": (_core(generation=1), _core(agent_id=999)),
    "substrate-of-missing-core": (_substrate(), lambda core_id: _substrate()(999)),
    # a port needs its core's substrate row, not just the core
    "port-of-missing-substrate": (_substrate(), _port()),
}


@pytest.mark.parametrize("valid, invalid", FOREIGN_KEYS.values(), ids=FOREIGN_KEYS.keys())
def test_foreign_key_is_enforced(seeded, valid, invalid):
    core_id = core_ids(seeded)[0]
    accepts(seeded, valid(core_id))
    error = rejects(seeded, invalid(core_id))
    assert "foreign key" in str(error.orig).lower()


def _copy(store, model, where, **changes):
    """INSERT of a copy of the row of `model` selected by `where`, with `changes`."""
    with store.read() as session:
        row = session.execute(select(model.__table__).where(where)).mappings().one()
    values = {key: value for key, value in row.items() if key != "id"}
    return insert(model).values(**{**values, **changes})


UNIQUE = {
    "population-name": (Population, lambda core_id: Population.name == "xor-1", "name", "xor-2"),
    "agent-serial": (Agent, lambda core_id: Agent.serial == 0, "serial", 7),
    "neuron-number": (Neuron, lambda core_id: Neuron.core_id == core_id, "number", 7),
    "sensor-number": (Sensor, lambda core_id: Sensor.core_id == core_id, "number", 7),
    "actuator-number": (Actuator, lambda core_id: Actuator.core_id == core_id, "number", 7),
    "synapse-number": (Synapse, lambda core_id: Synapse.core_id == core_id, "number", 7),
}


@pytest.mark.parametrize("model, where, column, free", UNIQUE.values(), ids=UNIQUE.keys())
def test_unique_constraint_is_enforced(seeded, model, where, column, free):
    core_id = core_ids(seeded)[0]
    accepts(seeded, _copy(seeded, model, where(core_id), **{column: free}))
    error = rejects(seeded, _copy(seeded, model, where(core_id)))
    assert "unique" in str(error.orig).lower()


def test_one_neuron_number_in_two_cores_is_allowed_but_not_twice_in_one(seeded):
    first, second = core_ids(seeded)
    row = dict(number=1, layer=0.5, activation="tanh", learning="none", parameters=[])
    with seeded.transaction() as session:
        session.execute(insert(Neuron).values(core_id=first, **row))
        session.execute(insert(Neuron).values(core_id=second, **row))
    error = rejects(seeded, insert(Neuron).values(core_id=first, **row))
    assert "unique" in str(error.orig).lower()


def test_core_per_agent_is_unique(seeded):
    with seeded.read() as session:
        agent_id = session.scalars(select(Core.agent_id)).first()
    error = rejects(seeded, insert(Core).values(agent_id=agent_id, kind="neural", parameters={}))
    assert "unique" in str(error.orig).lower()


# --- foreign keys are indexed ---------------------------------------------------------------------


def _covered(columns: list[str], indexes: list[list[str]]) -> bool:
    """Whether some index starts with exactly `columns` (in any order)."""
    return any(set(index[: len(columns)]) == set(columns) for index in indexes)


def test_covered_needs_the_leading_columns():
    assert _covered(["a", "b"], [["b", "a", "c"]])
    assert not _covered(["b"], [["a", "b"]])
    assert not _covered(["a", "b"], [["a"]])


def _model_keys() -> dict[str, tuple[list[list[str]], list[list[str]]]]:
    """Per table of the models: (foreign keys, indexes) as column-name lists."""
    keys = {}
    for name, table in Base.metadata.tables.items():
        indexes = [[c.name for c in index.columns] for index in table.indexes]
        indexes += [
            [c.name for c in constraint.columns]
            for constraint in table.constraints
            if isinstance(constraint, UniqueConstraint | PrimaryKeyConstraint)
        ]
        foreign = [[c.name for c in fk.columns] for fk in table.foreign_key_constraints]
        keys[name] = (foreign, indexes)
    return keys


def _migrated_keys(store) -> dict[str, tuple[list[list[str]], list[list[str]]]]:
    inspector = inspect(store.engine)
    keys = {}
    for name in inspector.get_table_names():
        if name == VERSION_TABLE:
            continue
        indexes = [index["column_names"] for index in inspector.get_indexes(name)]
        indexes += [unique["column_names"] for unique in inspector.get_unique_constraints(name)]
        indexes.append(inspector.get_pk_constraint(name)["constrained_columns"])
        foreign = [fk["constrained_columns"] for fk in inspector.get_foreign_keys(name)]
        keys[name] = (foreign, indexes)
    return keys


def _unindexed(keys) -> list[str]:
    return [
        f"{table}({', '.join(columns)})"
        for table, (foreign, indexes) in keys.items()
        for columns in foreign
        if not _covered(columns, indexes)
    ]


def _foreign_keys(keys) -> set[tuple[str, tuple[str, ...]]]:
    return {(table, tuple(sorted(c))) for table, (foreign, _) in keys.items() for c in foreign}


def test_every_foreign_key_of_the_models_is_indexed():
    keys = _model_keys()
    assert ("synapse", ("core_id", "from_neuron")) in _foreign_keys(keys)  # composite keys seen
    assert _unindexed(keys) == []


def test_every_foreign_key_of_the_migrated_database_is_indexed(store):
    keys = _migrated_keys(store)
    assert _foreign_keys(keys) == _foreign_keys(_model_keys())
    assert _unindexed(keys) == []
