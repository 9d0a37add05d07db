"""A substrate core's decoded network written as the equivalent neural genotype (docs/substrate.md):
its neurodes as tanh neurons without biases, its links as synapses in the substrate's own order,
so the compiled network computes the decoded substrate bit for bit. What reads networks and not
CPPNs (ONNX export, a drawing of the substrate itself) takes this. A plastic substrate's weights
change as it runs: its genotype holds them as decoded before a run (abcn: the decoded W;
iterative: 0), and its rule stays the decoded `PlasticSubstrateNet`'s (ONNX export carries it)."""

from __future__ import annotations

import itertools

from ..genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from .phenotype import compile_genotype
from .substrate import layout, link_layer_weights


def decoded_genotype(genotype: Genotype) -> Genotype:
    """The neural genotype that computes what the substrate `genotype` decodes to. Layer k of
    the substrate's processing layers (hidden ones, then the output sheet) sits at layer
    k / (depth + 1), so each reads the one below in the same cycle; the first reads each input
    port through one block link, later layers each neurode of the one below through its own link,
    in neurode order (the order of the substrate's sums). A recurrent link form's links are
    recurrent synapses: a neurode's own last output (neuronself_recurrent, its first synapse),
    the output sheet's last values after the input ports (jordan_recurrent). A plastic
    substrate's weights are its starting ones (see the module's docstring)."""
    substrate = genotype.substrate
    if substrate is None:
        return genotype
    phenotype = compile_genotype(genotype)
    weights = link_layer_weights(substrate, phenotype.net, phenotype.cpps, phenotype.cep)
    sizes = [len(layer) for layer in layout(substrate)]
    inputs = sorted(substrate.inputs, key=lambda p: p.number)
    sensors = tuple(SensorGene(p.number, p.name, p.vector_length) for p in inputs)
    own = int(substrate.link_form == "neuronself_recurrent")
    outputs = list(range(sum(sizes[1:-1]), sum(sizes[1:])))  # the output sheet's neuron numbers
    neurons: list[NeuronGene] = []
    synapses: list[SynapseGene] = []

    def link(to: int, w: float, pre: int) -> None:
        synapses.append(SynapseGene(len(synapses), to, "neuron", (w,), from_neuron=pre))

    below: list[int] = []  # the neuron numbers of the layer below (empty: the input ports)
    for k, matrix in enumerate(weights):
        layer = [len(neurons) + j for j in range(sizes[k + 1])]
        neurons += [
            NeuronGene(n, k / len(weights), "tanh", "none", genotype.generation) for n in layer
        ]
        for j, n in enumerate(layer):
            row = matrix[j].tolist()
            if own:
                link(n, row[0], n)
            row = row[own:]
            if not below:
                offsets = itertools.accumulate([0] + [p.vector_length for p in inputs])
                for port, start in zip(inputs, offsets, strict=False):
                    synapses.append(
                        SynapseGene(
                            number=len(synapses),
                            to_neuron=n,
                            link_type="block",
                            weights=tuple(row[start : start + port.vector_length]),
                            from_sensor=port.number,
                        )
                    )
                for pre, w in zip(outputs, row[sizes[0] :], strict=False):  # jordan_recurrent
                    link(n, w, pre)
            else:
                for pre, w in zip(below, row, strict=True):
                    link(n, w, pre)
        below = layer
    actuators = []
    position = 0
    for port in sorted(substrate.outputs, key=lambda p: p.number):
        gathered = tuple(below[position : position + port.vector_length])
        actuators.append(ActuatorGene(port.number, port.name, port.vector_length, gathered))
        position += port.vector_length
    return Genotype(
        label=genotype.label,
        kind="neural",
        generation=genotype.generation,
        sensors=sensors,
        actuators=tuple(actuators),
        neurons=tuple(neurons),
        synapses=tuple(synapses),
        parameters=dict(genotype.parameters),
    )
