"""Substrate cores built directly as plain data (no population initialisation needed), and a
way to store them as agents of a population: what the row, file, check and view tests share."""

from __future__ import annotations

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
) -> Genotype:
    """A valid substrate core: CPPs feeding neuron 0 (tanh) by block links, neuron 0 into neuron
    1 (tanh), neuron 1 read by the one CEP (set_weight). Densities (depth, 1, hidden…)."""
    dimensions = substrate_dimensions([*inputs, *outputs])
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
    synapses.append(SynapseGene(len(synapses), 1, "neuron", (1.5,), from_neuron=0))
    genotype = Genotype(
        label=label,
        kind="substrate",
        generation=0,
        sensors=sensors,
        actuators=(ActuatorGene(0, "set_weight", 1, (1,)),),
        neurons=(
            NeuronGene(0, 0.0, "tanh", "none", 0, bias=0.25),
            NeuronGene(1, 0.5, "tanh", "none", 0),
        ),
        synapses=tuple(synapses),
        substrate=SubstrateGene(
            densities=(depth, 1, *([hidden] * (dimensions - 2))),
            inputs=inputs,
            outputs=outputs,
            weight_threshold=weight_threshold,
            weight_scale=weight_scale,
        ),
    )
    check_genotype(genotype)
    return genotype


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
