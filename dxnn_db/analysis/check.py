"""`dxnn db check`: verify every genotype invariant and name each violation.

The schema enforces most of these (foreign keys, unique and CHECK constraints), but a database can
be edited by other tools — the sqlite3 shell runs with foreign keys off — so every rule is checked
again here, from the rows.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections import defaultdict
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from types import SimpleNamespace

from sqlalchemy import Text, and_, cast, func, select
from sqlalchemy.orm import Session, aliased

from ..catalog import ACTIVATIONS, LEARNING, parameter_count
from ..config import Config
from ..errors import GenotypeError
from ..genotype import ActuatorGene, Genotype, PortGene, SensorGene, SubstrateGene, check_genotype
from ..models import (
    Actuator,
    ActuatorInput,
    Agent,
    Core,
    Neuron,
    Population,
    Sensor,
    Substrate,
    SubstratePort,
    Synapse,
)


@dataclass(frozen=True)
class Violation:
    invariant: str
    message: str

    def __str__(self) -> str:
        return f"{self.invariant}: {self.message}"


class _Scope:
    """Labels for cores and agents, restricted to one population or one agent when asked (the
    rules then read only that scope's rows: `dxnn show` checks one agent of a large database)."""

    def __init__(self, session: Session, population: str | None, agent_id: int | None = None):
        query = select(Agent.id, Agent.serial, Agent.status, Population.name, Population.id).join(
            Population, Agent.population_id == Population.id
        )
        if population is not None:
            query = query.where(Population.name == population)
        if agent_id is not None:
            query = query.where(Agent.id == agent_id)
        self.agents = {row[0]: row for row in session.execute(query)}
        narrow = population is not None or agent_id is not None
        self.core_ids = (
            select(Core.id).where(Core.agent_id.in_(select(query.subquery().c.id)))
            if narrow
            else None
        )
        self.cores: dict[int, int] = dict(  # core id -> agent id
            session.execute(self.restrict(select(Core.id, Core.agent_id), Core.id)).all()
        )
        self.population = population
        self.narrow = narrow

    def restrict(self, query, core_column):
        """`query` limited to this scope's cores (unchanged for the whole database)."""
        return query if self.core_ids is None else query.where(core_column.in_(self.core_ids))

    def core_label(self, core_id: int) -> str:
        agent = self.cores.get(core_id)
        row = self.agents.get(agent) if agent is not None else None
        return f"agent {row[3]}/{row[1]}" if row else f"core {core_id} (no agent)"

    def wants(self, core_id: int) -> bool:
        return self.population is None or core_id in self.cores


def _serials_unique(session: Session, scope: _Scope) -> Iterator[str]:
    query = (
        select(Population.name, Agent.serial, func.count())
        .join(Population, Agent.population_id == Population.id)
        .group_by(Population.name, Agent.serial)
        .having(func.count() > 1)
    )
    if scope.narrow:  # the scope's agents' own (population, serial) pairs
        query = query.where(Population.id.in_({row[4] for row in scope.agents.values()}))
    wanted = {(row[3], row[1]) for row in scope.agents.values()}
    for name, serial, count in session.execute(query):
        if not scope.narrow or scope.population is not None or (name, serial) in wanted:
            yield f"population {name} has {count} agents with serial {serial}"


def _one_core_per_agent(session: Session, scope: _Scope) -> Iterator[str]:
    counts = dict(
        session.execute(
            scope.restrict(select(Core.agent_id, func.count()), Core.id).group_by(Core.agent_id)
        ).all()
    )
    for agent_id, (_, serial, status, name, _) in scope.agents.items():
        count = counts.get(agent_id, 0)
        if count > 1:
            yield f"agent {name}/{serial} has {count} cores"
        elif count == 0 and status == "alive":
            yield f"agent {name}/{serial} is alive but has no core"
    if not scope.narrow:
        for core_id, agent_id in scope.cores.items():
            if agent_id not in scope.agents:
                yield f"core {core_id} belongs to missing agent {agent_id}"


def _numbers_unique(session: Session, scope: _Scope) -> Iterator[str]:
    for table in (Neuron, Sensor, Actuator, Synapse):
        query = (
            scope.restrict(select(table.core_id, table.number, func.count()), table.core_id)
            .group_by(table.core_id, table.number)
            .having(func.count() > 1)
        )
        for core_id, number, count in session.execute(query):
            if scope.wants(core_id):
                yield (
                    f"{scope.core_label(core_id)} has {count} {table.__tablename__}s "
                    f"numbered {number}"
                )


def _layers_in_range(session: Session, scope: _Scope) -> Iterator[str]:
    query = scope.restrict(
        select(Neuron.core_id, Neuron.number, Neuron.layer).where(
            (Neuron.layer.is_(None)) | (Neuron.layer < 0) | (Neuron.layer >= 1)
        ),
        Neuron.core_id,
    )
    for core_id, number, layer in session.execute(query):
        if scope.wants(core_id):
            yield f"{scope.core_label(core_id)}: neuron {number} has layer {layer} outside [0, 1)"


def _elements(session: Session, scope: _Scope) -> tuple[dict, dict, dict]:
    neurons: dict[int, set[int]] = defaultdict(set)
    for core_id, number in session.execute(
        scope.restrict(select(Neuron.core_id, Neuron.number), Neuron.core_id)
    ):
        neurons[core_id].add(number)
    sensors: dict[int, dict[int, int]] = defaultdict(dict)
    for core_id, number, length in session.execute(
        scope.restrict(select(Sensor.core_id, Sensor.number, Sensor.vector_length), Sensor.core_id)
    ):
        sensors[core_id][number] = length
    actuators: dict[int, dict[int, int]] = defaultdict(dict)
    for core_id, number, length in session.execute(
        scope.restrict(
            select(Actuator.core_id, Actuator.number, Actuator.vector_length), Actuator.core_id
        )
    ):
        actuators[core_id][number] = length
    return neurons, sensors, actuators


_NOT_JSON = object()


def _json_text(column):
    """Read a JSON column as its text: rows written by other tools may not be JSON at all."""
    return cast(column, Text).label(column.key)


def _decode(text: str | None):
    if text is None:
        return None
    try:
        return json.loads(text)
    except (TypeError, ValueError):
        return _NOT_JSON


def _numbers(value) -> bool:
    return isinstance(value, list) and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    )


def _synapses(session: Session, scope: _Scope) -> Iterator[SimpleNamespace]:
    query = select(
        Synapse.core_id,
        Synapse.number,
        Synapse.to_neuron,
        Synapse.link_type,
        Synapse.from_neuron,
        Synapse.from_sensor,
        _json_text(Synapse.sensor_list),
        Synapse.sensor_index,
        Synapse.vector_length,
        _json_text(Synapse.weights),
    ).execution_options(yield_per=10_000)
    for row in session.execute(scope.restrict(query, Synapse.core_id)):
        fields = row._asdict()
        fields["sensor_list"] = _decode(fields["sensor_list"])
        fields["weights"] = _decode(fields["weights"])
        yield SimpleNamespace(**fields)


def _sensor_numbers(row) -> list:
    """The sensors a synapse reads; [] when its sensor list is malformed (reported elsewhere)."""
    listed = [row.from_sensor] if row.from_sensor is not None else []
    if isinstance(row.sensor_list, list):
        listed += row.sensor_list
    return listed


def _no_dangling_links(session: Session, scope: _Scope) -> Iterator[str]:
    neurons, sensors, actuators = _elements(session, scope)
    for row in _synapses(session, scope):
        if not scope.wants(row.core_id):
            continue
        where = f"{scope.core_label(row.core_id)}: synapse {row.number}"
        if row.core_id not in scope.cores:
            yield f"{where} belongs to missing core {row.core_id}"
        if row.to_neuron not in neurons[row.core_id]:
            yield f"{where} goes to missing neuron {row.to_neuron}"
        sources = [
            row.from_neuron is not None,
            row.from_sensor is not None,
            row.sensor_list is not None,
        ]
        expected = {"neuron": 0, "single": 1, "block": 1, "all": 2}.get(row.link_type)
        if expected is None:
            yield f"{where} has unknown link type {row.link_type!r}"
        elif sum(sources) != 1 or not sources[expected]:
            yield f"{where} ({row.link_type}) does not have exactly one matching source"
        if row.from_neuron is not None and row.from_neuron not in neurons[row.core_id]:
            yield f"{where} comes from missing neuron {row.from_neuron}"
        if row.sensor_list is not None and not (
            isinstance(row.sensor_list, list)
            and all(isinstance(v, int) and not isinstance(v, bool) for v in row.sensor_list)
        ):
            yield f"{where} has a sensor list that is not a list of sensor numbers"
        for sensor in _sensor_numbers(row):
            if sensor not in sensors[row.core_id]:
                yield f"{where} comes from missing sensor {sensor}"
        if row.link_type == "single" and row.from_sensor in sensors[row.core_id]:
            index = row.sensor_index
            if index is None or not 0 <= index < sensors[row.core_id][row.from_sensor]:
                yield f"{where} reads element {index} outside sensor {row.from_sensor}"
    for core_id, actuator, position, neuron in session.execute(
        scope.restrict(
            select(
                ActuatorInput.core_id,
                ActuatorInput.actuator_number,
                ActuatorInput.position,
                ActuatorInput.neuron_number,
            ),
            ActuatorInput.core_id,
        )
    ):
        if not scope.wants(core_id):
            continue
        where = f"{scope.core_label(core_id)}: actuator {actuator} input {position}"
        if actuator not in actuators[core_id]:
            yield f"{where} belongs to missing actuator {actuator}"
        if neuron not in neurons[core_id]:
            yield f"{where} reads missing neuron {neuron}"


def _weight_lengths(session: Session, scope: _Scope) -> Iterator[str]:
    _, sensors, _ = _elements(session, scope)
    for row in _synapses(session, scope):
        if not scope.wants(row.core_id):
            continue
        where = f"{scope.core_label(row.core_id)}: synapse {row.number}"
        if not _numbers(row.weights):
            yield f"{where} has weights that are not a list of numbers"
            continue
        if len(row.weights) != row.vector_length:
            yield f"{where} has {len(row.weights)} weights but vector length {row.vector_length}"
        known = sensors[row.core_id]
        if row.link_type in ("neuron", "single"):
            wanted = 1
        elif row.link_type == "block":
            wanted = known.get(row.from_sensor)
        elif (
            row.link_type == "all"
            and isinstance(row.sensor_list, list)
            and all(s in known for s in _sensor_numbers(row))
        ):
            wanted = sum(known[s] for s in _sensor_numbers(row))
        else:
            wanted = None
        if wanted is not None and row.vector_length != wanted:
            yield (
                f"{where} ({row.link_type}) has vector length {row.vector_length}, "
                f"its source {wanted}"
            )


def _actuator_fan_in(session: Session, scope: _Scope) -> Iterator[str]:
    fan_in = (
        select(ActuatorInput.core_id, ActuatorInput.actuator_number, func.count().label("n"))
        .group_by(ActuatorInput.core_id, ActuatorInput.actuator_number)
        .subquery()
    )
    query = (
        select(Actuator.core_id, Actuator.number, Actuator.vector_length, fan_in.c.n)
        .join(
            fan_in,
            and_(fan_in.c.core_id == Actuator.core_id, fan_in.c.actuator_number == Actuator.number),
        )
        .where(fan_in.c.n > Actuator.vector_length)
    )
    query = scope.restrict(query, Actuator.core_id)
    for core_id, number, length, count in session.execute(query):
        if scope.wants(core_id):
            yield (
                f"{scope.core_label(core_id)}: actuator {number} has {count} inputs for a vector "
                f"of {length}"
            )
    duplicate = aliased(ActuatorInput)
    query = select(
        ActuatorInput.core_id, ActuatorInput.actuator_number, ActuatorInput.neuron_number
    ).join(
        duplicate,
        and_(
            duplicate.core_id == ActuatorInput.core_id,
            duplicate.actuator_number == ActuatorInput.actuator_number,
            duplicate.neuron_number == ActuatorInput.neuron_number,
            duplicate.id > ActuatorInput.id,
        ),
    )
    query = scope.restrict(query, ActuatorInput.core_id)
    for core_id, actuator, neuron in session.execute(query):
        if scope.wants(core_id):
            yield f"{scope.core_label(core_id)}: actuator {actuator} reads neuron {neuron} twice"


def _known_tags(session: Session, scope: _Scope) -> Iterator[str]:
    query = scope.restrict(
        select(
            Neuron.core_id, Neuron.number, Neuron.activation, Neuron.learning, Neuron.parameters
        ),
        Neuron.core_id,
    )
    for core_id, number, activation, learning, parameters in session.execute(query):
        if not scope.wants(core_id):
            continue
        where = f"{scope.core_label(core_id)}: neuron {number}"
        if activation not in ACTIVATIONS:
            yield f"{where} has unknown activation function {activation!r}"
        if learning not in LEARNING:
            yield f"{where} has unknown learning method {learning!r}"
        elif not _numbers(parameters) or len(parameters) != parameter_count(learning):
            count = len(parameters) if _numbers(parameters) else "no list of"
            yield (
                f"{where} ({learning}) has {count} learning parameters, needs "
                f"{parameter_count(learning)}"
            )


def _weight_bounds(session: Session, scope: _Scope) -> dict[int, float]:
    """Population id -> the largest |weight| its runs store (Config.weight_bound), from the
    stored configuration as it is (a malformed one gives no bound: nothing to hold weights to)."""
    defaults = Config()
    bounds = {}
    wanted = {row[4] for row in scope.agents.values()}
    for population_id, text in session.execute(
        select(Population.id, _json_text(Population.config))
    ):
        if population_id not in wanted:
            continue
        stored = _decode(text)
        stored = stored if isinstance(stored, dict) else {}
        try:
            config = dataclasses.replace(
                defaults,
                **{
                    key: float(stored[key])
                    for key in ("weight_clamp", "init_weight_range")
                    if key in stored
                },
                splice_weights=stored.get("splice_weights", defaults.splice_weights),
            )
            bounds[population_id] = config.weight_bound
        except (TypeError, ValueError):
            continue
    return bounds


def _weights_in_bounds(session: Session, scope: _Scope) -> Iterator[str]:
    bounds = _weight_bounds(session, scope)

    def bound_of(core_id: int) -> float | None:
        agent = scope.agents.get(scope.cores.get(core_id))
        return bounds.get(agent[4]) if agent else None

    def problem(value: float, bound: float | None) -> str | None:
        if not math.isfinite(value):
            return "which is not finite"
        if bound is not None and abs(value) > bound:
            return f"beyond ±{bound:g}, the population's weight_clamp (or init_weight_range)"
        return None

    for row in _synapses(session, scope):
        if not scope.wants(row.core_id) or not _numbers(row.weights):
            continue  # malformed weights are weight-lengths' to report
        bound = bound_of(row.core_id)
        for i, weight in enumerate(row.weights):
            if why := problem(weight, bound):
                yield (
                    f"{scope.core_label(row.core_id)}: synapse {row.number} has weight "
                    f"{weight!r} (index {i}) {why}"
                )
                break  # one line per synapse
    query = scope.restrict(select(Neuron.core_id, Neuron.number, Neuron.bias), Neuron.core_id)
    for core_id, number, bias in session.execute(query.where(Neuron.bias.is_not(None))):
        if scope.wants(core_id) and (why := problem(bias, bound_of(core_id))):
            yield f"{scope.core_label(core_id)}: neuron {number} has bias {bias!r} {why}"


def _substrate_rows(session: Session, scope: _Scope) -> Iterator[str]:
    kinds = dict(session.execute(scope.restrict(select(Core.id, Core.kind), Core.id)).all())
    substrates = set(session.scalars(scope.restrict(select(Substrate.core_id), Substrate.core_id)))
    for core_id, kind in sorted(kinds.items()):
        if kind == "substrate" and core_id not in substrates:
            yield f"{scope.core_label(core_id)} is a substrate core without its substrate row"
        elif kind != "substrate" and core_id in substrates:
            yield f"{scope.core_label(core_id)} is a {kind} core with a substrate row"
    if not scope.narrow:
        for core_id in sorted(substrates - set(kinds)):
            yield f"substrate row of missing core {core_id}"
    orphans = scope.restrict(
        select(SubstratePort.core_id, SubstratePort.side, SubstratePort.number)
        .distinct()
        .where(SubstratePort.core_id.not_in(select(Substrate.core_id))),
        SubstratePort.core_id,
    )
    for core_id, side, number in session.execute(orphans):
        yield f"{scope.core_label(core_id)}: substrate {side} port {number} has no substrate row"
    sides = scope.restrict(
        select(SubstratePort.core_id, SubstratePort.side).where(
            SubstratePort.side.not_in(("input", "output"))
        ),
        SubstratePort.core_id,
    )
    for core_id, side in session.execute(sides):
        label = scope.core_label(core_id)
        yield f"{label}: a substrate port has side {side!r}, not input or output"


def _ints(value) -> bool:
    return isinstance(value, list) and all(
        isinstance(v, int) and not isinstance(v, bool) for v in value
    )


def _substrate_valid(session: Session, scope: _Scope) -> Iterator[str]:
    """genotype.check_genotype's substrate rules, on each substrate core's substrate, ports,
    CPP (sensor) and CEP (actuator) rows: the network's rules are the other invariants'."""
    rows = {
        row.core_id: row
        for row in session.execute(
            scope.restrict(
                select(
                    Substrate.core_id,
                    _json_text(Substrate.densities),
                    Substrate.link_form,
                    Substrate.plasticity,
                    Substrate.weight_threshold,
                    Substrate.weight_scale,
                    Substrate.weight_saturation,
                )
                .join(Core, Core.id == Substrate.core_id)
                .where(Core.kind == "substrate"),
                Substrate.core_id,
            )
        )
    }
    if not rows:
        return
    scope_cores = scope.core_ids if scope.core_ids is not None else select(Core.id)
    ports: dict[int, dict[str, list]] = defaultdict(lambda: {"input": [], "output": []})
    broken: dict[int, str] = {}
    for core_id, side, number, name, length, geometry in session.execute(
        select(
            SubstratePort.core_id,
            SubstratePort.side,
            SubstratePort.number,
            SubstratePort.name,
            SubstratePort.vector_length,
            _json_text(SubstratePort.geometry),
        )
        .join(Core, Core.id == SubstratePort.core_id)
        .where(Core.kind == "substrate", SubstratePort.core_id.in_(scope_cores))
        .order_by(SubstratePort.core_id, SubstratePort.side, SubstratePort.number)
    ):
        geometry = _decode(geometry)
        if not _ints(geometry):
            broken.setdefault(
                core_id, f"substrate {side} port {number} has a geometry that is not integers"
            )
        elif side in ("input", "output"):
            ports[core_id][side].append(PortGene(number, name, length, tuple(geometry)))
    sensors: dict[int, list] = defaultdict(list)
    for core_id, number, name, length in session.execute(
        select(Sensor.core_id, Sensor.number, Sensor.name, Sensor.vector_length)
        .join(Core, Core.id == Sensor.core_id)
        .where(Core.kind == "substrate", Sensor.core_id.in_(scope_cores))
        .order_by(Sensor.core_id, Sensor.number)
    ):
        sensors[core_id].append(SensorGene(number, name, length))
    actuators: dict[int, list] = defaultdict(list)
    for core_id, number, name, length in session.execute(
        select(Actuator.core_id, Actuator.number, Actuator.name, Actuator.vector_length)
        .join(Core, Core.id == Actuator.core_id)
        .where(Core.kind == "substrate", Actuator.core_id.in_(scope_cores))
        .order_by(Actuator.core_id, Actuator.number)
    ):
        actuators[core_id].append(ActuatorGene(number, name, length, ()))
    for core_id, row in sorted(rows.items()):
        label = scope.core_label(core_id)
        densities = _decode(row.densities)
        if core_id in broken:
            yield f"{label}: {broken[core_id]}"
            continue
        if not _ints(densities) or not densities:
            yield f"{label}: substrate densities {row.densities} are not a list of integers"
            continue
        genotype = Genotype(  # the network left out: only the substrate's own rules apply
            label=label,
            kind="substrate",
            generation=0,
            sensors=tuple(sensors[core_id]),
            actuators=tuple(actuators[core_id]),
            neurons=(),
            synapses=(),
            substrate=SubstrateGene(
                densities=tuple(densities),
                inputs=tuple(ports[core_id]["input"]),
                outputs=tuple(ports[core_id]["output"]),
                link_form=row.link_form,
                plasticity=row.plasticity,
                weight_threshold=row.weight_threshold,
                weight_scale=row.weight_scale,
                weight_saturation=row.weight_saturation,
            ),
        )
        try:
            check_genotype(genotype)
        except GenotypeError as err:
            yield f"{label}: {str(err).removeprefix(f'agent {label}: ')}"


def _steady_state_rows(session: Session, scope: _Scope) -> Iterator[str]:
    """A steady-state (Flatland) run's own rows, which a `db downgrade` below them drops and an
    upgrade does not bring back: the driver writes a life per counted evaluation, and a
    world_stat row per species every STAT_EVERY, in the transaction that counts them; its agents
    are of its scape's species (a life's agent of the life's)."""
    from ..evolution.steady import STAT_EVERY
    from ..models import Life, WorldStat
    from ..sims.registry import scape_names, scape_spec

    if scope.narrow and scope.population is None:
        return  # one agent's scope (`dxnn show`): these are population-wide counts
    steady = {n: scape_spec(n).species for n in scape_names() if scape_spec(n).driver == "steady"}
    query = select(Population.id, Population.name, Population.scape, Population.evaluations)
    if scope.population is not None:
        query = query.where(Population.name == scope.population)
    runs = [row for row in session.execute(query) if row.scape in steady and row.evaluations]
    if not runs:
        return
    ids = [row.id for row in runs]
    lives = dict(
        session.execute(
            select(Life.population_id, func.count())
            .where(Life.population_id.in_(ids))
            .group_by(Life.population_id)
        ).all()
    )
    stats = defaultdict(set)  # (population id, species) -> the evaluations of its rows
    for pid, species, evaluations in session.execute(
        select(WorldStat.population_id, WorldStat.species, WorldStat.evaluations).where(
            WorldStat.population_id.in_(ids)
        )
    ):
        stats[pid, species].add(evaluations)
    kinds = defaultdict(dict)  # population id -> species (None too) -> agents
    for pid, species, count in session.execute(
        select(Agent.population_id, Agent.species, func.count())
        .where(Agent.population_id.in_(ids))
        .group_by(Agent.population_id, Agent.species)
    ):
        kinds[pid][species] = count
    crossed = session.execute(
        select(Life.population_id, Life.evaluation, Life.species, Agent.serial, Agent.species)
        .join(Agent, Agent.id == Life.agent_id)
        .where(Life.population_id.in_(ids), Agent.species.is_distinct_from(Life.species))
        .order_by(Life.population_id, Life.evaluation)
    ).all()
    for row in runs:
        where = f"population {row.name} ({row.scape}, {row.evaluations:,} evaluations)"
        if (count := lives.get(row.id, 0)) != row.evaluations:
            yield f"{where} has {count:,} life rows, one per evaluation"
        for species in steady[row.scape]:
            due = range(STAT_EVERY, row.evaluations + 1, STAT_EVERY)
            if missing := [e for e in due if e not in stats[row.id, species]]:
                yield (
                    f"{where} lacks {len(missing):,} of its {len(due):,} world_stat rows of the "
                    f"{species} (one every {STAT_EVERY} evaluations), the first at {missing[0]:,}"
                )
        agents = kinds[row.id]
        if agents and set(agents) == {None}:
            yield f"{where}: none of its {agents[None]:,} agents has a species"
        for species in sorted(set(agents) - {None, *steady[row.scape]}):
            yield f"{where}: {agents[species]:,} agents have species {species!r}, not its own"
    for row in runs:  # one line per run, naming its first such life
        mine = [life for life in crossed if life[0] == row.id]
        if mine:
            _, evaluation, species, serial, agent_species = mine[0]
            yield (
                f"population {row.name}: {len(mine):,} lives are not of their agent's species, "
                f"the first life {evaluation} of the {species} by {row.name}/{serial} (species "
                f"{agent_species or 'none'})"
            )


INVARIANTS: dict[str, tuple[str, Callable[[Session, _Scope], Iterator[str]]]] = {
    "serials-unique": ("agent serials are unique within a population", _serials_unique),
    "one-core-per-agent": (
        "an agent has at most one core; a living one exactly one",
        _one_core_per_agent,
    ),
    "numbers-unique": (
        "neuron, sensor, actuator and synapse numbers are unique per core",
        _numbers_unique,
    ),
    "layers-in-range": ("neuron layers lie in [0, 1)", _layers_in_range),
    "no-dangling-links": (
        "every synapse and actuator input refers to existing elements",
        _no_dangling_links,
    ),
    "weight-lengths": ("a synapse has one weight per value its source delivers", _weight_lengths),
    "actuator-fan-in": (
        "an actuator has no more inputs than its vector length, each once",
        _actuator_fan_in,
    ),
    "known-tags": ("activation and learning tags are known, with their parameters", _known_tags),
    "weights-in-bounds": (
        "weights and biases are finite and within the population's weight_clamp (or "
        "init_weight_range, which new genes draw from, when larger)",
        _weights_in_bounds,
    ),
    "substrate-rows": (
        "a substrate core has its substrate row, a neural core none; every substrate port "
        "belongs to a substrate, on side input or output",
        _substrate_rows,
    ),
    "substrate-valid": (
        "a substrate core has input and output ports whose geometries hold their values, "
        "densities of its dimensions, a known link form and plasticity, a weight mapping with "
        "0 <= threshold < 1 and scale, saturation > 0, CPPs of the right length as its sensors "
        "(iow only on a plastic substrate) and exactly one CEP, one of its plasticity's, as its "
        "actuator",
        _substrate_valid,
    ),
    "steady-state-rows": (
        "a steady-state (Flatland) run that has counted evaluations has a life row for each, a "
        "world_stat row of each species every 500, and agents of its species, each life's of "
        "the life's",
        _steady_state_rows,
    ),
}


def check(
    session: Session, population: str | None = None, agent_id: int | None = None
) -> list[Violation]:
    """Every violation in the database, one population, or one agent (by row id). A stored
    text value that is not UTF-8 (SQLite keeps such bytes; no row could be read back whole) is a
    damaged database, a FaultError naming it, found first even in a column no rule reads."""
    if agent_id is None:
        from ..store.faults import damaged_text, not_utf8

        if damaged_text(session.connection()) is not None:
            raise not_utf8(None, session.connection())
    scope = _Scope(session, population, agent_id)
    return [
        Violation(name, message)
        for name, (_, rule) in INVARIANTS.items()
        for message in rule(session, scope)
    ]
