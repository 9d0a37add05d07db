"""Seed agents exactly as spec §2 and §2b."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sqlalchemy import select

from dxnn_db.config import from_stored, resolve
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


def test_several_sensors_and_one_actuator_give_the_papers_two_layers():
    """Flatland's range+color seed (§4.1: S neurons, one per sensor, then one per actuator
    output), which was one layer of 2 neurons fed by both sensors before."""
    info = ScapeSpec("two", (Port("range", 5), Port("color", 5)), (Port("two_wheels", 2),))
    genotype = seed_genotype(info, resolve("xor"), np.random.default_rng(0), "t/0")
    layers = [(n.number, n.layer) for n in genotype.neurons]
    assert layers == [(0, 0.0), (1, 0.0), (2, 0.5), (3, 0.5)]
    assert [
        (s.to_neuron, s.link_type, s.from_sensor, s.from_neuron) for s in genotype.synapses
    ] == [
        (0, "block", 0, None),
        (1, "block", 1, None),
        (2, "neuron", None, 0),
        (2, "neuron", None, 1),
        (3, "neuron", None, 0),
        (3, "neuron", None, 1),
    ]
    assert genotype.actuators[0].inputs == (2, 3)


def test_seed_layers_dxnn2_is_one_layer_fed_by_every_sensor():
    info = ScapeSpec("two", (Port("range", 5), Port("color", 5)), (Port("two_wheels", 2),))
    config = resolve("xor", sets=['seed_layers="dxnn2"'])
    genotype = seed_genotype(info, config, np.random.default_rng(0), "t/0")
    assert [(n.number, n.layer) for n in genotype.neurons] == [(0, 0.0), (1, 0.0)]
    assert [(s.to_neuron, s.from_sensor) for s in genotype.synapses] == [
        (0, 0),
        (0, 1),
        (1, 0),
        (1, 1),
    ]
    assert genotype.actuators[0].inputs == (0, 1)


def test_a_run_stored_before_seed_layers_keeps_its_one_layer_seed():
    stored = resolve("flatland-food").to_dict()
    assert stored.pop("seed_layers") == "paper"  # a new run's default
    assert from_stored("flatland-food", stored).seed_layers == "dxnn2"
    assert from_stored("flatland-food", {**stored, "seed_layers": "paper"}).seed_layers == "paper"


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
        ("substrate_link_form=jordan", "substrate_link_form must be one of 'l2l_feedforward', "),
        ("substrate_plasticity=hebbian", "must be one of 'none', 'iterative', 'abcn', got"),
        ("substrate_link_expression=on", "must be one of 'none', 'leo', 'leo_local', got 'on'"),
        (
            'substrate_cpps=["cartesian", "iow"]',
            "substrate_cpps: 'iow' (a link's [I, O, W]) is not listed: a plastic substrate's "
            "seed reads it by itself, as its first CPP, and a substrate of plasticity 'none' "
            "cannot: remove it",
        ),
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


def test_iow_in_substrate_cpps_and_link_expression_on_a_plastic_substrate_are_refused():
    from dxnn_db.errors import ConfigError

    with pytest.raises(ConfigError) as raised:
        resolve(
            "xor",
            sets=[
                "core=substrate",
                "substrate_plasticity=iterative",
                'substrate_cpps=["iow"]',
                "substrate_link_expression=leo_local",
            ],
        )
    assert raised.value.problems == [
        "substrate_cpps: 'iow' (a link's [I, O, W]) is not listed: a plastic substrate's seed "
        "reads it by itself, as its first CPP, and a substrate of plasticity 'none' cannot: "
        "remove it",
        "substrate_link_expression = 'leo_local' needs substrate_plasticity = 'none', got "
        "'iterative': a plastic substrate's CPPN sets every weight itself; drop one",
    ]
    for plasticity in ("none", "iterative", "abcn"):  # each alone is fine
        resolve("xor", sets=["core=substrate", f"substrate_plasticity={plasticity}"])
    for expression in ("none", "leo", "leo_local"):
        resolve("xor", sets=["core=substrate", f"substrate_link_expression={expression}"])


def _block_links(genotype) -> dict[int, list[tuple[int, int]]]:
    """neuron -> [(CPP sensor number, weight count)] of its block links, in synapse order."""
    links: dict[int, list[tuple[int, int]]] = {}
    for s in genotype.synapses:
        assert s.link_type == "block"
        links.setdefault(s.to_neuron, []).append((s.from_sensor, len(s.weights)))
    return links


@pytest.mark.parametrize(
    "plasticity, cep, outputs",
    [("none", "set_weight", 1), ("iterative", "delta_weight", 1), ("abcn", "set_abcn", 5)],
)
@pytest.mark.parametrize(
    "link_form", ["l2l_feedforward", "jordan_recurrent", "neuronself_recurrent"]
)
def test_a_substrate_seed_has_one_cppn_output_per_element_of_its_plasticitys_cep(
    plasticity, cep, outputs, link_form
):
    """DXNN2's construct_Cortex: one output neuron per element of the CEP's vector ([W, A, B,
    C, N] for abcn), each reading every CPP whole; a plastic seed reads iow (3 values) first."""
    genotype = _seed(
        "dpb-nv",
        core="substrate",
        substrate_plasticity=plasticity,
        substrate_link_form=link_form,
        substrate_cpps=["cartesian", "cartesian_distance"],
    )
    substrate = genotype.substrate
    assert (substrate.plasticity, substrate.link_form) == (plasticity, link_form)
    expected = [("cartesian", 6), ("cartesian_distance", 1)]
    if plasticity != "none":
        expected = [("iow", 3), *expected]
    assert [(s.number, s.name, s.vector_length) for s in genotype.sensors] == [
        (k, name, length) for k, (name, length) in enumerate(expected)
    ]
    assert [(a.name, a.vector_length, a.inputs) for a in genotype.actuators] == [
        (cep, outputs, tuple(range(outputs)))
    ]
    assert [(n.number, n.layer, n.learning, n.bias) for n in genotype.neurons] == [
        (k, 0.0, "none", None) for k in range(outputs)
    ]
    every_cpp = [(k, length) for k, (_, length) in enumerate(expected)]
    assert _block_links(genotype) == {k: every_cpp for k in range(outputs)}
    assert [s.number for s in genotype.synapses] == list(range(len(genotype.synapses)))
    assert all(abs(w) <= math.pi / 2 for s in genotype.synapses for w in s.weights)


def test_a_set_weight_seed_draws_as_before_the_new_modes():
    """The draws of a plasticity-none, no-LEO seed: its activation, then its weights, CPP by
    CPP (the stream a seed had before plastic seeds existed, so old runs replay)."""
    genotype = _seed("xor", serial=5, core="substrate", activations=["tanh", "sin", "gaussian"])
    rng = generator(1, 0, 5, Purpose.SEED_AGENT)
    activation = ("tanh", "sin", "gaussian")[rng.integers(3)]
    weights = rng.uniform(-math.pi / 2, math.pi / 2, 6)
    (neuron,) = genotype.neurons
    (synapse,) = genotype.synapses
    assert neuron.activation == activation
    assert synapse.weights == tuple(float(w) for w in weights)


def test_a_leo_seed_has_w_and_e_outputs_both_reading_every_cpp_at_random():
    genotype = _seed("xor", core="substrate", substrate_link_expression="leo")
    assert genotype.substrate.plasticity == "none"
    assert [(s.name, s.vector_length) for s in genotype.sensors] == [("cartesian", 6)]
    assert [(a.name, a.vector_length, a.inputs) for a in genotype.actuators] == [
        ("weight_expression", 2, (0, 1))
    ]
    assert _block_links(genotype) == {0: [(0, 6)], 1: [(0, 6)]}
    w, e = genotype.synapses
    assert w.weights != e.weights and len(set(e.weights)) == 6  # random, not a seeded locality


@pytest.mark.parametrize(
    "scape, cpps, gaussed, dimensions",
    [
        ("xor", ["cartesian"], 1, 3),  # added after the configured CPPs
        ("boxes", ["cartesian_gaussed_coord_diffs", "cartesian"], 0, 4),  # already there
    ],
)
def test_a_leo_local_seeds_e_toward_local_links(scape, cpps, gaussed, dimensions):
    """E reads only cartesian_gaussed_coord_diffs: 0 from the layer and depth entries, 1 from
    each grid entry, bias 0.5 - (D - 2), tanh; W reads every CPP at random."""
    genotype = _seed(
        scape, core="substrate", substrate_link_expression="leo_local", substrate_cpps=cpps
    )
    names = [s.name for s in genotype.sensors]
    assert names.count("cartesian_gaussed_coord_diffs") == 1
    assert names.index("cartesian_gaussed_coord_diffs") == gaussed
    assert genotype.substrate.dimensions == dimensions
    (cep,) = genotype.actuators
    assert (cep.name, cep.inputs) == ("weight_expression", (0, 1))
    w_neuron, e_neuron = genotype.neurons
    assert (e_neuron.activation, e_neuron.bias, e_neuron.learning) == (
        "tanh",
        0.5 - (dimensions - 2),
        "none",
    )
    assert w_neuron.bias is None
    e_links = genotype.inputs_of(1)
    assert [(s.link_type, s.from_sensor) for s in e_links] == [("block", gaussed)]
    assert e_links[0].weights == (0.0, 0.0) + (1.0,) * (dimensions - 2)
    assert [s.from_sensor for s in genotype.inputs_of(0)] == list(range(len(names)))

    # E's input, by hand: positive where every grid coordinate is the same (each exp(0) = 1),
    # negative once one grid coordinate differs by 0.9 (exp(-0.81) = 0.445 loses 0.555 > 0.5);
    # the layer and depth entries do not count.
    def e_of(diffs):
        gaussed_diffs = np.exp(-np.square(diffs))
        return math.tanh(float(np.dot(e_links[0].weights, gaussed_diffs)) + e_neuron.bias)

    grid = dimensions - 2
    assert e_of([2.0, 1.0] + [0.0] * grid) > 0
    assert e_of([0.0, 0.0, 0.9] + [0.0] * (grid - 1)) < 0


def test_seed_substrates_pass_the_genotype_check_in_every_mode():
    from dxnn_db.genotype import check_genotype

    for plasticity in ("none", "iterative", "abcn"):
        for serial in range(3):
            check_genotype(
                _seed("boxes", serial=serial, core="substrate", substrate_plasticity=plasticity)
            )
    for expression in ("leo", "leo_local"):
        check_genotype(_seed("boxes", core="substrate", substrate_link_expression=expression))


@pytest.mark.parametrize("scape", ["xor", "boxes"])
def test_a_leo_local_seed_decodes_to_links_only_between_nearby_neurodes(scape):
    """Through the runtime's own decode: a link exists only where E's input is positive, which
    the layout's coordinates give by hand (grid axes only); W decides the rest."""
    from dxnn_db.runtime.phenotype import compile_genotype
    from dxnn_db.runtime.substrate import layer_weights, layout

    far, near = 0, 0
    for serial in range(4):
        genotype = _seed(
            scape, serial=serial, core="substrate", substrate_link_expression="leo_local"
        )
        phenotype = compile_genotype(genotype)
        substrate = genotype.substrate
        weights = layer_weights(substrate, phenotype.net, phenotype.cpps, cep="weight_expression")
        bias = 0.5 - (substrate.dimensions - 2)
        for (pre, post), w in zip(
            zip(layout(substrate)[:-1], layout(substrate)[1:], strict=True), weights, strict=True
        ):
            grid = np.exp(-np.square(post[:, None, 2:] - pre[None, :, 2:])).sum(axis=2)
            local = grid + bias > 0
            assert np.all(w[~local] == 0.0)
            far += int((~local).sum())
            near += int(np.count_nonzero(w[local]))
    assert far > 0 and near > 0  # both kinds of pair occur, and local pairs do get links
