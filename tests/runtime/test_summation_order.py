"""The summation order docs/network.md promises ("Reproducibility"): a neuron adds its inputs'
products left to right, from 0.0, over its synapses in ascending synapse number and each synapse's
weights in vector order, then its bias. Weights of ±1e16 around a 1.0 make every other order give
another float64 answer (1e16 + 1 rounds to 1e16), so these cases fail if the order changes."""

from __future__ import annotations

import pytest

from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from dxnn_db.runtime.network import Network
from dxnn_db.runtime.phenotype import compile_genotype
from dxnn_db.runtime.reference import ReferenceNetwork

BIG = 1e16


def _single(number: int, index: int, weight: float) -> SynapseGene:
    return SynapseGene(
        number=number,
        to_neuron=0,
        link_type="single",
        weights=(weight,),
        from_sensor=0,
        sensor_index=index,
    )


def _net(synapses, bias=None) -> Genotype:
    return Genotype(
        label="order-1/0",
        kind="neural",
        generation=0,
        sensors=(SensorGene(number=0, name="s", vector_length=3),),
        actuators=(ActuatorGene(number=0, name="a", vector_length=1, inputs=(0,)),),
        neurons=(
            NeuronGene(
                number=0,
                layer=0.0,
                activation="linear",
                learning="none",
                generation=0,
                bias=bias,
                parameters=(),
            ),
        ),
        synapses=tuple(synapses),
    )


def _compiled(genotype: Genotype) -> float:
    return float(Network(compile_genotype(genotype).net).step([1.0, 1.0, 1.0])[0])


def _reference(genotype: Genotype) -> float:
    return float(ReferenceNetwork(genotype).step([1.0, 1.0, 1.0])[0])


CASES = {
    # listed out of order: by number it is ((0 + 1e16) + 1) - 1e16 = 0; in list order it would be 1
    "synapse number order": _net([_single(3, 2, -BIG), _single(1, 0, BIG), _single(2, 1, 1.0)]),
    # the bias comes last: (1e16 + 1) - 1e16 = 0; first, it would give 1
    "bias last": _net([_single(1, 0, BIG), _single(2, 1, 1.0)], bias=-BIG),
    # one synapse's weights in vector order
    "weights in vector order": _net(
        [
            SynapseGene(
                number=1, to_neuron=0, link_type="block", weights=(BIG, 1.0, -BIG), from_sensor=0
            )
        ]
    ),
}


@pytest.mark.parametrize("evaluate", [_compiled, _reference], ids=["compiled", "reference"])
@pytest.mark.parametrize("case", list(CASES))
def test_a_neuron_sums_left_to_right_in_the_documented_order(case, evaluate):
    assert evaluate(CASES[case]) == 0.0
