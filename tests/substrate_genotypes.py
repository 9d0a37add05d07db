"""Substrate cores built directly as plain data (no population initialisation needed), and a
way to store them as agents of a population: what the row, file, check and view tests share."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from genotype_strategies import genotypes
from hypothesis import strategies as st

from dxnn_db import catalog
from dxnn_db.config import resolve
from dxnn_db.evolution.initialize import create_population
from dxnn_db.genotype import (
    ActuatorGene,
    Genotype,
    NeuronGene,
    PortGene,
    SensorGene,
    SubstrateGene,
    SynapseGene,
    check_genotype,
    substrate_dimensions,
)
from dxnn_db.models.convert import insert_new_agents


def substrate_genotype(
    label: str = "sub/1",
    *,
    inputs: tuple[PortGene, ...] = (PortGene(0, "xor_input", 2),),
    outputs: tuple[PortGene, ...] = (PortGene(0, "xor_output", 1),),
    depth: int = 1,
    hidden: int = 3,
    cpps: tuple[str, ...] = ("cartesian",),
    weight_threshold: float = 0.33,
    weight_scale: float = 1.0,
    link_form: str = "l2l_feedforward",
    plasticity: str = "none",
    cep: str | None = None,
) -> Genotype:
    """A valid substrate core of any link form and plasticity: its CPPs (a plastic one's `iow`
    first) feed neuron 0 (tanh) by block links; output neuron k (tanh, 1 … the CEP's vector
    length) reads neuron 0 with weight 1.5·k; the CEP (its plasticity's first unless given)
    gathers them. Densities (depth, 1, hidden…)."""
    dimensions = substrate_dimensions([*inputs, *outputs])
    if plasticity in catalog.PLASTIC_SUBSTRATES:
        cpps = (*catalog.PLASTIC_CPPS, *cpps)
    cep = cep or catalog.CEPS_OF_PLASTICITY[plasticity][0]
    width = catalog.CEPS[cep]
    sensors = tuple(
        SensorGene(number, name, catalog.cpp_vector_length(name, dimensions))
        for number, name in enumerate(cpps)
    )
    synapses = [
        SynapseGene(
            number,
            0,
            "block",
            tuple(0.1 * (i + 1) * (-1) ** i for i in range(sensor.vector_length)),
            from_sensor=sensor.number,
        )
        for number, sensor in enumerate(sensors)
    ]
    for k in range(1, width + 1):
        synapses.append(SynapseGene(len(synapses), k, "neuron", (1.5 * k,), from_neuron=0))
    genotype = Genotype(
        label=label,
        kind="substrate",
        generation=0,
        sensors=sensors,
        actuators=(ActuatorGene(0, cep, width, tuple(range(1, width + 1))),),
        neurons=(
            NeuronGene(0, 0.0, "tanh", "none", 0, bias=0.25),
            *(NeuronGene(k, 0.5, "tanh", "none", 0) for k in range(1, width + 1)),
        ),
        synapses=tuple(synapses),
        substrate=SubstrateGene(
            densities=(depth, 1, *([hidden] * (dimensions - 2))),
            inputs=inputs,
            outputs=outputs,
            link_form=link_form,
            plasticity=plasticity,
            weight_threshold=weight_threshold,
            weight_scale=weight_scale,
        ),
    )
    check_genotype(genotype)
    return genotype


# One core of each new mode (issue 26), for the row, file and check tests.
MODE_SUBSTRATES = {
    "jordan_recurrent, iterative": dict(link_form="jordan_recurrent", plasticity="iterative"),
    "neuronself_recurrent, abcn": dict(link_form="neuronself_recurrent", plasticity="abcn"),
    "leo": dict(cep="weight_expression", cpps=("cartesian", "cartesian_gaussed_coord_diffs")),
}


def image_substrate(label: str = "img/1", resolution: int = 11) -> Genotype:
    """HyperNEAT's boxes layout: an N×N input sheet straight to an N×N output sheet (depth 0)."""
    size, grid = resolution * resolution, (resolution, resolution)
    return substrate_genotype(
        label,
        inputs=(PortGene(0, "field", size, grid),),
        outputs=(PortGene(0, "guess", size, grid),),
        depth=0,
        cpps=("cartesian", "cartesian_distance"),
        weight_threshold=0.2,
        weight_scale=3.0,
    )


def xor_population(session, name: str = "xor-1", size: int = 2):
    """A neural xor population of `size` seed agents (serials 0 …)."""
    config = resolve("xor", sets=[f"population_size={size}"])
    return create_population(session, name=name, scape="xor", config=config, seed=1)


def add_agents(session, population, genotypes, first_serial: int = 100) -> list[tuple[int, int]]:
    """Store `genotypes` as new parentless agents of `population`; their (agent id, core id)."""
    return insert_new_agents(
        session,
        population.id,
        0,
        [(first_serial + i, None, g) for i, g in enumerate(genotypes)],
    )


@st.composite
def substrate_genotypes(draw, max_neurons: int = 5):
    """A random valid substrate core: ports of random geometries, densities of their
    dimensions, any link form, plasticity and mapping, random CPPs (iow only when plastic), the
    one CEP (one of its plasticity's), and a random CPPN over them."""

    def ports(prefix: str):
        made = []
        for number in range(draw(st.integers(1, 2))):
            geometry = tuple(draw(st.lists(st.integers(1, 4), max_size=3)))
            length = math.prod(geometry) if geometry else draw(st.integers(1, 5))
            made.append(PortGene(number, f"{prefix}{number}", length, geometry))
        return tuple(made)

    inputs, outputs = ports("in"), ports("out")
    dimensions = substrate_dimensions([*inputs, *outputs])
    plasticity = draw(st.sampled_from(catalog.SUBSTRATE_PLASTICITY))
    plastic = plasticity in catalog.PLASTIC_SUBSTRATES
    cpps = [
        c
        for c in catalog.CPPS
        if catalog.cpp_vector_length(c, dimensions) and (plastic or c not in catalog.PLASTIC_CPPS)
    ]
    chosen = draw(st.lists(st.sampled_from(cpps), min_size=1, max_size=3))
    cep = draw(st.sampled_from(catalog.CEPS_OF_PLASTICITY[plasticity]))
    network = draw(
        genotypes(
            sensors=[(c, catalog.cpp_vector_length(c, dimensions)) for c in chosen],
            actuators=[(cep, catalog.CEPS[cep])],
            max_neurons=max_neurons,
        )
    )
    depth = draw(st.integers(0, 3))
    substrate = SubstrateGene(
        densities=(depth, 1, *(draw(st.integers(1, 6)) for _ in range(dimensions - 2))),
        inputs=inputs,
        outputs=outputs,
        link_form=draw(st.sampled_from(catalog.SUBSTRATE_LINK_FORMS)),
        plasticity=plasticity,
        weight_threshold=draw(st.floats(0.0, 0.99)),
        weight_scale=draw(st.floats(0.01, 10.0)),
        weight_saturation=draw(st.floats(0.01, 10.0)),
    )
    genotype = dataclasses.replace(network, kind="substrate", substrate=substrate)
    check_genotype(genotype)
    return genotype


# --- a random CPPN with biases and recurrent links, for the decode and drawing tests ----------

# DXNN2's mapping and Gauci's boxes mapping (threshold, scale).
MAPPINGS = {"dxnn2": (0.33, 1.0), "gauci": (0.2, 3.0)}


def random_cppn_substrate(
    inputs: tuple[PortGene, ...],
    outputs: tuple[PortGene, ...],
    densities: tuple[int, ...],
    cpps: tuple[str, ...] = ("cartesian",),
    mapping: str = "dxnn2",
    hidden: int = 3,
    seed: int = 0,
    recurrent: bool = True,
    label: str = "substrate/0",
    link_form: str = "l2l_feedforward",
    plasticity: str = "none",
    cep: str = "set_weight",
) -> Genotype:
    """A random CPPN over these CPPs: `hidden` neurons (tanh, sin, gaussian, …) reading every
    CPP's whole vector, one tanh output neuron per element of the CEP's vector reading them,
    with biases and, when `recurrent`, a self-loop on the first output (it reads 0 in a query)
    and a backward link."""
    rng = np.random.default_rng(seed)
    threshold, scale = MAPPINGS[mapping]
    substrate = SubstrateGene(
        densities=densities,
        inputs=inputs,
        outputs=outputs,
        link_form=link_form,
        plasticity=plasticity,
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
    outs = list(range(out, out + catalog.CEPS[cep]))
    neurons += [
        NeuronGene(n, 0.5, "tanh", "none", 0, bias=float(rng.uniform(-0.5, 0.5))) for n in outs
    ]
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
        for o in outs:
            weight = float(rng.uniform(-2, 2))
            add(to_neuron=o, link_type="neuron", from_neuron=n, weights=(weight,))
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
        actuators=(ActuatorGene(1, cep, len(outs), tuple(outs)),),
        neurons=tuple(neurons),
        synapses=tuple(synapses),
        substrate=substrate,
    )
    check_genotype(genotype)
    return genotype


def grid_port(number: int, width: int, height: int, name: str = "field") -> PortGene:
    """A row-major width x height image port (x, the first resolution, varies fastest)."""
    return PortGene(number, name, width * height, (width, height))
