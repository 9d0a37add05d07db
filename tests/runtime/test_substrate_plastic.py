"""Recurrent link forms, plastic substrates and link expression (docs/substrate.md §2, §4, §6):
hand-computed steps of tiny substrates for each mode, then the compiled runtime against the
plain-Python reference (runtime/substrate_reference.py) over several steps, reset included.

Hand-made CPPNs here are linear neurons with biases, so each weight is known exactly; tanh
comes from numba and from Python's math module, so outputs are compared within 1e-12."""

from __future__ import annotations

import math

import numpy as np
import pytest
from substrate_genotypes import random_cppn_substrate

from dxnn_db import catalog
from dxnn_db.genotype import (
    ActuatorGene,
    Genotype,
    NeuronGene,
    PortGene,
    SensorGene,
    SubstrateGene,
    SynapseGene,
)
from dxnn_db.runtime import substrate as compiled
from dxnn_db.runtime import substrate_reference as reference
from dxnn_db.runtime.network import Network
from dxnn_db.runtime.phenotype import compile_genotype

T = 0.33  # DXNN2's threshold: a CPPN output of 0.665 is the weight 0.5


def _weight(o: float) -> float:
    return math.copysign(min((abs(o) - T) / (1 - T), 3.1415), o) if abs(o) > T else 0.0


def _substrate(n_in, n_out, link_form="l2l_feedforward", plasticity="none", depth=0):
    return SubstrateGene(
        densities=(depth, 1, 2),
        inputs=(PortGene(1, "s", n_in),),
        outputs=(PortGene(1, "a", n_out),),
        link_form=link_form,
        plasticity=plasticity,
    )


def _linear_cppn(substrate, cpps, outputs, cep):
    """A CPPN of linear output neurons, one per CEP element: `outputs` is, per neuron, its bias
    and its weights on the CPPs' concatenated inputs ({input index: weight})."""
    d = substrate.dimensions
    sensors = tuple(
        SensorGene(k, name, catalog.cpp_vector_length(name, d)) for k, name in enumerate(cpps)
    )
    offsets = np.cumsum([0] + [s.vector_length for s in sensors])
    neurons, synapses = [], []
    for n, (bias, weights) in enumerate(outputs):
        neurons.append(NeuronGene(n, 0.0, "linear", "none", 0, bias=bias))
        for sensor in sensors:
            vector = tuple(
                float(weights.get(int(offsets[sensor.number]) + i, 0.0))
                for i in range(sensor.vector_length)
            )
            synapses.append(
                SynapseGene(len(synapses), n, "block", vector, from_sensor=sensor.number)
            )
    return Genotype(
        label="hand/1",
        kind="substrate",
        generation=0,
        sensors=sensors,
        actuators=(ActuatorGene(0, cep, len(outputs), tuple(range(len(outputs)))),),
        neurons=tuple(neurons),
        synapses=tuple(synapses),
        substrate=substrate,
    )


def _run(genotype, inputs):
    network = Network(compile_genotype(genotype).agent_net)
    network.reset()
    return [network.step(x).tolist() for x in inputs]


def test_jordan_recurrent_reads_the_last_outputs():
    """Depth 0, one input to one output: the output reads [input, its own last value], both
    links of weight 0.5, so y_t = tanh(0.5·x_t + 0.5·y_{t-1})."""
    genotype = _linear_cppn(
        _substrate(1, 1, "jordan_recurrent"), ("cartesian",), [(0.665, {})], "set_weight"
    )
    y1 = math.tanh(0.5 * 1.0)
    y2 = math.tanh(0.5 * 0.0 + 0.5 * y1)
    y3 = math.tanh(0.5 * -1.0 + 0.5 * y2)
    ours = _run(genotype, [[1.0], [0.0], [-1.0]])
    assert np.allclose(ours, [[y1], [y2], [y3]], rtol=0, atol=1e-12)
    assert compiled.link_count(genotype.substrate) == 2


def test_jordan_recurrent_feeds_only_the_first_processing_layer():
    """Depth 1 (two hidden neurodes): the hidden layer reads the input and the last output, the
    output sheet reads only the hidden layer."""
    substrate = _substrate(1, 1, "jordan_recurrent", depth=1)
    wiring = compiled.link_layers(substrate)
    assert [links.fan_in for links in wiring] == [2, 2]
    assert wiring[0].pre.tolist()[1] == compiled.layout(substrate)[-1].tolist()[0]
    genotype = _linear_cppn(substrate, ("cartesian",), [(0.665, {})], "set_weight")
    h = [0.0, 0.0]
    y = 0.0
    expected = []
    for x in (1.0, -0.5, 0.25):
        h = [math.tanh(0.5 * x + 0.5 * y)] * 2
        y = math.tanh(0.5 * h[0] + 0.5 * h[1])
        expected.append([y])
    assert np.allclose(_run(genotype, [[1.0], [-0.5], [0.25]]), expected, rtol=0, atol=1e-12)


def test_neuronself_recurrent_reads_its_own_last_output_first():
    """Depth 0, two inputs to one output: y_t = tanh(w_self·y_{t-1} + 0.5·x0 + 0.5·x1), the self
    link's weight queried on (Q, Q): here the CPPN reads the pre's layer coordinate, which is
    +1 for the self link (an output neurode) and -1 for the inputs."""
    # o = 0.165 - 0.5·p_layer: 0.665 (w = 0.5) from an input, -0.335 (w ≈ -0.0075) from itself
    genotype = _linear_cppn(
        _substrate(2, 1, "neuronself_recurrent"), ("cartesian",), [(0.165, {0: -0.5})], "set_weight"
    )
    w_self = _weight(0.165 - 0.5)
    y1 = math.tanh(0.5 * 1.0 + 0.5 * 1.0)
    y2 = math.tanh(w_self * y1 + 0.5 * 0.0 + 0.5 * -1.0)
    ours = _run(genotype, [[1.0, 1.0], [0.0, -1.0]])
    assert np.allclose(ours, [[y1], [y2]], rtol=0, atol=1e-12)
    weights = compiled.link_layer_weights(
        genotype.substrate, compile_genotype(genotype).net, genotype.sensors
    )
    assert np.allclose(weights[0], [[w_self, 0.5, 0.5]], rtol=0, atol=1e-15)


def test_abcn_learns_by_its_rule_and_reset_forgets():
    """One link, [W, A, B, C, N] = [0.5, 0.1, 0.2, 0.3, 0.4]: y = tanh(W·x), then
    W += N·(A·x·y + B·x + C·y), saturated at ±3.1415."""
    genotype = _linear_cppn(
        _substrate(1, 1, plasticity="abcn"),
        ("iow", "cartesian"),
        [(0.5, {}), (0.1, {}), (0.2, {}), (0.3, {}), (0.4, {})],
        "set_abcn",
    )
    w, expected = 0.5, []
    for x in (1.0, 0.5, -1.0):
        y = math.tanh(w * x)
        expected.append([y])
        w = min(max(w + 0.4 * (0.1 * x * y + 0.2 * x + 0.3 * y), -3.1415), 3.1415)
    network = Network(compile_genotype(genotype).agent_net)
    for _ in range(2):  # the second episode starts from the decoded weight again
        network.reset()
        ours = [network.step([x]).tolist() for x in (1.0, 0.5, -1.0)]
        assert np.allclose(ours, expected, rtol=0, atol=1e-12)


def test_abcn_saturates():
    genotype = _linear_cppn(
        _substrate(1, 1, plasticity="abcn"),
        ("iow", "cartesian"),
        [(1.0, {}), (0.0, {}), (1.0, {}), (0.0, {}), (1.0, {})],  # W += x each step
        "set_abcn",
    )
    network = Network(compile_genotype(genotype).agent_net)
    network.reset()
    outputs = [network.step([1.0])[0] for _ in range(5)]
    assert network.state.w.tolist() == [3.1415]
    assert outputs[-1] == pytest.approx(math.tanh(3.1415), abs=1e-12)


def test_iterative_starts_at_zero_and_adds_each_steps_query():
    """One link; the CPPN's output is 0.5·I + 0.5·O + 0.25·W (the iow CPP first): the weight
    starts at 0, so the first output is 0; after each step W += map(0.5·x + 0.5·y + 0.25·W)."""
    genotype = _linear_cppn(
        _substrate(1, 1, plasticity="iterative"),
        ("iow", "cartesian"),
        [(0.0, {0: 0.5, 1: 0.5, 2: 0.25})],
        "delta_weight",
    )
    w, expected = 0.0, []
    for x in (1.0, 1.0, 0.8, -1.0):
        y = math.tanh(w * x)
        expected.append([y])
        w = min(max(w + _weight(0.5 * x + 0.5 * y + 0.25 * w), -3.1415), 3.1415)
    assert expected[0] == [0.0]
    assert np.allclose(_run(genotype, [[1.0], [1.0], [0.8], [-1.0]]), expected, atol=1e-12)


def test_link_expression_keeps_only_the_expressed_links():
    """LEO: W is 0.5 everywhere, E is the pre neurode's x coordinate (-1, 0, 1 for three
    inputs), so only the third input's link exists."""
    substrate = _substrate(3, 1)
    genotype = _linear_cppn(
        substrate, ("cartesian",), [(0.665, {}), (0.0, {2: 1.0})], "weight_expression"
    )
    weights = compiled.layer_weights(
        substrate, compile_genotype(genotype).net, genotype.sensors, cep="weight_expression"
    )
    assert weights[0].tolist() == [[0.0, 0.0, pytest.approx(0.5, abs=1e-15)]]
    ours = _run(genotype, [[1.0, 1.0, 0.3]])
    assert ours == [[pytest.approx(math.tanh(0.5 * 0.3), abs=1e-12)]]


MODES = [
    (form, plasticity, cep, cpps)
    for form in catalog.SUBSTRATE_LINK_FORMS
    for plasticity, cep, cpps in (
        ("none", "set_weight", ("cartesian", "cartesian_distance")),
        ("none", "weight_expression", ("cartesian", "cartesian_gaussed_coord_diffs")),
        ("abcn", "set_abcn", ("iow", "cartesian")),
        ("iterative", "delta_weight", ("iow", "cartesian", "centripetal_distances")),
        ("iterative", "delta_weight", ("cartesian", "iow")),  # iow read after another CPP
    )
]


@pytest.mark.parametrize(("form", "plasticity", "cep", "cpps"), MODES)
@pytest.mark.parametrize("depth", [0, 1, 2])
def test_the_runtime_steps_like_the_reference(form, plasticity, cep, cpps, depth):
    """Several episodes of random inputs: every output within 1e-12 of the reference's (libm),
    the same again after a reset."""
    genotype = random_cppn_substrate(
        (PortGene(1, "s", 3),),
        (PortGene(1, "a", 2),),
        (depth, 1, 3),
        cpps=cpps,
        link_form=form,
        plasticity=plasticity,
        cep=cep,
        seed=depth + 7,
    )
    network = Network(compile_genotype(genotype).agent_net)
    ref = reference.ReferenceSubstrate(genotype)
    inputs = np.random.default_rng(depth).uniform(-1, 1, (8, 3))
    episodes = []
    for _ in range(2):
        network.reset()
        ref.reset()
        ours = np.array([network.step(x) for x in inputs])
        theirs = np.array([ref.step(x.tolist()) for x in inputs])
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-12)
        episodes.append(ours)
    assert np.array_equal(episodes[0], episodes[1])
    if plasticity != "none":  # the weights did change while it ran
        assert not np.array_equal(network.state.w, network.net.params[: network.net.n_edges])


def test_an_iterative_net_needs_its_scratch():
    genotype = random_cppn_substrate(
        (PortGene(1, "s", 3),),
        (PortGene(1, "a", 1),),
        (1, 1, 3),
        cpps=("iow", "cartesian"),
        plasticity="iterative",
        cep="delta_weight",
    )
    net = compile_genotype(genotype).agent_net
    cppn_inputs = 3 + 2 * 3
    assert net.rule.features.shape == (cppn_inputs, net.n_edges)
    assert net.buffer_length == net.n_inputs + 3 * net.n_neurons + cppn_inputs + 4 + 1
