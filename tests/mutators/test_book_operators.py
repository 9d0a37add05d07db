"""Sher's book operators (mutation_operators = "book", docs/algorithm.md): mutate_weights and
remove_bias on hand-made genotypes, and the phase's draw of the thirteen."""

from __future__ import annotations

import dataclasses
import math
from collections import Counter

import numpy as np
import pytest
from sqlalchemy import select

from dxnn_db.config import resolve
from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from dxnn_db.models import Agent, Population
from dxnn_db.models.convert import insert_genotype, load_genotype
from dxnn_db.mutators import operators as ops
from dxnn_db.mutators.context import MutationContext, NothingToDo
from dxnn_db.mutators.phase import BOOK_DRAW, draw_operator

SCAPE = "xor"


def _config(*sets: str):
    return resolve(SCAPE, sets=list(sets))


# Two sensors of 2 inputs; neuron 0 (layer 0) reads sensor 0 through a block link (0.1, 0.2)
# and has no bias; neuron 1 (layer 0.5) reads neuron 0 (weight 0.5) and has a bias 0.3 and
# feeds the actuator.
BASE = Genotype(
    label="hand/0",
    kind="neural",
    generation=3,
    sensors=(SensorGene(0, "xor_input", 2),),
    actuators=(ActuatorGene(0, "xor_output", 1, (1,)),),
    neurons=(
        NeuronGene(0, 0.0, "tanh", "none", 1),
        NeuronGene(1, 0.5, "tanh", "none", 2, bias=0.3),
    ),
    synapses=(
        SynapseGene(number=0, to_neuron=0, link_type="block", weights=(0.1, 0.2), from_sensor=0),
        SynapseGene(number=1, to_neuron=1, link_type="neuron", weights=(0.5,), from_neuron=0),
    ),
)


def apply(session, operator, genome, config, seed):
    """(Applied, genome after) of one operator, its SQL executed and the rows read back: they
    must be what the context's genome says."""
    population = session.scalar(select(Population).where(Population.name == "hand"))
    if population is None:
        population = Population(name="hand", scape=SCAPE, seed=0, config=config.to_dict())
        session.add(population)
        session.flush()
    agent = Agent(population_id=population.id, serial=1000 + seed)
    session.add(agent)
    session.flush()
    core_id = insert_genotype(session, agent.id, genome)
    ctx = MutationContext(
        core_id, genome.generation + 1, config, np.random.default_rng(seed), genome
    )
    applied = operator(ctx, genome)
    for statement, parameters in ctx.edits:
        session.connection().execute(statement, parameters)
    after = load_genotype(session, agent.id, "hand/0")
    assert ctx.genome == after
    return applied, after


def values(genome: Genotype) -> dict[int, tuple]:
    """Per neuron: its weights in synapse-number order, then its bias."""
    return {
        n.number: tuple(
            w
            for syn in sorted(genome.synapses, key=lambda x: x.number)
            if syn.to_neuron == n.number
            for w in syn.weights
        )
        + (n.bias,)
        for n in genome.neurons
    }


def test_mutate_weights_moves_only_one_neurons_values_within_the_spread_and_clamp():
    """Neuron 0 has two values (0.1, 0.2), neuron 1 two (0.5 and its bias 0.3): each moved with
    probability 1/sqrt(2) by U(-1, 1), clamped to ±0.9; the other neuron and every generation
    stay as they were."""
    config = _config("weight_limit=1.0", "weight_clamp=0.9")
    before = values(BASE)
    touched, moved = Counter(), Counter()
    for seed in range(400):
        ctx = MutationContext(1, 4, config, np.random.default_rng(seed), BASE)
        ops.mutate_weights(ctx, BASE)
        after = values(ctx.genome)
        assert [n.generation for n in ctx.genome.neurons] == [1, 2]
        changed = [k for k in before if after[k] != before[k]]
        assert len(changed) <= 1
        for k in changed:
            touched[k] += 1
            for a, b in zip(before[k], after[k], strict=True):
                if b != a:
                    moved[k] += 1
                    assert abs(b - a) <= 1.0 and abs(b) <= 0.9
    assert touched[0] > 100 and touched[1] > 100  # either neuron, about half the time each
    # two values each moved with probability 1/sqrt(2): 2/sqrt(2) = 1.414 a call (sd 0.03 over 400)
    assert 1.3 < (moved[0] + moved[1]) / 400 < 1.53


def test_a_single_value_always_moves():
    """One value: probability 1/sqrt(1) = 1 (here the 0.5 of a neuron without bias)."""
    genome = dataclasses.replace(
        BASE, neurons=(BASE.neurons[0], dataclasses.replace(BASE.neurons[1], bias=None))
    )
    config = _config("weight_limit=0.25")
    for seed in range(30):
        ctx = MutationContext(1, 4, config, np.random.default_rng(seed), genome)
        applied = ops.mutate_weights(ctx, genome)
        if applied.element == "neuron 1":
            (w,) = ctx.genome.synapses[1].weights
            assert w != 0.5 and abs(w - 0.5) <= 0.25
            assert applied.info == {"moved": 1}


def test_mutate_weights_writes_the_rows_the_genome_says(store):
    with store.transaction() as session:
        for seed in range(8):
            applied, after = apply(session, ops.mutate_weights, BASE, _config(), seed)
            assert applied.element in ("neuron 0", "neuron 1")
            assert [len(s.weights) for s in after.synapses] == [2, 1]


def test_remove_bias_takes_the_bias_of_a_biased_neuron(store):
    with store.transaction() as session:
        for seed in range(3):
            _, after = apply(session, ops.remove_bias, BASE, _config(), seed)
            assert after.neurons[0] == BASE.neurons[0]
            assert after.neurons[1] == dataclasses.replace(BASE.neurons[1], bias=None, generation=4)


def test_remove_bias_without_a_bias_does_nothing():
    genome = dataclasses.replace(
        BASE, neurons=tuple(dataclasses.replace(n, bias=None) for n in BASE.neurons)
    )
    ctx = MutationContext(1, 4, _config(), np.random.default_rng(0), genome)
    with pytest.raises(NothingToDo):
        ops.remove_bias(ctx, genome)
    assert ctx.edits == []


@pytest.mark.parametrize("kind", ["neural", "substrate"])
def test_the_book_draw_is_uniform_over_his_thirteen(kind):
    config = _config("mutation_operators=book")
    rng = np.random.default_rng(5)
    counts = Counter(draw_operator(config, rng, kind) for _ in range(13_000))
    assert set(counts) == set(BOOK_DRAW) and len(BOOK_DRAW) == 13
    for name, count in counts.items():  # add_link stands for both add_inlink and add_outlink
        expected = 1000 * BOOK_DRAW.count(name)
        assert abs(count - expected) < 5 * math.sqrt(expected)


def test_the_paper_draw_has_no_book_operator():
    rng = np.random.default_rng(5)
    drawn = {draw_operator(_config(), rng, "substrate") for _ in range(5000)}
    assert not drawn & set(ops.BOOK_OPERATORS)
