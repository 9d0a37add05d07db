"""A genotype printed as the paper's tuples (DXNN, Core and one Neuron tuple per neuron).

Element ids follow the paper's {{Layer, UniqueId}, Type} form, with sensors at layer -1 and
actuators at +1; a bias is an entry {bias, 1} of the neuron's InputList, as in DXNN.
"""

from __future__ import annotations

import json

from ..genotype import Genotype, SynapseGene
from ..models import Mutation


def _number(value: float) -> str:
    return repr(float(value)) if isinstance(value, float) else str(value)


def neuron_id(genotype: Genotype, number: int) -> str:
    try:
        layer = _number(genotype.neuron(number).layer)
    except KeyError:  # a dangling link, edited in behind dxnn_db's back: shown as stored
        layer = "?"
    return f"{{{{{layer},{number}}},neuron}}"


def sensor_id(number: int) -> str:
    return f"{{{{-1,{number}}},sensor}}"


def actuator_id(number: int) -> str:
    return f"{{{{1,{number}}},actuator}}"


def _source(genotype: Genotype, synapse: SynapseGene) -> str:
    if synapse.link_type == "neuron":
        return neuron_id(genotype, synapse.from_neuron)
    if synapse.link_type == "single":
        return f"{{{sensor_id(synapse.from_sensor)},single,{synapse.sensor_index}}}"
    if synapse.link_type == "block":
        return f"{{{sensor_id(synapse.from_sensor)},block}}"
    return "{[" + ",".join(sensor_id(s) for s in synapse.sensor_list or ()) + "],all}"


def _list(items) -> str:
    return "[" + ", ".join(items) + "]"


def render(genotype: Genotype, core_id: int, history: list[Mutation]) -> str:
    lines = []
    element_ids = (
        [sensor_id(s.number) for s in genotype.sensors]
        + [neuron_id(genotype, n.number) for n in genotype.neurons]
        + [actuator_id(a.number) for a in genotype.actuators]
    )
    lines.append(
        f"{{Id: {{{genotype.label},dxnn}}, Core_Id: {{{core_id},core}}, "
        f"ElementList: {_list(element_ids)}}}"
    )
    sensor_list = [
        f"{{{sensor_id(s.number)}, {s.name}, {s.vector_length}}}" for s in genotype.sensors
    ]
    actuator_list = [
        f"{{{actuator_id(a.number)}, {a.name}, {a.vector_length}, "
        f"{_list(neuron_id(genotype, n) for n in a.inputs)}}}"
        for a in genotype.actuators
    ]
    entries = [
        f"{{{m.operator}, {m.element}, {json.dumps(m.info, sort_keys=True)}}}" for m in history
    ]
    lines.append(
        f"{{Id: {{{core_id},core}}, SensorList: {_list(sensor_list)}, "
        f"ActuatorList: {_list(actuator_list)}, "
        f"ParameterList: {json.dumps(genotype.parameters, sort_keys=True)}, "
        f"SupervisedNeuronIds: {_list(neuron_id(genotype, n.number) for n in genotype.neurons)}, "
        f"Generation: {genotype.generation}, History: {_list(entries)}}}"
    )
    for neuron in sorted(genotype.neurons, key=lambda n: (n.layer, n.number)):
        inputs = genotype.inputs_of(neuron.number)
        input_list = [
            f"{{{_source(genotype, s)}, {s.vector_length}{', modulatory' if s.modulatory else ''}}}"
            for s in inputs
        ]
        weight_list = [_list(_number(w) for w in s.weights) for s in inputs]
        if neuron.bias is not None:
            input_list.append("{bias, 1}")
            weight_list.append(_list([_number(neuron.bias)]))
        outputs = [
            neuron_id(genotype, s.to_neuron)
            for s in genotype.synapses
            if s.link_type == "neuron" and s.from_neuron == neuron.number
        ] + [actuator_id(a.number) for a in genotype.actuators if neuron.number in a.inputs]
        lines.append(
            f"{{Id: {neuron_id(genotype, neuron.number)}, InputList: {_list(input_list)}, "
            f"OutputList: {_list(outputs)}, ActivationFunction: {neuron.activation}, "
            f"LearningMethod: {neuron.learning}, WeightList: {_list(weight_list)}, "
            f"ParameterList: {_list(_number(p) for p in neuron.parameters)}, "
            f"Generation: {neuron.generation}}}"
        )
    return "\n".join(lines)
