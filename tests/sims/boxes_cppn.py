"""A hand-made boxes substrate agent: a CPPN whose weight grows as the two cells get close."""

from __future__ import annotations

from dxnn_db.genotype import (
    ActuatorGene,
    Genotype,
    NeuronGene,
    PortGene,
    SensorGene,
    SubstrateGene,
    SynapseGene,
)

# The cartesian CPP on the 4-dimensional boxes layout: [-1, 0, y1, x1, 1, 0, y2, x2].
Y1, X1, Y2, X2 = 2, 3, 6, 7


def boxes_substrate(depth: int = 0) -> SubstrateGene:
    densities = (depth, 1, 5, 5)
    return SubstrateGene(
        densities=densities,
        inputs=(PortGene(0, "boxes_field", 121, (11, 11)),),
        outputs=(PortGene(0, "boxes_answer", 121, (11, 11)),),
        weight_threshold=0.2,
        weight_scale=3.0,
    )


def closeness_genotype(sharpness: float = 5.0, depth: int = 0) -> Genotype:
    """w(P, Q) from tanh(2 (g(x2 - x1) + g(y2 - y1)) - 3), g gaussian: near pairs excite."""
    k = sharpness

    def single(number, to, index, weight):
        return SynapseGene(number, to, "single", (weight,), from_sensor=0, sensor_index=index)

    synapses = (
        single(0, 0, X1, -k),
        single(1, 0, X2, k),
        single(2, 1, Y1, -k),
        single(3, 1, Y2, k),
        SynapseGene(4, 2, "neuron", (2.0,), from_neuron=0),
        SynapseGene(5, 2, "neuron", (2.0,), from_neuron=1),
    )
    return Genotype(
        label="boxes-closeness",
        kind="substrate",
        generation=0,
        sensors=(SensorGene(0, "cartesian", 8),),
        actuators=(ActuatorGene(0, "set_weight", 1, (2,)),),
        neurons=(
            NeuronGene(0, 0.0, "gaussian", "none", 0),
            NeuronGene(1, 0.0, "gaussian", "none", 0),
            NeuronGene(2, 0.5, "tanh", "none", 0, bias=-3.0),
        ),
        synapses=synapses,
        substrate=boxes_substrate(depth),
    )
