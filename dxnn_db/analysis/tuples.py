"""A genotype printed as the paper's tuples (DXNN, Core and one Neuron tuple per neuron).

Element ids follow the paper's {{Layer, UniqueId}, Type} form, with sensors at layer -1 and
actuators at +1; a bias is an entry {bias, 1} of the neuron's InputList, as in DXNN.

A substrate core (paper §4.1, Fig. 5) adds a Substrate tuple after the Core's, as DXNN2's
substrate record: densities, link form, plasticity, the CEP's weight mapping and the substrate's
ports ({{input|output, Number}, Name, VectorLength, Geometry}). The Core's SensorList and
ActuatorList are then the real sensors and actuators (the ports), and its CPPN's own sensors and
actuators appear as CPPs ({{-1,N},cpp}) and CEPs ({{1,N},cep}), in a CPPList and a CEPList.
"""

from __future__ import annotations

import json

from ..genotype import Genotype, PortGene, SubstrateGene, SynapseGene
from ..models import Mutation


def _number(value: float) -> str:
    return repr(float(value)) if isinstance(value, float) else str(value)


def neuron_id(genotype: Genotype, number: int) -> str:
    try:
        layer = _number(genotype.neuron(number).layer)
    except KeyError:  # a dangling link, edited in behind dxnn_db's back: shown as stored
        layer = "?"
    return f"{{{{{layer},{number}}},neuron}}"


def sensor_id(number: int, kind: str = "sensor") -> str:
    return f"{{{{-1,{number}}},{kind}}}"


def actuator_id(number: int, kind: str = "actuator") -> str:
    return f"{{{{1,{number}}},{kind}}}"


def _kinds(genotype: Genotype) -> tuple[str, str]:
    """What the core's sensor and actuator rows are: a substrate core's are CPPs and CEPs."""
    return ("cpp", "cep") if genotype.substrate is not None else ("sensor", "actuator")


def _source(genotype: Genotype, synapse: SynapseGene) -> str:
    sensor = _kinds(genotype)[0]
    if synapse.link_type == "neuron":
        return neuron_id(genotype, synapse.from_neuron)
    if synapse.link_type == "single":
        return f"{{{sensor_id(synapse.from_sensor, sensor)},single,{synapse.sensor_index}}}"
    if synapse.link_type == "block":
        return f"{{{sensor_id(synapse.from_sensor, sensor)},block}}"
    return "{[" + ",".join(sensor_id(s, sensor) for s in synapse.sensor_list or ()) + "],all}"


def _port(side: str, port: PortGene) -> str:
    geometry = _list(str(r) for r in port.geometry)
    return f"{{{{{side},{port.number}}}, {port.name}, {port.vector_length}, {geometry}}}"


def _substrate_tuple(genotype: Genotype, core_id: int, substrate: SubstrateGene) -> str:
    cpp, cep = _kinds(genotype)
    # The mapping is the CEP's (set_weight, weight_expression, delta_weight, set_abcn …).
    ceps = ",".join(a.name for a in genotype.actuators) or "none"
    mapping = (
        f"{{{ceps}, Threshold: {_number(substrate.weight_threshold)}, "
        f"Scale: {_number(substrate.weight_scale)}, "
        f"Saturation: {_number(substrate.weight_saturation)}}}"
    )
    return (
        f"{{Id: {{{core_id},substrate}}, Densities: {_list(str(d) for d in substrate.densities)}, "
        f"Dimensions: {substrate.dimensions}, LinkForm: {substrate.link_form}, "
        f"Plasticity: {substrate.plasticity}, Mapping: {mapping}, "
        f"InputList: {_list(_port('input', p) for p in substrate.inputs)}, "
        f"OutputList: {_list(_port('output', p) for p in substrate.outputs)}, "
        f"CPPIds: {_list(sensor_id(s.number, cpp) for s in genotype.sensors)}, "
        f"CEPIds: {_list(actuator_id(a.number, cep) for a in genotype.actuators)}}}"
    )


def _list(items) -> str:
    return "[" + ", ".join(items) + "]"


def render(genotype: Genotype, core_id: int, history: list[Mutation]) -> str:
    lines = []
    sensor, actuator = _kinds(genotype)
    element_ids = (
        [sensor_id(s.number, sensor) for s in genotype.sensors]
        + [neuron_id(genotype, n.number) for n in genotype.neurons]
        + [actuator_id(a.number, actuator) for a in genotype.actuators]
    )
    lines.append(
        f"{{Id: {{{genotype.label},dxnn}}, Core_Id: {{{core_id},core}}, "
        f"ElementList: {_list(element_ids)}}}"
    )
    sensor_list = [
        f"{{{sensor_id(s.number, sensor)}, {s.name}, {s.vector_length}}}" for s in genotype.sensors
    ]
    actuator_list = [
        f"{{{actuator_id(a.number, actuator)}, {a.name}, {a.vector_length}, "
        f"{_list(neuron_id(genotype, n) for n in a.inputs)}}}"
        for a in genotype.actuators
    ]
    entries = [
        f"{{{m.operator}, {m.element}, {json.dumps(m.info, sort_keys=True)}}}" for m in history
    ]
    substrate = genotype.substrate
    if substrate is None:
        elements = f"SensorList: {_list(sensor_list)}, ActuatorList: {_list(actuator_list)}"
    else:  # the real sensors and actuators are the substrate's ports
        elements = (
            f"Type: substrate, "
            f"SensorList: {_list(_port('input', p) for p in substrate.inputs)}, "
            f"ActuatorList: {_list(_port('output', p) for p in substrate.outputs)}, "
            f"CPPList: {_list(sensor_list)}, CEPList: {_list(actuator_list)}, "
            f"Substrate_Id: {{{core_id},substrate}}"
        )
    lines.append(
        f"{{Id: {{{core_id},core}}, {elements}, "
        f"ParameterList: {json.dumps(genotype.parameters, sort_keys=True)}, "
        f"SupervisedNeuronIds: {_list(neuron_id(genotype, n.number) for n in genotype.neurons)}, "
        f"Generation: {genotype.generation}, History: {_list(entries)}}}"
    )
    if substrate is not None:
        lines.append(_substrate_tuple(genotype, core_id, substrate))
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
        ] + [
            actuator_id(a.number, actuator) for a in genotype.actuators if neuron.number in a.inputs
        ]
        lines.append(
            f"{{Id: {neuron_id(genotype, neuron.number)}, InputList: {_list(input_list)}, "
            f"OutputList: {_list(outputs)}, ActivationFunction: {neuron.activation}, "
            f"LearningMethod: {neuron.learning}, WeightList: {_list(weight_list)}, "
            f"ParameterList: {_list(_number(p) for p in neuron.parameters)}, "
            f"Generation: {neuron.generation}}}"
        )
    return "\n".join(lines)
