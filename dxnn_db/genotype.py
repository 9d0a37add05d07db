"""The genotype as immutable plain data: what the runtime compiles and what export writes.

Elements are numbered within their core and refer to each other by those numbers, exactly as the
rows do. Nothing here knows about the database (models/convert.py loads and saves these) or the
file format (portable.py); both read the field tables below, so a gene's fields are written once.
`check_genotype` is the one statement of what makes a genotype valid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from . import catalog
from .errors import GenotypeError

LINK_TYPES = ("single", "block", "all", "neuron")
SENSOR_LINK_TYPES = ("single", "block", "all")
CORE_KINDS = catalog.CORE_TYPES


@dataclass(frozen=True)
class SensorGene:
    number: int
    name: str
    vector_length: int
    parameters: dict = field(default_factory=dict, compare=True, hash=False)


@dataclass(frozen=True)
class ActuatorGene:
    number: int
    name: str
    vector_length: int
    inputs: tuple[int, ...]  # neuron numbers, in the order the actuator gathers their outputs
    parameters: dict = field(default_factory=dict, compare=True, hash=False)


@dataclass(frozen=True)
class NeuronGene:
    number: int
    layer: float  # in [0, 1); sensors count as layer -1 and actuators as +1
    activation: str
    learning: str
    generation: int
    bias: float | None = None
    parameters: tuple[float, ...] = ()  # learning parameters (eta, A, B, C, D …)


@dataclass(frozen=True)
class SynapseGene:
    """One entry of a neuron's InputList: a link into `to_neuron` with its weights.

    Exactly one source: `from_neuron` (link_type "neuron"), `from_sensor` ("single": element
    `sensor_index` of that sensor's vector; "block": its whole vector), or `sensor_list` ("all": the
    concatenation of those sensors' vectors, in that order).
    """

    number: int
    to_neuron: int
    link_type: str
    weights: tuple[float, ...]
    from_neuron: int | None = None
    from_sensor: int | None = None
    sensor_list: tuple[int, ...] | None = None
    sensor_index: int | None = None
    modulatory: bool = False

    @property
    def vector_length(self) -> int:
        return len(self.weights)


@dataclass(frozen=True)
class PortGene:
    """A real sensor or actuator of a substrate core: a sheet of neurodes laid out by its
    geometry (resolutions, the first varying fastest; () is `no_geo`, a line of its values)."""

    number: int
    name: str
    vector_length: int
    geometry: tuple[int, ...] = ()

    @property
    def resolutions(self) -> tuple[int, ...]:
        return self.geometry or (self.vector_length,)


@dataclass(frozen=True)
class SubstrateGene:
    """What a substrate core is besides its CPPN (docs/substrate.md): the sheets its real
    sensors and actuators feed and read, the hidden layers between them, and how the CPPN's
    outputs become weights.

    `densities` is DXNN2's list, one entry per coordinate: (depth, 1, hidden resolutions…), its
    length the substrate's dimensions D = max(geometry dimensions of the ports) + 2; depth 0 links
    the input sheet straight to the output sheet (HyperNEAT's layout). A weight is
    sign(o)·(|o| − threshold)/(1 − threshold)·scale for a CPPN output |o| > threshold, else 0,
    then saturated to ±saturation."""

    densities: tuple[int, ...]
    inputs: tuple[PortGene, ...]
    outputs: tuple[PortGene, ...]
    link_form: str = "l2l_feedforward"
    plasticity: str = "none"
    weight_threshold: float = 0.33
    weight_scale: float = 1.0
    weight_saturation: float = 3.1415

    @property
    def depth(self) -> int:
        return self.densities[0]

    @property
    def hidden(self) -> tuple[int, ...]:
        """The resolutions of each hidden layer's plane (DXNN2: densities after the first two)."""
        return self.densities[2:]

    @property
    def dimensions(self) -> int:
        return substrate_dimensions([*self.inputs, *self.outputs])


def substrate_dimensions(ports) -> int:
    """DXNN2's Dimensions: the most geometry dimensions of any port (no_geo counts 1), plus 2 (the
    layer coordinate and the port's depth coordinate)."""
    return max((len(port.geometry) or 1 for port in ports), default=1) + 2


@dataclass(frozen=True)
class Genotype:
    """One agent's core: {Id, SensorList, ActuatorList, ParameterList, neurons, Generation}.

    A substrate core (kind "substrate", `substrate` set) is its CPPN: `sensors` are its CPPs
    and `actuators` its CEPs (catalog.CPPS, catalog.CEPS), so the neurons and synapses are a
    network like any other; the real sensors and actuators are the substrate's ports."""

    label: str  # how errors name the agent, e.g. "xor-1/7"
    kind: str
    generation: int
    sensors: tuple[SensorGene, ...]
    actuators: tuple[ActuatorGene, ...]
    neurons: tuple[NeuronGene, ...]
    synapses: tuple[SynapseGene, ...]
    parameters: dict = field(default_factory=dict, compare=True, hash=False)
    substrate: SubstrateGene | None = None

    @property
    def scape_sensors(self) -> tuple[SensorGene | PortGene, ...]:
        """The sensors the agent reads its scape through, in number order: a neural core's own,
        a substrate core's input ports (its `sensors` are the CPPN's CPPs)."""
        ports = self.sensors if self.substrate is None else self.substrate.inputs
        return tuple(sorted(ports, key=lambda p: p.number))

    @property
    def scape_actuators(self) -> tuple[ActuatorGene | PortGene, ...]:
        """The actuators the agent acts on its scape through, in number order (a substrate core's
        output ports)."""
        ports = self.actuators if self.substrate is None else self.substrate.outputs
        return tuple(sorted(ports, key=lambda p: p.number))

    def neuron(self, number: int) -> NeuronGene:
        for gene in self.neurons:
            if gene.number == number:
                return gene
        raise KeyError(number)

    def sensor(self, number: int) -> SensorGene:
        for gene in self.sensors:
            if gene.number == number:
                return gene
        raise KeyError(number)

    def inputs_of(self, neuron: int) -> tuple[SynapseGene, ...]:
        """The neuron's InputList, in synapse-number order."""
        return tuple(s for s in self.synapses if s.to_neuron == neuron)

    def with_values(
        self,
        synapse_weights: dict[int, list[float]],
        neuron_bias: dict[int, float],
        neuron_parameters: dict[int, list[float]],
    ) -> Genotype:
        """The same genotype with new weights (synapse number -> all its weights), biases and
        learning parameters (neuron number -> …): what tuning writes back."""
        return replace(
            self,
            synapses=tuple(
                replace(s, weights=tuple(synapse_weights[s.number]))
                if s.number in synapse_weights
                else s
                for s in self.synapses
            ),
            neurons=tuple(
                replace(
                    n,
                    bias=neuron_bias.get(n.number, n.bias),
                    parameters=tuple(neuron_parameters.get(n.number, n.parameters)),
                )
                if n.number in neuron_bias or n.number in neuron_parameters
                else n
                for n in self.neurons
            ),
        )


# --- the fields of each gene, for the row and file converters ----------------------------------


@dataclass(frozen=True)
class GeneField:
    """One field of a gene: its attribute (= its column), kind, and key in a genotype file.

    kinds: int, number, str, bool, dict, ints (tuple of int), numbers (tuple of float).
    `link_types`: a synapse field present only for these link types (else None)."""

    attr: str
    kind: str
    key: str = ""
    optional: bool = False  # may be null in a file (None in the gene)
    link_types: tuple[str, ...] | None = None

    @property
    def file_key(self) -> str:
        return self.key or self.attr


SENSOR_FIELDS = (
    GeneField("number", "int"),
    GeneField("name", "str"),
    GeneField("vector_length", "int"),
    GeneField("parameters", "dict", optional=True),
)
# `inputs` is not a column: models/convert.py stores it as actuator_input rows.
ACTUATOR_FIELDS = (
    GeneField("number", "int"),
    GeneField("name", "str"),
    GeneField("vector_length", "int"),
    GeneField("inputs", "ints"),
    GeneField("parameters", "dict", optional=True),
)
NEURON_FIELDS = (
    GeneField("number", "int"),
    GeneField("layer", "number"),
    GeneField("activation", "str"),
    GeneField("learning", "str"),
    GeneField("generation", "int"),
    GeneField("bias", "number", optional=True),
    GeneField("parameters", "numbers"),
)
SYNAPSE_FIELDS = (
    GeneField("number", "int"),
    GeneField("to_neuron", "int", key="to"),
    GeneField("link_type", "str", key="type"),
    GeneField("from_neuron", "int", link_types=("neuron",)),
    GeneField("from_sensor", "int", link_types=("single", "block")),
    GeneField("sensor_index", "int", key="index", link_types=("single",)),
    GeneField("sensor_list", "ints", key="sensors", link_types=("all",)),
    GeneField("weights", "numbers"),
    GeneField("modulatory", "bool", optional=True),
)


PORT_FIELDS = (
    GeneField("number", "int"),
    GeneField("name", "str"),
    GeneField("vector_length", "int"),
    GeneField("geometry", "ints"),
)
SUBSTRATE_FIELDS = (
    GeneField("densities", "ints"),
    GeneField("link_form", "str"),
    GeneField("plasticity", "str"),
    GeneField("weight_threshold", "number"),
    GeneField("weight_scale", "number"),
    GeneField("weight_saturation", "number"),
)


# --- validity ---------------------------------------------------------------------------------


def check_genotype(genotype: Genotype) -> None:
    """Every rule the runtime relies on; a GenotypeError names the first broken one.

    Unique neuron numbers, known activation and learning tags with enough learning parameters,
    links to existing neurons from existing neurons or sensors, a single link's element inside its
    sensor's vector, one weight per value a link's source delivers, actuators gathering existing
    neurons and no more than their vector length."""

    def fail(message: str) -> GenotypeError:
        return GenotypeError(f"agent {genotype.label}: {message}")

    _check_substrate(genotype, fail)

    sensor_length = {sensor.number: sensor.vector_length for sensor in genotype.sensors}
    neurons = {neuron.number: neuron for neuron in genotype.neurons}
    if len(neurons) != len(genotype.neurons):
        raise fail("two neurons share a number")
    for neuron in sorted(genotype.neurons, key=lambda n: (n.layer, n.number)):
        if neuron.activation not in catalog.ACTIVATIONS:
            raise fail(
                f"neuron {neuron.number} has unknown activation function {neuron.activation!r} "
                f"(known: {', '.join(catalog.ACTIVATIONS)})"
            )
        if neuron.learning not in catalog.LEARNING:
            raise fail(
                f"neuron {neuron.number} has unknown learning method {neuron.learning!r} "
                f"(known: {', '.join(catalog.LEARNING)})"
            )
    for synapse in sorted(genotype.synapses, key=lambda s: s.number):
        if synapse.to_neuron not in neurons:
            raise fail(f"synapse {synapse.number}: neuron {synapse.to_neuron} does not exist")
    for neuron in sorted(genotype.neurons, key=lambda n: (n.layer, n.number)):
        for synapse in sorted(genotype.inputs_of(neuron.number), key=lambda s: s.number):
            values = _values_read(synapse, neurons, sensor_length, fail)
            if values != len(synapse.weights):
                raise fail(
                    f"synapse {synapse.number} has {len(synapse.weights)} weights for "
                    f"{values} input values"
                )
    for neuron in sorted(genotype.neurons, key=lambda n: (n.layer, n.number)):
        count = catalog.parameter_count(neuron.learning)
        if len(neuron.parameters) < count:
            raise fail(
                f"neuron {neuron.number} has learning method {neuron.learning!r}, which needs "
                f"{count} parameter(s), but its parameter list has {len(neuron.parameters)}"
            )
    for actuator in sorted(genotype.actuators, key=lambda a: a.number):
        if len(actuator.inputs) > actuator.vector_length:
            raise fail(
                f"actuator {actuator.number} has {len(actuator.inputs)} inputs for a vector of "
                f"{actuator.vector_length}"
            )
        for neuron_number in actuator.inputs:
            if neuron_number not in neurons:
                raise fail(
                    f"actuator {actuator.number} gathers neuron {neuron_number}, "
                    "which does not exist"
                )


def _values_read(synapse: SynapseGene, neurons, sensor_length, fail) -> int:
    """How many values the synapse's source delivers (checking that the source exists)."""
    if synapse.link_type == "neuron":
        if synapse.from_neuron not in neurons:
            raise fail(
                f"synapse {synapse.number} comes from neuron {synapse.from_neuron}, "
                "which does not exist"
            )
        return 1
    if synapse.link_type == "all":
        listed = synapse.sensor_list or ()
    elif synapse.link_type in SENSOR_LINK_TYPES:
        listed = (synapse.from_sensor,)
    else:
        raise fail(f"synapse {synapse.number} has unknown link type {synapse.link_type!r}")
    for sensor in listed:
        if sensor not in sensor_length:
            raise fail(f"synapse {synapse.number} comes from sensor {sensor}, which does not exist")
    if synapse.link_type == "single":
        element = synapse.sensor_index
        if element is None or not 0 <= element < sensor_length[synapse.from_sensor]:
            raise fail(
                f"synapse {synapse.number} reads element {element} of sensor "
                f"{synapse.from_sensor}, outside its vector"
            )
        return 1
    return sum(sensor_length[s] for s in listed)


def _check_substrate(genotype: Genotype, fail) -> None:
    """A substrate core's own rules: a substrate exactly when the kind says so, its ports with
    geometries that hold their values, densities of its dimensions, known link form, plasticity,
    CPPs (of the right length for its dimensions; a link's [I, O, W] only on a plastic substrate),
    exactly one CEP, its plasticity's, and a weight mapping that makes sense."""
    substrate = genotype.substrate
    if genotype.kind != "substrate":
        if substrate is not None:
            raise fail(f"a {genotype.kind} core has no substrate")
        return
    if substrate is None:
        raise fail("a substrate core needs its substrate (densities, ports, weight mapping)")
    if not substrate.inputs or not substrate.outputs:
        raise fail("a substrate needs at least one input port and one output port")
    for side, ports in (("input", substrate.inputs), ("output", substrate.outputs)):
        if len({port.number for port in ports}) != len(ports):
            raise fail(f"two substrate {side} ports share a number")
        for port in ports:
            if port.vector_length < 1 or (
                port.geometry
                and (min(port.geometry) < 1 or math.prod(port.geometry) != port.vector_length)
            ):
                raise fail(
                    f"substrate {side} port {port.name} has geometry {list(port.geometry)} for "
                    f"{port.vector_length} values"
                )
    dimensions = substrate.dimensions
    densities = substrate.densities
    if len(densities) != dimensions or densities[0] < 0 or min(densities[1:]) < 1:
        raise fail(
            f"substrate densities {list(densities)} must be {dimensions} numbers (its dimensions): "
            "depth >= 0, then resolutions >= 1"
        )
    for name, value, known in (
        ("link form", substrate.link_form, catalog.SUBSTRATE_LINK_FORMS),
        ("plasticity", substrate.plasticity, catalog.SUBSTRATE_PLASTICITY),
    ):
        if value not in known:
            raise fail(f"unknown substrate {name} {value!r} (known: {', '.join(known)})")
    if not 0.0 <= substrate.weight_threshold < 1.0:
        raise fail(f"substrate weight threshold {substrate.weight_threshold} is not in [0, 1)")
    for name in ("weight_scale", "weight_saturation"):
        if not getattr(substrate, name) > 0.0:
            raise fail(f"substrate {name.replace('_', ' ')} must be > 0")
    plastic = substrate.plasticity in catalog.PLASTIC_SUBSTRATES
    for sensor in genotype.sensors:
        expected = catalog.cpp_vector_length(sensor.name, dimensions)
        if expected is None:
            raise fail(
                f"sensor {sensor.number} of a substrate core must be a CPP of a "
                f"{dimensions}-dimensional substrate (one of "
                f"{', '.join(c for c in catalog.CPPS if catalog.cpp_vector_length(c, dimensions))}"
                f"), not {sensor.name!r}"
            )
        if sensor.vector_length != expected:
            raise fail(f"CPP {sensor.name} gives {expected} values, not {sensor.vector_length}")
        if sensor.name in catalog.PLASTIC_CPPS and not plastic:
            raise fail(
                f"CPP {sensor.name} (sensor {sensor.number}) reads a link's state, which only a "
                f"plastic substrate ({', '.join(catalog.PLASTIC_SUBSTRATES)}) has, not one of "
                f"plasticity {substrate.plasticity!r}: remove it or make the substrate plastic"
            )
    ceps = catalog.CEPS_OF_PLASTICITY[substrate.plasticity]
    known = ", ".join(f"{name} of {catalog.CEPS[name]}" for name in ceps)
    if len(genotype.actuators) != 1:
        raise fail(
            f"a substrate core has exactly one CEP (one of {', '.join(ceps)} for plasticity "
            f"{substrate.plasticity!r}), not {len(genotype.actuators)}"
        )
    for actuator in genotype.actuators:
        if actuator.name not in ceps or catalog.CEPS[actuator.name] != actuator.vector_length:
            raise fail(
                f"actuator {actuator.number} of a substrate core of plasticity "
                f"{substrate.plasticity!r} must be its CEP ({known}), not "
                f"{actuator.name!r} of {actuator.vector_length}"
            )
