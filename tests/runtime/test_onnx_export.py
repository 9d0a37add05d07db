"""ONNX export (docs/onnx.md): the graph in onnxruntime step for step beside the compiled runtime.

Bit-identical where both sides use only IEEE-exact float64 operations (+ − × ÷ √, comparisons);
where an activation function or the modulation needs tanh, exp, log, sin or cos, onnxruntime uses
its own vectorised code, not the platform's libm, so a step from the same state agrees to
TOLERANCE (docs/onnx.md gives the measured errors).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from genotype_strategies import genotypes
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from dxnn_db.catalog import ACTIVATIONS, LEARNING
from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from dxnn_db.runtime.network import Network
from dxnn_db.runtime.phenotype import WEIGHT, compile_genotype

ort = pytest.importorskip("onnxruntime")
pytest.importorskip("onnx")

from dxnn_db.onnx_file import model_of  # noqa: E402
from dxnn_db.portable import genotype_from_dict, read_file  # noqa: E402
from dxnn_db.runtime.onnx_export import NEXT, RESET_STATE, build_model  # noqa: E402

CHAMPIONS = Path(__file__).parent / "champions"
# Activation functions computed with IEEE-exact operations only: bit-identical in onnxruntime.
EXACT = ("linear", "absolute", "sqrt", "sgn", "bin", "trinary", "multiquadric", "quadratic")
TOLERANCE = 1e-12  # relative and absolute, one step from the same state (docs/onnx.md)
STEPS = 1000


class OnnxNetwork:
    """An exported model stepped in onnxruntime, knowing only the file (as a user would)."""

    def __init__(self, model):
        data = model if isinstance(model, bytes) else model.SerializeToString()
        self.session = ort.InferenceSession(data, providers=["CPUExecutionProvider"])
        meta = self.session.get_modelmeta().custom_metadata_map
        self.meta = meta
        self.reset_state = {k: np.array(v) for k, v in json.loads(meta[RESET_STATE]).items()}
        self.sensors = [
            (i.name, i.shape[0])
            for i in self.session.get_inputs()
            if i.name not in self.reset_state
        ]
        self.names = [o.name for o in self.session.get_outputs()]
        self.actuators = [n for n in self.names if not n.startswith(NEXT)]
        self.cuts = np.cumsum([length for _, length in self.sensors])[:-1]
        self.reset()

    def reset(self) -> None:
        self.state = dict(self.reset_state)

    def run(self, x: np.ndarray, state: dict) -> tuple[np.ndarray, dict]:
        """(actuator values concatenated, next state) of one step from `state`."""
        parts = np.split(np.asarray(x, dtype=np.float64), self.cuts)
        feed = {name: part for (name, _), part in zip(self.sensors, parts, strict=True)}
        results = self.session.run(None, {**feed, **state})
        outputs = results[: len(self.actuators)]
        outputs = outputs[0] if len(outputs) == 1 else np.concatenate(outputs)
        after = zip(self.names[len(self.actuators) :], results[len(self.actuators) :], strict=True)
        return outputs, {name.removeprefix(NEXT): value for name, value in after}

    def step(self, x: np.ndarray) -> np.ndarray:
        outputs, self.state = self.run(x, self.state)
        return outputs


class RuntimeState:
    """Reads the runtime's state as the model's state inputs, mapped through the model's
    metadata (neuron numbers, synapse weights) onto the compiled arrays."""

    def __init__(self, genotype: Genotype, onnx_net: OnnxNetwork):
        phenotype = compile_genotype(genotype)
        self.outputs = self.weights = None
        if "state_outputs" in onnx_net.reset_state:
            numbers = json.loads(onnx_net.meta["dxnn.state_outputs_neurons"])
            self.outputs = phenotype.net.n_inputs + np.array(
                [int(np.flatnonzero(phenotype.neuron_numbers == n)[0]) for n in numbers]
            )
        if "state_weights" in onnx_net.reset_state:
            owners = json.loads(onnx_net.meta["dxnn.state_weights_synapses"])
            self.weights = np.array(
                [
                    np.flatnonzero(
                        (phenotype.param_kind == WEIGHT)
                        & (phenotype.param_synapse == synapse)
                        & (phenotype.param_slot == slot)
                    )[0]
                    for synapse, slot in owners
                ],
                dtype=np.int64,
            )

    def __call__(self, network: Network) -> dict:
        state = {}
        if self.outputs is not None:  # this cycle's outputs: the next cycle's last-cycle outputs
            state["state_outputs"] = network.state.buf[self.outputs].copy()
        if self.weights is not None:
            state["state_weights"] = network.state.w[self.weights].copy()
        return state


def same_bits(a, b) -> bool:
    """Equal to the bit, the sign of zero included."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


def _layers(genotype: Genotype) -> dict[int, float]:
    return {n.number: n.layer for n in genotype.neurons}


def _recurrent(genotype: Genotype, synapse: SynapseGene) -> bool:
    layer = _layers(genotype)
    return synapse.link_type == "neuron" and layer[synapse.from_neuron] >= layer[synapse.to_neuron]


def _exact(genotype: Genotype) -> bool:
    """Only IEEE-exact operations: exact activation functions and no modulation (tanh)."""
    return all(n.activation in EXACT for n in genotype.neurons) and not any(
        s.modulatory for s in genotype.synapses
    )


def _compare(genotype: Genotype, seed: int) -> None:
    """STEPS random steps: from the runtime's own state each step (all networks, to TOLERANCE,
    or bit-identical when exact), and, for exact networks, free-running: bit-identical."""
    model = build_model(genotype)
    onnx_net = OnnxNetwork(model)
    network = Network.from_genotype(genotype)
    free = OnnxNetwork(model)
    exact = _exact(genotype)
    runtime_state = RuntimeState(genotype, onnx_net)
    rng = np.random.default_rng(seed)
    assert network.n_inputs == sum(length for _, length in onnx_net.sensors)
    for t in range(STEPS):
        x = rng.normal(0.0, 2.0, network.n_inputs)
        state = runtime_state(network)
        got, next_state = onnx_net.run(x, state)
        want = network.step(x)
        want_state = runtime_state(network)
        if exact:
            assert same_bits(got, want), f"step {t}"
            for key, value in want_state.items():
                assert same_bits(next_state[key], value), f"step {t}: {key}"
            assert same_bits(free.step(x), want), f"step {t}, free-running"
        else:
            np.testing.assert_allclose(got, want, rtol=TOLERANCE, atol=TOLERANCE)
            for key, value in want_state.items():
                np.testing.assert_allclose(
                    next_state[key], value, rtol=TOLERANCE, atol=TOLERANCE, err_msg=key
                )


RULES = (*LEARNING, "mixed")


@pytest.mark.parametrize("functions", ["exact", "all"])
@pytest.mark.parametrize("structure", ["feedforward", "recurrent"])
@pytest.mark.parametrize("rule", RULES)
@settings(max_examples=3, deadline=None)
@given(data=st.data())
def test_random_networks_step_for_step(rule, structure, functions, data):
    """Every learning rule (and all mixed), feed-forward or recurrent, every activation."""
    genotype = data.draw(
        genotypes(
            activations=EXACT if functions == "exact" else ACTIVATIONS,
            learning=LEARNING if rule == "mixed" else (rule,),
        )
    )
    if structure == "feedforward":
        kept = tuple(s for s in genotype.synapses if not _recurrent(genotype, s))
        genotype = Genotype(**{**genotype.__dict__, "synapses": kept})
    else:
        assume(any(_recurrent(genotype, s) for s in genotype.synapses))
    onnx_inputs = {i.name for i in OnnxNetwork(build_model(genotype)).session.get_inputs()}
    assert ("state_outputs" in onnx_inputs) == (structure == "recurrent")
    _compare(genotype, data.draw(st.integers(0, 2**32 - 1)))


def _one_neuron(activation: str, learning: str = "none") -> Genotype:
    return Genotype(
        label="af/0",
        kind="neural",
        generation=0,
        sensors=(SensorGene(0, "x", 1),),
        actuators=(ActuatorGene(0, "y", 1, (0,)),),
        neurons=(NeuronGene(0, 0.0, activation, learning, 0, None, (0.01,) * 5),),
        synapses=(SynapseGene(0, 0, "single", (1.0,), from_sensor=0, sensor_index=0),),
    )


# Values where the functions turn (0, the thresholds, the clamps of sigmoid and gaussian) and
# beyond the ±1 output clamp.
SPECIAL = [0.0, -0.0, 0.33, -0.33, 0.3299999, 1e-300, -1e-300, 500.0, 501.0, -501.0, 10.0, 11.0]


@pytest.mark.parametrize("activation", ACTIVATIONS)
def test_every_activation_function(activation):
    """All 15 on random sums and on their special points: bit-identical where exact."""
    genotype = _one_neuron(activation)
    onnx_net = OnnxNetwork(build_model(genotype))
    network = Network.from_genotype(genotype)
    rng = np.random.default_rng(1)
    values = [*SPECIAL, *rng.normal(0.0, 3.0, STEPS), *rng.uniform(-1e3, 1e3, 100)]
    for value in values:
        got, want = onnx_net.step(np.array([value])), network.step([value])
        if activation in EXACT:
            assert same_bits(got, want), value
        else:
            np.testing.assert_allclose(got, want, rtol=TOLERANCE, atol=TOLERANCE, err_msg=value)


def test_block_and_all_links_keep_the_summation_order():
    """Inputs where another order of the sum gives another answer (as test_summation_order): an
    `all` link over two sensors in its listed order, then a `block` link, the bias last."""
    tiny = 2.0**-54  # half an ulp of 0.5: 0.5 + tiny rounds back to 0.5
    genotype = Genotype(
        label="order/0",
        kind="neural",
        generation=0,
        sensors=(SensorGene(0, "a", 2), SensorGene(1, "b", 1)),
        actuators=(ActuatorGene(0, "out", 1, (0,)),),
        neurons=(NeuronGene(0, 0.0, "linear", "none", 0, tiny),),
        synapses=(
            SynapseGene(0, 0, "all", (1.0, 1.0, 1.0), sensor_list=(1, 0)),
            SynapseGene(1, 0, "block", (1.0, 0.0), from_sensor=0),
        ),
    )
    onnx_net = OnnxNetwork(build_model(genotype))
    network = Network.from_genotype(genotype)
    a, b = [tiny, -0.5], [0.5]
    terms = [*b, *a, 1.0 * a[0], 0.0 * a[1], tiny]  # the all link (b, a), the block link, bias
    in_order = 0.0
    for term in terms:
        in_order += term
    other = 0.0
    for term in reversed(terms):
        other += term
    assert in_order != other  # the inputs tell the orders apart
    got = onnx_net.step(np.array([*a, *b]))
    assert same_bits(got, network.step([*a, *b])) and got[0] == in_order
    assert [name for name, _ in onnx_net.sensors] == ["a", "b"]
    assert onnx_net.actuators == ["out"]


def test_ports_sharing_a_name_or_taking_a_state_name_get_their_number():
    genotype = Genotype(
        label="names/0",
        kind="neural",
        generation=0,
        sensors=(
            SensorGene(0, "eye", 1),
            SensorGene(1, "eye", 1),
            SensorGene(2, "state_outputs", 1),
        ),
        actuators=(ActuatorGene(0, "eye_0", 1, (0,)),),
        neurons=(NeuronGene(0, 0.0, "linear", "none", 0, None),),
        synapses=(SynapseGene(0, 0, "all", (1.0, 2.0, 4.0), sensor_list=(0, 1, 2)),),
    )
    onnx_net = OnnxNetwork(build_model(genotype))
    assert [name for name, _ in onnx_net.sensors] == ["eye_0", "eye_1", "state_outputs_2"]
    assert onnx_net.actuators == ["eye_0_0"]  # "eye_0" is taken by a sensor
    assert onnx_net.step(np.array([0.125, 0.0625, 0.03125]))[0] == 0.125 + 0.125 + 0.125


def test_constants_near_0_and_1_survive_onnxruntimes_optimiser():
    """onnxruntime drops x·c and x+c for a one-element c that is 1 or 0 as a float32: a lone
    neuron with weight 1 + 1e-12, bias 1e-300 and Hebbian rate 1 + 1e-12 must keep all three."""
    genotype = Genotype(
        label="near/0",
        kind="neural",
        generation=0,
        sensors=(SensorGene(0, "x", 1),),
        actuators=(ActuatorGene(0, "y", 1, (0,)),),
        neurons=(NeuronGene(0, 0.0, "linear", "hebbian", 0, 1e-300, (1 + 1e-12,)),),
        synapses=(SynapseGene(0, 0, "single", (1 + 1e-12,), from_sensor=0, sensor_index=0),),
    )
    onnx_net = OnnxNetwork(build_model(genotype))
    network = Network.from_genotype(genotype)
    for x in (0.0, 0.5, -0.25, 0.125):
        assert same_bits(onnx_net.step(np.array([x])), network.step([x]))
        assert same_bits(onnx_net.state["state_weights"], network.state.w)
    assert onnx_net.step(np.array([0.0]))[0] == 1e-300  # the bias alone


# --- substrate cores -------------------------------------------------------------------------

LINK_FORMS = ("l2l_feedforward", "jordan_recurrent", "neuronself_recurrent")
SUBSTRATE_MODES = {  # name: (plasticity, CEP)
    "set_weight": ("none", "set_weight"),
    "leo": ("none", "weight_expression"),
    "abcn": ("abcn", "set_abcn"),
    "iterative": ("iterative", "delta_weight"),
}
# A plastic substrate's free run is held to TOLERANCE over its first steps only: its weights feed
# back through tanh, and some of these substrates are chaotic, so the last-bit differences of tanh
# (and of the iterative CPPN's sin, cos, exp) grow until the trajectories part; the runtime parts
# from itself alike when its starting weights move by 1 ulp (docs/onnx.md).
PLASTIC_FREE_STEPS = 10


def _substrate(link_form: str, mode: str, depth: int) -> Genotype:
    """A random CPPN (tanh, sin, gaussian, sigmoid, linear, cos neurons, biases, a recurrent
    link) on a 3-dimensional substrate of two input ports and one output port."""
    from substrate_genotypes import random_cppn_substrate

    from dxnn_db.genotype import PortGene

    plasticity, cep = SUBSTRATE_MODES[mode]
    return random_cppn_substrate(
        (PortGene(1, "s", 3), PortGene(2, "t", 2)),
        (PortGene(1, "a", 2),),
        (depth, 1, 3),
        cpps=("cartesian",) if plasticity == "none" else ("iow", "cartesian"),
        seed=depth + 11,
        link_form=link_form,
        plasticity=plasticity,
        cep=cep,
    )


class SubstrateState:
    """The runtime's state of a decoded substrate as the model's state inputs: the outputs of
    the neurodes named in the metadata (their numbers are their indices) and every link's
    weight (the substrate's link order is the runtime's edge order)."""

    def __init__(self, network: Network, onnx_net: OnnxNetwork):
        numbers = json.loads(onnx_net.meta["dxnn.state_outputs_neurons"])
        self.outputs = network.net.n_inputs + np.array(numbers, dtype=np.int64)
        self.keys = set(onnx_net.reset_state)

    def __call__(self, network: Network) -> dict:
        state = {}
        if "state_outputs" in self.keys:
            state["state_outputs"] = network.state.buf[self.outputs].copy()
        if "state_weights" in self.keys:
            state["state_weights"] = network.state.w.copy()
        return state


@pytest.mark.parametrize("depth", [0, 1, 2])
@pytest.mark.parametrize("mode", SUBSTRATE_MODES)
@pytest.mark.parametrize("link_form", LINK_FORMS)
def test_substrates_step_for_step(link_form, mode, depth):
    """Every link form, weight mapping (set_weight, LEO) and plasticity (abcn, iterative):
    STEPS random steps of the graph from the runtime's own state, outputs and next state to
    TOLERANCE (the neurodes are tanh, the iterative CPPN has sin, cos, exp: libm, see the
    module's docstring); and the graph free-running beside `Network.step`, its next state fed
    back: a fixed substrate stays within TOLERANCE for all STEPS, a plastic one for its first
    PLASTIC_FREE_STEPS."""
    genotype = _substrate(link_form, mode, depth)
    plastic = SUBSTRATE_MODES[mode][0] != "none"
    model = build_model(genotype)
    onnx_net, free = OnnxNetwork(model), OnnxNetwork(model)
    network = Network.from_genotype(genotype)
    runtime_state = SubstrateState(network, onnx_net)
    recurrent = link_form != "l2l_feedforward"
    assert [name for name, _ in onnx_net.sensors] == ["s", "t"]
    expected = {"state_outputs"} if recurrent else set()
    assert set(onnx_net.reset_state) == expected | ({"state_weights"} if plastic else set())
    if plastic:  # the weights as decoded: abcn's W, iterative's 0
        assert same_bits(onnx_net.reset_state["state_weights"], network.net.params)
        assert onnx_net.meta["dxnn.substrate_plasticity"] == mode
    rng = np.random.default_rng(depth)
    for t in range(STEPS):
        x = rng.uniform(-1.0, 1.0, 5)
        got, next_state = onnx_net.run(x, runtime_state(network))
        free_got = free.step(x)
        want = network.step(x)
        np.testing.assert_allclose(got, want, rtol=TOLERANCE, atol=TOLERANCE, err_msg=t)
        for key, value in runtime_state(network).items():
            np.testing.assert_allclose(
                next_state[key], value, rtol=TOLERANCE, atol=TOLERANCE, err_msg=f"{t} {key}"
            )
        if not plastic or t < PLASTIC_FREE_STEPS:
            np.testing.assert_allclose(free_got, want, rtol=TOLERANCE, atol=TOLERANCE, err_msg=t)
    if plastic:  # the weights did change
        assert not np.array_equal(network.state.w, network.net.params)


@settings(max_examples=12, deadline=None)
@given(data=st.data())
def test_random_substrates_step_for_step(data):
    """Any ports, CPPs, link form, plasticity, weight mapping (threshold, scale, saturation) and
    CPPN: 30 steps from the runtime's state, outputs and next state to TOLERANCE."""
    from substrate_genotypes import substrate_genotypes

    from dxnn_db.runtime.substrate import link_count

    genotype = data.draw(substrate_genotypes())
    assume(link_count(genotype.substrate) <= 500)  # the test's time, not a limit of the export
    onnx_net = OnnxNetwork(build_model(genotype))
    network = Network.from_genotype(genotype)
    runtime_state = SubstrateState(network, onnx_net)
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    for t in range(30):
        x = rng.uniform(-1.0, 1.0, network.n_inputs)
        got, next_state = onnx_net.run(x, runtime_state(network))
        np.testing.assert_allclose(got, network.step(x), rtol=TOLERANCE, atol=TOLERANCE)
        for key, value in runtime_state(network).items():
            np.testing.assert_allclose(
                next_state[key], value, rtol=TOLERANCE, atol=TOLERANCE, err_msg=f"{t} {key}"
            )


def test_an_iterative_substrate_whose_cppn_has_no_parameters():
    """No synapse, no bias, a CEP reading nothing (0): every change is 0, the weights stay 0."""
    from dxnn_db.genotype import PortGene, SubstrateGene

    genotype = Genotype(
        label="bare/0",
        kind="substrate",
        generation=0,
        sensors=(SensorGene(0, "iow", 3),),
        actuators=(ActuatorGene(0, "delta_weight", 1, ()),),
        neurons=(NeuronGene(0, 0.0, "tanh", "none", 0),),
        synapses=(),
        substrate=SubstrateGene(
            densities=(0, 1, 1),
            inputs=(PortGene(0, "in0", 1),),
            outputs=(PortGene(0, "out0", 2),),
            plasticity="iterative",
            weight_threshold=0.0,
        ),
    )
    onnx_net = OnnxNetwork(build_model(genotype))
    network = Network.from_genotype(genotype)
    for x in (0.5, -0.25):
        assert same_bits(onnx_net.step(np.array([x])), network.step([x]))
        assert same_bits(onnx_net.state["state_weights"], np.zeros(2))


@pytest.mark.parametrize("mode", ["abcn", "iterative"])
def test_a_one_link_plastic_substrate(mode):
    """One input, one output, no hidden layer: a single link, whose rule's constants are rows
    of two like every constant in the graph (see onnx_export's _SCALARS), the copy dropped."""
    from substrate_genotypes import random_cppn_substrate

    from dxnn_db.genotype import PortGene

    plasticity, cep = SUBSTRATE_MODES[mode]
    genotype = random_cppn_substrate(
        (PortGene(1, "s", 1),),
        (PortGene(1, "a", 1),),
        (0, 1, 1),
        ("iow", "cartesian"),
        seed=3,
        plasticity=plasticity,
        cep=cep,
    )
    onnx_net = OnnxNetwork(build_model(genotype))
    network = Network.from_genotype(genotype)
    assert network.net.n_edges == 1 and onnx_net.reset_state["state_weights"].shape == (1,)
    rng = np.random.default_rng(4)
    for _ in range(100):
        x = rng.uniform(-1.0, 1.0, 1)
        got, next_state = onnx_net.run(x, {"state_weights": network.state.w.copy()})
        np.testing.assert_allclose(got, network.step(x), rtol=TOLERANCE, atol=TOLERANCE)
        np.testing.assert_allclose(
            next_state["state_weights"], network.state.w, rtol=TOLERANCE, atol=TOLERANCE
        )
    assert network.state.w[0] != network.net.params[0]


# --- champions -------------------------------------------------------------------------------


def _champion(name: str) -> tuple[dict, Genotype, OnnxNetwork]:
    document = read_file(CHAMPIONS / f"{name}.json")
    genotype = genotype_from_dict(document, name, name)
    return document, genotype, OnnxNetwork(model_of(document, name))


def test_xor_champion_solves_xor_in_onnxruntime():
    from dxnn_db.sims.xor import INPUTS, TARGETS, Xor
    from dxnn_db.sims.xor import TOLERANCE as XOR_TOLERANCE

    document, genotype, onnx_net = _champion("xor-1")
    outputs = []
    for pattern in INPUTS:
        onnx_net.reset()  # the scape resets before each pattern
        outputs.append(onnx_net.step(pattern)[0])
    errors = np.array(outputs) - TARGETS
    fitness = 1.0 / (float(np.sum(errors * errors)) + 1e-5)
    evaluation = Xor().evaluate(compile_genotype(genotype).net, 0)
    assert evaluation.goal and np.max(np.abs(errors)) <= XOR_TOLERANCE
    assert fitness == pytest.approx(evaluation.fitness, rel=1e-12)
    assert fitness == pytest.approx(document["source"]["fitness"], rel=1e-12)


def _pole_episode(step, scape, steps: int, wiggles: np.ndarray | None = None):
    """Steps balanced by `step` (inputs -> outputs) from the standard start, and the states."""
    from dxnn_db.sims.dpb.physics import START_STATE, control_step, failed, observe, wiggle_record
    from dxnn_db.sims.dpb.scape import FORCE

    state = START_STATE.copy()
    x = np.zeros(6 if scape.velocities else 3)
    trajectory = np.zeros((steps, 6))
    for t in range(steps):
        observe(state, scape.velocities, x)
        control_step(state, FORCE * float(step(x)[0]), scape.p)
        trajectory[t] = state
        if failed(state):
            return t, trajectory[:t]
        if wiggles is not None:
            wiggle_record(wiggles, t + 1, state)
    return steps, trajectory


POLE_STEPS = 100_000  # the double pole's episode: at most 100,000 steps, solved at 100,000


@pytest.mark.parametrize(("name", "compared"), [("dpb-v-1", POLE_STEPS), ("dpb-nv-1", 10_000)])
def test_double_pole_champions_balance_in_onnxruntime(name, compared):
    """The whole standard episode driven through onnxruntime balances as long as through the
    runtime, on a trajectory within 1e-6 of the runtime's over its first `compared` steps (tanh
    differs in the last bits; dpb-nv's state drifts from the runtime's by up to 3e-3 over the
    whole episode, docs/onnx.md)."""
    from dxnn_db.sims.registry import make_scape

    document, genotype, onnx_net = _champion(name)
    scape = make_scape(document["scape"], document["scape_options"])
    network = Network.from_genotype(genotype, document["weight_clamp"])
    balanced, trajectory = _pole_episode(onnx_net.step, scape, POLE_STEPS)
    runtime_balanced, runtime_trajectory = _pole_episode(network.step, scape, POLE_STEPS)
    assert balanced == runtime_balanced == POLE_STEPS
    assert scape.episode(compile_genotype(genotype).net, POLE_STEPS) == POLE_STEPS
    np.testing.assert_allclose(
        trajectory[:compared], runtime_trajectory[:compared], rtol=0, atol=1e-6
    )


def test_damped_double_pole_champion_in_onnxruntime():
    """The damped task's fitness episode (1,000 steps, wiggle sum) and its whole 100,000-step
    champion test. Chaotic: the trajectories part in the last bits and the gap grows; the steps
    balanced are the same, the fitness agrees to 1e-6 here (docs/onnx.md)."""
    from dxnn_db.sims.dpb.physics import DAMPED_STEPS, WIGGLE_WINDOW, damped_fitness
    from dxnn_db.sims.registry import make_scape

    document, genotype, onnx_net = _champion("dpb-nv-damped-1")
    scape = make_scape(document["scape"], document["scape_options"])
    wiggles = np.zeros(WIGGLE_WINDOW)
    balanced, _ = _pole_episode(onnx_net.step, scape, DAMPED_STEPS, wiggles)
    fitness = damped_fitness(balanced, wiggles.sum())
    assert balanced == DAMPED_STEPS
    evaluation = scape.evaluate(compile_genotype(genotype).net, 0)
    assert fitness == pytest.approx(evaluation.fitness, rel=1e-6)
    onnx_net.reset()
    network = Network.from_genotype(genotype, document["weight_clamp"])
    runtime_balanced, _ = _pole_episode(network.step, scape, POLE_STEPS)
    assert _pole_episode(onnx_net.step, scape, POLE_STEPS)[0] == runtime_balanced == POLE_STEPS


def test_flatland_champion_drives_a_robot_in_onnxruntime():
    """The same world, the robot driven once by the compiled network and once by onnxruntime:
    the same trajectory (to 1e-9: tanh's last bits) and the same plants eaten."""
    from dxnn_db.sims.flatland.config import PREY
    from dxnn_db.sims.flatland.world import World

    document, genotype, onnx_net = _champion("flatland-food-1")
    sensors = [s.name for s in sorted(genotype.sensors, key=lambda s: s.number)]

    def life(controller) -> tuple[np.ndarray, int]:
        world = World(seed=7)
        world.add_robot(PREY, 0, controller, sensors=sensors, position=(400.0, 250.0), heading=0.3)
        path = []
        for _ in range(250):
            world.step()
            robot = world.robot(PREY, 0)
            path.append((robot.x, robot.y, robot.heading, robot.energy, robot.plants))
        return np.array(path), world.step_count

    network = compile_genotype(genotype, document["weight_clamp"]).net
    runtime_path, _ = life(network)
    onnx_path, _ = life(lambda obs: onnx_net.step(obs))
    assert np.ptp(runtime_path[:, 0]) + np.ptp(runtime_path[:, 1]) > 10  # it does move
    np.testing.assert_allclose(onnx_path, runtime_path, rtol=0, atol=1e-9)


# --- docs/onnx.md's examples -----------------------------------------------------------------

DOC = Path(__file__).parents[2] / "docs" / "onnx.md"


def _example(heading: str) -> str:
    """The first ```python block after `heading` in docs/onnx.md."""
    text = DOC.read_text()
    after = text[text.index(heading) :]
    return after.split("```python\n", 1)[1].split("```", 1)[0]


def test_doc_example_steps_the_file_with_onnxruntime_alone(tmp_path):
    """The example runs in a fresh interpreter that never imports dxnn_db, and prints what the
    runtime computes for the same four steps (state carried, as in the example)."""
    import subprocess
    import sys

    from dxnn_db.onnx_file import export_onnx

    export_onnx(CHAMPIONS / "xor-1.json", tmp_path / "champion.onnx")
    code = _example("## Stepping it in onnxruntime")
    assert len(code.strip().splitlines()) <= 16
    check = "\nimport sys\nassert not any(m.startswith('dxnn_db') for m in sys.modules)\n"
    result = subprocess.run(
        [sys.executable, "-c", code + check],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    document = read_file(CHAMPIONS / "xor-1.json")
    network = Network.from_genotype(genotype_from_dict(document, "xor", "xor"))
    printed = result.stdout.strip().splitlines()
    assert len(printed) == 4
    for line, x in zip(printed, ([-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]), strict=True):
        assert line.startswith(str(x))
        value = float(line.split("[")[-1].rstrip("]"))
        assert value == pytest.approx(network.step(x)[0], rel=1e-6)  # as printed: 8 digits


def test_doc_example_wraps_the_file_as_a_torch_module(tmp_path, monkeypatch, capsys):
    """Only where torch and onnx2torch are installed (neither is a dependency)."""
    pytest.importorskip("torch")
    pytest.importorskip("onnx2torch")
    from dxnn_db.onnx_file import export_onnx

    export_onnx(CHAMPIONS / "xor-1.json", tmp_path / "champion.onnx")
    monkeypatch.chdir(tmp_path)
    exec(_example("## As a `torch.nn.Module`"), {})
    document = read_file(CHAMPIONS / "xor-1.json")
    network = Network.from_genotype(genotype_from_dict(document, "xor", "xor"))
    printed = capsys.readouterr().out.strip().splitlines()
    assert len(printed) == 2
    for line, x in zip(printed, ([-1.0, -1.0], [-1.0, 1.0]), strict=True):
        value = float(line.split("[")[-1].split("]")[0])
        assert value == pytest.approx(network.step(x)[0], rel=1e-4)  # torch prints 4 digits
