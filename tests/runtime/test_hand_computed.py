"""Both evaluators — the plain-Python reference and the compiled fast path — against numbers worked
out by hand from docs/network.md.

Every expected value is written as arithmetic here (math.tanh etc.), never obtained by running the
code under test, so these tests pin the meaning of a genotype, not just self-consistency. Each test
runs once per evaluator through the `Network` fixture.
"""

from __future__ import annotations

import copy
import math

import pytest

from dxnn_db.errors import GenotypeError
from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from dxnn_db.runtime.network import Network as CompiledNetwork
from dxnn_db.runtime.phenotype import DEFAULT_WEIGHT_CLAMP, compile_genotype
from dxnn_db.runtime.reference import ACTIVATIONS, LEARNING, ReferenceNetwork


class FastNetwork:
    """The compiled fast path behind the reference evaluator's interface."""

    def __init__(self, genotype: Genotype, weight_clamp: float = DEFAULT_WEIGHT_CLAMP):
        self.phenotype = compile_genotype(genotype, weight_clamp)
        self.runner = CompiledNetwork(self.phenotype.net)
        self.genotype = genotype

    def reset(self) -> None:
        self.runner.reset()

    def step(self, inputs) -> list[float]:
        return self.runner.step(inputs).tolist()

    @property
    def weights(self) -> dict[int, list[float]]:
        """Plastic weights per synapse number, from the working copy of the edge weights."""
        p = self.phenotype
        weights: dict[int, list[float]] = {}
        for e in range(p.net.n_edges):
            weights.setdefault(int(p.param_synapse[e]), []).append(float(self.runner.state.w[e]))
        for s in self.genotype.synapses:
            weights.setdefault(s.number, [])
        return weights

    @property
    def input_length(self) -> int:
        return self.phenotype.net.n_inputs

    @property
    def output_length(self) -> int:
        return self.phenotype.net.n_outputs

    @property
    def outputs(self) -> dict[int, float]:
        n_in = self.phenotype.net.n_inputs
        return {
            int(number): float(self.runner.state.buf[n_in + i])
            for i, number in enumerate(self.phenotype.neuron_numbers)
        }


@pytest.fixture(params=[ReferenceNetwork, FastNetwork], ids=["reference", "fast"])
def Network(request):  # noqa: N802 - it stands for a class
    return request.param


# -- building genotypes -------------------------------------------------------------------------


def sensor(number: int, length: int = 1) -> SensorGene:
    return SensorGene(number=number, name=f"s{number}", vector_length=length)


def actuator(number: int, length: int, inputs: tuple[int, ...]) -> ActuatorGene:
    return ActuatorGene(number=number, name=f"a{number}", vector_length=length, inputs=inputs)


def neuron(
    number: int,
    layer: float = 0.0,
    af: str = "linear",
    lm: str = "none",
    bias: float | None = None,
    params: tuple[float, ...] = (),
) -> NeuronGene:
    return NeuronGene(
        number=number,
        layer=layer,
        activation=af,
        learning=lm,
        generation=0,
        bias=bias,
        parameters=params,
    )


def from_neuron(number: int, to: int, source: int, w: float, modulatory: bool = False):
    return SynapseGene(
        number=number,
        to_neuron=to,
        link_type="neuron",
        weights=(w,),
        from_neuron=source,
        modulatory=modulatory,
    )


def single(number: int, to: int, sensor_: int, index: int, w: float, modulatory: bool = False):
    return SynapseGene(
        number=number,
        to_neuron=to,
        link_type="single",
        weights=(w,),
        from_sensor=sensor_,
        sensor_index=index,
        modulatory=modulatory,
    )


def block(number: int, to: int, sensor_: int, weights: tuple[float, ...]):
    return SynapseGene(
        number=number, to_neuron=to, link_type="block", weights=weights, from_sensor=sensor_
    )


def all_(number: int, to: int, sensors: tuple[int, ...], weights: tuple[float, ...]):
    return SynapseGene(
        number=number, to_neuron=to, link_type="all", weights=weights, sensor_list=sensors
    )


def genotype(sensors, actuators, neurons, synapses, label: str = "test-1/0") -> Genotype:
    return Genotype(
        label=label,
        kind="neural",
        generation=0,
        sensors=tuple(sensors),
        actuators=tuple(actuators),
        neurons=tuple(neurons),
        synapses=tuple(synapses),
    )


def one_neuron(af: str = "linear", lm: str = "none", bias=None, params=(), w: float = 1.0):
    """sensor 0 (length 1) --single, weight w--> neuron 1 --> actuator 0 (length 1)."""
    return genotype(
        [sensor(0)],
        [actuator(0, 1, (1,))],
        [neuron(1, af=af, lm=lm, bias=bias, params=params)],
        [single(10, 1, 0, 0, w)],
    )


# -- link types ---------------------------------------------------------------------------------


def test_single_link_picks_its_element(Network):
    g = genotype(
        [sensor(0, 3), sensor(1, 2)],
        [actuator(0, 2, (1, 2))],
        [neuron(1), neuron(2)],
        [single(10, 1, 0, 2, 0.5), single(11, 2, 1, 0, -2.0)],
    )
    out = Network(g).step([0.1, 0.2, 0.3, 0.4, 0.7])
    assert out == pytest.approx([0.5 * 0.3, -2.0 * 0.4], abs=1e-15)


def test_block_link_reads_the_whole_vector(Network):
    g = genotype(
        [sensor(0, 3)], [actuator(0, 1, (1,))], [neuron(1)], [block(10, 1, 0, (0.1, 0.2, 0.3))]
    )
    out = Network(g).step([1.0, -2.0, 0.5])
    assert out == pytest.approx([0.1 * 1.0 + 0.2 * -2.0 + 0.3 * 0.5], abs=1e-15)


def test_all_link_concatenates_in_sensor_list_order(Network):
    # sensor_list (1, 0): the weights meet sensor 1's vector first, then sensor 0's.
    g = genotype(
        [sensor(0, 2), sensor(1, 1)],
        [actuator(0, 1, (1,))],
        [neuron(1)],
        [all_(10, 1, (1, 0), (0.1, 0.2, 0.3))],
    )
    s0 = [0.5, -1.0]
    s1 = [2.0]
    out = Network(g).step(s0 + s1)
    assert out == pytest.approx([0.1 * s1[0] + 0.2 * s0[0] + 0.3 * s0[1]], abs=1e-15)


def test_neuron_link_feed_forward_reads_this_cycle(Network):
    g = genotype(
        [sensor(0)],
        [actuator(0, 1, (2,))],
        [neuron(1, 0.0, "tanh"), neuron(2, 0.5, "tanh")],
        [single(10, 1, 0, 0, 0.8), from_neuron(11, 2, 1, -1.5)],
    )
    net = Network(g)
    for x in (0.3, -0.7):  # no memory: each cycle depends on its own input only
        assert net.step([x]) == pytest.approx([math.tanh(-1.5 * math.tanh(0.8 * x))], abs=1e-15)


def test_sensors_listed_out_of_order_split_inputs_by_sensor_number(Network):
    # Unused sensor 1 still takes its place in the input vector.
    g = genotype(
        [sensor(2, 1), sensor(0, 2), sensor(1, 1)],
        [actuator(0, 2, (1, 2))],
        [neuron(1), neuron(2)],
        [single(10, 1, 0, 1, 1.0), single(11, 2, 2, 0, 1.0)],
    )
    net = Network(g)
    assert net.input_length == 4
    assert net.step([0.1, 0.2, 0.3, 0.4]) == [0.2, 0.4]


# -- recurrence ---------------------------------------------------------------------------------


def test_self_loop_reads_previous_output_and_reset_clears_it(Network):
    g = genotype(
        [sensor(0)],
        [actuator(0, 1, (1,))],
        [neuron(1)],
        [single(10, 1, 0, 0, 1.0), from_neuron(11, 1, 1, 0.5)],
    )
    net = Network(g)
    o1 = 0.2 + 0.5 * 0.0
    o2 = 0.2 + 0.5 * o1
    o3 = 0.2 + 0.5 * o2
    assert net.step([0.2]) == pytest.approx([o1], abs=1e-15)
    assert net.step([0.2]) == pytest.approx([o2], abs=1e-15)
    assert net.step([0.2]) == pytest.approx([o3], abs=1e-15)
    net.reset()
    assert net.outputs == {1: 0.0}
    assert net.step([0.2]) == pytest.approx([o1], abs=1e-15)


def test_same_layer_links_read_previous_cycle_in_both_directions(Network):
    # 1 and 2 share layer 0; 1 comes first in the order, yet 2 reads 1's *previous* output,
    # and 1 reads 2's previous output too.
    g = genotype(
        [sensor(0)],
        [actuator(0, 2, (1, 2))],
        [neuron(1, 0.0), neuron(2, 0.0)],
        [single(10, 1, 0, 0, 1.0), from_neuron(11, 2, 1, 0.5), from_neuron(12, 1, 2, -0.25)],
    )
    net = Network(g)
    x = [0.4, 0.1, -0.3]
    a1, b1 = x[0] + -0.25 * 0.0, 0.5 * 0.0
    a2, b2 = x[1] + -0.25 * b1, 0.5 * a1
    a3, b3 = x[2] + -0.25 * b2, 0.5 * a2
    assert net.step([x[0]]) == pytest.approx([a1, b1], abs=1e-15)
    assert net.step([x[1]]) == pytest.approx([a2, b2], abs=1e-15)
    assert net.step([x[2]]) == pytest.approx([a3, b3], abs=1e-15)
    net.reset()
    assert net.step([x[0]]) == pytest.approx([a1, b1], abs=1e-15)


def test_backward_link_reads_previous_cycle(Network):
    # 2 (layer 0.5) -> 1 (layer 0) goes down a layer: recurrent.
    g = genotype(
        [sensor(0)],
        [actuator(0, 2, (1, 2))],
        [neuron(1, 0.0, "tanh"), neuron(2, 0.5, "tanh")],
        [single(10, 1, 0, 0, 1.0), from_neuron(11, 2, 1, 2.0), from_neuron(12, 1, 2, -1.0)],
    )
    net = Network(g)
    a1 = math.tanh(0.3 - 1.0 * 0.0)
    b1 = math.tanh(2.0 * a1)
    a2 = math.tanh(0.6 - 1.0 * b1)
    b2 = math.tanh(2.0 * a2)  # feed-forward 1 -> 2 reads this cycle's a2
    assert net.step([0.3]) == pytest.approx([a1, b1], abs=1e-15)
    assert net.step([0.6]) == pytest.approx([a2, b2], abs=1e-15)
    net.reset()
    assert net.step([0.3]) == pytest.approx([a1, b1], abs=1e-15)


# -- bias ---------------------------------------------------------------------------------------


def test_bias_is_added_only_when_present(Network):
    with_bias = Network(one_neuron("tanh", bias=0.25, w=0.5))
    without = Network(one_neuron("tanh", w=0.5))
    assert with_bias.step([0.4]) == pytest.approx([math.tanh(0.5 * 0.4 + 0.25)], abs=1e-15)
    assert without.step([0.4]) == pytest.approx([math.tanh(0.5 * 0.4)], abs=1e-15)
    # A bias of 0.0 is present but adds nothing.
    zero = Network(one_neuron("linear", bias=0.0, w=0.5))
    assert zero.step([0.4]) == pytest.approx([0.2], abs=1e-15)


def test_bias_feeds_a_neuron_without_inputs(Network):
    g = genotype(
        [sensor(0)], [actuator(0, 2, (1, 2))], [neuron(1, bias=-0.5), neuron(2, af="tanh")], []
    )
    assert Network(g).step([9.0]) == pytest.approx([-0.5, math.tanh(0.0)], abs=1e-15)


# -- activation functions -----------------------------------------------------------------------

ACTIVATION_CASES = [
    ("tanh", 0.5, math.tanh(0.5)),
    ("tanh", -2.0, math.tanh(-2.0)),
    ("tanh", 1000.0, 1.0),
    ("sigmoid", 0.0, 0.5),
    ("sigmoid", 2.0, 1 / (1 + math.exp(-2.0))),
    ("sigmoid", -1000.0, 1 / (1 + math.exp(500.0))),  # x clamped to -500: no overflow
    ("sigmoid", 1000.0, 1 / (1 + math.exp(-500.0))),
    ("sin", 1.0, math.sin(1.0)),
    ("sin", -4.0, math.sin(-4.0)),
    ("cos", 2.0, math.cos(2.0)),
    ("cos", 0.0, 1.0),
    ("gaussian", 0.5, math.exp(-0.25)),
    ("gaussian", 20.0, math.exp(-100.0)),  # x clamped to 10
    ("gaussian", -20.0, math.exp(-100.0)),
    ("linear", 0.3, 0.3),
    ("linear", 5.0, 1.0),  # output clamp
    ("linear", -5.0, -1.0),
    ("absolute", -0.4, 0.4),
    ("absolute", -3.0, 1.0),
    ("sqrt", 0.25, 0.5),
    ("sqrt", -0.25, -0.5),
    ("sqrt", 0.0, 0.0),
    ("sqrt", 4.0, 1.0),
    ("log", 0.0, 0.0),
    ("log", 0.5, math.log(0.5)),
    ("log", -0.5, -math.log(0.5)),
    ("log", 2.0, math.log(2.0)),
    ("log", 10.0, 1.0),  # ln 10 = 2.30, clamped
    ("log", -10.0, -1.0),
    ("sgn", -0.2, -1.0),
    ("sgn", 0.0, 0.0),
    ("sgn", 3.0, 1.0),
    ("bin", 0.0, 0.0),
    ("bin", 0.1, 1.0),
    ("bin", -0.1, 0.0),
    ("trinary", 0.33, 1.0),
    ("trinary", 0.3299, 0.0),
    ("trinary", -0.33, -1.0),
    ("trinary", -0.3299, 0.0),
    ("trinary", 0.0, 0.0),
    ("multiquadric", 0.0, math.sqrt(0.01)),
    ("multiquadric", -0.5, math.sqrt(0.25 + 0.01)),
    ("multiquadric", 2.0, 1.0),
    ("quadratic", 0.5, 0.25),
    ("quadratic", -0.5, -0.25),
    ("quadratic", -3.0, -1.0),
    ("mexican_hat", 0.0, 1.0),
    ("mexican_hat", 1.0, 0.0),
    ("mexican_hat", 0.5, 0.75 * math.exp(-0.125)),
    ("mexican_hat", -2.0, (1 - 4.0) * math.exp(-2.0)),
    ("mexican_hat", 3.0, (1 - 9.0) * math.exp(-4.5)),
]


@pytest.mark.parametrize(("af", "x", "expected"), ACTIVATION_CASES)
def test_activation_function(Network, af, x, expected):
    # weight 1.0 and no bias: the activation sum is exactly x.
    out = Network(one_neuron(af)).step([x])
    assert out == pytest.approx([expected], rel=1e-14, abs=1e-300)


def test_activation_table_is_exactly_the_documented_one():
    documented = {
        "tanh",
        "sigmoid",
        "sin",
        "cos",
        "gaussian",
        "linear",
        "absolute",
        "sqrt",
        "log",
        "sgn",
        "bin",
        "trinary",
        "multiquadric",
        "quadratic",
        "mexican_hat",
    }
    assert set(ACTIVATIONS) == documented
    assert {case[0] for case in ACTIVATION_CASES} == documented
    assert set(LEARNING) == {"none", "hebbian", "oja", "neuromodulation"}


# -- learning -----------------------------------------------------------------------------------


def test_hebbian_over_three_cycles(Network):
    eta = 0.1
    g = genotype(
        [sensor(0, 2)],
        [actuator(0, 1, (1,))],
        [neuron(1, lm="hebbian", params=(eta,))],
        [block(10, 1, 0, (0.5, -0.25))],
    )
    net = Network(g)
    x = [0.4, 0.2]
    w0, w1 = 0.5, -0.25
    for _ in range(3):
        o = w0 * x[0] + w1 * x[1]  # output uses the weights before this cycle's learning
        assert net.step(x) == pytest.approx([o], abs=1e-15)
        w0, w1 = w0 + eta * x[0] * o, w1 + eta * x[1] * o
        assert net.weights[10] == pytest.approx([w0, w1], abs=1e-15)
    # o1 = 0.15, w = (0.506, -0.247): spot-check the first step by plain numbers too.
    net.reset()
    net.step(x)
    assert net.weights[10] == pytest.approx([0.506, -0.247], abs=1e-15)


def test_hebbian_recurrent_weight_learns_from_the_value_it_read(Network):
    # The self-loop reads 0 in cycle 1 (so it does not move), then cycle 1's output.
    eta = 0.5
    g = genotype(
        [sensor(0)],
        [actuator(0, 1, (1,))],
        [neuron(1, af="tanh", lm="hebbian", params=(eta,))],
        [single(10, 1, 0, 0, 1.0), from_neuron(11, 1, 1, 0.5)],
    )
    net = Network(g)
    x = 0.6
    o1 = math.tanh(1.0 * x + 0.5 * 0.0)
    w_in, w_self = 1.0 + eta * x * o1, 0.5 + eta * 0.0 * o1
    assert net.step([x]) == pytest.approx([o1], abs=1e-15)
    assert net.weights[10] == pytest.approx([w_in], abs=1e-15)
    assert net.weights[11] == pytest.approx([w_self], abs=1e-15)
    o2 = math.tanh(w_in * x + w_self * o1)
    w_in, w_self = w_in + eta * x * o2, w_self + eta * o1 * o2
    assert net.step([x]) == pytest.approx([o2], abs=1e-15)
    assert net.weights[10] == pytest.approx([w_in], abs=1e-15)
    assert net.weights[11] == pytest.approx([w_self], abs=1e-15)


def test_oja_over_three_cycles(Network):
    eta = 0.5
    g = genotype(
        [sensor(0)],
        [actuator(0, 1, (1,))],
        [neuron(1, af="tanh", lm="oja", params=(eta,))],
        [single(10, 1, 0, 0, 0.9)],
    )
    net = Network(g)
    w = 0.9
    for x in (0.8, -0.5, 1.0):
        o = math.tanh(w * x)
        assert net.step([x]) == pytest.approx([o], abs=1e-15)
        w = w + eta * o * (x - o * w)
        assert net.weights[10] == pytest.approx([w], abs=1e-15)


def test_neuromodulation_with_one_modulatory_synapse(Network):
    eta, a, b, c, d = 0.5, 1.0, 0.5, -0.25, 0.1
    g = genotype(
        [sensor(0, 2)],
        [actuator(0, 1, (1,))],
        [neuron(1, af="tanh", lm="neuromodulation", params=(eta, a, b, c, d))],
        [single(10, 1, 0, 0, 0.7), single(11, 1, 0, 1, 2.0, modulatory=True)],
    )
    net = Network(g)
    w = 0.7
    for x, y in ((0.5, 0.3), (-0.4, -0.2), (0.9, 0.05)):
        o = math.tanh(w * x)  # the modulatory input does not enter the activation sum
        m = math.tanh(2.0 * y)
        assert net.step([x, y]) == pytest.approx([o], abs=1e-15)
        w = w + m * eta * (a * x * o + b * x + c * o + d)
        assert net.weights[10] == pytest.approx([w], abs=1e-15)
        assert net.weights[11] == [2.0]  # modulatory weights never learn


def test_neuromodulation_without_modulatory_synapse_does_not_learn(Network):
    g = one_neuron("tanh", lm="neuromodulation", params=(0.5, 1.0, 1.0, 1.0, 1.0), w=0.7)
    net = Network(g)
    for _ in range(3):
        net.step([0.5])
    assert net.weights[10] == [0.7]  # M = tanh(0) = 0


def test_modulatory_synapse_into_hebbian_neuron_neither_sums_nor_learns(Network):
    eta = 0.2
    g = genotype(
        [sensor(0, 2)],
        [actuator(0, 1, (1,))],
        [neuron(1, lm="hebbian", params=(eta,))],
        [single(10, 1, 0, 0, 0.5), single(11, 1, 0, 1, 3.0, modulatory=True)],
    )
    net = Network(g)
    assert net.step([0.4, 0.9]) == pytest.approx([0.5 * 0.4], abs=1e-15)
    assert net.weights[10] == pytest.approx([0.5 + eta * 0.4 * 0.2], abs=1e-15)
    assert net.weights[11] == [3.0]


def test_learned_weights_are_clamped(Network):
    eta = 10.0
    g = genotype(
        [sensor(0, 2)],
        [actuator(0, 1, (1,))],
        [neuron(1, lm="hebbian", params=(eta,))],
        [block(10, 1, 0, (0.9, -0.9))],
    )
    net = Network(g, weight_clamp=1.0)
    o = 0.9 * 0.5 + -0.9 * -0.5  # 0.9
    assert net.step([0.5, -0.5]) == pytest.approx([o], abs=1e-15)
    # unclamped: 0.9 + 10·0.5·0.9 = 5.4 and -0.9 + 10·(-0.5)·0.9 = -5.4
    assert net.weights[10] == [1.0, -1.0]
    o2 = 1.0 * 0.5 + -1.0 * -0.5  # 1.0, still inside the output clamp
    assert net.step([0.5, -0.5]) == pytest.approx([o2], abs=1e-15)
    assert net.weights[10] == [1.0, -1.0]


def test_default_weight_clamp_is_ten_pi(Network):
    g = one_neuron("linear", lm="hebbian", params=(1000.0,), w=1.0)
    net = Network(g)
    net.step([0.5])  # 1 + 1000·0.5·0.5 = 251
    assert net.weights[10] == [10 * math.pi]


def test_reset_restores_genotype_weights_and_genotype_is_unchanged(Network):
    eta = 0.3
    g = genotype(
        [sensor(0)],
        [actuator(0, 1, (1,))],
        [neuron(1, af="tanh", lm="hebbian", params=(eta,))],
        [single(10, 1, 0, 0, 0.8), from_neuron(11, 1, 1, -0.4)],
    )
    before = copy.deepcopy(g)
    net = Network(g)
    first = net.step([0.5])
    net.step([0.5])
    net.step([-0.5])
    assert net.weights != {10: [0.8], 11: [-0.4]}
    net.reset()
    assert net.weights == {10: [0.8], 11: [-0.4]}
    assert net.outputs == {1: 0.0}
    assert net.step([0.5]) == first == pytest.approx([math.tanh(0.8 * 0.5)], abs=1e-15)
    assert g == before
    assert g.synapses[0].weights == (0.8,)


# -- actuators ----------------------------------------------------------------------------------


def test_actuator_with_fewer_inputs_pads_with_zero_and_keeps_input_order(Network):
    g = genotype(
        [sensor(0, 2)],
        [actuator(0, 4, (2, 1))],
        [neuron(1), neuron(2)],
        [single(10, 1, 0, 0, 1.0), single(11, 2, 0, 1, 1.0)],
    )
    assert Network(g).step([0.1, 0.2]) == [0.2, 0.1, 0.0, 0.0]


def test_actuators_are_concatenated_by_actuator_number(Network):
    g = genotype(
        [sensor(0, 2)],
        [actuator(1, 1, (1,)), actuator(0, 2, (2,))],
        [neuron(1), neuron(2)],
        [single(10, 1, 0, 0, 1.0), single(11, 2, 0, 1, 1.0)],
    )
    net = Network(g)
    assert net.output_length == 3
    assert net.step([0.1, 0.2]) == [0.2, 0.0, 0.1]


def test_wrong_input_length_is_a_value_error(Network):
    net = Network(one_neuron())
    with pytest.raises(ValueError, match="expected 1 input"):
        net.step([0.1, 0.2])
    with pytest.raises(ValueError):
        net.step([])


# -- genotype errors ----------------------------------------------------------------------------


def test_unknown_activation_names_tag_neuron_and_agent(Network):
    g = genotype([sensor(0)], [actuator(0, 1, (3,))], [neuron(3, af="foo")], [], label="xor-1/7")
    with pytest.raises(GenotypeError) as info:
        Network(g)
    message = str(info.value)
    assert message.startswith("agent xor-1/7: neuron 3 has unknown activation function 'foo'")
    assert "(known: tanh, sigmoid, " in message


def test_unknown_learning_method_names_tag_neuron_and_agent(Network):
    g = genotype([sensor(0)], [actuator(0, 1, (3,))], [neuron(3, lm="bar")], [], label="xor-1/7")
    with pytest.raises(GenotypeError) as info:
        Network(g)
    message = str(info.value)
    assert message.startswith("agent xor-1/7: neuron 3 has unknown learning method 'bar'")
    assert "none, hebbian, oja, neuromodulation" in message


@pytest.mark.parametrize(
    ("lm", "params"),
    [("hebbian", ()), ("oja", ()), ("neuromodulation", (0.1, 0.2, 0.3, 0.4))],
)
def test_too_few_learning_parameters(Network, lm, params):
    g = genotype(
        [sensor(0)], [actuator(0, 1, (1,))], [neuron(1, lm=lm, params=params)], [], label="a/1"
    )
    with pytest.raises(GenotypeError, match=rf"agent a/1: neuron 1 .*'{lm}'.*parameter"):
        Network(g)


def test_extra_learning_parameters_are_ignored(Network):
    g = one_neuron("linear", lm="hebbian", params=(0.5, 99.0, 99.0), w=1.0)
    net = Network(g)
    net.step([0.4])
    assert net.weights[10] == pytest.approx([1.0 + 0.5 * 0.4 * 0.4], abs=1e-15)


def test_dangling_neuron_source(Network):
    g = genotype(
        [sensor(0)],
        [actuator(0, 1, (1,))],
        [neuron(1)],
        [from_neuron(5, 1, 9, 1.0)],
        label="xor-1/7",
    )
    with pytest.raises(GenotypeError, match=r"^agent xor-1/7: synapse 5 .*neuron 9.*not exist"):
        Network(g)


@pytest.mark.parametrize(
    "synapse",
    [
        single(5, 1, 4, 0, 1.0),
        block(5, 1, 4, (1.0,)),
        all_(5, 1, (0, 4), (1.0, 1.0)),
    ],
    ids=["single", "block", "all"],
)
def test_dangling_sensor_source(Network, synapse):
    g = genotype([sensor(0)], [actuator(0, 1, (1,))], [neuron(1)], [synapse], label="xor-1/7")
    with pytest.raises(GenotypeError, match=r"^agent xor-1/7: synapse 5 .*sensor 4.*not exist"):
        Network(g)


@pytest.mark.parametrize(
    ("synapses", "actuators", "pattern"),
    [
        ([single(5, 8, 0, 0, 1.0)], [actuator(0, 1, (1,))], "neuron 8 does not exist"),
        ([single(5, 1, 0, 1, 1.0)], [actuator(0, 1, (1,))], "element 1 of sensor 0"),
        ([block(5, 1, 0, (1.0, 2.0))], [actuator(0, 1, (1,))], "2 weight"),
        ([], [actuator(0, 1, (7,))], "actuator 0 gathers neuron 7"),
        ([], [actuator(0, 1, (1, 1))], "actuator 0 has 2 input"),
    ],
    ids=["dangling-target", "index-out-of-range", "weight-count", "actuator-input", "full"],
)
def test_other_malformed_genotypes(Network, synapses, actuators, pattern):
    g = genotype([sensor(0)], actuators, [neuron(1)], synapses, label="b/2")
    with pytest.raises(GenotypeError, match=rf"^agent b/2: .*{pattern}"):
        Network(g)
