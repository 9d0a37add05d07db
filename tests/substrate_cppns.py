"""Small substrate genotypes built in Python, for the decode and drawing tests."""

from __future__ import annotations

import numpy as np

from dxnn_db import catalog
from dxnn_db.genotype import (
    ActuatorGene,
    Genotype,
    NeuronGene,
    PortGene,
    SensorGene,
    SubstrateGene,
    SynapseGene,
    check_genotype,
)

# DXNN2's mapping and Gauci's boxes mapping (threshold, scale).
MAPPINGS = {"dxnn2": (0.33, 1.0), "gauci": (0.2, 3.0)}


def substrate_genotype(
    inputs: tuple[PortGene, ...],
    outputs: tuple[PortGene, ...],
    densities: tuple[int, ...],
    cpps: tuple[str, ...] = ("cartesian",),
    mapping: str = "dxnn2",
    hidden: int = 3,
    seed: int = 0,
    recurrent: bool = True,
    label: str = "substrate/0",
) -> Genotype:
    """A random CPPN over these CPPs: `hidden` neurons (tanh, sin, gaussian, …) reading every
    CPP's whole vector, one tanh output neuron (the CEP's) reading them, with biases and, when
    `recurrent`, a self-loop on the output (it reads 0 in a decode) and a backward link."""
    rng = np.random.default_rng(seed)
    threshold, scale = MAPPINGS[mapping]
    substrate = SubstrateGene(
        densities=densities,
        inputs=inputs,
        outputs=outputs,
        weight_threshold=threshold,
        weight_scale=scale,
    )
    d = substrate.dimensions
    sensors = tuple(
        SensorGene(number=k, name=name, vector_length=catalog.cpp_vector_length(name, d))
        for k, name in enumerate(cpps, start=1)
    )
    activations = ("tanh", "sin", "gaussian", "sigmoid", "linear", "cos")
    neurons = [
        NeuronGene(
            number=n,
            layer=0.0,
            activation=activations[(n - 1) % len(activations)],
            learning="none",
            generation=0,
            bias=float(rng.uniform(-1, 1)),
        )
        for n in range(1, hidden + 1)
    ]
    out = hidden + 1
    neurons.append(NeuronGene(out, 0.5, "tanh", "none", 0, bias=float(rng.uniform(-0.5, 0.5))))
    synapses = []

    def add(**fields):
        synapses.append(SynapseGene(number=len(synapses) + 1, **fields))

    for n in range(1, hidden + 1):
        for sensor in sensors:
            add(
                to_neuron=n,
                link_type="block",
                from_sensor=sensor.number,
                weights=tuple(float(w) for w in rng.uniform(-2, 2, sensor.vector_length)),
            )
        add(to_neuron=out, link_type="neuron", from_neuron=n, weights=(float(rng.uniform(-2, 2)),))
    first = sensors[0]
    add(to_neuron=out, link_type="single", from_sensor=first.number, sensor_index=0, weights=(0.7,))
    if recurrent:
        add(to_neuron=out, link_type="neuron", from_neuron=out, weights=(0.9,))
        add(to_neuron=1, link_type="neuron", from_neuron=out, weights=(-1.3,))
    genotype = Genotype(
        label=label,
        kind="substrate",
        generation=0,
        sensors=sensors,
        actuators=(ActuatorGene(1, "set_weight", 1, (out,)),),
        neurons=tuple(neurons),
        synapses=tuple(synapses),
        substrate=substrate,
    )
    check_genotype(genotype)
    return genotype


def grid_port(number: int, width: int, height: int, name: str = "field") -> PortGene:
    """A row-major width x height image port (x, the first resolution, varies fastest)."""
    return PortGene(number, name, width * height, (width, height))
