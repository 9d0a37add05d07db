"""The mutation operators on a substrate core (spec substrate.md §6), on SQLite and PostgreSQL.

A substrate core is mutated as its CPPN: its sensors are its CPPs, its one actuator the CEP.

1. add_cpp: a CPP the core does not use yet, as a new sensor row read whole ("block") by a CPPN
   neuron; refused once every CPP of the substrate's dimensions is in use; iow only for a
   plastic substrate. add_cep: refused for every core with its one CEP (every valid core);
   gives a core lacking it one of its plasticity's.
2. The other operators keep the CPPN feedforward (neuron links go strictly upwards), never add a
   scape port, and leave the CEP its one input.
3. The phase: add_cpp and add_cep drawn for substrate cores only, their History rows, determinism.

The substrate gene is not stored by these tests (its table is not theirs): the rows hold the
CPPN (sensor, actuator, neuron, synapse rows), and the substrate is put back on what is loaded.
Expectations come from the spec and DXNN2's semantics, not from the code under test.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections import Counter

import numpy as np
import pytest
from sqlalchemy import select

from dxnn_db import catalog
from dxnn_db.config import resolve
from dxnn_db.errors import GenotypeError
from dxnn_db.genotype import (
    ActuatorGene,
    Genotype,
    NeuronGene,
    PortGene,
    SensorGene,
    SubstrateGene,
    SynapseGene,
    check_genotype,
)
from dxnn_db.models import Agent, Mutation, Population
from dxnn_db.models.convert import core_of, insert_genotype, load_genotype
from dxnn_db.mutators import operators as ops
from dxnn_db.mutators import phase
from dxnn_db.mutators.clone import clone_agent
from dxnn_db.mutators.context import Applied, MutationContext, NothingToDo
from dxnn_db.runtime.phenotype import compile_genotype
from dxnn_db.runtime.substrate import link_count

HALF_PI = math.pi / 2  # new weights are uniform in [-pi/2, pi/2] (config default)
# Every CPP of a three-dimensional substrate (no_geo ports: 1 + 2 dimensions), spherical included;
# on four dimensions (2-D ports) spherical does not exist (spec §3).
CPPS_3D = (
    "cartesian",
    "centripetal_distances",
    "cartesian_distance",
    "cartesian_coord_diffs",
    "cartesian_gaussed_coord_diffs",
    "spherical",
)
LENGTH_3D = {  # vector lengths at D = 3 (spec §3)
    "cartesian": 6,
    "centripetal_distances": 2,
    "cartesian_distance": 1,
    "cartesian_coord_diffs": 3,
    "cartesian_gaussed_coord_diffs": 3,
    "spherical": 6,
}

SUBSTRATE_3D = SubstrateGene(
    densities=(1, 1, 3), inputs=(PortGene(0, "in", 2),), outputs=(PortGene(0, "out", 1),)
)
SUBSTRATE_4D = SubstrateGene(
    densities=(0, 1, 2, 2),
    inputs=(PortGene(0, "pixels", 4, (2, 2)),),
    outputs=(PortGene(0, "cells", 4, (2, 2)),),
)


def N(number, layer, af="tanh", lm="none", generation=0):
    parameters = tuple(0.1 * (k + 1) for k in range(catalog.parameter_count(lm)))
    return NeuronGene(number, layer, af, lm, generation, None, parameters)


def cppn(substrate=SUBSTRATE_3D, generation=3) -> Genotype:
    """A CPPN reading `cartesian`: neurons 0 and 1 (layer 0) feed neuron 2 (layer 0.5), whose
    output the CEP gathers."""
    length = catalog.cpp_vector_length("cartesian", substrate.dimensions)
    return Genotype(
        label="sub/0",
        kind="substrate",
        generation=generation,
        sensors=(SensorGene(0, "cartesian", length),),
        actuators=(ActuatorGene(0, "set_weight", 1, (2,)),),
        neurons=(N(0, 0.0), N(1, 0.0, "sin", generation=1), N(2, 0.5, generation=2)),
        synapses=(
            SynapseGene(0, 0, "block", tuple(0.1 * (k + 1) for k in range(length)), from_sensor=0),
            SynapseGene(1, 1, "single", (0.7,), from_sensor=0, sensor_index=2),
            SynapseGene(2, 2, "neuron", (0.25,), from_neuron=0),
            SynapseGene(3, 2, "neuron", (-0.75,), from_neuron=1),
        ),
        substrate=substrate,
    )


CPPN = cppn()


def _config(*sets: str):
    return resolve("xor", sets=list(sets))


_serials = itertools.count()


def insert(session, genome: Genotype) -> tuple[int, int]:
    """A new agent whose rows hold `genome`'s CPPN: (agent id, core id)."""
    population = session.scalar(select(Population).where(Population.name == "subst"))
    if population is None:
        population = Population(name="subst", scape="xor", seed=0, config=_config().to_dict())
        session.add(population)
        session.flush()
    agent = Agent(population_id=population.id, serial=next(_serials))
    session.add(agent)
    session.flush()
    return agent.id, insert_genotype(session, agent.id, genome)


def load(session, agent_id, substrate) -> Genotype:
    """The core as its rows hold it, with its substrate put back."""
    return dataclasses.replace(load_genotype(session, agent_id, "sub/0"), substrate=substrate)


def apply(session, operator, genome, config, seed):
    """(before, Applied, after) of one operator on a fresh copy of `genome`: the context's genome
    and the rows its SQL leaves agree exactly."""
    agent_id, core_id = insert(session, genome)
    before = load(session, agent_id, genome.substrate)
    assert before == genome
    ctx = MutationContext(
        core_id, genome.generation + 1, config, np.random.default_rng(seed), before
    )
    applied = operator(ctx, before)
    assert isinstance(applied, Applied) and applied.element
    for statement, parameters in ctx.edits:  # the operator's SQL, as the phase executes it
        session.connection().execute(statement, parameters)
    after = load(session, agent_id, genome.substrate)
    assert ctx.genome == after
    return before, applied, after


def refuses(session, operator, genome, config, seeds=range(10)) -> str:
    """The operator raises NothingToDo for every seed, before recording any edit; its message."""
    messages = set()
    for seed in seeds:
        agent_id, core_id = insert(session, genome)
        start = load(session, agent_id, genome.substrate)
        ctx = MutationContext(
            core_id, genome.generation + 1, config, np.random.default_rng(seed), start
        )
        with pytest.raises(NothingToDo) as refused:
            operator(ctx, start)
        assert ctx.edits == []
        assert load(session, agent_id, genome.substrate) == genome
        messages.add(str(refused.value))
    assert len(messages) == 1
    return messages.pop()


def assert_feedforward(genome: Genotype) -> None:
    """Every neuron-to-neuron link goes to a strictly higher layer; the CEP has one input."""
    layer = {n.number: n.layer for n in genome.neurons}
    for s in genome.synapses:
        if s.link_type == "neuron":
            assert layer[s.from_neuron] < layer[s.to_neuron], s
    assert [(a.name, a.vector_length, len(a.inputs)) for a in genome.actuators] == [
        ("set_weight", 1, 1)
    ]


def decodes(genome: Genotype) -> None:
    """The core compiles and decodes into its substrate: every link, finite weights."""
    net = compile_genotype(genome).agent_net
    assert net.n_edges == link_count(genome.substrate)
    assert np.all(np.isfinite(net.params))


# --- add_cpp ------------------------------------------------------------------------------------


def test_add_cpp_adds_an_unused_cpp_read_whole_by_one_cppn_neuron(store):
    config = _config()
    chosen, targets = Counter(), Counter()
    with store.transaction() as session:
        for seed in range(40):
            before, applied, after = apply(session, ops.add_cpp, CPPN, config, seed)
            assert after.neurons != () and len(after.sensors) == 2
            assert after.sensors[0] == before.sensors[0]
            new = after.sensors[1]
            assert new.number == 1 and new.name in CPPS_3D[1:]
            assert new.vector_length == LENGTH_3D[new.name]
            # one new synapse, a block link from the new CPP into an existing neuron
            assert after.synapses[:-1] == before.synapses
            link = after.synapses[-1]
            assert (link.number, link.link_type, link.from_sensor) == (4, "block", 1)
            assert link.from_neuron is None and link.sensor_index is None
            assert len(link.weights) == new.vector_length
            assert all(-HALF_PI <= w <= HALF_PI for w in link.weights)
            assert not link.modulatory
            # the neuron it feeds takes the core's new generation; nothing else changes
            for old, now in zip(before.neurons, after.neurons, strict=True):
                expected = before.generation + 1 if old.number == link.to_neuron else old.generation
                assert now == dataclasses.replace(old, generation=expected)
            assert after.actuators == before.actuators and after.substrate == before.substrate
            assert applied == Applied(
                "sensor 1", {"cpp": new.name, "to": f"neuron {link.to_neuron}", "synapse": 4}
            )
            check_genotype(after)
            chosen[new.name] += 1
            targets[link.to_neuron] += 1
    assert set(chosen) == set(CPPS_3D[1:])  # a uniform choice over the unused ones
    assert set(targets) == {0, 1, 2}


def test_add_cpp_uses_up_the_cpps_of_the_substrates_dimensions_then_refuses(store):
    config = _config()
    with store.transaction() as session:
        for substrate, expected in ((SUBSTRATE_3D, CPPS_3D), (SUBSTRATE_4D, CPPS_3D[:-1])):
            genome, seen = cppn(substrate), ["cartesian"]
            for seed in range(len(expected) - 1):
                _, applied, genome = apply(session, ops.add_cpp, genome, config, seed)
                seen.append(applied.info["cpp"])
                decodes(genome)
            assert sorted(seen) == sorted(expected)  # each once: spherical only at D = 3
            assert [s.number for s in genome.sensors] == list(range(len(expected)))
            lengths = {s.name: s.vector_length for s in genome.sensors}
            assert lengths == {
                name: catalog.cpp_vector_length(name, substrate.dimensions) for name in expected
            }
            assert refuses(session, ops.add_cpp, genome, config) == "already using all CPPs"


def test_add_cpp_and_add_cep_refuse_a_neural_core(store):
    neural = dataclasses.replace(
        CPPN,
        kind="neural",
        substrate=None,
        sensors=(SensorGene(0, "inputs", 6),),
        actuators=(ActuatorGene(0, "output", 1, (2,)),),
    )
    with store.transaction() as session:
        for operator in (ops.add_cpp, ops.add_cep):
            assert "neural core has no CPPs or CEPs" in refuses(
                session, operator, neural, _config()
            )


def test_add_cpp_names_a_substrate_core_loaded_without_its_substrate():
    """Its CPPs depend on the substrate's dimensions: a genome without them is a caller's bug,
    named, not a silent refusal."""
    bare = dataclasses.replace(CPPN, substrate=None)
    ctx = MutationContext(1, 4, _config(), np.random.default_rng(0), bare)
    for operator in (ops.add_cpp, ops.add_cep):
        with pytest.raises(GenotypeError, match="sub/0: a substrate core without its substrate"):
            operator(ctx, bare)
    assert ctx.edits == []


def test_add_cpp_is_deterministic_for_a_seed(store):
    with store.transaction() as session:
        runs = [apply(session, ops.add_cpp, CPPN, _config(), 11)[1:] for _ in range(2)]
    assert runs[0] == runs[1]


# --- add_cep ------------------------------------------------------------------------------------


def _with_cep(genome: Genotype, plasticity: str, cep: str) -> Genotype:
    """`genome` with another plasticity and its CEP, gathering neuron 2 (plastic: also iow)."""
    sensors = genome.sensors
    if plasticity in catalog.PLASTIC_SUBSTRATES:
        sensors = (*sensors, SensorGene(len(sensors), "iow", 3))
    changed = dataclasses.replace(
        genome,
        sensors=sensors,
        actuators=(ActuatorGene(0, cep, catalog.CEPS[cep], (2,)),),
        substrate=dataclasses.replace(genome.substrate, plasticity=plasticity),
    )
    check_genotype(changed)
    return changed


EVERY_CEP = [(p, cep) for p, ceps in catalog.CEPS_OF_PLASTICITY.items() for cep in ceps]


@pytest.mark.parametrize("plasticity, cep", EVERY_CEP)
def test_add_cep_refuses_a_core_with_its_one_cep(store, plasticity, cep):
    """A substrate core has exactly one CEP, whatever its plasticity: add_cep never applies
    (weight_expression is not offered beside set_weight: that would be two CEPs)."""
    genome = _with_cep(CPPN, plasticity, cep)
    assert ops.available_ceps(genome) == []
    with store.transaction() as session:
        assert refuses(session, ops.add_cep, genome, _config()) == "already has its one CEP"


def test_add_cep_gives_a_core_without_a_cep_one_of_its_plasticity_fed_by_one_cppn_neuron(store):
    """DXNN2's add_cep on a core lacking its CEP (not a valid core: check_genotype wants one):
    a new actuator row of the plasticity's CEP gathering one random CPPN neuron, then refusal."""
    bare = dataclasses.replace(CPPN, actuators=())
    assert ops.available_ceps(bare) == ["set_weight", "weight_expression"]
    plastic = dataclasses.replace(
        bare, substrate=dataclasses.replace(CPPN.substrate, plasticity="abcn")
    )
    assert ops.available_ceps(plastic) == ["set_abcn"]
    sources, names = Counter(), Counter()
    with store.transaction() as session:
        for seed in range(20):
            before, applied, after = apply(session, ops.add_cep, bare, _config(), seed)
            (new,) = after.actuators
            assert (new.number, new.vector_length, len(new.inputs)) == (
                0,
                catalog.CEPS[new.name],
                1,
            )
            (neuron,) = new.inputs
            assert applied == Applied("actuator 0", {"cep": new.name, "from": f"neuron {neuron}"})
            assert after.synapses == before.synapses and after.sensors == before.sensors
            assert after.neuron(neuron).generation == before.generation + 1
            sources[neuron] += 1
            names[new.name] += 1
        assert set(sources) == {0, 1, 2}
        assert set(names) == {"set_weight", "weight_expression"}
        assert refuses(session, ops.add_cep, after, _config()) == "already has its one CEP"


def test_add_cpp_offers_iow_only_to_a_plastic_substrate():
    """A link's [I, O, W] exists only where weights change during the evaluation: never
    offered to plasticity none; offered to a plastic core that lacks it, not to one that has it."""
    everything = dataclasses.replace(
        CPPN, sensors=tuple(SensorGene(k, c, LENGTH_3D[c]) for k, c in enumerate(CPPS_3D))
    )
    assert ops.available_cpps(everything) == []
    for plasticity in catalog.PLASTIC_SUBSTRATES:
        plastic = dataclasses.replace(
            everything, substrate=dataclasses.replace(CPPN.substrate, plasticity=plasticity)
        )
        assert ops.available_cpps(plastic) == ["iow"]
        (cep,) = catalog.CEPS_OF_PLASTICITY[plasticity]
        assert ops.available_cpps(_with_cep(CPPN, plasticity, cep)) == list(CPPS_3D[1:])


def test_add_cpp_adds_iow_to_a_plastic_core_lacking_it(store):
    genome = dataclasses.replace(
        CPPN,
        sensors=tuple(SensorGene(k, c, LENGTH_3D[c]) for k, c in enumerate(CPPS_3D)),
        actuators=(ActuatorGene(0, "delta_weight", 1, (2,)),),
        substrate=dataclasses.replace(CPPN.substrate, plasticity="iterative"),
    )
    check_genotype(genome)
    with store.transaction() as session:
        _, applied, after = apply(session, ops.add_cpp, genome, _config(), 0)
        assert applied.info["cpp"] == "iow"
        assert after.sensors[-1] == SensorGene(len(CPPS_3D), "iow", 3)
        check_genotype(after)
        assert refuses(session, ops.add_cpp, after, _config()) == "already using all CPPs"


# --- the CPPN operators on a substrate core -------------------------------------------------------


def test_add_link_in_a_cppn_goes_upwards_only(store):
    """From neuron 2 (the top layer) there is nothing to feed: refused; from 0 or 1 only neuron
    2; from the CPP any neuron. A neural core with the same network does link backwards."""
    config = _config()
    with store.transaction() as session:
        new_links = Counter()
        refused = 0
        for seed in range(60):
            try:
                _, _, after = apply(session, ops.add_link, CPPN, config, seed)
            except NothingToDo:
                refused += 1
                continue
            assert_feedforward(after)
            (link,) = after.synapses[len(CPPN.synapses) :]
            new_links[link.from_neuron if link.link_type == "neuron" else "cpp"] += 1
        assert refused > 0 and set(new_links) <= {0, 1, "cpp"} and new_links["cpp"] > 0
        neural = dataclasses.replace(CPPN, kind="neural", substrate=None)
        backwards = 0
        for seed in range(60):
            try:
                _, _, after = apply(session, ops.add_link, neural, config, seed)
            except NothingToDo:
                continue
            layer = {n.number: n.layer for n in after.neurons}
            backwards += any(
                s.link_type == "neuron" and layer[s.from_neuron] >= layer[s.to_neuron]
                for s in after.synapses
            )
        assert backwards > 0  # the rule is the substrate's, not every core's


def test_add_neuron_in_a_cppn_is_fed_from_below_and_feeds_above(store):
    """The new neuron goes into an existing layer: in layer 0 it is fed by the CPP and feeds
    neuron 2; in layer 0.5 (the top) nothing lies above it and the CEP is full: refused."""
    config = _config()
    applied_layers = Counter()
    with store.transaction() as session:
        for seed in range(40):
            try:
                before, applied, after = apply(session, ops.add_neuron, CPPN, config, seed)
            except NothingToDo as refused:
                assert "around layer 0.5" in str(refused)
                applied_layers["refused"] += 1
                continue
            assert_feedforward(after)
            (new,) = after.neurons[len(before.neurons) :]
            assert new.layer == 0.0
            into, out_of = after.synapses[-2:]
            assert into.to_neuron == new.number and into.link_type != "neuron"
            assert (out_of.from_neuron, out_of.to_neuron) == (new.number, 2)
            applied_layers[new.layer] += 1
    assert applied_layers[0.0] > 0 and applied_layers["refused"] > 0


def test_splice_grows_the_cppn_and_the_cep_keeps_one_input(store):
    config = _config()
    with store.transaction() as session:
        cep_spliced = 0
        for seed in range(30):
            before, applied, after = apply(session, ops.splice, CPPN, config, seed)
            assert_feedforward(after)
            assert len(after.neurons) == len(before.neurons) + 1
            if after.actuators[0].inputs != (2,):
                (neuron,) = after.actuators[0].inputs
                assert 0.5 < after.neuron(neuron).layer < 1.0
                cep_spliced += 1
            decodes(after)
        assert cep_spliced > 0


def test_tag_operators_add_no_port_to_a_substrate(store):
    """The sensor tag's pool is the core's CPPs: every one is linked, so it refuses; a CPP row
    no link reads gets linked. The CEP has its input: the actuator tag refuses. The ports stay."""
    config = _config()
    with store.transaction() as session:
        assert refuses(session, ops.add_sensor_tag, CPPN, config) == "every sensor is in use"
        assert refuses(session, ops.add_actuator_tag, CPPN, config) == "every actuator is in use"
        unlinked = dataclasses.replace(
            CPPN, sensors=(*CPPN.sensors, SensorGene(1, "cartesian_distance", 1))
        )
        for seed in range(10):
            before, applied, after = apply(session, ops.add_sensor_tag, unlinked, config, seed)
            assert after.sensors == before.sensors and after.substrate == before.substrate
            link = after.synapses[-1]
            assert link.from_sensor == 1 or 1 in (link.sensor_list or ())
            assert_feedforward(after)


# --- the phase ----------------------------------------------------------------------------------


def test_draw_operator_gives_add_cpp_and_add_cep_to_substrate_cores_only():
    """Each about 1 in 175 of a substrate core's draws (binomial bounds, 6 sigma), never a neural
    core's; the neural draw stream is the one it was (the pinned-run tests hold it)."""
    config = _config("sensor_tag_probability=0.1", "actuator_tag_probability=0.1")
    draws = 175 * 400
    rng = np.random.default_rng(3)
    substrate = Counter(phase.draw_operator(config, rng, "substrate") for _ in range(draws))
    expected = draws / 175
    sigma = math.sqrt(draws * (1 / 175) * (1 - 1 / 175))
    for name in ("add_cpp", "add_cep"):
        assert abs(substrate[name] - expected) < 6 * sigma
    rest = draws - substrate["add_cpp"] - substrate["add_cep"]
    assert abs(substrate["add_sensor_tag"] - 0.1 * rest) < 6 * math.sqrt(rest * 0.09)
    rng = np.random.default_rng(3)
    neural = Counter(phase.draw_operator(config, rng) for _ in range(draws))
    assert not {"add_cpp", "add_cep"} & set(neural)
    assert set(neural) == {*ops.OPERATORS, *ops.TAG_OPERATORS}
    assert set(ops.CORE_TYPES_OF) == {
        *ops.OPERATORS,
        *ops.TAG_OPERATORS,
        *ops.BOOK_OPERATORS,
        "add_cpp",
        "add_cep",
    }
    assert ops.CORE_TYPES_OF["add_cpp"] == ops.CORE_TYPES_OF["add_cep"] == ("substrate",)


def _mutation_rows(session, agent_id):
    return [
        (m.seq, m.generation, m.operator, m.element, m.info)
        for m in session.scalars(
            select(Mutation).where(Mutation.agent_id == agent_id).order_by(Mutation.seq)
        )
    ]


def test_phase_writes_add_cpp_with_its_history(store, monkeypatch):
    """Every draw made add_cpp or add_cep (SUBSTRATE_DRAW = 2): add_cep always refuses, so each
    applied operator is add_cpp, until the CPPs run out; rows, genome and History agree."""
    monkeypatch.setattr(phase, "SUBSTRATE_DRAW", 2)
    config = _config()
    with store.transaction() as session:
        agent_id, core_id = insert(session, CPPN)
        applied, genome = phase.mutate_genome(
            session, agent_id, core_id, CPPN, config, np.random.default_rng(7)
        )
        assert set(applied) == {"add_cpp"} and 1 <= len(applied) <= 2  # round(sqrt(3)) = 2
        assert load(session, agent_id, CPPN.substrate) == genome
        assert genome.generation == CPPN.generation + 1
        rows = _mutation_rows(session, agent_id)
        assert [(seq, gen, op) for seq, gen, op, _, _ in rows] == [
            (k, 4, "add_cpp") for k in range(len(applied))
        ]
        for (_, _, _, element, info), sensor in zip(rows, genome.sensors[1:], strict=True):
            assert element == f"sensor {sensor.number}" and info["cpp"] == sensor.name
            link = next(s for s in genome.synapses if s.from_sensor == sensor.number)
            assert info == {
                "cpp": sensor.name,
                "to": f"neuron {link.to_neuron}",
                "synapse": link.number,
            }


def test_substrate_phases_keep_the_cppn_feedforward_and_valid(store):
    """Chains of whole phases with every operator in play: each genome the rows hold is a valid
    substrate core (CPPs only, one CEP with one input, feedforward) that decodes; reruns from the
    same seeds give the same genomes."""
    config = _config(
        'activations=["tanh", "sin", "gaussian"]',
        "sensor_tag_probability=0.1",
        "actuator_tag_probability=0.1",
    )
    runs = []
    with store.transaction() as session:
        for _ in range(2):
            genome, chain, seen = CPPN, [], Counter()
            agent_id, _ = insert(session, genome)
            for step in range(25):  # each offspring a clone of the last (its CPPN rows)
                agent_id = clone_agent(
                    session, agent_id, serial=next(_serials), born_generation=step + 1
                )
                core_id = core_of(session, agent_id).id
                applied, genome = phase.mutate_genome(
                    session, agent_id, core_id, genome, config, np.random.default_rng(step)
                )
                assert load(session, agent_id, CPPN.substrate) == genome
                check_genotype(genome)
                assert_feedforward(genome)
                assert {s.name for s in genome.sensors} <= set(CPPS_3D)
                assert genome.substrate == CPPN.substrate
                decodes(genome)
                seen.update(applied)
                chain.append(dataclasses.replace(genome, label=""))
            runs.append(chain)
    assert runs[0] == runs[1]
    assert {"add_neuron", "add_link", "splice"} <= set(seen)
