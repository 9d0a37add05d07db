"""Genotype rows <-> plain data: `load_genotype` (the runtime's input) and `insert_genotype`.

Loading is one SELECT per element table; inserting is one executemany per table. The columns are
the genes' fields (genotype.py's field tables).
"""

from __future__ import annotations

from collections import defaultdict

from sqlalchemy import bindparam, insert, select
from sqlalchemy.orm import Session

from ..errors import GenotypeError
from ..genotype import (
    ACTUATOR_FIELDS,
    NEURON_FIELDS,
    SENSOR_FIELDS,
    SYNAPSE_FIELDS,
    ActuatorGene,
    Genotype,
    NeuronGene,
    SensorGene,
    SynapseGene,
)
from .genome import Actuator, ActuatorInput, Core, Neuron, Sensor, Synapse
from .population import Agent, Population


def agent_label(session: Session, agent_id: int) -> str:
    row = session.execute(
        select(Population.name, Agent.serial)
        .join(Agent, Agent.population_id == Population.id)
        .where(Agent.id == agent_id)
    ).one_or_none()
    return f"{row.name}/{row.serial}" if row else f"agent#{agent_id}"


_KIND_TO_PYTHON = {
    "int": int,
    "number": float,
    "str": str,
    "bool": bool,
    "dict": lambda value: dict(value or {}),
    "ints": lambda value: tuple(int(v) for v in value),
    "numbers": lambda value: tuple(float(v) for v in value or ()),
}
# The gene classes, their element tables and field tables (genotype.py); actuator inputs are rows
# of actuator_input, not a column.
_ELEMENTS = (
    (SensorGene, Sensor, SENSOR_FIELDS),
    (ActuatorGene, Actuator, tuple(f for f in ACTUATOR_FIELDS if f.attr != "inputs")),
    (NeuronGene, Neuron, NEURON_FIELDS),
    (SynapseGene, Synapse, SYNAPSE_FIELDS),
)


def _reader(gene_class, fields):
    """row -> gene: each column converted by its field's kind. A NULL number stays None (a bias,
    a source of another link type); a NULL flag, table or list reads as False, {} or ()."""
    convert = [
        (f.attr, _KIND_TO_PYTHON[f.kind], f.kind in ("int", "number", "ints")) for f in fields
    ]

    def read(row, **extra):
        values = {
            attr: None if value is None and keeps_null else to_python(value)
            for (attr, to_python, keeps_null), value in zip(convert, row, strict=True)
        }
        return gene_class(**values, **extra)

    return read


def _column(value):
    return list(value) if isinstance(value, tuple) else value


def _select(table, fields, order: tuple[str, ...] = ("number",)):
    """A prepared SELECT of one core's rows (built once: building statements is the slow part)."""
    t = table.__table__
    return (
        select(*(t.c[f.attr] for f in fields))
        .where(t.c.core_id == bindparam("core_id"))
        .order_by(*(t.c[name] for name in order))
    )


_CORE = select(
    Core.__table__.c.id,
    Core.__table__.c.kind,
    Core.__table__.c.generation,
    Core.__table__.c.parameters,
).where(Core.__table__.c.agent_id == bindparam("agent"))
_INPUTS = (
    select(ActuatorInput.__table__.c.actuator_number, ActuatorInput.__table__.c.neuron_number)
    .where(ActuatorInput.__table__.c.core_id == bindparam("core_id"))
    .order_by(ActuatorInput.__table__.c.actuator_number, ActuatorInput.__table__.c.position)
)
_LOADERS = {
    gene_class: (_select(table, fields), _reader(gene_class, fields))
    for gene_class, table, fields in _ELEMENTS
}


def core_of(session: Session, agent_id: int):
    """The agent's core row (id, kind, generation, parameters)."""
    core = session.connection().execute(_CORE, {"agent": agent_id}).one_or_none()
    if core is None:
        raise GenotypeError(
            f"agent {agent_label(session, agent_id)} has no genotype (it was deleted)"
        )
    return core


def load_genotype(session: Session, agent_id: int, label: str | None = None) -> Genotype:
    """The agent's genotype as immutable plain data."""
    core = core_of(session, agent_id)
    connection = session.connection()
    where = {"core_id": core.id}
    inputs: dict[int, list[int]] = defaultdict(list)
    for actuator_number, neuron_number in connection.execute(_INPUTS, where):
        inputs[actuator_number].append(neuron_number)

    def genes(gene_class):
        statement, read = _LOADERS[gene_class]
        return tuple(read(row) for row in connection.execute(statement, where))

    actuators, read_actuator = _LOADERS[ActuatorGene]

    return Genotype(
        label=label or agent_label(session, agent_id),
        kind=core.kind,
        generation=core.generation,
        parameters=dict(core.parameters or {}),
        sensors=genes(SensorGene),
        actuators=tuple(
            read_actuator(row, inputs=tuple(inputs.get(row.number, ())))
            for row in connection.execute(actuators, where)
        ),
        neurons=genes(NeuronGene),
        synapses=genes(SynapseGene),
    )


def insert_genotype(session: Session, agent_id: int, genotype: Genotype) -> int:
    """Write `genotype` as the agent's core and elements; returns the core id."""
    core_id = session.execute(
        insert(Core)
        .values(
            agent_id=agent_id,
            kind=genotype.kind,
            generation=genotype.generation,
            parameters=genotype.parameters,
        )
        .returning(Core.id)
    ).scalar_one()
    elements = {
        SensorGene: genotype.sensors,
        ActuatorGene: genotype.actuators,
        NeuronGene: genotype.neurons,
        SynapseGene: genotype.synapses,
    }
    for gene_class, table, fields in _ELEMENTS:  # in foreign-key order
        rows = [
            {"core_id": core_id, **{f.attr: _column(getattr(gene, f.attr)) for f in fields}}
            for gene in elements[gene_class]
        ]
        if table is Synapse:
            for row in rows:
                row["vector_length"] = len(row["weights"])
        if rows:
            session.execute(insert(table), rows)
    inputs = [
        dict(core_id=core_id, actuator_number=a.number, position=position, neuron_number=neuron)
        for a in genotype.actuators
        for position, neuron in enumerate(a.inputs)
    ]
    if inputs:
        session.execute(insert(ActuatorInput), inputs)
    session.execute(
        Agent.__table__.update()
        .where(Agent.id == agent_id)
        .values(neuron_count=len(genotype.neurons), fingerprint=fingerprint_of(genotype))
    )
    return core_id


def fingerprint_of(genotype: Genotype) -> str:
    """Spec §7: agents are topologically the same when they have the same number of input
    connections (links from sensors), output connections (actuator fan-in), neurons, and the same
    set of activation functions."""
    sensor_links = sum(1 for s in genotype.synapses if s.link_type != "neuron")
    outputs = sum(len(a.inputs) for a in genotype.actuators)
    functions = ",".join(sorted({n.activation for n in genotype.neurons}))
    return f"in={sensor_links} out={outputs} neurons={len(genotype.neurons)} af={functions}"
