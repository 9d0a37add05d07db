"""The topological mutation operators and phase (spec §1, §5), on SQLite and PostgreSQL.

1. Each operator on small hand-made genotypes: the rows it leaves are exactly what the spec says
   (what is added, what is removed, which neurons take the new generation and which keep theirs).
2. The phase: generation + 1, the operator count, the mutation rows, savepoints, determinism.
3. Properties: long random clone-and-mutate runs keep every store invariant, and every genotype
   still compiles and runs.

Expectations are computed from the spec (layers, weight counts, sensor lists, rounding), never by
running the code under test a second time.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import math
import re
from collections import Counter

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from sqlalchemy import func, select

from dxnn_db.analysis.check import check
from dxnn_db.catalog import ACTIVATIONS, LEARNING, parameter_count
from dxnn_db.config import resolve
from dxnn_db.evolution.initialize import create_population
from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from dxnn_db.models import Agent, Core, Mutation, Population
from dxnn_db.models.convert import core_of, fingerprint_of, insert_genotype, load_genotype
from dxnn_db.mutators import operators as ops
from dxnn_db.mutators import phase
from dxnn_db.mutators.clone import clone_agent, delete_genotype
from dxnn_db.mutators.context import Applied, MutationContext, NothingToDo
from dxnn_db.mutators.phase import MAX_DRAWS, mutate, mutate_genome
from dxnn_db.rng import Purpose, generator
from dxnn_db.runtime.network import Network
from dxnn_db.runtime.phenotype import compile_genotype
from dxnn_db.sims.registry import Port, ScapeSpec, register
from dxnn_db.store import open_store

HALF_PI = math.pi / 2  # new weights are uniform in [-pi/2, pi/2] (config default)
STRUCTURAL = (
    "add_neuron",
    "add_link",
    "splice",
    "change_activation",
    "change_learning",
    "add_bias",
)
TAGS = ("add_sensor_tag", "add_actuator_tag")

# A scape with several ports, for the phase and the property tests.
SCAPE = "test-mutation-ports"
PORT_SENSORS = (("near", 2), ("far", 3))
PORT_ACTUATORS = (("drive", 2), ("signal", 1))
register(
    ScapeSpec(
        SCAPE,
        tuple(Port(*p) for p in PORT_SENSORS),
        tuple(Port(*p) for p in PORT_ACTUATORS),
    )
)


def _config(*sets: str):
    return resolve(SCAPE, sets=list(sets))


def _tags(tags) -> str:
    return "[" + ", ".join(f'"{t}"' for t in tags) + "]"


def round_half_away(x: float) -> int:
    """Spec §2b: halves go away from zero (written here independently of dxnn_db.rng)."""
    return int(math.floor(x + 0.5)) if x >= 0 else -int(math.floor(-x + 0.5))


def operator_bound(neurons: int) -> int:
    """Spec §5: n_mut is uniform in 1..max(1, round(sqrt(parent neuron count)))."""
    return max(1, round_half_away(math.sqrt(neurons)))


# --- hand-made genotypes ---------------------------------------------------------------------

SENSORS = (("near", 2), ("far", 3), ("mid", 1))  # sensor numbers 0, 1, 2


def N(number, layer, af="tanh", lm="none", generation=0, bias=None):
    parameters = tuple(0.1 * (k + 1) for k in range(parameter_count(lm)))
    return NeuronGene(number, layer, af, lm, generation, bias, parameters)


def nlink(source, target, weight=0.5, modulatory=False):
    return dict(
        to_neuron=target,
        link_type="neuron",
        from_neuron=source,
        weights=(weight,),
        modulatory=modulatory,
    )


def block(sensor, target, sensors=SENSORS):
    length = sensors[sensor][1]
    return dict(
        to_neuron=target,
        link_type="block",
        from_sensor=sensor,
        weights=tuple(0.1 * (k + 1) for k in range(length)),
    )


def single(sensor, index, target):
    return dict(
        to_neuron=target, link_type="single", from_sensor=sensor, sensor_index=index, weights=(0.7,)
    )


def all_link(listed, target, sensors=SENSORS):
    length = sum(sensors[s][1] for s in listed)
    return dict(
        to_neuron=target,
        link_type="all",
        sensor_list=tuple(listed),
        weights=tuple(-0.1 * (k + 1) for k in range(length)),
    )


def genotype(neurons, links, actuators, sensors=SENSORS, generation=3) -> Genotype:
    return Genotype(
        label="hand/0",
        kind="neural",
        generation=generation,
        sensors=tuple(SensorGene(i, name, length) for i, (name, length) in enumerate(sensors)),
        actuators=tuple(
            ActuatorGene(i, name, length, tuple(inputs))
            for i, (name, length, inputs) in enumerate(actuators)
        ),
        neurons=tuple(neurons),
        synapses=tuple(SynapseGene(number=i, **fields) for i, fields in enumerate(links)),
    )


# BASE: sensors near and far in use, mid unused; four neurons on two layers (every learning
# method, one bias, mixed generations); feed-forward, recurrent, self and modulatory links; an
# open actuator (drive: 2 of 3 inputs, neuron 2 at position 1) and a full one (signal).
BASE_NEURONS = [
    N(0, 0.0, "tanh", "none", 0),
    N(1, 0.0, "sin", "hebbian", 1),
    N(2, 0.5, "tanh", "neuromodulation", 2),
    N(3, 0.5, "cos", "oja", 0, bias=0.3),
]
BASE_LINKS = [
    block(0, 0),
    single(1, 2, 1),
    all_link((0, 1), 2),
    nlink(0, 2, 0.25, modulatory=True),
    nlink(1, 2, -0.75),
    nlink(1, 3, 1.25),
    nlink(3, 3, 0.5),  # self-loop
    nlink(2, 0, -0.5),  # backwards
]
BASE_ACTUATORS = [("drive", 3, [3, 2]), ("signal", 1, [3])]
BASE = genotype(BASE_NEURONS, BASE_LINKS, BASE_ACTUATORS)
USED = (0, 1)  # sensors some link of BASE reads


def used_sensors(genome: Genotype) -> set[int]:
    """Spec §1: the sensors the core uses are those already linked to some neuron."""
    used = set()
    for s in genome.synapses:
        if s.from_sensor is not None:
            used.add(s.from_sensor)
        used.update(s.sensor_list or ())
    return used


def link_key(s: SynapseGene):
    return (s.to_neuron, s.link_type, s.from_neuron, s.from_sensor, s.sensor_list, s.sensor_index)


_serials = itertools.count(10**6)  # above the serials the tests give clones (99, 1000 + seed)


def insert(session, genome: Genotype) -> tuple[int, int]:
    """A new agent holding `genome`: (agent id, core id)."""
    population = session.scalar(select(Population).where(Population.name == "hand"))
    if population is None:
        population = Population(name="hand", scape=SCAPE, seed=0, config=_config().to_dict())
        session.add(population)
        session.flush()
    agent = Agent(population_id=population.id, serial=next(_serials))
    session.add(agent)
    session.flush()
    return agent.id, insert_genotype(session, agent.id, genome)


def apply(session, operator, genome, config, seed):
    """(before, Applied, after) of one operator on a fresh copy of `genome`."""
    agent_id, core_id = insert(session, genome)
    before = load_genotype(session, agent_id, "hand/0")
    assert before == genome
    ctx = MutationContext(
        core_id, genome.generation + 1, config, np.random.default_rng(seed), before
    )
    applied = operator(ctx, before)
    assert isinstance(applied, Applied) and applied.element
    for statement, parameters in ctx.edits:  # the operator's SQL, as the phase executes it
        session.connection().execute(statement, parameters)
    after = load_genotype(session, agent_id, "hand/0")
    assert ctx.genome == after  # the context's genome follows every edit exactly
    return before, applied, after


def assert_refuses(session, operator, genome, config, seeds=range(25)):
    """The operator raises NothingToDo for every seed, and (savepoint rolled back) no row moved."""
    for seed in seeds:
        agent_id, core_id = insert(session, genome)
        start = load_genotype(session, agent_id, "hand/0")
        ctx = MutationContext(
            core_id, genome.generation + 1, config, np.random.default_rng(seed), start
        )
        with pytest.raises(NothingToDo):
            operator(ctx, start)
        assert ctx.edits == []  # refused before recording any edit
        assert load_genotype(session, agent_id, "hand/0") == genome


@dataclasses.dataclass
class Diff:
    new_neurons: list[NeuronGene]
    changed_neurons: dict[int, tuple[NeuronGene, NeuronGene]]
    new_synapses: list[SynapseGene]
    removed_synapses: list[SynapseGene]
    changed_synapses: dict[int, tuple[SynapseGene, SynapseGene]]
    changed_actuators: dict[int, tuple[tuple[int, ...], tuple[int, ...]]]


def diff(before: Genotype, after: Genotype) -> Diff:
    assert after.sensors == before.sensors
    assert after.generation == before.generation  # the phase, not the operator, moves the core
    assert [(a.number, a.name, a.vector_length) for a in after.actuators] == [
        (a.number, a.name, a.vector_length) for a in before.actuators
    ]
    old_n = {n.number: n for n in before.neurons}
    new_n = {n.number: n for n in after.neurons}
    assert set(old_n) <= set(new_n), "no operator removes a neuron"
    old_s = {s.number: s for s in before.synapses}
    new_s = {s.number: s for s in after.synapses}
    return Diff(
        new_neurons=[new_n[k] for k in sorted(set(new_n) - set(old_n))],
        changed_neurons={k: (old_n[k], new_n[k]) for k in old_n if old_n[k] != new_n[k]},
        new_synapses=[new_s[k] for k in sorted(set(new_s) - set(old_s))],
        removed_synapses=[old_s[k] for k in sorted(set(old_s) - set(new_s))],
        changed_synapses={
            k: (old_s[k], new_s[k]) for k in set(old_s) & set(new_s) if old_s[k] != new_s[k]
        },
        changed_actuators={
            a.number: (a.inputs, b.inputs)
            for a, b in zip(before.actuators, after.actuators, strict=True)
            if a.inputs != b.inputs
        },
    )


def assert_touched_exactly(d: Diff, touched: set[int], generation: int) -> None:
    """The neurons in `touched` changed only by taking `generation`; every other neuron kept its
    row, generation included (spec §5: only what an operator creates or touches moves)."""
    assert set(d.changed_neurons) == touched
    for old, new in d.changed_neurons.values():
        assert old.generation != generation
        assert new == dataclasses.replace(old, generation=generation)


def assert_new_neuron(neuron: NeuronGene, config, generation: int) -> None:
    """Spec §5.1 / §1: random AF and LM from the lists, no bias, fresh learning parameters."""
    assert neuron.bias is None
    assert neuron.activation in config.activations
    assert neuron.learning in config.learning
    assert neuron.generation == generation
    assert 0.0 <= neuron.layer < 1.0
    assert len(neuron.parameters) == parameter_count(neuron.learning)
    assert all(-0.5 <= p <= 0.5 for p in neuron.parameters)


def assert_weights(synapse: SynapseGene, length: int, limit: float = HALF_PI) -> None:
    assert len(synapse.weights) == length
    assert all(-limit <= w <= limit for w in synapse.weights)


def assert_modulatory_allowed(synapse: SynapseGene, genome: Genotype) -> None:
    """Only a synapse into a neuromodulation neuron can be modulatory."""
    if genome.neuron(synapse.to_neuron).learning != "neuromodulation":
        assert not synapse.modulatory


def sensor_link_kind(synapse: SynapseGene, before: Genotype, readable: set[int]) -> str:
    """Check a new sensor -> neuron link (spec §1) reading only `readable` sensors, and with an
    `all` link listing exactly `readable` in sensor order. Returns its link type."""
    lengths = {s.number: s.vector_length for s in before.sensors}
    assert synapse.from_neuron is None
    if synapse.link_type == "single":
        assert synapse.from_sensor in readable and synapse.sensor_list is None
        assert 0 <= synapse.sensor_index < lengths[synapse.from_sensor]
        assert_weights(synapse, 1)
    elif synapse.link_type == "block":
        assert synapse.from_sensor in readable and synapse.sensor_list is None
        assert synapse.sensor_index is None
        assert_weights(synapse, lengths[synapse.from_sensor])
    else:
        assert synapse.link_type == "all"
        assert synapse.from_sensor is None and synapse.sensor_index is None
        assert synapse.sensor_list == tuple(sorted(readable))
        assert_weights(synapse, sum(lengths[s] for s in readable))
    return synapse.link_type


NEURON_SOURCES = ("neuron", "single", "block", "all")


# --- 1. add_neuron ---------------------------------------------------------------------------


def test_add_neuron_adds_one_neuron_in_an_existing_layer_with_one_input_and_one_output(store):
    config = _config(
        f"activations={_tags(['tanh', 'sin', 'gaussian'])}", f"learning={_tags(LEARNING)}"
    )
    seen = Counter()
    with store.transaction() as session:
        for seed in range(60):
            before, applied, after = apply(session, ops.add_neuron, BASE, config, seed)
            gen = before.generation + 1
            d = diff(before, after)
            (new,) = d.new_neurons
            assert_new_neuron(new, config, gen)
            assert new.layer in {n.layer for n in before.neurons}
            assert applied.element == f"neuron {new.number}"
            assert not d.removed_synapses and not d.changed_synapses
            (into,) = [s for s in d.new_synapses if s.to_neuron == new.number]
            out = [s for s in d.new_synapses if s.to_neuron != new.number]
            assert len(d.new_synapses) == 1 + len(out)
            touched = {new.number}
            if into.link_type == "neuron":
                assert into.from_neuron in {n.number for n in before.neurons}
                assert_weights(into, 1)
                touched.add(into.from_neuron)
            else:  # a used sensor only: "mid" is reached only through add_sensor_tag
                sensor_link_kind(into, before, set(USED))
            assert_modulatory_allowed(into, after)
            seen["from " + into.link_type] += 1
            if out:  # to a neuron
                (link,) = out
                assert not d.changed_actuators
                assert (link.link_type, link.from_neuron) == ("neuron", new.number)
                assert link.to_neuron in {n.number for n in before.neurons}
                assert_weights(link, 1)
                assert_modulatory_allowed(link, after)
                touched.add(link.to_neuron)
                seen["to neuron"] += 1
            else:  # to a non-full actuator, appended to its fan-in
                ((number, (old, now)),) = d.changed_actuators.items()
                actuator = next(a for a in before.actuators if a.number == number)
                assert len(old) < actuator.vector_length
                assert now == (*old, new.number)
                seen["to actuator"] += 1
            assert_touched_exactly(d, touched - {new.number}, gen)
            seen[f"layer {new.layer}"] += 1
            seen[f"lm {new.learning}"] += 1
    assert {f"from {k}" for k in NEURON_SOURCES} <= set(seen)
    assert {"to neuron", "to actuator", "layer 0.0", "layer 0.5"} <= set(seen)
    assert {f"lm {lm}" for lm in LEARNING} <= set(seen)


# --- 1. add_link -----------------------------------------------------------------------------


def test_add_link_adds_one_new_link_recurrent_or_not(store):
    config = _config(f"learning={_tags(LEARNING)}")
    seen = Counter()
    layer = {n.number: n.layer for n in BASE.neurons}
    old_keys = {link_key(s) for s in BASE.synapses}
    with store.transaction() as session:
        for seed in range(80):
            try:
                before, applied, after = apply(session, ops.add_link, BASE, config, seed)
            except NothingToDo:  # drew an existing link
                seen["refused"] += 1
                continue
            gen = before.generation + 1
            d = diff(before, after)
            assert not d.new_neurons and not d.removed_synapses and not d.changed_synapses
            if d.new_synapses:
                (link,) = d.new_synapses
                assert not d.changed_actuators
                assert link_key(link) not in old_keys, "no duplicate links"
                assert link.to_neuron in layer
                assert_modulatory_allowed(link, after)
                assert applied.element == f"synapse {link.number}"
                if link.link_type == "neuron":
                    assert link.from_neuron in layer
                    assert_weights(link, 1)
                    kind = "recurrent" if layer[link.from_neuron] >= layer[link.to_neuron] else "ff"
                    seen[kind] += 1
                    touched = {link.from_neuron, link.to_neuron}
                else:
                    seen[sensor_link_kind(link, before, set(USED))] += 1
                    touched = {link.to_neuron}
            else:  # neuron -> non-full actuator
                ((number, (old, now)),) = d.changed_actuators.items()
                actuator = next(a for a in before.actuators if a.number == number)
                assert len(old) < actuator.vector_length
                assert now[:-1] == old and now[-1] not in old and now[-1] in layer
                seen["actuator"] += 1
                touched = {now[-1]}
            assert_touched_exactly(d, touched, gen)
    assert {"recurrent", "ff", "single", "block", "all", "actuator", "refused"} <= set(seen)


def test_a_feedforward_architecture_adds_only_upward_neuron_links(store):
    """`connection_architecture = "feedforward"` (Sher's book constraint): add_link and
    add_neuron link neurons from a lower layer to a strictly higher one only, never recurrently;
    the default draws recurrent links from the same genome and seeds (the check can fail)."""
    kinds = {}
    for architecture in ("recurrent", "feedforward"):
        config = _config(f"connection_architecture={architecture}")
        seen = Counter()
        with store.transaction() as session:
            for operator, seed in itertools.product((ops.add_link, ops.add_neuron), range(60)):
                try:
                    before, _, after = apply(session, operator, BASE, config, seed)
                except NothingToDo:
                    continue
                layer = {n.number: n.layer for n in after.neurons}
                for link in diff(before, after).new_synapses:
                    if link.link_type == "neuron":
                        upward = layer[link.from_neuron] < layer[link.to_neuron]
                        seen["ff" if upward else "recurrent"] += 1
        kinds[architecture] = seen
    assert kinds["recurrent"]["recurrent"] > 0 and kinds["recurrent"]["ff"] > 0
    assert kinds["feedforward"]["recurrent"] == 0 and kinds["feedforward"]["ff"] > 0


# One neuron with every link it can have: a self-loop, all three sensor links from the one used
# sensor (length 1: a single link can only read element 0), and it already feeds the only
# non-full actuator. Every link add_link can draw exists.
DUP_SENSORS = (("near", 1), ("far", 2))
SATURATED = genotype(
    [N(0, 0.0)],
    [
        nlink(0, 0),
        single(0, 0, 0),
        block(0, 0, DUP_SENSORS),
        all_link((0,), 0, DUP_SENSORS),
    ],
    [("drive", 2, [0]), ("signal", 1, [0])],
    sensors=DUP_SENSORS,
)


def test_add_link_refuses_duplicates(store):
    with store.transaction() as session:
        assert_refuses(session, ops.add_link, SATURATED, _config(), seeds=range(40))


# --- 1. splice -------------------------------------------------------------------------------


def check_splice(before: Genotype, after: Genotype, applied, config) -> tuple[str, int, int]:
    """Everything spec §5.3 says of one splice; returns (kind of B, A, N)."""
    gen = before.generation + 1
    d = diff(before, after)
    (new,) = d.new_neurons
    assert_new_neuron(new, config, gen)
    assert applied.element == f"neuron {new.number}"
    assert not d.changed_synapses
    layer = {n.number: n.layer for n in before.neurons}
    into = [s for s in d.new_synapses if s.to_neuron == new.number]
    (a_to_n,) = into
    assert a_to_n.link_type == "neuron" and a_to_n.from_neuron in layer  # A is a neuron
    a = a_to_n.from_neuron
    assert_modulatory_allowed(a_to_n, after)
    if d.removed_synapses:  # A -> B, B a neuron in a strictly higher layer
        (old,) = d.removed_synapses
        assert (old.link_type, old.from_neuron) == ("neuron", a)
        b = old.to_neuron
        assert layer[b] > layer[a]
        assert not d.changed_actuators
        (n_to_b,) = [s for s in d.new_synapses if s.to_neuron != new.number]
        assert (n_to_b.link_type, n_to_b.from_neuron, n_to_b.to_neuron) == ("neuron", new.number, b)
        upper = layer[b]
        kind = "neuron"
        touched = {a, b}
        if config.splice_weights == "neutral":
            assert n_to_b.weights == old.weights
            assert n_to_b.modulatory == old.modulatory
        else:
            assert_weights(n_to_b, 1)
            assert n_to_b.weights != old.weights
            assert_modulatory_allowed(n_to_b, after)
    else:  # A -> actuator: N takes A's place in the fan-in
        assert d.new_synapses == [a_to_n]
        ((number, (old_inputs, new_inputs)),) = d.changed_actuators.items()
        position = old_inputs.index(a)
        assert new_inputs == (*old_inputs[:position], new.number, *old_inputs[position + 1 :])
        upper = 1.0
        kind = "actuator"
        touched = {a}
    if config.splice_weights == "neutral":
        assert a_to_n.weights == (1.0,)
    else:
        assert_weights(a_to_n, 1)
        assert a_to_n.weights != (1.0,)
    between = sorted({x for x in layer.values() if layer[a] < x < upper})
    assert new.layer == (between[0] if between else (layer[a] + upper) / 2)
    assert_touched_exactly(d, touched, gen)
    return kind, a, new.number


@pytest.mark.parametrize("mode", ["neutral", "fresh"])
def test_splice_replaces_a_feed_forward_link(store, mode):
    config = _config(f"splice_weights={mode}", f"learning={_tags(LEARNING)}")
    seen = Counter()
    with store.transaction() as session:
        for seed in range(50):
            before, applied, after = apply(session, ops.splice, BASE, config, seed)
            kind, a, n = check_splice(before, after, applied, config)
            seen[kind] += 1
            seen[f"A {a}"] += 1
    # feed-forward links of BASE: 0->2, 1->2, 1->3 (synapses) and 3, 2 -> drive, 3 -> signal
    assert set(seen) == {"neuron", "actuator", "A 0", "A 1", "A 2", "A 3"}


def _only_one_feed_forward(lower, upper, others, tail):
    """Neuron 0 at `lower` -> neuron 1 at `upper` is the only feed-forward neuron link; the other
    neurons (at `others`) have only sensor and recurrent links; no actuator has an input."""
    neurons = [N(0, lower), N(1, upper, generation=1)]
    links = [block(0, 0), nlink(0, 1, 0.9), nlink(1, 0, 0.2)]
    for k, at in enumerate(others, start=2):
        neurons.append(N(k, at, generation=2))
        links += [single(1, 0, k), nlink(k, k), nlink(1, k) if at <= upper else nlink(k, 1)]
    return genotype(neurons, links + tail, [("drive", 2, []), ("signal", 1, [])])


@pytest.mark.parametrize(
    "lower, upper, others, expected",
    [
        (0.0, 0.9, [0.6, 0.3, 0.95], 0.3),  # first existing layer after A's, strictly between
        (0.1, 0.6, [0.6, 0.1, 0.0], (0.1 + 0.6) / 2),  # none strictly between: the midpoint
        (0.25, 0.5, [], 0.375),
    ],
)
@pytest.mark.parametrize("mode", ["neutral", "fresh"])
def test_splice_layer_of_the_new_neuron(store, lower, upper, others, expected, mode):
    genome = _only_one_feed_forward(lower, upper, others, [])
    config = _config(f"splice_weights={mode}")
    with store.transaction() as session:
        for seed in range(3):
            before, applied, after = apply(session, ops.splice, genome, config, seed)
            kind, a, n = check_splice(before, after, applied, config)
            assert (kind, a) == ("neuron", 0)
            assert after.neuron(n).layer == expected
            (a_to_n,) = after.inputs_of(n)
            (n_to_b,) = [s for s in after.synapses if s.from_neuron == n]
            assert n_to_b.to_neuron == 1
            if mode == "neutral":  # N -> B inherits the old weight, A -> N gets 1
                assert (a_to_n.weights, n_to_b.weights) == ((1.0,), (0.9,))


def test_splice_of_an_actuator_input_keeps_the_position(store):
    # the only feed-forward neuron link goes to an actuator: 2 -> drive, at position 1
    genome = genotype(
        [N(0, 0.0), N(1, 0.0, generation=1), N(2, 0.5, generation=2)],
        [block(0, 0), block(0, 1), block(0, 2), nlink(2, 0), nlink(1, 1)],
        [("drive", 3, [1, 2, 0]), ("signal", 1, [])],
    )
    config = _config()
    seen = set()
    with store.transaction() as session:
        for seed in range(20):
            before, applied, after = apply(session, ops.splice, genome, config, seed)
            kind, a, n = check_splice(before, after, applied, config)
            assert kind == "actuator"
            expected = [1, 2, 0]
            expected[expected.index(a)] = n
            assert after.actuators[0].inputs == tuple(expected)
            # 0 and 1 (layer 0) -> the existing layer 0.5; 2 (layer 0.5) -> midpoint 0.75
            assert after.neuron(n).layer == {0: 0.5, 1: 0.5, 2: 0.75}[a]
            assert after.inputs_of(n)[0].weights == (1.0,)
            seen.add(a)
    assert seen == {0, 1, 2}


def test_splice_without_a_feed_forward_link_from_a_neuron_does_nothing(store):
    # sensor links (feed-forward, but A is always a neuron), same-layer links, self-loops and
    # backward links; no actuator has an input
    genome = genotype(
        [N(0, 0.0), N(1, 0.5), N(2, 0.5)],
        [block(0, 0), single(1, 1, 1), all_link((0, 1), 2)]
        + [nlink(1, 0), nlink(1, 2), nlink(2, 1), nlink(0, 0), nlink(2, 2)],
        [("drive", 2, []), ("signal", 1, [])],
    )
    with store.transaction() as session:
        assert_refuses(session, ops.splice, genome, _config())


# --- 1. change_activation, change_learning, add_bias ----------------------------------------


def test_change_activation_picks_another_function_from_the_list(store):
    listed = ["tanh", "sin", "cos", "gaussian"]
    config = _config(f"activations={_tags(listed)}")
    seen = Counter()
    with store.transaction() as session:
        for seed in range(40):
            before, applied, after = apply(session, ops.change_activation, BASE, config, seed)
            d = diff(before, after)
            assert not (d.new_neurons or d.new_synapses or d.removed_synapses)
            assert not (d.changed_synapses or d.changed_actuators)
            ((number, (old, new)),) = d.changed_neurons.items()
            assert new.activation != old.activation and new.activation in listed
            assert new == dataclasses.replace(
                old, activation=new.activation, generation=before.generation + 1
            )
            assert applied.element == f"neuron {number}"
            seen[number] += 1
            seen[new.activation] += 1
    assert set(seen) == {0, 1, 2, 3, *listed}


ALL_TANH_NONE = genotype(
    [
        dataclasses.replace(n, activation="tanh", learning="none", parameters=())
        for n in BASE_NEURONS
    ],
    [{**link, "modulatory": False} for link in BASE_LINKS],
    BASE_ACTUATORS,
)


def test_change_activation_with_one_function_does_nothing(store):
    with store.transaction() as session:
        assert_refuses(
            session, ops.change_activation, ALL_TANH_NONE, _config('activations=["tanh"]')
        )


def test_change_learning_picks_another_method_with_fresh_parameters(store):
    config = _config(f"learning={_tags(LEARNING)}")
    seen = Counter()
    with store.transaction() as session:
        for seed in range(60):
            before, applied, after = apply(session, ops.change_learning, BASE, config, seed)
            gen = before.generation + 1
            d = diff(before, after)
            assert not (d.new_neurons or d.new_synapses or d.removed_synapses)
            assert not d.changed_actuators
            ((number, (old, new)),) = d.changed_neurons.items()
            assert new.learning != old.learning and new.learning in LEARNING
            assert len(new.parameters) == parameter_count(new.learning)
            assert all(-0.5 <= p <= 0.5 for p in new.parameters)
            if new.parameters:
                assert new.parameters != old.parameters, "fresh learning parameters"
            assert new == dataclasses.replace(
                old, learning=new.learning, parameters=new.parameters, generation=gen
            )
            inputs = {s.number for s in before.inputs_of(number)}
            if old.learning == "neuromodulation":  # leaving it: no modulatory input is left
                assert not any(s.modulatory for s in after.inputs_of(number))
                seen["left neuromodulation"] += 1
            # only the chosen neuron's modulatory flags may change, and only to False
            for k, (s_old, s_new) in d.changed_synapses.items():
                assert k in inputs and s_old.modulatory and not s_new.modulatory
                assert s_new == dataclasses.replace(s_old, modulatory=False)
            if old.learning == "neuromodulation":
                assert set(d.changed_synapses) == {
                    s.number for s in before.inputs_of(number) if s.modulatory
                }
            else:
                assert not d.changed_synapses
            seen[f"{old.learning}->{new.learning}"] += 1
    assert seen["left neuromodulation"] > 0
    assert {"none->neuromodulation", "hebbian->oja", "oja->hebbian"} <= set(seen)


def test_change_learning_with_one_method_does_nothing(store):
    with store.transaction() as session:
        assert_refuses(session, ops.change_learning, ALL_TANH_NONE, _config('learning=["none"]'))


def test_add_bias_gives_a_neuron_without_bias_a_bias(store):
    seen = Counter()
    with store.transaction() as session:
        for seed in range(30):
            before, applied, after = apply(session, ops.add_bias, BASE, _config(), seed)
            d = diff(before, after)
            assert not (d.new_neurons or d.new_synapses or d.removed_synapses)
            assert not (d.changed_synapses or d.changed_actuators)
            ((number, (old, new)),) = d.changed_neurons.items()
            assert old.bias is None and -HALF_PI <= new.bias <= HALF_PI
            assert new == dataclasses.replace(old, bias=new.bias, generation=before.generation + 1)
            seen[number] += 1
    assert set(seen) == {0, 1, 2}  # neuron 3 has a bias already


def test_add_bias_when_every_neuron_has_one_does_nothing(store):
    genome = dataclasses.replace(
        BASE, neurons=tuple(dataclasses.replace(n, bias=0.5) for n in BASE.neurons)
    )
    with store.transaction() as session:
        assert_refuses(session, ops.add_bias, genome, _config())


# --- 1. add_sensor_tag, add_actuator_tag -------------------------------------------------------


# Only "near" is in use; "far" and "mid" are unused; "spare" and "signal" actuators have no input.
TAGGABLE = genotype(
    [N(0, 0.0), N(1, 0.5, "tanh", "neuromodulation", 1)],
    [block(0, 0), nlink(0, 1)],
    [("drive", 2, [1]), ("signal", 1, []), ("spare", 3, [])],
)


# "far" is used only through an `all` link: "mid" is the one unused sensor.
LISTED_ONLY = genotype(
    [N(0, 0.0), N(1, 0.5, generation=1)],
    [block(0, 0), all_link((0, 1), 1)],
    [("drive", 2, [1])],
)


def test_add_sensor_tag_connects_an_unused_sensor(store):
    seen = Counter()
    with store.transaction() as session:
        for genome in (TAGGABLE, BASE, LISTED_ONLY):
            used = used_sensors(genome)
            unused = {s.number for s in genome.sensors} - used
            for seed in range(30):
                before, applied, after = apply(session, ops.add_sensor_tag, genome, _config(), seed)
                d = diff(before, after)
                assert not (d.new_neurons or d.removed_synapses or d.changed_synapses)
                assert not d.changed_actuators
                (link,) = d.new_synapses
                assert link.to_neuron in {n.number for n in before.neurons}
                (sensor,) = used_sensors(after) - used  # exactly one more sensor in use
                assert sensor in unused
                # single/block read the new sensor; an `all` link lists the used ones and it
                kind = link.link_type
                if kind == "all":
                    sensor_link_kind(link, before, used | {sensor})
                else:
                    sensor_link_kind(link, before, {sensor})
                assert_modulatory_allowed(link, after)
                assert_touched_exactly(d, {link.to_neuron}, before.generation + 1)
                seen[kind] += 1
                seen[f"sensor {sensor}"] += 1
                seen[f"neuron {link.to_neuron}"] += 1
    assert {"single", "block", "all", "sensor 1", "sensor 2"} <= set(seen)
    assert {"neuron 0", "neuron 1", "neuron 2", "neuron 3"} <= set(seen)


def test_add_sensor_tag_when_every_sensor_is_used_does_nothing(store):
    genome = genotype(BASE_NEURONS, [*BASE_LINKS, single(2, 0, 3)], BASE_ACTUATORS)
    with store.transaction() as session:
        assert_refuses(session, ops.add_sensor_tag, genome, _config())


def test_add_actuator_tag_connects_an_unused_actuator(store):
    seen = Counter()
    with store.transaction() as session:
        for seed in range(30):
            before, applied, after = apply(session, ops.add_actuator_tag, TAGGABLE, _config(), seed)
            d = diff(before, after)
            assert not (d.new_neurons or d.new_synapses or d.removed_synapses)
            assert not d.changed_synapses
            ((number, (old, new)),) = d.changed_actuators.items()
            assert old == () and len(new) == 1 and new[0] in {0, 1}
            assert number in {1, 2}
            assert applied.element == f"actuator {number}"
            assert_touched_exactly(d, {new[0]}, before.generation + 1)
            seen[f"actuator {number}"] += 1
            seen[f"neuron {new[0]}"] += 1
    assert set(seen) == {"actuator 1", "actuator 2", "neuron 0", "neuron 1"}


def test_add_actuator_tag_when_every_actuator_is_used_does_nothing(store):
    with store.transaction() as session:
        assert_refuses(session, ops.add_actuator_tag, BASE, _config())


def test_add_link_and_add_neuron_leave_unused_actuators_to_add_actuator_tag(store):
    with store.transaction() as session:
        for operator in (ops.add_link, ops.add_neuron):
            for seed in range(40):
                try:
                    before, _, after = apply(session, operator, TAGGABLE, _config(), seed)
                except NothingToDo:
                    continue
                for old, new in zip(before.actuators, after.actuators, strict=True):
                    if not old.inputs:
                        assert not new.inputs, f"{operator.__name__} connected {old.name}"


# --- 2. the phase ------------------------------------------------------------------------------


def _rows(session, agent_id):
    return [
        (m.seq, m.generation, m.operator, m.element, m.info)
        for m in session.scalars(
            select(Mutation).where(Mutation.agent_id == agent_id).order_by(Mutation.seq)
        )
    ]


def _links(genome: Genotype) -> int:
    return len(genome.synapses) + sum(len(a.inputs) for a in genome.actuators)


def assert_phase(parent: Genotype, child: Genotype, applied, rows, agent, config) -> None:
    """What spec §5 says of one phase, whatever the operators drawn."""
    gen = parent.generation + 1
    assert child.generation == gen
    assert 1 <= len(applied) <= operator_bound(len(parent.neurons))
    assert set(applied) <= set(STRUCTURAL + TAGS)
    # one mutation row per applied operator, in order
    assert [r[0] for r in rows] == list(range(len(applied)))
    assert [r[2] for r in rows] == list(applied)
    assert all(r[1] == gen for r in rows)
    for _, _, name, element, _ in rows:
        assert re.fullmatch(r"(neuron|synapse|actuator) \d+", element)
        if name in ("add_neuron", "splice", "change_activation", "change_learning", "add_bias"):
            assert element.startswith("neuron ")
        elif name == "add_sensor_tag":
            assert element.startswith("synapse ")
        elif name == "add_actuator_tag":
            assert element.startswith("actuator ")
    count = Counter(applied)
    # what each operator adds (spec §5): one neuron for add_neuron and splice; two links for
    # add_neuron, one for add_link, splice (-1 +2, or +1 when B is an actuator) and the tags
    assert len(child.neurons) == len(parent.neurons) + count["add_neuron"] + count["splice"]
    assert (
        _links(child)
        == _links(parent)
        + 2 * count["add_neuron"]
        + count["add_link"]
        + count["splice"]
        + count["add_sensor_tag"]
        + count["add_actuator_tag"]
    )
    biased = sum(n.bias is not None for n in child.neurons)
    assert biased == sum(n.bias is not None for n in parent.neurons) + count["add_bias"]
    assert len(used_sensors(child) - used_sensors(parent)) == count["add_sensor_tag"]
    assert used_sensors(parent) <= used_sensors(child)
    # the agent row follows its genotype
    assert agent.neuron_count == len(child.neurons)
    assert agent.fingerprint == fingerprint_of(child)
    # generations: new or changed elements take the new one; nothing else moves
    old = {n.number: n for n in parent.neurons}

    def wiring(genome, number):
        inputs = sorted(
            (link_key(s), s.weights, s.modulatory) for s in genome.synapses if s.to_neuron == number
        )
        outputs = sorted(link_key(s) for s in genome.synapses if s.from_neuron == number)
        feeds = sorted(
            (a.number, a.inputs.index(number)) for a in genome.actuators if number in a.inputs
        )
        return inputs, outputs, feeds

    for neuron in child.neurons:
        assert 0.0 <= neuron.layer < 1.0
        if neuron.number not in old:
            assert neuron.generation == gen
            assert neuron.bias is None or count["add_bias"]
            continue
        was = old[neuron.number]
        assert neuron.layer == was.layer
        assert neuron.bias == was.bias or was.bias is None
        changed = dataclasses.replace(neuron, generation=was.generation) != was or wiring(
            child, neuron.number
        ) != wiring(parent, neuron.number)
        if changed:
            assert neuron.generation == gen, (
                f"neuron {neuron.number} changed but kept its generation"
            )
        else:
            assert neuron.generation in (was.generation, gen)
        if neuron.generation != was.generation:
            assert neuron.generation == gen
    # links: no duplicates, weights from the initial range (no tuning here), modulatory only
    # into neuromodulation neurons; surviving links keep their weights
    keys = [link_key(s) for s in child.synapses]
    assert len(keys) == len(set(keys)), "duplicate link"
    kept = {s.number: s for s in parent.synapses}
    limit = config.init_weight_range
    for s in child.synapses:
        assert all(-limit <= w <= limit for w in s.weights)
        assert_modulatory_allowed(s, child)
        if s.number in kept:
            assert s == dataclasses.replace(kept[s.number], modulatory=s.modulatory)
            assert s.modulatory <= kept[s.number].modulatory
    for a, b in zip(parent.actuators, child.actuators, strict=True):
        assert len(b.inputs) >= len(a.inputs) and len(b.inputs) <= b.vector_length


def run_phase(session, parent_id, config, seed, serial):
    child = clone_agent(session, parent_id, serial=serial, born_generation=1)
    applied = mutate(session, child, config, np.random.default_rng(seed))
    return child, applied


@pytest.fixture
def counted(monkeypatch):
    """Records every operator_count result and every operator call with its outcome."""
    record = {"counts": [], "calls": []}
    real_count = phase.operator_count

    def count(neurons, rng):
        value = real_count(neurons, rng)
        record["counts"].append(value)
        return value

    monkeypatch.setattr(phase, "operator_count", count)
    for table in (ops.OPERATORS, ops.TAG_OPERATORS):
        for name, operator in list(table.items()):

            def spy(ctx, genome, name=name, operator=operator):
                try:
                    result = operator(ctx, genome)
                except NothingToDo:
                    record["calls"].append((name, False))
                    raise
                record["calls"].append((name, True))
                return result

            monkeypatch.setitem(table, name, spy)
    return record


def test_phase_generation_rows_and_agent(store):
    config = _config(f"activations={_tags(['tanh', 'sin', 'cos'])}", f"learning={_tags(LEARNING)}")
    seen = Counter()
    with store.transaction() as session:
        parent_id, _ = insert(session, BASE)
        for seed in range(30):
            child, applied = run_phase(session, parent_id, config, seed, 1000 + seed)
            after = load_genotype(session, child, "hand/0")
            assert_phase(
                BASE, after, applied, _rows(session, child), session.get(Agent, child), config
            )
            assert after.generation == BASE.generation + 1
            seen[len(applied)] += 1
            seen.update(applied)
        # the parent is untouched, generation included
        assert load_genotype(session, parent_id, "hand/0") == BASE
        assert session.scalar(select(Core.generation).where(Core.agent_id == parent_id)) == 3
        assert not _rows(session, parent_id)
    assert {1, 2} <= set(seen) and max(k for k in seen if isinstance(k, int)) == 2
    assert set(STRUCTURAL) <= set(seen)


@pytest.mark.parametrize("neurons, bound", [(1, 1), (3, 2), (7, 3), (13, 4), (21, 5)])
def test_phase_operator_count_is_uniform_in_1_to_round_sqrt(store, counted, neurons, bound):
    assert operator_bound(neurons) == bound
    genome = genotype(
        [N(k, 0.0) for k in range(neurons)],
        [block(0, k) for k in range(neurons)],
        [("drive", neurons, list(range(neurons)))],
    )
    config = _config(f"activations={_tags(['tanh', 'sin'])}")
    seen = Counter()
    with store.transaction() as session:
        parent_id, _ = insert(session, genome)
        for seed in range(8 * bound):
            counted["counts"].clear()
            child, applied = run_phase(session, parent_id, config, seed, 1000 + seed)
            assert len(applied) == counted["counts"][-1]
            assert len(_rows(session, child)) == len(applied)
            seen[len(applied)] += 1
    assert set(seen) == set(range(1, bound + 1))


def test_failing_operators_leave_no_trace(store, counted, monkeypatch):
    """With one AF and one LM, change_activation and change_learning always fail; add_bias and
    add_neuron are made to write and then fail: the savepoints roll all of it back, and the phase
    still makes exactly the drawn number of successful operators."""

    def write_then_fail(name, operator):
        def failing(ctx, genome):
            operator(ctx, genome)
            counted["calls"].append((name, False))
            raise NothingToDo("written, then refused")

        return failing

    monkeypatch.setitem(ops.OPERATORS, "add_bias", write_then_fail("add_bias", ops.add_bias))
    monkeypatch.setitem(ops.OPERATORS, "add_neuron", write_then_fail("add_neuron", ops.add_neuron))
    config = _config('activations=["tanh"]', 'learning=["none"]')
    genome = dataclasses.replace(
        ALL_TANH_NONE,
        neurons=tuple(dataclasses.replace(n, bias=None) for n in ALL_TANH_NONE.neurons),
    )
    failed = Counter()
    with store.transaction() as session:
        parent_id, _ = insert(session, genome)
        for seed in range(25):
            counted["counts"].clear()
            counted["calls"].clear()
            child, applied = run_phase(session, parent_id, config, seed, 1000 + seed)
            after = load_genotype(session, child, "hand/0")
            rows = _rows(session, child)
            assert len(applied) == counted["counts"][-1]
            assert applied == [name for name, ok in counted["calls"] if ok]
            assert set(applied) <= {"add_link", "splice"}
            failed.update(name for name, ok in counted["calls"] if not ok)
            assert_phase(genome, after, applied, rows, session.get(Agent, child), config)
            assert all(n.bias is None for n in after.neurons)
            assert all((n.activation, n.learning) == ("tanh", "none") for n in after.neurons)
            assert len(after.neurons) == len(genome.neurons) + applied.count("splice")
    assert {"change_activation", "change_learning", "add_bias", "add_neuron"} <= set(failed)


def test_phase_that_cannot_apply_any_operator_raises_and_leaves_nothing(store, counted):
    """sensor_tag_probability = 1 and no unused sensor: every draw fails; after MAX_DRAWS draws
    the phase raises RuntimeError, and the caller's transaction leaves no trace."""
    genome = genotype(BASE_NEURONS, [*BASE_LINKS, single(2, 0, 3)], BASE_ACTUATORS)
    config = _config("sensor_tag_probability=1.0")
    with store.transaction() as session:
        parent_id, _ = insert(session, genome)
    with (
        pytest.raises(RuntimeError, match=f"{MAX_DRAWS} draws"),
        store.transaction() as session,
    ):
        run_phase(session, parent_id, config, 5, 99)
    assert counted["calls"] == [("add_sensor_tag", False)] * MAX_DRAWS
    with store.read() as session:
        assert session.scalar(select(func.count()).select_from(Agent)) == 1
        assert session.scalar(select(func.count()).select_from(Mutation)) == 0
        assert load_genotype(session, parent_id, "hand/0") == genome


def test_phase_with_sensor_tag_probability_one_and_an_unused_sensor(store):
    genome = genotype([N(0, 0.0)], [block(0, 0)], [("drive", 1, [0])])
    config = _config("sensor_tag_probability=1.0")
    with store.transaction() as session:
        parent_id, _ = insert(session, genome)
        for seed in range(10):
            child, applied = run_phase(session, parent_id, config, seed, 1000 + seed)
            assert applied == ["add_sensor_tag"]
            after = load_genotype(session, child, "hand/0")
            assert len(used_sensors(after)) == 2
            assert [r[2] for r in _rows(session, child)] == ["add_sensor_tag"]


# Seed whose stream makes the phase of a one-neuron genotype (one operator wanted) fail
# MAX_DRAWS - 1 draws of add_sensor_tag, then draw add_neuron — which always applies — on the
# last allowed draw. See test_phase_success_on_the_last_allowed_draw.
LAST_DRAW_SEED = 5644
LAST_DRAW_P = 0.999


def _first_structural_draw(seed: int, p: float) -> tuple[int, int]:
    """(index of the first draw that is not add_sensor_tag, index of the operator drawn) for
    mutate's rng: operator_count draws first (1..1 here), then each draw is rng.random() < p, and a
    failed add_sensor_tag (no unused sensor) draws nothing else."""
    rng = np.random.default_rng(seed)
    assert phase.operator_count(1, rng) == 1
    for draw in range(MAX_DRAWS):
        if rng.random() >= p:
            return draw, int(rng.integers(len(ops.OPERATORS)))
    return MAX_DRAWS, -1


def test_phase_success_on_the_last_allowed_draw(store, counted):
    assert _first_structural_draw(LAST_DRAW_SEED, LAST_DRAW_P) == (MAX_DRAWS - 1, 0)
    assert list(ops.OPERATORS)[0] == "add_neuron"
    genome = genotype([N(0, 0.0)], [block(0, 0)], [("drive", 1, [0])], sensors=(("near", 2),))
    config = _config(f"sensor_tag_probability={LAST_DRAW_P}")
    with store.transaction() as session:
        parent_id, _ = insert(session, genome)
        child = clone_agent(session, parent_id, serial=99, born_generation=1)
        applied = mutate(session, child, config, np.random.default_rng(LAST_DRAW_SEED))
        assert applied == ["add_neuron"]
        assert len(counted["calls"]) == MAX_DRAWS


def _run_chain(session, config, seed, steps, name):
    """A population for SCAPE and `steps` clone-and-mutate steps: the genotypes and rows."""
    population = create_population(session, name=name, scape=SCAPE, config=config, seed=seed)
    agents = list(
        session.scalars(
            select(Agent.id).where(Agent.population_id == population.id).order_by(Agent.serial)
        )
    )
    pick = np.random.default_rng(seed)
    for step in range(steps):
        serial = config.population_size + step
        parent = agents[int(pick.integers(len(agents)))]
        child = clone_agent(session, parent, serial=serial, born_generation=step + 1)
        mutate(session, child, config, generator(seed, step, serial, Purpose.MUTATION))
        agents.append(child)
    return [
        (dataclasses.replace(load_genotype(session, a), label=""), _rows(session, a))
        for a in agents
    ]


RICH_CONFIG = (
    f"activations={_tags(ACTIVATIONS)}",
    f"learning={_tags(LEARNING)}",
    "sensor_tag_probability=0.2",
    "actuator_tag_probability=0.2",
    'seed_sensors=["near"]',
    'seed_actuators=["drive"]',
    "population_size=3",
)


def test_same_seed_same_offspring(store):
    config = _config(*RICH_CONFIG)
    with store.transaction() as session:
        first = _run_chain(session, config, 11, 12, "det-a")
        again = _run_chain(session, config, 11, 12, "det-b")
        other = _run_chain(session, config, 12, 12, "det-c")
    assert first == again
    assert first != other
    assert sum(len(rows) for _, rows in first) >= 12


@pytest.mark.postgres
def test_sqlite_and_postgresql_give_the_same_offspring(sqlite_url, postgres_url):
    config = _config(*RICH_CONFIG, "splice_weights=fresh")
    results = []
    for url in (sqlite_url, postgres_url):
        store = open_store(url)
        try:
            with store.transaction() as session:
                results.append([_run_chain(session, config, s, 10, f"x-{s}") for s in (1, 2, 3)])
        finally:
            store.dispose()
    assert results[0] == results[1]


# --- 3. properties -------------------------------------------------------------------------------


class _Rollback(Exception):
    pass


@contextlib.contextmanager
def scratch(store):
    """A transaction that is rolled back at the end, so examples do not pile up rows."""
    with contextlib.suppress(_Rollback), store.transaction() as session:
        yield session
        raise _Rollback


_names = itertools.count()
CYCLES = 4


def evolve(session, seed: int, clones: int, living_limit: int = 6, recent: int = 3) -> int:
    """Clone a random living agent and mutate it, `clones` times, checking everything after each
    phase; old agents die (genotype deleted) to keep the living set small. Returns the number of
    operators applied."""
    variant = seed % 4
    sets = [
        f"activations={_tags(ACTIVATIONS)}",
        f"learning={_tags(LEARNING)}",
        "sensor_tag_probability=0.2",
        "actuator_tag_probability=0.2",
        "population_size=3",
        f"splice_weights={'fresh' if variant & 1 else 'neutral'}",
    ]
    if variant & 2:
        sets += ['seed_sensors=["near"]', 'seed_actuators=["drive"]']
    config = _config(*sets)
    name = f"prop-{next(_names)}"
    population = create_population(session, name=name, scape=SCAPE, config=config, seed=seed)
    living = list(session.scalars(select(Agent.id).where(Agent.population_id == population.id)))
    rng = np.random.default_rng([seed, 99])
    outputs = sum(length for _, length in PORT_ACTUATORS)
    inputs = sum(length for _, length in PORT_SENSORS)
    operators = 0
    for step in range(clones):
        serial = config.population_size + step
        parent_id = living[-1 - int(rng.integers(min(len(living), recent)))]
        parent = load_genotype(session, parent_id)
        child = clone_agent(session, parent_id, serial=serial, born_generation=step + 1)
        applied, kept = mutate_genome(
            session,
            child,
            core_of(session, child).id,
            parent,
            config,
            generator(seed, step, serial, Purpose.MUTATION),
        )
        operators += len(applied)
        after = load_genotype(session, child)
        # The phase never reads the core back: the genome it kept must be the rows exactly.
        assert dataclasses.replace(kept, label=after.label) == after
        assert check(session, name) == []
        assert_phase(
            parent, after, applied, _rows(session, child), session.get(Agent, child), config
        )
        runner = Network(compile_genotype(after, config.weight_clamp).net)
        for _ in range(CYCLES):
            out = runner.step(rng.uniform(-1, 1, inputs))
            assert out.shape == (outputs,)
            assert np.all(np.isfinite(out)) and np.all(np.abs(out) <= 1.0)
        living.append(child)
        if len(living) > living_limit:
            victim = living.pop(int(rng.integers(len(living))))
            agent = session.get(Agent, victim)
            agent.status, agent.died_generation = "dead", step
            session.flush()
            delete_genotype(session, victim)
    assert check(session) == []
    return operators


TOTALS: Counter = Counter()  # operators and clones run by the property tests (shown with -s)


@pytest.fixture(scope="module", autouse=True)
def _report_totals():
    yield
    if TOTALS:
        print(f"\nproperty runs: {dict(TOTALS)}")


@pytest.mark.slow
def test_long_random_runs_keep_every_invariant(store):
    """Many seeds, a few hundred clones per back end: thousands of operators on SQLite."""
    seeds, clones = (range(14), 60) if store.backend == "sqlite" else (range(5), 30)
    for seed in seeds:
        with scratch(store) as session:
            TOTALS[f"operators {store.backend}"] += evolve(session, seed, clones, recent=2)
            TOTALS[f"clones {store.backend}"] += clones


@given(st.integers(0, 2**32 - 1))
def test_random_seeds_keep_every_invariant(store, seed):
    with scratch(store) as session:
        clones = 8 if store.backend == "sqlite" else 4
        TOTALS[f"hypothesis operators {store.backend}"] += evolve(session, seed, clones, recent=2)
        TOTALS[f"hypothesis clones {store.backend}"] += clones
