"""Hypothesis strategies for random genotypes: every link type, recurrence, plasticity, biases."""

from __future__ import annotations

from hypothesis import strategies as st

from dxnn_db.catalog import ACTIVATIONS, LEARNING, parameter_count
from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene

LAYERS = (0.0, 0.25, 0.5, 0.5, 0.75, 0.9)


def weight(limit: float = 3.0):
    return st.floats(-limit, limit, allow_nan=False, allow_infinity=False)


@st.composite
def genotypes(
    draw,
    *,
    sensors=None,
    actuators=None,
    max_neurons: int = 6,
    activations=ACTIVATIONS,
    learning=LEARNING,
    weight_limit: float = 3.0,
):
    """A valid genotype. `sensors`/`actuators` fix the ports as [(name, length)] when given."""
    if sensors is None:
        sensors = [(f"s{i}", draw(st.integers(1, 3))) for i in range(draw(st.integers(1, 3)))]
    if actuators is None:
        actuators = [(f"a{i}", draw(st.integers(1, 2))) for i in range(draw(st.integers(1, 2)))]
    sensor_genes = tuple(SensorGene(i, name, length) for i, (name, length) in enumerate(sensors))
    numbers = sorted(
        draw(st.lists(st.integers(0, 30), min_size=1, max_size=max_neurons, unique=True))
    )
    neurons = []
    for number in numbers:
        lm = draw(st.sampled_from(learning))
        neurons.append(
            NeuronGene(
                number=number,
                layer=draw(st.sampled_from(LAYERS) | st.floats(0, 0.999)),
                activation=draw(st.sampled_from(activations)),
                learning=lm,
                generation=draw(st.integers(0, 6)),
                bias=draw(st.none() | weight(weight_limit)),
                parameters=tuple(draw(weight(1.0)) for _ in range(parameter_count(lm))),
            )
        )
    synapses = []
    for neuron in neurons:
        for _ in range(draw(st.integers(0, 4))):
            kind = draw(st.sampled_from(("neuron", "neuron", "single", "block", "all")))
            fields: dict = {}
            if kind == "neuron":
                fields["from_neuron"] = draw(st.sampled_from(numbers))
                length = 1
            elif kind == "all":
                listed = draw(
                    st.lists(st.sampled_from(range(len(sensor_genes))), min_size=1, unique=True)
                )
                fields["sensor_list"] = tuple(listed)
                length = sum(sensor_genes[s].vector_length for s in listed)
            else:
                sensor = draw(st.sampled_from(sensor_genes))
                fields["from_sensor"] = sensor.number
                if kind == "single":
                    fields["sensor_index"] = draw(st.integers(0, sensor.vector_length - 1))
                    length = 1
                else:
                    length = sensor.vector_length
            synapses.append(
                SynapseGene(
                    number=len(synapses),
                    to_neuron=neuron.number,
                    link_type=kind,
                    weights=tuple(draw(weight(weight_limit)) for _ in range(length)),
                    modulatory=neuron.learning == "neuromodulation" and draw(st.booleans()),
                    **fields,
                )
            )
    actuator_genes = []
    for i, (name, length) in enumerate(actuators):
        inputs = draw(st.lists(st.sampled_from(numbers), max_size=length, unique=True))
        actuator_genes.append(ActuatorGene(i, name, length, tuple(inputs)))
    return Genotype(
        label="random/0",
        kind="neural",
        generation=draw(st.integers(0, 6)),
        sensors=sensor_genes,
        actuators=tuple(actuator_genes),
        neurons=tuple(neurons),
        synapses=tuple(synapses),
    )
