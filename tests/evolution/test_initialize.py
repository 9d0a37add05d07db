"""Seed agents exactly as spec §2 and §2b."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sqlalchemy import select

from dxnn_db.config import resolve
from dxnn_db.errors import UserError
from dxnn_db.evolution.initialize import create_population, next_free_name, seed_genotype
from dxnn_db.models import Agent, Population
from dxnn_db.models.convert import load_genotype
from dxnn_db.rng import Purpose, generator
from dxnn_db.sims.registry import Port, ScapeSpec, scape_spec


def _seed(scape: str, seed: int = 1, serial: int = 0, **config):
    toml = {k: str(v).lower() if isinstance(v, bool) else repr(v) for k, v in config.items()}
    cfg = resolve(scape, sets=[f"{k}={v}".replace("'", '"') for k, v in toml.items()])
    return seed_genotype(
        scape_spec(scape), cfg, generator(seed, 0, serial, Purpose.SEED_AGENT), "t/0"
    )


@pytest.mark.parametrize("scape, inputs", [("xor", 2), ("dpb-v", 6), ("dpb-nv", 3)])
def test_one_sensor_one_actuator_gives_a_single_neuron_without_bias(scape, inputs):
    genotype = _seed(scape)
    assert len(genotype.neurons) == 1
    neuron = genotype.neurons[0]
    assert (neuron.layer, neuron.activation, neuron.learning, neuron.bias) == (
        0.0,
        "tanh",
        "none",
        None,
    )
    assert neuron.generation == 0 and genotype.generation == 0
    (synapse,) = genotype.synapses
    assert (
        synapse.link_type == "block" and synapse.from_sensor == 0 and len(synapse.weights) == inputs
    )
    assert all(-math.pi / 2 <= w <= math.pi / 2 for w in synapse.weights)
    assert genotype.actuators[0].inputs == (0,)


def test_seeds_are_deterministic_per_seed_and_serial():
    assert _seed("dpb-v", seed=5, serial=3) == _seed("dpb-v", seed=5, serial=3)
    assert _seed("dpb-v", seed=5, serial=3) != _seed("dpb-v", seed=5, serial=4)
    assert _seed("dpb-v", seed=5, serial=3) != _seed("dpb-v", seed=6, serial=3)


def test_initial_weight_range_is_configurable():
    genotype = _seed("dpb-v", init_weight_range=0.5)
    assert all(-0.5 <= w <= 0.5 for w in genotype.synapses[0].weights)


def test_seed_recurrent_adds_a_self_link_to_each_output_neuron_and_changes_nothing_else():
    plain = _seed("dpb-nv", seed=5, serial=3)
    looped = _seed("dpb-nv", seed=5, serial=3, seed_recurrent=True)
    extra = looped.synapses[len(plain.synapses) :]
    assert looped.synapses[: len(plain.synapses)] == plain.synapses
    assert looped.neurons == plain.neurons
    outputs = [n for a in plain.actuators for n in a.inputs]
    assert [(s.link_type, s.from_neuron, s.to_neuron) for s in extra] == [
        ("neuron", n, n) for n in outputs
    ]
    assert all(len(s.weights) == 1 and abs(s.weights[0]) <= math.pi / 2 for s in extra)


def test_several_sensors_and_actuators_give_two_fully_connected_layers():
    info = ScapeSpec(
        "two-by-two",
        (Port("range", 5), Port("color", 5)),
        (Port("drive", 2), Port("signal", 1)),
    )
    config = resolve(
        "xor",
        sets=['learning=["none", "hebbian", "neuromodulation"]', 'activations=["tanh", "sin"]'],
    )
    genotype = seed_genotype(info, config, np.random.default_rng(0), "t/0")
    first = [n for n in genotype.neurons if n.layer == 0.0]
    second = [n for n in genotype.neurons if n.layer == 0.5]
    assert len(first) == 2 and len(second) == 3
    for i, neuron in enumerate(first):
        (link,) = genotype.inputs_of(neuron.number)
        assert (link.link_type, link.from_sensor, len(link.weights)) == ("block", i, 5)
    for neuron in second:
        sources = sorted(s.from_neuron for s in genotype.inputs_of(neuron.number))
        assert sources == [n.number for n in first]
    assert genotype.actuators[0].inputs == (second[0].number, second[1].number)
    assert genotype.actuators[1].inputs == (second[2].number,)
    for neuron in genotype.neurons:
        expected = {"none": 0, "hebbian": 1, "neuromodulation": 5}[neuron.learning]
        assert len(neuron.parameters) == expected
        assert all(-0.5 <= p <= 0.5 for p in neuron.parameters)


def test_seed_sensors_choose_the_connected_sensors():
    info = ScapeSpec("two", (Port("range", 5), Port("color", 5)), (Port("drive", 2),))
    config = resolve("xor").__class__(seed_sensors=("range",))
    genotype = seed_genotype(info, config, np.random.default_rng(0), "t/0")
    assert len(genotype.sensors) == 2  # both stay in the core's list for add_sensor_tag
    assert {s.from_sensor for s in genotype.synapses if s.link_type != "neuron"} == {0}
    assert len(genotype.neurons) == 2  # one sensor and one actuator: one layer of A = 2 neurons


def test_create_population_stores_the_seed_agents(store):
    config = resolve("xor", sets=["population_size=4"])
    with store.transaction() as session:
        population = create_population(session, name="p", scape="xor", config=config, seed=9)
        population_id = population.id
    with store.read() as session:
        agents = session.scalars(
            select(Agent).where(Agent.population_id == population_id).order_by(Agent.serial)
        ).all()
        assert [a.serial for a in agents] == [0, 1, 2, 3]
        assert all(
            a.status == "alive" and a.born_generation == 0 and a.parent_id is None for a in agents
        )
        population = session.get(Population, population_id)
        assert (population.stage, population.generation, population.next_serial) == ("tune", 0, 4)
        assert population.config["population_size"] == 4
        for agent in agents:
            stored = load_genotype(session, agent.id, "t/0")
            expected = seed_genotype(
                scape_spec("xor"), config, generator(9, 0, agent.serial, Purpose.SEED_AGENT), "t/0"
            )
            assert stored == expected


def test_population_names_are_checked_and_unique(store):
    config = resolve("xor", sets=["population_size=1"])
    with store.transaction() as session:
        create_population(session, name="xor-1", scape="xor", config=config, seed=1)
        assert next_free_name(session, "xor") == "xor-2"
    with pytest.raises(UserError, match="already exists"), store.transaction() as session:
        create_population(session, name="xor-1", scape="xor", config=config, seed=1)
    with pytest.raises(UserError, match="invalid population name"), store.transaction() as session:
        create_population(session, name="has/slash", scape="xor", config=config, seed=1)


def test_a_substrate_seed_is_dxnn2s_one_neuron_cppn_over_its_scapes_ports():
    genotype = _seed("dpb-nv", core="substrate")
    substrate = genotype.substrate
    assert genotype.kind == "substrate" and substrate.dimensions == 3
    assert substrate.densities == (1, 1, 5)  # DXNN2's construct_Cortex: depth 1, density 5
    assert [(p.name, p.vector_length) for p in substrate.inputs] == [("pole_angles", 3)]
    assert [(p.name, p.vector_length) for p in substrate.outputs] == [("cart_force", 1)]
    assert [(s.name, s.vector_length) for s in genotype.sensors] == [("cartesian", 6)]
    assert [(a.name, a.vector_length, a.inputs) for a in genotype.actuators] == [
        ("set_weight", 1, (0,))
    ]
    (neuron,) = genotype.neurons
    (synapse,) = genotype.synapses
    assert neuron.learning == "none" and neuron.bias is None
    assert (synapse.link_type, synapse.from_sensor, len(synapse.weights)) == ("block", 0, 6)
    assert (substrate.weight_threshold, substrate.weight_scale) == (0.33, 1.0)


def test_substrate_keys_shape_the_seed():
    genotype = _seed(
        "xor",
        core="substrate",
        substrate_depth=0,
        substrate_density=3,
        substrate_cpps=["cartesian", "cartesian_distance"],
        substrate_weight_threshold=0.2,
        substrate_weight_scale=3.0,
    )
    substrate = genotype.substrate
    assert substrate.densities == (0, 1, 3)
    assert (substrate.weight_threshold, substrate.weight_scale) == (0.2, 3.0)
    assert [(s.name, s.vector_length) for s in genotype.sensors] == [
        ("cartesian", 6),
        ("cartesian_distance", 1),
    ]
    assert len(genotype.synapses) == 2


def test_a_mixed_population_draws_each_agents_core_type_and_a_single_type_draws_nothing():
    kinds = {_seed("xor", serial=s, core=["neural", "substrate"]).kind for s in range(12)}
    assert kinds == {"neural", "substrate"}
    # one core type: no draw, so the neural seed is exactly as before the key existed
    assert _seed("xor", serial=3, core="neural") == _seed("xor", serial=3)


@pytest.mark.parametrize(
    "assignment, problem",
    [
        ("core=quantum", "core: unknown 'quantum' (known: neural, substrate)"),
        ("core=[]", "core must name at least one"),
        ("substrate_depth=-1", "substrate_depth must be >= 0"),
        ("substrate_weight_threshold=1.0", "substrate_weight_threshold must be <= 0.99"),
        ("substrate_weight_scale=0", "substrate_weight_scale must be > 0.0"),
        ('substrate_cpps=["polar"]', "substrate_cpps: unknown 'polar'"),
    ],
)
def test_bad_substrate_keys_are_named(assignment, problem):
    from dxnn_db.errors import ConfigError

    with pytest.raises(ConfigError) as raised:
        sets = [assignment] if assignment.startswith("core=") else ["core=substrate", assignment]
        resolve("xor", sets=sets)
    assert any(problem in line for line in raised.value.problems), raised.value.problems


def test_a_cpp_the_substrate_has_no_dimensions_for_is_refused():
    from dxnn_db.errors import ConfigError

    spec = ScapeSpec("image", (Port("pixels", 4, (2, 2)),), (Port("out", 1),))
    from dxnn_db.config import validate
    from dxnn_db.sims import registry

    registry.register(spec)
    try:
        with pytest.raises(ConfigError) as raised:
            validate("image", [("test", {"core": "substrate", "substrate_cpps": ["spherical"]})])
        assert "do not exist on this scape's 4-dimensional substrate" in str(raised.value)
    finally:
        registry._SPECS.pop("image")
