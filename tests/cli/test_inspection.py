"""What a user reads about an agent: its lineage, its History through its ancestors, `dxnn show`
and the paper's tuples (`show --tuples`), checked against the rows they come from."""

from __future__ import annotations

import re

import pytest
from sqlalchemy import select

from dxnn_db.analysis.queries import history, lineage
from dxnn_db.config import resolve
from dxnn_db.evolution.generational import GenerationalDriver
from dxnn_db.evolution.initialize import new_population
from dxnn_db.models import Agent, Mutation
from dxnn_db.models.convert import load_genotype


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A finished XOR run and its deepest agent (the one with most ancestors)."""
    from dxnn_db.store import open_store

    url = f"sqlite:///{tmp_path_factory.mktemp('inspect') / 'x.sqlite'}"
    store = open_store(url)
    name, _ = new_population(store, "xor", resolve("xor"), seed=8)
    GenerationalDriver(store, name).run()
    with store.read() as session:
        agents = session.scalars(select(Agent)).all()
        deepest = max(agents, key=lambda a: (len(lineage(session, a.id)), -a.serial))
    yield store, url, name, deepest
    store.dispose()


def test_lineage_is_the_parent_chain_oldest_first(run):
    store, _, _, agent = run
    with store.read() as session:
        chain = lineage(session, agent.id)
    assert len(chain) >= 3
    assert chain[0].parent_id is None and chain[-1].id == agent.id
    for parent, child in zip(chain, chain[1:], strict=False):
        assert child.parent_id == parent.id
        assert child.born_generation > parent.born_generation


def test_history_is_every_ancestors_mutations_in_order(run):
    store, _, _, agent = run
    with store.read() as session:
        chain = lineage(session, agent.id)
        expected = [
            (m.agent_id, m.seq)
            for a in chain
            for m in session.scalars(
                select(Mutation).where(Mutation.agent_id == a.id).order_by(Mutation.seq)
            )
        ]
        got = [(m.agent_id, m.seq) for m in history(session, agent.id)]
        generations = [m.generation for m in history(session, agent.id)]
    assert got == expected and len(got) >= len(chain) - 1
    assert generations == sorted(generations)  # a later ancestor's operators come later


def test_show_names_parent_ancestors_and_every_neuron(run, dxnn_inprocess):
    store, url, name, agent = run
    result = dxnn_inprocess("show", f"{name}/{agent.serial}", "--db", url)
    assert result.returncode == 0, result.stderr
    with store.read() as session:
        chain = lineage(session, agent.id)
        genotype = load_genotype(session, agent.id)
    out = result.stdout
    assert f"parent {name}/{chain[-2].serial}" in out
    assert f"{len(chain) - 1} ancestors" in out
    assert f"{len(genotype.neurons)} neurons, {len(genotype.synapses)} synapses" in out
    for neuron in genotype.neurons:
        assert re.search(rf"neuron {neuron.number} layer {neuron.layer:g} ", out)


def test_tuples_are_the_papers_records_of_the_rows(run, dxnn_inprocess):
    store, url, name, agent = run
    result = dxnn_inprocess("show", f"{name}/{agent.serial}", "--tuples", "--db", url)
    assert result.returncode == 0, result.stderr
    with store.read() as session:
        genotype = load_genotype(session, agent.id)
        operators = [m.operator for m in history(session, agent.id)]
    dxnn, core, *neurons = result.stdout.strip().splitlines()
    assert dxnn.startswith(f"{{Id: {{{name}/{agent.serial},dxnn}}")
    for n in genotype.neurons:
        assert f"{{{{{float(n.layer)!r},{n.number}}},neuron}}" in dxnn
    assert re.findall(r"\{(add_\w+|splice|change_\w+), ", core) == operators
    assert f"Generation: {genotype.generation}," in core
    assert len(neurons) == len(genotype.neurons)
    for line, neuron in zip(
        neurons, sorted(genotype.neurons, key=lambda n: (n.layer, n.number)), strict=True
    ):
        inputs = genotype.inputs_of(neuron.number)
        assert line.startswith(f"{{Id: {{{{{float(neuron.layer)!r},{neuron.number}}},neuron}}")
        assert f"ActivationFunction: {neuron.activation}," in line
        for synapse in inputs:
            for weight in synapse.weights:
                assert repr(weight) in line  # weights exactly as stored
        assert line.count("{bias, 1}") == (neuron.bias is not None)
