"""The mutation context: an operator's view of one core and the edits it makes to it.

An operator reads the core as plain data (`genome`, so its random choices are made over a
deterministic order) and changes it only through the context's edit methods: each records its
INSERT / UPDATE / DELETE (a prepared statement and its parameters) and applies the same edit to the
context's genome, so nothing is read back (tests check the rows and the genome agree). The phase
executes the recorded edits in the caller's transaction. An operator that cannot apply raises
`NothingToDo`; one that applied returns `Applied`, its History entry.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
from sqlalchemy import bindparam, update

from ..config import Config
from ..genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from ..models import Actuator, ActuatorInput, Neuron, Sensor, Synapse
from ..store import pipelined_insert
from .genes import choose, new_learning_parameters, new_modulatory_flag, new_weights

SENSOR_LAYER, ACTUATOR_LAYER = -1.0, 1.0
_NEURON, _SYNAPSE, _INPUT = Neuron.__table__, Synapse.__table__, ActuatorInput.__table__
_SENSOR, _ACTUATOR = Sensor.__table__, Actuator.__table__
# The edits, prepared once: building a statement costs several times executing it; the INSERTs
# return nothing, so that the edits can go in a pipeline (store.pipelined).
_INSERT_NEURON = pipelined_insert(_NEURON).values(
    core_id=bindparam("core"),
    **{c: bindparam(c) for c in ("number", "layer", "activation", "learning", "generation")},
    bias=bindparam("bias"),
    parameters=bindparam("parameters"),
)
_INSERT_SYNAPSE = pipelined_insert(_SYNAPSE).values(
    core_id=bindparam("core"),
    **{
        c: bindparam(c)
        for c in (
            "number",
            "to_neuron",
            "link_type",
            "from_neuron",
            "from_sensor",
            "sensor_list",
            "sensor_index",
            "vector_length",
            "weights",
            "modulatory",
        )
    },
)
_DELETE_SYNAPSE = _SYNAPSE.delete().where(
    _SYNAPSE.c.core_id == bindparam("core"), _SYNAPSE.c.number == bindparam("n")
)
_SET_NEURON = (
    update(_NEURON)
    .where(_NEURON.c.core_id == bindparam("core"), _NEURON.c.number == bindparam("n"))
    .values(
        **{c: bindparam(c) for c in ("activation", "learning", "parameters", "bias", "generation")}
    )
)
_SET_WEIGHTS = (
    update(_SYNAPSE)
    .where(_SYNAPSE.c.core_id == bindparam("core"), _SYNAPSE.c.number == bindparam("n"))
    .values(weights=bindparam("weights"))
)
_CLEAR_MODULATORY = (
    update(_SYNAPSE)
    .where(_SYNAPSE.c.core_id == bindparam("core"), _SYNAPSE.c.to_neuron == bindparam("n"))
    .values(modulatory=False)
)
_INSERT_INPUT = pipelined_insert(_INPUT).values(
    core_id=bindparam("core"),
    actuator_number=bindparam("a"),
    position=bindparam("at"),
    neuron_number=bindparam("neuron"),
)
_SET_INPUT = (
    update(_INPUT)
    .where(
        _INPUT.c.core_id == bindparam("core"),
        _INPUT.c.actuator_number == bindparam("a"),
        _INPUT.c.position == bindparam("at"),
    )
    .values(neuron_number=bindparam("neuron"))
)
# A new sensor or actuator of the core's list: only add_cpp and add_cep make them (a substrate
# core's CPPs and CEPs are its sensors and actuators).
_INSERT_SENSOR, _INSERT_ACTUATOR = (
    pipelined_insert(table).values(
        core_id=bindparam("core"),
        **{c: bindparam(c) for c in ("number", "name", "vector_length", "parameters")},
    )
    for table in (_SENSOR, _ACTUATOR)
)
_TOUCH = (
    update(_NEURON)
    .where(_NEURON.c.core_id == bindparam("core"), _NEURON.c.number == bindparam("n"))
    .values(generation=bindparam("g"))
)


class NothingToDo(Exception):
    """The operator found nothing to apply to; the phase drops the edits it recorded."""


@dataclass(frozen=True)
class Applied:
    """What a successful operator did: its History entry {operator, element, info}."""

    element: str
    info: dict[str, Any] = field(default_factory=dict)


Edit = tuple[Any, dict[str, Any]]  # a prepared statement and its parameters


@dataclass
class MutationContext:
    core_id: int
    generation: int  # the core's new generation
    config: Config
    rng: np.random.Generator
    genome: Genotype  # the core as it stands: every edit below changes the rows and this alike
    edits: list[Edit] = field(default_factory=list)  # the SQL of those edits, in order

    # --- reading -------------------------------------------------------------------------------

    def layer(self, genome: Genotype, end: tuple[str, int]) -> float:
        kind, number = end
        if kind == "sensor":
            return SENSOR_LAYER
        if kind == "actuator":
            return ACTUATOR_LAYER
        return genome.neuron(number).layer

    # --- writing -------------------------------------------------------------------------------

    def _execute(self, statement, parameters: dict) -> None:
        self.edits.append((statement, {"core": self.core_id, **parameters}))

    def new_neuron(self, layer: float) -> tuple[int, str]:
        """Insert a neuron (random AF and LM, no bias) in `layer`; returns (number, LM)."""
        number = max(n.number for n in self.genome.neurons) + 1
        learning = choose(self.rng, self.config.learning)
        gene = NeuronGene(
            number=number,
            layer=layer,
            activation=choose(self.rng, self.config.activations),
            learning=learning,
            generation=self.generation,
            bias=None,
            parameters=new_learning_parameters(self.rng, learning),
        )
        self._execute(_INSERT_NEURON, {**asdict(gene), "parameters": list(gene.parameters)})
        self.genome = replace(self.genome, neurons=(*self.genome.neurons, gene))
        return number, learning

    def new_synapse(
        self,
        to_neuron: int,
        target_learning: str,
        link_type: str,
        weights: tuple[float, ...] | None = None,
        modulatory: bool | None = None,
        **source: Any,
    ) -> int:
        """Insert a synapse; random weights and modulatory flag unless given. Returns its number."""
        length = source.pop("length", 1)
        number = max((s.number for s in self.genome.synapses), default=-1) + 1
        if weights is None:
            weights = new_weights(self.rng, length, self.config)
        if modulatory is None:
            modulatory = new_modulatory_flag(self.rng, target_learning)
        listed = source.get("sensor_list")
        gene = SynapseGene(
            number=number,
            to_neuron=to_neuron,
            link_type=link_type,
            weights=tuple(weights),
            from_neuron=source.get("from_neuron"),
            from_sensor=source.get("from_sensor"),
            sensor_list=None if listed is None else tuple(listed),
            sensor_index=source.get("sensor_index"),
            modulatory=modulatory,
        )
        row = asdict(gene)
        row.update(
            weights=list(gene.weights),
            sensor_list=None if listed is None else list(listed),
            vector_length=len(gene.weights),
        )
        self._execute(_INSERT_SYNAPSE, row)
        self.genome = replace(self.genome, synapses=(*self.genome.synapses, gene))
        return number

    def delete_synapse(self, number: int) -> None:
        self._execute(_DELETE_SYNAPSE, {"n": number})
        self.genome = replace(
            self.genome, synapses=tuple(s for s in self.genome.synapses if s.number != number)
        )

    def update_neuron(self, number: int, **values: Any) -> None:
        """Change fields of one neuron (activation, learning, parameters, bias, generation)."""
        self._replace_neurons({number}, **values)
        gene = self.genome.neuron(number)
        self._execute(
            _SET_NEURON,
            {
                "n": number,
                "activation": gene.activation,
                "learning": gene.learning,
                "parameters": list(gene.parameters),
                "bias": gene.bias,
                "generation": gene.generation,
            },
        )

    def update_weights(self, number: int, weights: tuple[float, ...]) -> None:
        """New weights for one synapse (as many as it has)."""
        self._execute(_SET_WEIGHTS, {"n": number, "weights": list(weights)})
        self.genome = replace(
            self.genome,
            synapses=tuple(
                replace(s, weights=tuple(weights)) if s.number == number else s
                for s in self.genome.synapses
            ),
        )

    def clear_modulatory(self, to_neuron: int) -> None:
        """Every synapse into `to_neuron` becomes ordinary."""
        self._execute(_CLEAR_MODULATORY, {"n": to_neuron})
        self.genome = replace(
            self.genome,
            synapses=tuple(
                replace(s, modulatory=False) if s.to_neuron == to_neuron else s
                for s in self.genome.synapses
            ),
        )

    def new_sensor(self, name: str, vector_length: int) -> int:
        """Insert a sensor (no link reads it yet) at the end of the core's list; its number."""
        number = max((s.number for s in self.genome.sensors), default=-1) + 1
        gene = SensorGene(number=number, name=name, vector_length=vector_length)
        self._execute(_INSERT_SENSOR, asdict(gene))
        self.genome = replace(self.genome, sensors=(*self.genome.sensors, gene))
        return number

    def new_actuator(self, name: str, vector_length: int) -> int:
        """Insert an actuator with no input at the end of the core's list; its number."""
        number = max((a.number for a in self.genome.actuators), default=-1) + 1
        gene = ActuatorGene(number=number, name=name, vector_length=vector_length, inputs=())
        row = asdict(gene)
        del row["inputs"]  # actuator_input rows, one per input
        self._execute(_INSERT_ACTUATOR, row)
        self.genome = replace(self.genome, actuators=(*self.genome.actuators, gene))
        return number

    def new_actuator_input(self, actuator: int, neuron: int) -> int:
        """`neuron` joins the actuator's fan-in at its end; returns the position."""
        position = len(next(a for a in self.genome.actuators if a.number == actuator).inputs)
        self._execute(_INSERT_INPUT, {"a": actuator, "at": position, "neuron": neuron})
        self._replace_inputs(actuator, lambda inputs: (*inputs, neuron))
        return position

    def replace_actuator_input(self, actuator: int, position: int, neuron: int) -> None:
        self._execute(_SET_INPUT, {"a": actuator, "at": position, "neuron": neuron})
        self._replace_inputs(
            actuator, lambda inputs: (*inputs[:position], neuron, *inputs[position + 1 :])
        )

    def touch(self, *neurons: int | None) -> None:
        """The neurons an operator created or touched take the core's new generation."""
        numbers = sorted({n for n in neurons if n is not None})
        for number in numbers:
            self._execute(_TOUCH, {"n": number, "g": self.generation})
        self._replace_neurons(set(numbers), generation=self.generation)

    def _replace_neurons(self, numbers: set[int], **values: Any) -> None:
        self.genome = replace(
            self.genome,
            neurons=tuple(
                replace(n, **values) if n.number in numbers else n for n in self.genome.neurons
            ),
        )

    def _replace_inputs(self, actuator: int, change) -> None:
        self.genome = replace(
            self.genome,
            actuators=tuple(
                replace(a, inputs=tuple(change(a.inputs))) if a.number == actuator else a
                for a in self.genome.actuators
            ),
        )

    def sensor_link(self, genome: Genotype, sensor: int, used: list[int]) -> dict[str, Any]:
        """Fields of a new link from `sensor`: single, block or all, drawn uniformly (spec §1).
        An `all` link reads the sensors `used` (sorted) — the list is stored with the link."""
        link_type = choose(self.rng, ("single", "block", "all"))
        length = genome.sensor(sensor).vector_length
        if link_type == "single":
            index = int(self.rng.integers(length))
            return dict(link_type="single", from_sensor=sensor, sensor_index=index, length=1)
        if link_type == "block":
            return dict(link_type="block", from_sensor=sensor, length=length)
        listed = sorted(set(used) | {sensor})
        total = sum(genome.sensor(s).vector_length for s in listed)
        return dict(link_type="all", sensor_list=listed, length=total)
