"""compile(genotype) -> Phenotype: the network as flat arrays for the compiled kernels.

`compile_genotype` checks the genotype (dxnn_db.genotype.check_genotype) and flattens it.

Layout (docs/network.md gives the meaning):
- neurons are indexed in order of (layer, number);
- every weight of every synapse is one *edge*; a neuron's edges are contiguous (`edge_ptr`, CSR);
- `params` holds every tunable value: the edge weights (edge e's weight is params[e]), then the
  biases, then the learning parameters, with maps back to (synapse or neuron, index) for write-back;
- the kernels' working buffer is [inputs | outputs this cycle | outputs last cycle | modulation],
  and `edge_src` indexes it, so a recurrent edge simply points into the "last cycle" block.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..catalog import parameter_count
from ..genotype import Genotype, SensorGene, SubstrateGene, check_genotype
from .activations import ACTIVATIONS
from .learning import LEARNING
from .net import AnyNet, Net
from .substrate import decode

WEIGHT, BIAS, LEARNING_PARAMETER = 0, 1, 2
DEFAULT_WEIGHT_CLAMP = 10 * np.pi


@dataclass(frozen=True)
class Phenotype:
    """A compiled network plus the maps from its arrays back to the genotype's elements."""

    label: str
    net: Net
    generation: int  # the core's
    neuron_numbers: np.ndarray  # int64[N]: genotype number of each neuron index
    neuron_generations: np.ndarray  # int64[N]
    param_neuron: np.ndarray  # int64[P]: neuron index each parameter belongs to
    param_synapse: np.ndarray  # int64[P]: synapse number of a weight, else -1
    param_slot: np.ndarray  # int64[P]: index in the synapse's weights / the learning parameters
    param_kind: np.ndarray  # int8[P]: WEIGHT, BIAS or LEARNING_PARAMETER
    # A substrate core: `net` is its CPPN (what is tuned), the agent's network is decoded from it.
    substrate: SubstrateGene | None = None
    cpps: tuple[SensorGene, ...] = ()
    cep: str = "set_weight"  # what the CPPN's outputs become (its one actuator)

    @property
    def params(self) -> np.ndarray:
        return self.net.params

    def with_params(self, params: np.ndarray) -> AnyNet:
        """The agent's network with another parameter array (the tuner's working copy): the
        same network reading it, or, for a substrate core, the substrate decoded from the CPPN
        reading it (each evaluation of a substrate agent decodes it again, as in DXNN2)."""
        net = self.net._replace(params=params)
        if self.substrate is None:
            return net
        return decode(self.substrate, net, self.cpps, self.cep)

    @property
    def agent_net(self) -> AnyNet:
        """The network the agent acts with: the compiled network, or the decoded substrate."""
        return self.with_params(self.net.params)

    def parameters_of(self, neuron_index: int) -> np.ndarray:
        """Indices into params of everything tunable in one neuron: its weights, bias, learning."""
        return np.flatnonzero(self.param_neuron == neuron_index)

    def changes(self, params: np.ndarray) -> GenotypeChanges:
        """What differs between `params` and the compiled genotype, as whole rows to rewrite."""
        changed = params != self.net.params
        synapses: dict[int, list[float]] = {}
        for number in np.unique(self.param_synapse[changed & (self.param_kind == WEIGHT)]):
            indices = np.flatnonzero(self.param_synapse == number)
            synapses[int(number)] = params[indices[np.argsort(self.param_slot[indices])]].tolist()
        biases = {
            int(self.neuron_numbers[self.param_neuron[i]]): float(params[i])
            for i in np.flatnonzero(changed & (self.param_kind == BIAS))
        }
        learning: dict[int, list[float]] = {}
        for neuron in np.unique(
            self.param_neuron[changed & (self.param_kind == LEARNING_PARAMETER)]
        ):
            indices = np.flatnonzero(
                (self.param_neuron == neuron) & (self.param_kind == LEARNING_PARAMETER)
            )
            number = int(self.neuron_numbers[neuron])
            learning[number] = params[indices[np.argsort(self.param_slot[indices])]].tolist()
        return GenotypeChanges(synapses, biases, learning)


@dataclass(frozen=True)
class GenotypeChanges:
    synapse_weights: dict[int, list[float]]  # synapse number -> all its weights
    neuron_bias: dict[int, float]  # neuron number -> bias
    neuron_parameters: dict[int, list[float]]  # neuron number -> learning parameters

    def __bool__(self) -> bool:
        return bool(self.synapse_weights or self.neuron_bias or self.neuron_parameters)


def compile_genotype(genotype: Genotype, weight_clamp: float = DEFAULT_WEIGHT_CLAMP) -> Phenotype:
    """Check a genotype (a GenotypeError names what is broken), then flatten it."""
    check_genotype(genotype)
    return flatten(genotype, weight_clamp)


def flatten(genotype: Genotype, weight_clamp: float = DEFAULT_WEIGHT_CLAMP) -> Phenotype:
    """The arrays of a valid genotype (see `check_genotype`); nothing is checked here."""
    sensor_offset: dict[int, int] = {}
    sensor_length: dict[int, int] = {}
    n_inputs = 0
    for sensor in sorted(genotype.sensors, key=lambda s: s.number):
        sensor_offset[sensor.number] = n_inputs
        sensor_length[sensor.number] = sensor.vector_length
        n_inputs += sensor.vector_length

    neurons = sorted(genotype.neurons, key=lambda n: (n.layer, n.number))
    index = {neuron.number: i for i, neuron in enumerate(neurons)}
    n = len(neurons)
    current, previous = n_inputs, n_inputs + n
    inputs_of: dict[int, list] = {neuron.number: [] for neuron in neurons}
    for synapse in sorted(genotype.synapses, key=lambda s: s.number):
        inputs_of[synapse.to_neuron].append(synapse)

    def sources(synapse, target_layer: float) -> list[int]:
        """Buffer index of every value the synapse reads, in weight order."""
        if synapse.link_type == "neuron":
            i = index[synapse.from_neuron]
            return [(previous if neurons[i].layer >= target_layer else current) + i]
        if synapse.link_type == "single":
            return [sensor_offset[synapse.from_sensor] + synapse.sensor_index]
        listed = synapse.sensor_list if synapse.link_type == "all" else (synapse.from_sensor,)
        return [sensor_offset[s] + k for s in listed for k in range(sensor_length[s])]

    edge_ptr = [0]
    edge_src: list[int] = []
    edge_mod: list[bool] = []
    weights: list[float] = []
    owner: list[tuple[int, int, int, int]] = []  # (neuron index, synapse number, slot, kind)
    for j, neuron in enumerate(neurons):
        for synapse in inputs_of[neuron.number]:
            read = sources(synapse, neuron.layer)
            edge_src += read
            edge_mod += [synapse.modulatory] * len(read)
            weights += synapse.weights
            owner += [(j, synapse.number, k, WEIGHT) for k in range(len(read))]
        edge_ptr.append(len(edge_src))

    bias = np.full(n, -1, dtype=np.int64)
    extra: list[float] = []
    for j, neuron in enumerate(neurons):
        if neuron.bias is not None:
            bias[j] = len(weights) + len(extra)
            extra.append(neuron.bias)
            owner.append((j, -1, 0, BIAS))
    lp = np.full(n, -1, dtype=np.int64)
    for j, neuron in enumerate(neurons):
        count = parameter_count(neuron.learning)
        if count:
            lp[j] = len(weights) + len(extra)
            extra += neuron.parameters[:count]
            owner += [(j, -1, k, LEARNING_PARAMETER) for k in range(count)]

    out_src: list[int] = []
    for actuator in sorted(genotype.actuators, key=lambda a: a.number):
        out_src += [current + index[neuron_number] for neuron_number in actuator.inputs]
        out_src += [-1] * (actuator.vector_length - len(actuator.inputs))

    lm = np.array([LEARNING.code(neuron.learning) for neuron in neurons], dtype=np.int64)
    owners = np.array(owner, dtype=np.int64).reshape(-1, 4)
    net = Net(
        n_inputs=n_inputs,
        n_neurons=n,
        params=np.array(weights + extra, dtype=np.float64),
        edge_ptr=np.array(edge_ptr, dtype=np.int64),
        edge_src=np.array(edge_src, dtype=np.int64),
        edge_mod=np.array(edge_mod, dtype=np.bool_),
        bias=bias,
        act=np.array([ACTIVATIONS.code(neuron.activation) for neuron in neurons], dtype=np.int64),
        lm=lm,
        lp=lp,
        out_src=np.array(out_src, dtype=np.int64),
        weight_clamp=float(weight_clamp),
        plastic=bool(lm.any()),
    )
    return Phenotype(
        label=genotype.label,
        net=net,
        generation=genotype.generation,
        neuron_numbers=np.array([neuron.number for neuron in neurons], dtype=np.int64),
        neuron_generations=np.array([neuron.generation for neuron in neurons], dtype=np.int64),
        param_neuron=owners[:, 0].copy(),
        param_synapse=owners[:, 1].copy(),
        param_slot=owners[:, 2].copy(),
        param_kind=owners[:, 3].astype(np.int8),
        substrate=genotype.substrate,
        cpps=genotype.sensors if genotype.substrate is not None else (),
        cep=genotype.actuators[0].name if genotype.substrate is not None else "set_weight",
    )
