"""Shared by the Flatland tests: networks built by hand from genes (`net_factory`)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from dxnn_db.runtime.phenotype import Net, compile_genotype
from dxnn_db.sims.flatland.config import N_RAYS, SENSOR_LENGTH


def build_net(
    rng: np.random.Generator,
    sensors: tuple[str, ...] = ("range", "color"),
    recurrent: bool = False,
) -> Net:
    """The seed shape (two tanh neurons, each fed by every sensor, block links), weights uniform
    in [-π/2, π/2]; `recurrent` adds a self-loop on neuron 0 and a link 0 -> 1 from the previous
    cycle, so the network has memory that a resumed world must restore."""
    genes = [SensorGene(i, name, SENSOR_LENGTH[name]) for i, name in enumerate(sensors)]
    synapses = []
    for n in range(2):
        for s, gene in enumerate(genes):
            weights = tuple(rng.uniform(-np.pi / 2, np.pi / 2, gene.vector_length))
            synapses.append(SynapseGene(len(synapses), n, "block", weights, from_sensor=s))
    if recurrent:
        for source, target in ((0, 0), (1, 0)):  # 0 -> 0 and 1 -> 0: both read the last cycle
            weight = (float(rng.uniform(-1, 1)),)
            synapses.append(
                SynapseGene(len(synapses), target, "neuron", weight, from_neuron=source)
            )
    genotype = Genotype(
        label="flatland-test",
        kind="neural",
        generation=0,
        sensors=tuple(genes),
        actuators=(ActuatorGene(0, "two_wheels", 2, (0, 1)),),
        neurons=tuple(NeuronGene(n, 0.0, "tanh", "none", 0, bias=0.1 * n) for n in range(2)),
        synapses=tuple(synapses),
    )
    return compile_genotype(genotype).net


@pytest.fixture
def net_factory() -> Callable[..., Net]:
    """build_net(rng, sensors=("range", "color"), recurrent=False) -> Net."""
    return build_net


assert N_RAYS == 5  # the tests' hand-computed scenes assume the paper's resolution
