"""Initialization (spec §2, §2b): a new population of seed agents, every element at generation 0.

With one connected actuator a seed is one layer of A neurons (A = the actuator's vector length),
each fed by the whole vector of every connected sensor (a block link each): XOR and double pole
start from a single neuron without bias, a Flatland robot from two neurons (specs/flatland.md).
With several actuators it is two fully connected layers: S neurons at layer 0 (neuron i fed by
sensor i) and A1 + … + AK neurons at layer 0.5 feeding the actuators.
"""

from __future__ import annotations

import re
import secrets
from collections.abc import Iterable

import numpy as np

from .. import catalog
from ..config import Config
from ..errors import UserError
from ..genotype import (
    ActuatorGene,
    Genotype,
    NeuronGene,
    PortGene,
    SensorGene,
    SubstrateGene,
    SynapseGene,
    substrate_dimensions,
)
from ..models import Population
from ..models.convert import insert_new_agents
from ..models.populations import add_population, check_population_name, names_starting
from ..mutators.genes import choose, new_learning_parameters, new_modulatory_flag, new_weights
from ..rng import Purpose, generator
from ..sims.registry import ScapeSpec, scape_spec
from ..store import Store


def seed_genotype(
    spec: ScapeSpec, config: Config, rng: np.random.Generator, label: str, generation: int = 0
) -> Genotype:
    """A seed agent's genotype, every element of `generation` (0, or a re-seed's generation); its
    core type drawn from `config.core` (no draw when there is one)."""
    kind = choose(rng, config.core) if len(config.core) > 1 else config.core[0]
    if kind == "substrate":
        return seed_substrate(spec, config, rng, label, generation)
    sensor_ports, actuator_ports = spec.morphology(config.scape)
    sensors = tuple(SensorGene(i, p.name, p.vector_length) for i, p in enumerate(sensor_ports))
    actuators = [(i, p) for i, p in enumerate(actuator_ports)]
    wanted = _seed_sensor_names(spec, config)
    connected_sensors = [s for s in sensors if not wanted or s.name in wanted]
    connected_actuators = [
        (i, p) for i, p in actuators if not config.seed_actuators or p.name in config.seed_actuators
    ]
    if not connected_sensors or not connected_actuators:
        raise UserError("a seed agent needs at least one connected sensor and one actuator")

    def neuron(number: int, layer: float) -> NeuronGene:
        learning = choose(rng, config.learning)
        return NeuronGene(
            number=number,
            layer=layer,
            activation=choose(rng, config.activations),
            learning=learning,
            generation=generation,
            parameters=new_learning_parameters(rng, learning),
        )

    output_count = sum(p.vector_length for _, p in connected_actuators)
    neurons: list[NeuronGene] = []
    links: list[dict] = []  # synapse fields without weights, drawn after all neurons
    # One sensor and one actuator: one layer of the actuator's outputs; otherwise the paper's two
    # layers, a neuron per sensor and then one per actuator output (§4.1), unless DXNN2's one
    # layer fed by every sensor is asked for.
    one_layer = len(connected_sensors) == 1 or config.seed_layers == "dxnn2"
    if len(connected_actuators) == 1 and one_layer:
        neurons = [neuron(i, 0.0) for i in range(output_count)]
        links = [
            dict(
                to_neuron=n.number,
                link_type="block",
                from_sensor=sensor.number,
                length=sensor.vector_length,
            )
            for n in neurons
            for sensor in connected_sensors
        ]
        outputs = [n.number for n in neurons]
    else:
        first = [neuron(i, 0.0) for i in range(len(connected_sensors))]
        second = [neuron(len(first) + i, 0.5) for i in range(output_count)]
        neurons = first + second
        links = [
            dict(
                to_neuron=n.number, link_type="block", from_sensor=s.number, length=s.vector_length
            )
            for n, s in zip(first, connected_sensors, strict=True)
        ]
        links += [
            dict(to_neuron=b.number, link_type="neuron", from_neuron=a.number, length=1)
            for b in second
            for a in first
        ]
        outputs = [n.number for n in second]
    if config.seed_recurrent:  # drawn last: without it, every seed is as before
        links += [dict(to_neuron=n, link_type="neuron", from_neuron=n, length=1) for n in outputs]
    by_number = {n.number: n for n in neurons}
    synapses = []
    for number, link in enumerate(links):
        length = link.pop("length")
        weights = new_weights(rng, length, config)
        modulatory = new_modulatory_flag(rng, by_number[link["to_neuron"]].learning)
        synapses.append(SynapseGene(number=number, weights=weights, modulatory=modulatory, **link))
    actuator_genes = []
    position = 0
    for i, port in actuators:
        inputs: tuple[int, ...] = ()
        if any(i == j for j, _ in connected_actuators):
            inputs = tuple(outputs[position : position + port.vector_length])
            position += port.vector_length
        actuator_genes.append(ActuatorGene(i, port.name, port.vector_length, inputs))
    return Genotype(
        label=label,
        kind="neural",
        generation=generation,
        sensors=sensors,
        actuators=tuple(actuator_genes),
        neurons=tuple(neurons),
        synapses=tuple(synapses),
    )


def _seed_sensor_names(spec: ScapeSpec, config: Config) -> tuple[str, ...]:
    """The sensors seed agents start connected to (empty: all): the configuration's, else the
    scape's own choice for its options."""
    return config.seed_sensors or (spec.seed_sensors(config.scape) if spec.seed_sensors else ())


# The CPP a link-local E output reads (leo_local): exp(-(q - p)^2) per coordinate.
LOCALITY_CPP = "cartesian_gaussed_coord_diffs"


def seed_cep(config: Config) -> str:
    """The one CEP of a seed substrate core: its plasticity's, or for plasticity none the link
    expression's (set_weight without, weight_expression with)."""
    if config.substrate_plasticity != "none":
        (cep,) = catalog.CEPS_OF_PLASTICITY[config.substrate_plasticity]
        return cep
    return "set_weight" if config.substrate_link_expression == "none" else "weight_expression"


def seed_cpps(config: Config) -> tuple[str, ...]:
    """The CPPs a seed CPPN reads, in sensor-number order: a plastic substrate's [I, O, W]
    first (DXNN2 prefixes every CPP with them), then `config.substrate_cpps`, then for leo_local
    the Gaussian coordinate differences its E output reads, unless already among them."""
    cpps = tuple(config.substrate_cpps)
    if config.substrate_plasticity in catalog.PLASTIC_SUBSTRATES:
        cpps = tuple(catalog.PLASTIC_CPPS) + cpps
    if config.substrate_link_expression == "leo_local" and LOCALITY_CPP not in cpps:
        cpps += (LOCALITY_CPP,)
    return cpps


def seed_substrate(
    spec: ScapeSpec, config: Config, rng: np.random.Generator, label: str, generation: int = 0
) -> Genotype:
    """A seed substrate core (DXNN2's construct_Cortex): the substrate's input sheet holds the
    connected sensors, its output sheet every actuator; its CPPN is one layer of output neurons,
    one per element of the CEP's vector (its W, A, B, C, N …), each fed by the whole vector of
    every CPP (a block link each, random weights), except leo_local's E neuron, which reads only
    the Gaussian coordinate differences with fixed weights that make it positive on local links
    (docs/substrate.md)."""
    sensor_ports, actuator_ports = spec.morphology(config.scape)
    wanted = _seed_sensor_names(spec, config)
    inputs = tuple(
        PortGene(i, p.name, p.vector_length, p.geometry)
        for i, p in enumerate(sensor_ports)
        if not wanted or p.name in wanted
    )
    outputs = tuple(
        PortGene(i, p.name, p.vector_length, p.geometry)
        for i, p in enumerate(actuator_ports)
        if not config.seed_actuators or p.name in config.seed_actuators
    )
    if not inputs or not outputs:
        raise UserError("a seed agent needs at least one connected sensor and one actuator")
    dimensions = substrate_dimensions([*inputs, *outputs])
    substrate = SubstrateGene(
        densities=(config.substrate_depth, 1) + (config.substrate_density,) * (dimensions - 2),
        inputs=inputs,
        outputs=outputs,
        link_form=config.substrate_link_form,
        plasticity=config.substrate_plasticity,
        weight_threshold=config.substrate_weight_threshold,
        weight_scale=config.substrate_weight_scale,
    )
    cpps = tuple(
        SensorGene(i, name, catalog.cpp_vector_length(name, dimensions))
        for i, name in enumerate(seed_cpps(config))
    )
    cep = seed_cep(config)
    local = config.substrate_link_expression == "leo_local"
    # The CPPN's neurons do not learn: each weight is one step of it from reset. Activations are
    # drawn first, then the weights neuron by neuron (a set_weight seed draws as it always did).
    neurons = [
        NeuronGene(k, 0.0, choose(rng, config.activations), "none", generation)
        for k in range(catalog.CEPS[cep] - local)
    ]
    synapses = [
        SynapseGene(
            number=len(cpps) * neuron.number + i,
            to_neuron=neuron.number,
            link_type="block",
            weights=new_weights(rng, cpp.vector_length, config),
            from_sensor=cpp.number,
        )
        for neuron in neurons
        for i, cpp in enumerate(cpps)
    ]
    if local:  # E: sum of exp(-dx^2) over the grid axes > D - 2.5, i.e. every grid step small
        gaussed = next(cpp for cpp in cpps if cpp.name == LOCALITY_CPP)
        neurons.append(
            NeuronGene(len(neurons), 0.0, "tanh", "none", generation, bias=0.5 - (dimensions - 2))
        )
        synapses.append(
            SynapseGene(
                number=len(synapses),
                to_neuron=neurons[-1].number,
                link_type="block",
                weights=(0.0, 0.0) + (1.0,) * (dimensions - 2),
                from_sensor=gaussed.number,
            )
        )
    return Genotype(
        label=label,
        kind="substrate",
        generation=generation,
        sensors=cpps,
        actuators=(ActuatorGene(0, cep, catalog.CEPS[cep], tuple(n.number for n in neurons)),),
        neurons=tuple(neurons),
        synapses=tuple(synapses),
        substrate=substrate,
    )


def seed_genotypes(
    spec: ScapeSpec, config: Config, seed: int, name: str, generation: int, serials: Iterable[int]
) -> list[tuple[int, Genotype]]:
    """(serial, genotype) of new seed agents of `generation` in population NAME, each from its
    own stream (the run's seed, the generation, its serial)."""
    return [
        (
            serial,
            seed_genotype(
                spec,
                config,
                generator(seed, generation, serial, Purpose.SEED_AGENT),
                f"{name}/{serial}",
                generation,
            ),
        )
        for serial in serials
    ]


def create_population(session, *, name: str, scape: str, config: Config, seed: int) -> Population:
    """A new population at generation 0, stage "tune", with `population_size` seed agents (of
    each species, serials in species order, for a world scape's co-evolving species)."""
    check_population_name(name)
    if not 0 <= seed < 2**63:
        raise UserError(f"seed must be in 0 … 2**63 - 1, got {seed}")
    spec = scape_spec(scape)
    species = spec.species or (None,)
    size = config.population_size
    population = add_population(
        session,
        name=name,
        scape=scape,
        config=config.to_dict(),
        seed=seed,
        next_serial=size * len(species),
    )
    seeds = seed_genotypes(spec, config, seed, name, 0, range(size * len(species)))
    insert_new_agents(
        session,
        population.id,
        0,
        [(serial, species[serial // size], genotype) for serial, genotype in seeds],
    )
    return population


def next_free_name(session, scape: str) -> str:
    """SCAPE-N with the smallest N not yet taken."""
    prefix = re.sub(r"[^A-Za-z0-9_.:+-]", "_", scape)
    taken = names_starting(session, f"{prefix}-")
    n = 1
    while f"{prefix}-{n}" in taken:
        n += 1
    return f"{prefix}-{n}"


def new_seed(seed: int | None) -> int:
    """The given seed, else a random one (stored with the population, so the run is repeatable)."""
    return secrets.randbits(32) if seed is None else seed


def new_population(
    store: Store, scape: str, config: Config, *, name: str | None = None, seed: int | None = None
) -> tuple[str, int]:
    """Create a population in its own transaction (the one path of `dxnn run`, `dxnn init` and
    `dxnn_db.evolve`); returns its (name, seed)."""
    with store.transaction() as session:
        name = next_free_name(session, scape) if name is None else name  # "" is refused
        population = create_population(
            session, name=name, scape=scape, config=config, seed=new_seed(seed)
        )
        return population.name, population.seed
