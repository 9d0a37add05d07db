"""The genotype as immutable plain data: what the runtime compiles and what export writes.

Elements are numbered within their core and refer to each other by those numbers, exactly as the
rows do. Nothing here knows about the database (models/convert.py loads and saves these) or the
file format (portable.py); both read the field tables below, so a gene's fields are written once.
`check_genotype` is the one statement of what makes a genotype valid.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from . import catalog
from .errors import GenotypeError

LINK_TYPES = ("single", "block", "all", "neuron")
SENSOR_LINK_TYPES = ("single", "block", "all")
CORE_KINDS = ("neural", "substrate")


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
class Genotype:
    """One agent's core: {Id, SensorList, ActuatorList, ParameterList, neurons, Generation}."""

    label: str  # how errors name the agent, e.g. "xor-1/7"
    kind: str
    generation: int
    sensors: tuple[SensorGene, ...]
    actuators: tuple[ActuatorGene, ...]
    neurons: tuple[NeuronGene, ...]
    synapses: tuple[SynapseGene, ...]
    parameters: dict = field(default_factory=dict, compare=True, hash=False)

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


# --- validity ---------------------------------------------------------------------------------


def check_genotype(genotype: Genotype) -> None:
    """Every rule the runtime relies on; a GenotypeError names the first broken one.

    Unique neuron numbers, known activation and learning tags with enough learning parameters,
    links to existing neurons from existing neurons or sensors, a single link's element inside its
    sensor's vector, one weight per value a link's source delivers, actuators gathering existing
    neurons and no more than their vector length."""

    def fail(message: str) -> GenotypeError:
        return GenotypeError(f"agent {genotype.label}: {message}")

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
