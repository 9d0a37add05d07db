"""Genotype rows <-> plain data: `load_genotypes` (the runtime's input) and `insert_genotypes`.

Loading any number of agents is one SELECT per element table; inserting is one executemany per
table. The columns are the genes' fields (genotype.py's field tables).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence

from sqlalchemy import bindparam, insert, select
from sqlalchemy.orm import Session

from ..errors import GenotypeError
from ..genotype import (
    ACTUATOR_FIELDS,
    NEURON_FIELDS,
    PORT_FIELDS,
    SENSOR_FIELDS,
    SUBSTRATE_FIELDS,
    SYNAPSE_FIELDS,
    ActuatorGene,
    Genotype,
    NeuronGene,
    PortGene,
    SensorGene,
    SubstrateGene,
    SynapseGene,
)
from .genome import (
    Actuator,
    ActuatorInput,
    Core,
    Neuron,
    Sensor,
    Substrate,
    SubstratePort,
    Synapse,
)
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


def _select(table, fields):
    """A prepared SELECT of the rows of a set of cores, by core then number (built once)."""
    t = table.__table__
    return (
        select(t.c.core_id, *(t.c[f.attr] for f in fields))
        .where(t.c.core_id.in_(bindparam("cores", expanding=True)))
        .order_by(t.c.core_id, t.c.number)
    )


_core = Core.__table__
_CORES = select(
    _core.c.agent_id, _core.c.id, _core.c.kind, _core.c.generation, _core.c.parameters
).where(_core.c.agent_id.in_(bindparam("agents", expanding=True)))
_INSERT_CORE = insert(_core)
_INSERT_CORE_RETURNING = _INSERT_CORE.returning(_core.c.agent_id, _core.c.id)
CORE_IDS = select(_core.c.agent_id, _core.c.id).where(  # agent id -> core id
    _core.c.agent_id.in_(bindparam("agents", expanding=True))
)
_input = ActuatorInput.__table__
_agent = Agent.__table__
_INPUTS = (
    select(_input.c.core_id, _input.c.actuator_number, _input.c.neuron_number)
    .where(_input.c.core_id.in_(bindparam("cores", expanding=True)))
    .order_by(_input.c.core_id, _input.c.actuator_number, _input.c.position)
)
_LOADERS = {
    gene_class: (_select(table, fields), _reader(gene_class, fields))
    for gene_class, table, fields in _ELEMENTS
}
# A substrate core's own rows: its substrate row and its ports (side, then number).
_substrate, _port = Substrate.__table__, SubstratePort.__table__
_SUBSTRATES = select(_substrate.c.core_id, *(_substrate.c[f.attr] for f in SUBSTRATE_FIELDS)).where(
    _substrate.c.core_id.in_(bindparam("cores", expanding=True))
)
_PORTS = (
    select(_port.c.core_id, _port.c.side, *(_port.c[f.attr] for f in PORT_FIELDS))
    .where(_port.c.core_id.in_(bindparam("cores", expanding=True)))
    .order_by(_port.c.core_id, _port.c.side, _port.c.number)
)
_read_port = _reader(PortGene, PORT_FIELDS)
_read_substrate = _reader(SubstrateGene, SUBSTRATE_FIELDS)


def core_of(session: Session, agent_id: int):
    """The agent's core row (agent_id, id, kind, generation, parameters)."""
    cores = session.connection().execute(_CORES, {"agents": [agent_id]}).all()
    if not cores:
        raise GenotypeError(
            f"agent {agent_label(session, agent_id)} has no genotype (it was deleted)"
        )
    if len(cores) > 1:  # only an edit behind dxnn_db's back does this
        raise GenotypeError(
            f"agent {agent_label(session, agent_id)} has {len(cores)} cores, so no one genotype: "
            "`dxnn db check` reports it"
        )
    return cores[0]


def load_genotype(session: Session, agent_id: int, label: str | None = None) -> Genotype:
    """The agent's genotype as immutable plain data."""
    core_of(session, agent_id)  # a clear error when it has none
    label = label or agent_label(session, agent_id)
    return load_genotypes(session.connection(), {agent_id: label})[agent_id][1]


def load_genotypes(connection, labels: dict[int, str]) -> dict[int, tuple[int, Genotype]]:
    """agent id -> (core id, genotype) for every agent of `labels` (agent id -> label) that has a
    genotype: one query per element table, whatever the number of agents."""
    cores = {row.id: row for row in connection.execute(_CORES, {"agents": list(labels)})}
    where = {"cores": list(cores)}
    inputs: dict[tuple[int, int], list[int]] = defaultdict(list)
    for core_id, actuator_number, neuron_number in connection.execute(_INPUTS, where):
        inputs[core_id, actuator_number].append(neuron_number)
    genes: dict[type, dict[int, list]] = {}
    for gene_class, (statement, read) in _LOADERS.items():
        by_core: dict[int, list] = defaultdict(list)
        for row in connection.execute(statement, where):
            core_id, *fields = row
            extra = (
                {"inputs": tuple(inputs.get((core_id, fields[0]), ()))}
                if gene_class is ActuatorGene
                else {}
            )
            try:
                by_core[core_id].append(read(fields, **extra))
            except (TypeError, ValueError) as err:  # rows edited behind dxnn_db's back
                raise GenotypeError(
                    f"agent {labels[cores[core_id].agent_id]}: a {gene_class.__name__} row "
                    f"cannot be read ({err}): `dxnn db check` names what is broken"
                ) from None
        genes[gene_class] = by_core
    substrate_cores = [core_id for core_id, core in cores.items() if core.kind == "substrate"]
    substrates = (  # a neural population asks nothing more
        _load_substrates(
            connection, {"cores": substrate_cores}, lambda c: labels[cores[c].agent_id]
        )
        if substrate_cores
        else {}
    )
    return {
        core.agent_id: (
            core_id,
            Genotype(
                label=labels[core.agent_id],
                kind=core.kind,
                generation=core.generation,
                parameters=dict(core.parameters or {}),
                sensors=tuple(genes[SensorGene].get(core_id, ())),
                actuators=tuple(genes[ActuatorGene].get(core_id, ())),
                neurons=tuple(genes[NeuronGene].get(core_id, ())),
                synapses=tuple(genes[SynapseGene].get(core_id, ())),
                substrate=substrates.get(core_id),
            ),
        )
        for core_id, core in cores.items()
    }


def _load_substrates(connection, where, label_of) -> dict[int, SubstrateGene]:
    """core id -> its substrate, for the cores of `where` (the substrate cores) that have one:
    one query for the substrate rows and one for their ports."""
    ports: dict[tuple[int, str], list[PortGene]] = defaultdict(list)
    substrates = {}
    try:
        for core_id, side, *fields in connection.execute(_PORTS, where):
            ports[core_id, side].append(_read_port(fields))
        for core_id, *fields in connection.execute(_SUBSTRATES, where):
            substrates[core_id] = _read_substrate(
                fields,
                inputs=tuple(ports.get((core_id, "input"), ())),
                outputs=tuple(ports.get((core_id, "output"), ())),
            )
    except (TypeError, ValueError) as err:  # rows edited behind dxnn_db's back
        raise GenotypeError(
            f"agent {label_of(core_id)}: a substrate row cannot be read ({err}): "
            "`dxnn db check` names what is broken"
        ) from None
    return substrates


def returned_ids(connection, insert, rows, returning, select, keys) -> dict:
    """Run `insert` (rows: a list, or one statement's parameters) and return {key: id} rows:
    from `returning` (the insert returning them) where the database can, else `insert` and then
    `select` (keys: its parameters). Each returned row names its key (a serial, an agent id), so
    their order does not matter (in parameter order, SQLite returns them one INSERT at a time)."""
    many = isinstance(rows, list)
    dialect = connection.dialect
    if dialect.insert_executemany_returning if many else dialect.insert_returning:
        return dict(connection.execute(returning, rows).all())
    connection.execute(insert, rows)
    return dict(connection.execute(select, keys).all())


def insert_genotype(session: Session, agent_id: int, genotype: Genotype) -> int:
    """Write `genotype` as the agent's core and elements; returns the core id."""
    return insert_genotypes(session, [(agent_id, genotype)])[0]


def insert_genotypes(session: Session, genotypes: Sequence[tuple[int, Genotype]]) -> list[int]:
    """Write each (agent id, genotype) as the agent's core and elements, one executemany per
    table for them all; returns the core ids, in order."""
    if not genotypes:
        return []
    core_rows = [
        {
            "agent_id": agent_id,
            "kind": genotype.kind,
            "generation": genotype.generation,
            "parameters": genotype.parameters,
        }
        for agent_id, genotype in genotypes
    ]
    agents = [agent_id for agent_id, _ in genotypes]
    core_of_agent = returned_ids(
        session.connection(),
        _INSERT_CORE,
        core_rows,
        _INSERT_CORE_RETURNING,
        CORE_IDS,
        {"agents": agents},
    )
    cores = [core_of_agent[agent_id] for agent_id in agents]
    for gene_class, table, fields in _ELEMENTS:  # in foreign-key order
        rows = [
            {"core_id": core_id, **{f.attr: _column(getattr(gene, f.attr)) for f in fields}}
            for core_id, (_, genotype) in zip(cores, genotypes, strict=True)
            for gene in _genes(genotype, gene_class)
        ]
        if table is Synapse:
            for row in rows:
                row["vector_length"] = len(row["weights"])
        if rows:
            session.execute(insert(table), rows)
    _insert_substrates(session, cores, genotypes)
    inputs = [
        dict(core_id=core_id, actuator_number=a.number, position=position, neuron_number=neuron)
        for core_id, (_, genotype) in zip(cores, genotypes, strict=True)
        for a in genotype.actuators
        for position, neuron in enumerate(a.inputs)
    ]
    if inputs:
        session.execute(insert(ActuatorInput), inputs)
    write_topology(session.connection(), genotypes)
    return cores


def _insert_substrates(session: Session, cores, genotypes) -> None:
    """The substrate rows and port rows of the substrate cores among `genotypes`."""
    made = [
        (core_id, genotype.substrate)
        for core_id, (_, genotype) in zip(cores, genotypes, strict=True)
        if genotype.substrate is not None
    ]
    if not made:
        return
    session.execute(
        insert(Substrate),
        [
            {"core_id": core_id, **{f.attr: _column(getattr(s, f.attr)) for f in SUBSTRATE_FIELDS}}
            for core_id, s in made
        ],
    )
    ports = [
        {
            "core_id": core_id,
            "side": side,
            **{f.attr: _column(getattr(p, f.attr)) for f in PORT_FIELDS},
        }
        for core_id, s in made
        for side, side_ports in (("input", s.inputs), ("output", s.outputs))
        for p in side_ports
    ]
    if ports:
        session.execute(insert(SubstratePort), ports)


def insert_new_agents(
    session: Session,
    population_id: int,
    born_generation: int,
    agents: Sequence[tuple[int, str | None, Genotype]],
) -> list[tuple[int, int]]:
    """Parentless agents (serial, species, genotype) born in `born_generation`, in one
    executemany per table; returns their (agent id, core id), in order."""
    ids = insert_agents(
        session.connection(),
        population_id,
        born_generation,
        [(serial, None, species) for serial, species, _ in agents],
    )
    ordered = [ids[serial] for serial, _, _ in agents]
    genotypes = [(agent_id, g) for agent_id, (_, _, g) in zip(ordered, agents, strict=True)]
    return list(zip(ordered, insert_genotypes(session, genotypes), strict=True))


_INSERT_AGENT = insert(_agent).values(
    **{
        c: bindparam(c)
        for c in ("population_id", "serial", "parent_id", "born_generation", "species")
    }
)
_INSERT_AGENT_RETURNING = _INSERT_AGENT.returning(_agent.c.serial, _agent.c.id)
_AGENT_IDS = select(_agent.c.serial, _agent.c.id).where(
    _agent.c.population_id == bindparam("p"),
    _agent.c.serial.in_(bindparam("serials", expanding=True)),
)


def insert_agents(
    connection,
    population_id: int,
    born_generation: int,
    agents: Sequence[tuple[int, int | None, str | None]],
) -> dict[int, int]:
    """New agent rows (serial, parent agent id or None, species), in one executemany; returns
    serial -> agent id."""
    if not agents:
        return {}
    rows = [
        {
            "population_id": population_id,
            "serial": serial,
            "parent_id": parent,
            "born_generation": born_generation,
            "species": species,
        }
        for serial, parent, species in agents
    ]
    serials = [serial for serial, _, _ in agents]
    return returned_ids(
        connection,
        _INSERT_AGENT,
        rows,
        _INSERT_AGENT_RETURNING,
        _AGENT_IDS,
        {"p": population_id, "serials": serials},
    )


def _genes(genotype: Genotype, gene_class) -> tuple:
    return {
        SensorGene: genotype.sensors,
        ActuatorGene: genotype.actuators,
        NeuronGene: genotype.neurons,
        SynapseGene: genotype.synapses,
    }[gene_class]


_SET_TOPOLOGY = (
    _agent.update()
    .where(_agent.c.id == bindparam("agent"))
    .values(neuron_count=bindparam("neurons"), fingerprint=bindparam("fingerprint"))
)


def write_topology(connection, genotypes: Sequence[tuple[int, Genotype]]) -> None:
    """The one writer of the agents' columns derived from their genotypes (agent id, genotype):
    neuron_count and fingerprint, written when a genotype is inserted or mutated."""
    if genotypes:
        connection.execute(
            _SET_TOPOLOGY,
            [
                {"agent": agent, "neurons": len(g.neurons), "fingerprint": fingerprint_of(g)}
                for agent, g in genotypes
            ],
        )


def fingerprint_of(genotype: Genotype) -> str:
    """Spec §7: agents are topologically the same when they have the same number of input
    connections (links from sensors), output connections (actuator fan-in), neurons, and the same
    set of activation functions; a substrate agent's also names its core type and densities
    (docs/queries.md)."""
    sensor_links = sum(1 for s in genotype.synapses if s.link_type != "neuron")
    outputs = sum(len(a.inputs) for a in genotype.actuators)
    functions = ",".join(sorted({n.activation for n in genotype.neurons}))
    shape = f"in={sensor_links} out={outputs} neurons={len(genotype.neurons)} af={functions}"
    if genotype.substrate is None:
        return shape
    # A substrate agent is another species than a neural one with the same CPPN, and than one
    # decoding its CPPN onto another substrate, or with another link form or plasticity (named
    # only when not the defaults, so a feedforward, non-plastic agent's is as it always was).
    substrate = genotype.substrate
    densities = "x".join(str(d) for d in substrate.densities)
    modes = "".join(
        f" {value}"
        for value, default in (
            (substrate.link_form, "l2l_feedforward"),
            (substrate.plasticity, "none"),
        )
        if value != default
    )
    return f"substrate {densities}{modes} {shape}"
