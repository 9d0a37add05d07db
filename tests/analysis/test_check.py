"""`dxnn db check`: every invariant detects a database corrupted in exactly that one way.

Each test builds a valid database, sees `dxnn db check` pass, corrupts it the way a user with
another tool would (foreign keys off; CHECK, UNIQUE or NOT NULL constraints ignored or dropped where
the corruption needs it) and sees the real command fail, naming that invariant and the agent, and
no other.
"""

from __future__ import annotations

import re
import shutil
import sqlite3
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pytest
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url
from substrate_genotypes import substrate_genotype

from dxnn_db.analysis.check import INVARIANTS
from dxnn_db.config import resolve
from dxnn_db.evolution.initialize import create_population, new_population
from dxnn_db.evolution.runs import make_driver
from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from dxnn_db.models import Actuator, Agent, Neuron, Population, Sensor, Synapse
from dxnn_db.models.convert import insert_genotype
from dxnn_db.store import open_store

# A genotype with every link type: two sensors, three neurons, an actuator fed by two of them.
RICH = Genotype(
    label="rich-1/0",
    kind="neural",
    generation=0,
    sensors=(SensorGene(0, "xor_input", 2), SensorGene(1, "extra", 3)),
    actuators=(ActuatorGene(0, "xor_output", 2, inputs=(1, 2)),),
    neurons=(
        NeuronGene(0, 0.0, "tanh", "none", 0),
        NeuronGene(1, 0.5, "tanh", "none", 0),
        NeuronGene(2, 0.5, "sigmoid", "hebbian", 0, bias=0.25, parameters=(0.1,)),
    ),
    synapses=(
        SynapseGene(0, to_neuron=0, link_type="block", weights=(0.1, 0.2), from_sensor=0),
        SynapseGene(
            1, to_neuron=0, link_type="single", weights=(0.3,), from_sensor=1, sensor_index=2
        ),
        SynapseGene(
            2, to_neuron=1, link_type="all", weights=(0.1, 0.2, 0.3, 0.4, 0.5), sensor_list=(0, 1)
        ),
        SynapseGene(3, to_neuron=1, link_type="neuron", weights=(0.6,), from_neuron=0),
        SynapseGene(4, to_neuron=2, link_type="neuron", weights=(0.7,), from_neuron=0),
    ),
)


@pytest.fixture
def dxnn(dxnn_inprocess):
    """`dxnn db check` runs in this process: hundreds of subprocesses would take minutes. The
    one-line error of a real subprocess is tested at the end (test_unknown_population…)."""
    return dxnn_inprocess


def build_database(url: str) -> str:
    """Populations xor-1 and xor-2 (two seed agents each), rich-1 (one agent, RICH) and sub-1
    (one substrate agent: CPP cartesian 0, CEP 0, input port 0 xor_input, output port 0)."""
    store = open_store(url)
    with store.transaction() as session:
        for name, seed in (("xor-1", 1), ("xor-2", 2)):
            config = resolve("xor", sets=["population_size=2"])
            create_population(session, name=name, scape="xor", config=config, seed=seed)
        rich = Population(
            name="rich-1", scape="xor", config=resolve("xor").to_dict(), seed=3, next_serial=1
        )
        session.add(rich)
        session.flush()
        agent = Agent(population_id=rich.id, serial=0)
        session.add(agent)
        session.flush()
        insert_genotype(session, agent.id, RICH)
        sub = Population(
            name="sub-1", scape="xor", config=resolve("xor").to_dict(), seed=4, next_serial=1
        )
        session.add(sub)
        session.flush()
        agent = Agent(population_id=sub.id, serial=0)
        session.add(agent)
        session.flush()
        insert_genotype(session, agent.id, substrate_genotype("sub-1/0"))
    store.dispose()
    return url


@pytest.fixture
def database(db_url) -> str:
    return build_database(db_url)


# --- editing a database behind dxnn_db's back -----------------------------------------------------


class _Editor:
    """Raw SQL on the database with foreign keys off; `:name` parameters on both back ends."""

    def run(self, sql: str, **params) -> None:
        raise NotImplementedError

    def one(self, sql: str, **params):
        """The single value the query returns."""
        raise NotImplementedError

    def ignore_checks(self, table: str) -> None:
        """From now on, rows of `table` may break its CHECK constraints."""
        raise NotImplementedError

    def drop_unique(self, table: str, constraint: str) -> None:
        raise NotImplementedError

    def drop_not_null(self, table: str, column: str) -> None:
        raise NotImplementedError

    def agent(self, label: str) -> int:
        name, serial = label.split("/")
        return self.one(
            "SELECT a.id FROM agent a JOIN population p ON p.id = a.population_id"
            " WHERE p.name = :name AND a.serial = :serial",
            name=name,
            serial=int(serial),
        )

    def core(self, label: str) -> int:
        return self.one("SELECT id FROM core WHERE agent_id = :agent", agent=self.agent(label))

    def copy_element(self, model, label: str, number: int) -> None:
        """A second row of `model` with the same number in the agent's core."""
        columns = ", ".join(c.name for c in model.__table__.columns if c.name != "id")
        table = model.__tablename__
        self.run(
            f"INSERT INTO {table} ({columns}) SELECT {columns} FROM {table}"
            " WHERE core_id = :core AND number = :number",
            core=self.core(label),
            number=number,
        )


class _SQLiteEditor(_Editor):
    def __init__(self, url: str):
        self.connection = sqlite3.connect(make_url(url).database, isolation_level=None)
        self.connection.execute("PRAGMA foreign_keys = OFF")

    def run(self, sql: str, **params) -> None:
        self.connection.execute(sql, params)

    def one(self, sql: str, **params):
        (value,) = self.connection.execute(sql, params).fetchone()
        return value

    def ignore_checks(self, table: str) -> None:
        self.connection.execute("PRAGMA ignore_check_constraints = ON")

    def drop_unique(self, table: str, constraint: str) -> None:
        self._rebuild(table, rf",\s*CONSTRAINT {constraint} UNIQUE \([^)]*\)", "")

    def drop_not_null(self, table: str, column: str) -> None:
        self._rebuild(table, rf"(\b{column} \w+) NOT NULL", r"\1")

    def _rebuild(self, table: str, pattern: str, replacement: str) -> None:
        """SQLite cannot drop a constraint: copy the table into one created without it.

        legacy_alter_table keeps the other tables' foreign keys naming `table`, not the old copy.
        """
        sql = self.one("SELECT sql FROM sqlite_master WHERE type = 'table' AND name = :t", t=table)
        edited, count = re.subn(pattern, replacement, sql)
        assert count == 1, f"{pattern!r} not found in {sql}"
        self.run("PRAGMA legacy_alter_table = ON")
        self.run(f"ALTER TABLE {table} RENAME TO {table}_old")
        self.run(edited)
        self.run(f"INSERT INTO {table} SELECT * FROM {table}_old")
        self.run(f"DROP TABLE {table}_old")

    def close(self) -> None:
        self.connection.close()


class _PostgresEditor(_Editor):
    def __init__(self, url: str):
        self.engine = create_engine(
            make_url(url).set(drivername="postgresql+psycopg"), isolation_level="AUTOCOMMIT"
        )
        self.connection = self.engine.connect()
        # Foreign keys are triggers; a superuser can switch them off for this session.
        self.connection.exec_driver_sql("SET session_replication_role = replica")

    def run(self, sql: str, **params) -> None:
        self.connection.execute(text(sql), params)

    def one(self, sql: str, **params):
        return self.connection.execute(text(sql), params).scalar_one()

    def ignore_checks(self, table: str) -> None:
        names = self.connection.execute(
            text(
                "SELECT conname FROM pg_constraint WHERE conrelid = CAST(:t AS regclass)"
                " AND contype = 'c'"
            ),
            {"t": table},
        ).scalars()
        for name in list(names):
            self.run(f"ALTER TABLE {table} DROP CONSTRAINT {name}")

    def drop_unique(self, table: str, constraint: str) -> None:
        # CASCADE: the composite foreign keys that reference the numbers go with it.
        self.run(f"ALTER TABLE {table} DROP CONSTRAINT {constraint} CASCADE")

    def drop_not_null(self, table: str, column: str) -> None:
        self.run(f"ALTER TABLE {table} ALTER COLUMN {column} DROP NOT NULL")

    def close(self) -> None:
        self.connection.close()
        self.engine.dispose()


@contextmanager
def editing(url: str):
    editor = _SQLiteEditor(url) if url.startswith("sqlite") else _PostgresEditor(url)
    try:
        yield editor
    finally:
        editor.close()


# --- running the check ----------------------------------------------------------------------------


def violations(stdout: str) -> list[tuple[str, str]]:
    """(invariant, message) per reported line; the summary line must count them."""
    assert stdout, "no output"
    *lines, summary = stdout.splitlines()
    assert re.fullmatch(rf"{len(lines)} violation\(s\) in .+", summary), stdout
    reported = []
    for line in lines:
        name, _, message = line.partition(": ")
        assert name in INVARIANTS, f"not a violation line: {line!r}"
        reported.append((name, message))
    return reported


def assert_clean(dxnn, url: str, *options: str) -> None:
    result = dxnn("db", "check", "--db", url, *options)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.strip().endswith(f"all {len(INVARIANTS)} invariants hold"), result.stdout


def assert_reports(dxnn, url: str, invariant: str, expected: str, *options: str) -> None:
    result = dxnn("db", "check", "--db", url, *options)
    assert "Traceback" not in result.stderr, result.stderr
    assert result.returncode == 1, result.stdout + result.stderr
    reported = violations(result.stdout)
    assert {name for name, _ in reported} == {invariant}, result.stdout
    assert any(expected in message for _, message in reported), result.stdout


# --- the corruptions ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Corruption:
    invariant: str
    expected: str  # part of one reported message, naming the agent
    population: str | None  # the population it breaks; None when it leaves no agent to name
    apply: Callable[[_Editor], None]


CORRUPTIONS: dict[str, Corruption] = {}


def corruption(invariant: str, name: str, expected: str, population: str | None = "xor-1"):
    def register(apply):
        CORRUPTIONS[f"{invariant}/{name}"] = Corruption(invariant, expected, population, apply)
        return apply

    return register


@corruption("serials-unique", "duplicate-serial", "population xor-1 has 2 agents with serial 0")
def _(db):
    db.drop_unique("agent", "uq_agent_population_id_serial")
    db.run("UPDATE agent SET serial = 0 WHERE id = :agent", agent=db.agent("xor-1/1"))


@corruption("one-core-per-agent", "alive-without-core", "agent xor-1/0 is alive but has no core")
def _(db):
    core = db.core("xor-1/0")
    for table in ("actuator_input", "synapse", "neuron", "sensor", "actuator"):
        db.run(f"DELETE FROM {table} WHERE core_id = :core", core=core)
    db.run("DELETE FROM core WHERE id = :core", core=core)


@corruption("one-core-per-agent", "two-cores", "agent xor-1/0 has 2 cores")
def _(db):
    db.drop_unique("core", "uq_core_agent_id")
    db.run(
        "INSERT INTO core (agent_id, kind, generation, parameters)"
        " VALUES (:agent, 'neural', 0, '{}')",
        agent=db.agent("xor-1/0"),
    )


@corruption("one-core-per-agent", "core-of-missing-agent", "belongs to missing agent", None)
def _(db):
    db.run("DELETE FROM agent WHERE id = :agent", agent=db.agent("xor-1/0"))


for _model in (Neuron, Sensor, Actuator, Synapse):

    @corruption(
        "numbers-unique",
        f"duplicate-{_model.__tablename__}",
        f"agent xor-1/0 has 2 {_model.__tablename__}s numbered 0",
    )
    def _(db, model=_model):
        db.drop_unique(model.__tablename__, f"uq_{model.__tablename__}_core_id_number")
        db.copy_element(model, "xor-1/0", 0)


for _layer in (1.0, -0.1):

    @corruption("layers-in-range", f"layer-{_layer}", f"agent xor-1/0: neuron 0 has layer {_layer}")
    def _(db, layer=_layer):
        db.ignore_checks("neuron")
        db.run(
            "UPDATE neuron SET layer = :layer WHERE core_id = :core",
            layer=layer,
            core=db.core("xor-1/0"),
        )


@corruption("layers-in-range", "layer-null", "agent xor-1/0: neuron 0 has layer None")
def _(db):
    db.drop_not_null("neuron", "layer")
    db.run("UPDATE neuron SET layer = NULL WHERE core_id = :core", core=db.core("xor-1/0"))


def _update_synapse(db, number: int, assignments: str, label: str = "rich-1/0", **values):
    db.run(
        f"UPDATE synapse SET {assignments} WHERE core_id = :core AND number = :number",
        core=db.core(label),
        number=number,
        **values,
    )


def _dangling(
    name: str, expected: str, number: int, assignments: str, checks: bool = False, **values
):
    @corruption("no-dangling-links", name, f"agent rich-1/0: {expected}", "rich-1")
    def _(db):
        if checks:
            db.ignore_checks("synapse")
        _update_synapse(db, number, assignments, **values)


_dangling("to-missing-neuron", "synapse 3 goes to missing neuron 9", 3, "to_neuron = 9")
_dangling("from-missing-neuron", "synapse 3 comes from missing neuron 9", 3, "from_neuron = 9")
_dangling(
    "block-from-missing-sensor", "synapse 0 comes from missing sensor 9", 0, "from_sensor = 9"
)
_dangling(
    "single-from-missing-sensor", "synapse 1 comes from missing sensor 9", 1, "from_sensor = 9"
)
_dangling(
    "all-names-missing-sensor",
    "synapse 2 comes from missing sensor 9",
    2,
    "sensor_list = :sensors",
    sensors="[0, 9]",
)
_dangling(
    "single-index-past-sensor", "synapse 1 reads element 3 outside sensor 1", 1, "sensor_index = 3"
)
_dangling(
    "single-index-negative",
    "synapse 1 reads element -1 outside sensor 1",
    1,
    "sensor_index = -1",
    checks=True,
)
_dangling(
    "unknown-link-type",
    "synapse 3 has unknown link type 'bogus'",
    3,
    "link_type = 'bogus'",
    checks=True,
)
_dangling(
    "two-sources",
    "synapse 3 (neuron) does not have exactly one matching source",
    3,
    "from_sensor = 0",
    checks=True,
)
_dangling(
    "source-of-wrong-kind",
    "synapse 0 (block) does not have exactly one matching source",
    0,
    "from_sensor = NULL, from_neuron = 0",
    checks=True,
)


@corruption(
    "no-dangling-links",
    "synapse-of-missing-core",
    "core 999 (no agent): synapse 3 belongs to missing core 999",
    None,
)
def _(db):
    _update_synapse(db, 3, "core_id = 999")


for _name, _column, _expected in (
    (
        "actuator-input-reads-missing-neuron",
        "neuron_number",
        "actuator 0 input 0 reads missing neuron 9",
    ),
    (
        "actuator-input-of-missing-actuator",
        "actuator_number",
        "actuator 9 input 0 belongs to missing actuator 9",
    ),
):

    @corruption("no-dangling-links", _name, f"agent rich-1/0: {_expected}", "rich-1")
    def _(db, column=_column):
        db.run(
            f"UPDATE actuator_input SET {column} = 9 WHERE core_id = :core AND position = 0",
            core=db.core("rich-1/0"),
        )


@corruption(
    "weight-lengths",
    "json-length-differs",
    "agent xor-1/0: synapse 0 has 1 weights but vector length 2",
)
def _(db):
    db.ignore_checks("synapse")
    _update_synapse(db, 0, "weights = :w", "xor-1/0", w="[0.5]")


@corruption(
    "weight-lengths",
    "block-longer-than-sensor",
    "agent xor-1/0: synapse 0 (block) has vector length 3, its source 2",
)
def _(db):
    _update_synapse(db, 0, "vector_length = 3, weights = :w", "xor-1/0", w="[0.1, 0.2, 0.3]")


@corruption(
    "weight-lengths",
    "sensor-longer-than-block",
    "agent xor-1/0: synapse 0 (block) has vector length 2, its source 3",
)
def _(db):
    db.run("UPDATE sensor SET vector_length = 3 WHERE core_id = :core", core=db.core("xor-1/0"))


@corruption(
    "weight-lengths",
    "all-shorter-than-sensors",
    "agent rich-1/0: synapse 2 (all) has vector length 4, its source 5",
    "rich-1",
)
def _(db):
    _update_synapse(db, 2, "vector_length = 4, weights = :w", w="[0.1, 0.2, 0.3, 0.4]")


@corruption(
    "weight-lengths",
    "neuron-link-wider-than-one",
    "agent rich-1/0: synapse 3 (neuron) has vector length 2, its source 1",
    "rich-1",
)
def _(db):
    db.ignore_checks("synapse")
    _update_synapse(db, 3, "vector_length = 2, weights = :w", w="[0.1, 0.2]")


for _name, _weights, _checks in (
    ("weights-strings", '["a"]', False),
    ("weights-booleans", "[true]", False),
    ("weights-object", '{"a": 1}', True),
):

    @corruption(
        "weight-lengths",
        _name,
        "agent rich-1/0: synapse 3 has weights that are not a list of numbers",
        "rich-1",
    )
    def _(db, weights=_weights, checks=_checks):
        if checks:
            db.ignore_checks("synapse")
        _update_synapse(db, 3, "weights = :w", w=weights)


@corruption(
    "actuator-fan-in",
    "too-many-inputs",
    "agent rich-1/0: actuator 0 has 3 inputs for a vector of 2",
    "rich-1",
)
def _(db):
    db.run(
        "INSERT INTO actuator_input (core_id, actuator_number, position, neuron_number)"
        " VALUES (:core, 0, 2, 0)",
        core=db.core("rich-1/0"),
    )


@corruption(
    "actuator-fan-in",
    "vector-shrunk",
    "agent rich-1/0: actuator 0 has 2 inputs for a vector of 1",
    "rich-1",
)
def _(db):
    db.run("UPDATE actuator SET vector_length = 1 WHERE core_id = :core", core=db.core("rich-1/0"))


@corruption(
    "actuator-fan-in",
    "neuron-read-twice",
    "agent rich-1/0: actuator 0 reads neuron 1 twice",
    "rich-1",
)
def _(db):
    db.drop_unique("actuator_input", "uq_actuator_input_core_id_actuator_number_neuron_number")
    db.run(
        "UPDATE actuator_input SET neuron_number = 1 WHERE core_id = :core AND position = 1",
        core=db.core("rich-1/0"),
    )


for _name, _label, _number, _assignment, _expected in (
    (
        "unknown-activation",
        "xor-1/0",
        0,
        "activation = 'bogus'",
        "neuron 0 has unknown activation function 'bogus'",
    ),
    (
        "unknown-learning",
        "xor-1/0",
        0,
        "learning = 'bogus'",
        "neuron 0 has unknown learning method 'bogus'",
    ),
    (
        "too-few-learning-parameters",
        "rich-1/0",
        2,
        "parameters = '[]'",
        "neuron 2 (hebbian) has 0 learning parameters, needs 1",
    ),
    (
        "too-many-learning-parameters",
        "xor-1/0",
        0,
        "parameters = '[0.1]'",
        "neuron 0 (none) has 1 learning parameters, needs 0",
    ),
    (
        "learning-method-changed",
        "xor-1/0",
        0,
        "learning = 'neuromodulation'",
        "neuron 0 (neuromodulation) has 0 learning parameters, needs 5",
    ),
    (
        "parameters-not-a-list",
        "xor-1/0",
        0,
        "parameters = '{}'",
        "neuron 0 (none) has no list of learning parameters, needs 0",
    ),
):

    @corruption("known-tags", _name, f"agent {_label}: {_expected}", _label.split("/")[0])
    def _(db, label=_label, number=_number, assignment=_assignment):
        db.run(
            f"UPDATE neuron SET {assignment} WHERE core_id = :core AND number = :number",
            core=db.core(label),
            number=number,
        )


@corruption(
    "weights-in-bounds",
    "weight-beyond-the-clamp",
    "agent rich-1/0: synapse 3 has weight 1e+308 (index 0) beyond ±31.4159",
    "rich-1",
)
def _(db):
    _update_synapse(db, 3, "weights = :w", w="[1e308]")


@corruption(
    "weights-in-bounds",
    "bias-beyond-the-clamp",
    "agent rich-1/0: neuron 2 has bias -40.0 beyond ±31.4159",
    "rich-1",
)
def _(db):
    db.run(
        "UPDATE neuron SET bias = -40 WHERE core_id = :core AND number = 2",
        core=db.core("rich-1/0"),
    )


@corruption(
    "substrate-rows",
    "substrate-core-without-substrate",
    "agent sub-1/0 is a substrate core without its substrate row",
    "sub-1",
)
def _(db):
    db.run("DELETE FROM substrate_port WHERE core_id = :core", core=db.core("sub-1/0"))
    db.run("DELETE FROM substrate WHERE core_id = :core", core=db.core("sub-1/0"))


@corruption(
    "substrate-rows",
    "neural-core-with-substrate",
    "agent xor-1/0 is a neural core with a substrate row",
)
def _(db):
    db.run(
        "INSERT INTO substrate (core_id, densities, link_form, plasticity, weight_threshold,"
        " weight_scale, weight_saturation)"
        " SELECT :core, densities, link_form, plasticity, weight_threshold, weight_scale,"
        " weight_saturation FROM substrate WHERE core_id = :sub",
        core=db.core("xor-1/0"),
        sub=db.core("sub-1/0"),
    )


@corruption(
    "substrate-rows",
    "port-without-substrate",
    "agent sub-1/0: substrate input port 0 has no substrate row",
    "sub-1",
)
def _(db):
    db.run("DELETE FROM substrate WHERE core_id = :core", core=db.core("sub-1/0"))


@corruption(
    "substrate-rows",
    "port-side",
    "agent sub-1/0: a substrate port has side 'hidden', not input or output",
    "sub-1",
)
def _(db):
    db.ignore_checks("substrate_port")
    db.run(
        "INSERT INTO substrate_port (core_id, side, number, name, vector_length, geometry)"
        " VALUES (:core, 'hidden', 0, 'h', 3, '[]')",
        core=db.core("sub-1/0"),
    )


def _update_substrate(db, assignment: str, table: str = "substrate", where: str = "") -> None:
    db.ignore_checks(table)
    db.run(f"UPDATE {table} SET {assignment} WHERE core_id = :core{where}", core=db.core("sub-1/0"))


for _name, _expected, _apply in (
    (
        "densities-of-other-dimensions",
        "substrate densities [1, 1, 3, 3] must be 3 numbers (its dimensions)",
        lambda db: _update_substrate(db, "densities = '[1, 1, 3, 3]'"),
    ),
    (
        "densities-not-integers",
        'substrate densities [1, "a", 3] are not a list of integers',
        lambda db: _update_substrate(db, """densities = '[1, "a", 3]'"""),
    ),
    (
        "zero-resolution",
        "substrate densities [1, 0, 3] must be 3 numbers (its dimensions): depth >= 0",
        lambda db: _update_substrate(db, "densities = '[1, 0, 3]'"),
    ),
    (
        "link-form",
        "unknown substrate link form 'l2l_recurrent'",
        lambda db: _update_substrate(db, "link_form = 'l2l_recurrent'"),
    ),
    (
        "threshold",
        "substrate weight threshold 1.5 is not in [0, 1)",
        lambda db: _update_substrate(db, "weight_threshold = 1.5"),
    ),
    (
        "saturation",
        "substrate weight saturation must be > 0",
        lambda db: _update_substrate(db, "weight_saturation = 0"),
    ),
    (
        "geometry-that-does-not-hold-its-values",
        "substrate input port xor_input has geometry [3] for 2 values",
        lambda db: _update_substrate(
            db, "geometry = '[3]'", "substrate_port", " AND side = 'input'"
        ),
    ),
    (
        "no-output-port",
        "a substrate needs at least one input port and one output port",
        lambda db: db.run(
            "DELETE FROM substrate_port WHERE core_id = :core AND side = 'output'",
            core=db.core("sub-1/0"),
        ),
    ),
    (
        "sensor-not-a-cpp",
        "sensor 0 of a substrate core must be a CPP of a 3-dimensional substrate",
        lambda db: _update_substrate(db, "name = 'xor_input'", "sensor"),
    ),
    (
        "cpp-of-the-wrong-length",
        "CPP cartesian gives 6 values, not 4",
        lambda db: db.run(
            "INSERT INTO sensor (core_id, number, name, vector_length, parameters)"
            " VALUES (:core, 5, 'cartesian', 4, '{}')",
            core=db.core("sub-1/0"),
        ),
    ),
    (
        "iow-without-plasticity",
        "CPP iow (sensor 5) reads a link's state, which only a plastic substrate (iterative, "
        "abcn) has, not one of plasticity 'none'",
        lambda db: db.run(
            "INSERT INTO sensor (core_id, number, name, vector_length, parameters)"
            " VALUES (:core, 5, 'iow', 3, '{}')",
            core=db.core("sub-1/0"),
        ),
    ),
    (
        "two-ceps",
        "a substrate core has exactly one CEP (one of set_weight, weight_expression for "
        "plasticity 'none'), not 2",
        lambda db: db.run(
            "INSERT INTO actuator (core_id, number, name, vector_length, parameters)"
            " VALUES (:core, 1, 'set_weight', 1, '{}')",
            core=db.core("sub-1/0"),
        ),
    ),
    (
        "actuator-not-a-cep",
        "actuator 0 of a substrate core of plasticity 'none' must be its CEP (set_weight of 1, "
        "weight_expression of 2), not 'xor_output' of 1",
        lambda db: _update_substrate(db, "name = 'xor_output'", "actuator"),
    ),
    (
        "cep-of-another-plasticity",
        "actuator 0 of a substrate core of plasticity 'abcn' must be its CEP (set_abcn of 5), "
        "not 'set_weight' of 1",
        lambda db: _update_substrate(db, "plasticity = 'abcn'"),
    ),
):
    corruption("substrate-valid", _name, f"agent sub-1/0: {_expected}", "sub-1")(_apply)


def _as_steady_run(db, lives: bool, species: str | None) -> None:
    """xor-1 as a flatland-food run that has counted 2 evaluations: with or without the life of
    each (one per agent), its agents of `species`."""
    db.run("UPDATE population SET scape = 'flatland-food', evaluations = 2 WHERE name = 'xor-1'")
    for serial in (0, 1):
        agent = db.agent(f"xor-1/{serial}")
        db.run("UPDATE agent SET species = :s WHERE id = :agent", s=species, agent=agent)
        if lives:
            db.run(
                "INSERT INTO life (population_id, agent_id, species, evaluation, phase,"
                " start_step, end_step, fitness, plants, poison, prey, cause)"
                " SELECT population_id, id, 'prey', :e, 0, 0, 10, 1.0, 1, 0, 0, 'energy'"
                " FROM agent WHERE id = :agent",
                e=serial + 1,
                agent=agent,
            )


@corruption(
    "steady-state-rows",
    "lives-missing",
    "population xor-1 (flatland-food, 2 evaluations) has 0 life rows, one per evaluation",
)
def _(db):
    _as_steady_run(db, lives=False, species="prey")


@corruption(
    "steady-state-rows",
    "agents-without-species",
    "population xor-1 (flatland-food, 2 evaluations): none of its 2 agents has a species",
)
def _(db):
    _as_steady_run(db, lives=True, species=None)


# --- tests ----------------------------------------------------------------------------------------


def test_every_invariant_has_corruptions():
    assert {c.invariant for c in CORRUPTIONS.values()} == set(INVARIANTS)


@pytest.mark.parametrize("name", CORRUPTIONS)
def test_check_reports_exactly_the_broken_invariant(database, dxnn, name):
    corruption = CORRUPTIONS[name]
    assert_clean(dxnn, database)
    with editing(database) as db:
        corruption.apply(db)
    assert_reports(dxnn, database, corruption.invariant, corruption.expected)


def test_a_dead_agent_may_lack_its_core(database, dxnn):
    with editing(database) as db:
        CORRUPTIONS["one-core-per-agent/alive-without-core"].apply(db)
        db.run(
            "UPDATE agent SET status = 'dead', died_generation = 0 WHERE id = :agent",
            agent=db.agent("xor-1/0"),
        )
    assert_clean(dxnn, database)


def _one_per_invariant() -> list[str]:
    first: dict[str, str] = {}
    for name, corruption in CORRUPTIONS.items():
        if corruption.population is not None:
            first.setdefault(corruption.invariant, name)
    return list(first.values())


@pytest.mark.parametrize("name", _one_per_invariant())
def test_population_option_checks_only_that_population(database, dxnn, name):
    corruption = CORRUPTIONS[name]
    with editing(database) as db:
        corruption.apply(db)
    assert_clean(dxnn, database, "--population", "xor-2")
    assert_reports(
        dxnn,
        database,
        corruption.invariant,
        corruption.expected,
        "--population",
        corruption.population,
    )


def test_clean_population_reports_its_name(database, dxnn):
    result = dxnn("db", "check", "--db", database, "--population", "xor-2")
    assert result.returncode == 0, result.stderr
    assert result.stdout == f"population xor-2: all {len(INVARIANTS)} invariants hold\n"


def test_unknown_population_is_one_line_and_status_2(database, dxnn_subprocess):
    result = dxnn_subprocess("db", "check", "--db", database, "--population", "nope")
    assert result.returncode == 2
    assert result.stdout == ""
    assert len(result.stderr.splitlines()) == 1
    assert result.stderr.startswith("error: no population named 'nope'"), result.stderr


# --- malformed JSON ------------------------------------------------------------------------


def test_all_link_whose_sensor_list_is_not_a_list_is_reported(database, dxnn):
    assert_clean(dxnn, database)
    with editing(database) as db:
        _update_synapse(db, 2, "sensor_list = :sensors", sensors="5")
    result = dxnn("db", "check", "--db", database)
    assert "Traceback" not in result.stderr, result.stderr
    assert result.returncode == 1, result.stdout
    assert any(
        message.startswith("agent rich-1/0: synapse 2") for _, message in violations(result.stdout)
    ), result.stdout


def test_weights_that_are_not_json_are_reported(sqlite_url, dxnn):
    url = build_database(sqlite_url)
    with editing(url) as db:
        db.ignore_checks("synapse")
        _update_synapse(db, 3, "weights = 'not json'")
    assert_reports(
        dxnn,
        url,
        "weight-lengths",
        "agent rich-1/0: synapse 3 has weights that are not a list of numbers",
    )


def _flagged_agents() -> list[tuple[str, str]]:
    """(corruption, agent label) for every corruption that names the agent it breaks."""
    found = []
    for name, corruption in CORRUPTIONS.items():
        match = re.search(r"agent ([\w.-]+/\d+)", corruption.expected)
        if match:
            found.append((name, match.group(1)))
    return found


@pytest.mark.parametrize("name, label", _flagged_agents(), ids=[n for n, _ in _flagged_agents()])
def test_show_and_export_of_a_flagged_agent_warn_in_one_line(
    sqlite_url, dxnn, tmp_path, name, label
):
    """`dxnn show` / `dxnn export` of an agent `db check` flags: shown or exported as stored with
    one `warning:` line naming the invariant, or, when its rows cannot even be read as a
    genotype, refused in one `error:` line; never a traceback."""
    database = build_database(sqlite_url)
    corruption = CORRUPTIONS[name]
    with editing(database) as db:
        corruption.apply(db)
    for argv in (
        ["show", label],
        ["show", label, "--tuples"],
        ["export", label, "-o", str(tmp_path / "agent.json")],
    ):
        result = dxnn(*argv, "--db", database)
        assert "Traceback" not in result.stderr, result.stderr
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        assert len(lines) == 1, (argv, result.stderr)
        if result.returncode == 0:
            assert lines[0].startswith("warning: ") and corruption.invariant in lines[0], lines
        else:
            assert result.returncode == 2 and lines[0].startswith("error: "), (argv, lines)


# --- a steady-state run's own rows, on a real run ---------------------------------------------


@pytest.fixture(scope="module")
def steady_run(tmp_path_factory) -> Path:
    """A small flatland-food run (600 evaluations: a world_stat row at 500 and at the end)."""
    path = tmp_path_factory.mktemp("steady") / "food.sqlite"
    store = open_store(f"sqlite:///{path}")
    sets = ["population_size=3", "scape.world={max_age = 800}", "max_evaluations=600"]
    name, _ = new_population(
        store, "flatland-food", resolve("flatland-food", sets=sets), name="ff", seed=3
    )
    make_driver(store, name).run()
    store.dispose()
    return path


@pytest.fixture
def steady_copy(steady_run, tmp_path) -> str:
    copy = tmp_path / "copy.sqlite"
    shutil.copyfile(steady_run, copy)
    return f"sqlite:///{copy}"


def test_a_steady_run_downgraded_then_upgraded_fails_the_check(steady_copy, dxnn):
    """`db downgrade` below the steady-state tables drops every life, world_stat and species;
    the upgrade brings the tables back empty: the check names what is gone."""
    assert_clean(dxnn, steady_copy)
    assert dxnn("db", "downgrade", "0005", "--yes", "--db", steady_copy).returncode == 0
    assert dxnn("db", "upgrade", "--db", steady_copy).returncode == 0
    result = dxnn("db", "check", "--db", steady_copy)
    assert result.returncode == 1, result.stdout + result.stderr
    reported = violations(result.stdout)
    assert {name for name, _ in reported} == {"steady-state-rows"}, result.stdout
    where = "population ff (flatland-food, 600 evaluations)"
    assert [message for _, message in reported] == [
        f"{where} has 0 life rows, one per evaluation",
        f"{where} lacks 1 of its 1 world_stat rows of the prey (one every 500 evaluations), "
        "the first at 500",
        f"{where}: none of its {_agents(steady_copy)} agents has a species",
    ]


def _agents(url: str) -> int:
    with editing(url) as db:
        return db.one("SELECT count(*) FROM agent")


@pytest.mark.parametrize(
    "edit, expected",
    [
        ("DELETE FROM life WHERE evaluation = 7", "has 599 life rows, one per evaluation"),
        (
            "DELETE FROM world_stat WHERE evaluations = 500",
            "lacks 1 of its 1 world_stat rows of the prey (one every 500 evaluations), the "
            "first at 500",
        ),
        (
            "UPDATE agent SET species = 'predator' WHERE serial = 0",
            "1 agents have species 'predator', not its own",
        ),
        (
            "UPDATE life SET species = 'predator' WHERE evaluation = 7",
            "1 lives are not of their agent's species, the first life 7 of the predator by ff/",
        ),
    ],
    ids=["a-life-gone", "a-stat-gone", "agent-of-another-species", "life-of-another-species"],
)
def test_a_steady_run_with_rows_edited_away_fails_the_check(steady_copy, dxnn, edit, expected):
    assert_clean(dxnn, steady_copy)
    with editing(steady_copy) as db:
        db.run(edit)
    result = dxnn("db", "check", "--db", steady_copy)
    assert result.returncode == 1, result.stdout + result.stderr
    reported = violations(result.stdout)
    assert {name for name, _ in reported} == {"steady-state-rows"}, result.stdout
    assert any(expected in message for _, message in reported), result.stdout
