"""Core, sensors, actuators, neurons and synapses: one agent's genotype as rows.

Every element is numbered within its core and every link refers to those numbers through
composite foreign keys (core_id, number), so a genotype can be copied with INSERT ... SELECT
statements that only substitute the core id.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import (
    JSON,
    CheckConstraint,
    ForeignKey,
    ForeignKeyConstraint,
    Index,
    String,
    UniqueConstraint,
)
from sqlalchemy.orm import Mapped, mapped_column

from ..catalog import SUBSTRATE_LINK_FORMS, SUBSTRATE_PLASTICITY
from ..genotype import CORE_KINDS, LINK_TYPES
from .base import Base, one_of


class Core(Base):
    """{Id, SensorList, ActuatorList, ParameterList, SupervisedNeuronIds, Generation, History}."""

    __tablename__ = "core"
    __table_args__ = (CheckConstraint(one_of("kind", CORE_KINDS), name="kind"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    agent_id: Mapped[int] = mapped_column(ForeignKey("agent.id", ondelete="CASCADE"), unique=True)
    kind: Mapped[str] = mapped_column(String(16), default="neural")
    # +1 each time the agent passes a topological mutation phase.
    generation: Mapped[int] = mapped_column(default=0)
    parameters: Mapped[dict[str, Any]] = mapped_column(default=dict)


class Sensor(Base):
    __tablename__ = "sensor"
    __table_args__ = (
        UniqueConstraint("core_id", "number"),
        CheckConstraint("vector_length > 0", name="vector_length"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    core_id: Mapped[int] = mapped_column(ForeignKey("core.id", ondelete="CASCADE"))
    number: Mapped[int]
    name: Mapped[str] = mapped_column(String(100))  # the sensor program's tag
    vector_length: Mapped[int]
    parameters: Mapped[dict[str, Any]] = mapped_column(default=dict)


class Actuator(Base):
    __tablename__ = "actuator"
    __table_args__ = (
        UniqueConstraint("core_id", "number"),
        CheckConstraint("vector_length > 0", name="vector_length"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    core_id: Mapped[int] = mapped_column(ForeignKey("core.id", ondelete="CASCADE"))
    number: Mapped[int]
    name: Mapped[str] = mapped_column(String(100))
    vector_length: Mapped[int]
    parameters: Mapped[dict[str, Any]] = mapped_column(default=dict)


class Neuron(Base):
    """{Id, InputList, OutputList, AF, LM, WeightList, ParameterList, Generation}.

    The InputList is the synapses into the neuron; the OutputList is derived, not stored."""

    __tablename__ = "neuron"
    __table_args__ = (
        UniqueConstraint("core_id", "number"),
        CheckConstraint("layer >= 0 AND layer < 1", name="layer"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    core_id: Mapped[int] = mapped_column(ForeignKey("core.id", ondelete="CASCADE"))
    number: Mapped[int]
    layer: Mapped[float]
    activation: Mapped[str] = mapped_column(String(32))
    learning: Mapped[str] = mapped_column(String(32), default="none")
    generation: Mapped[int] = mapped_column(default=0)
    bias: Mapped[float | None]
    parameters: Mapped[list[Any]] = mapped_column(default=list)  # learning parameters


class ActuatorInput(Base):
    """One entry of an actuator's fan-in: the neuron whose output fills `position` of its vector."""

    __tablename__ = "actuator_input"
    __table_args__ = (
        UniqueConstraint("core_id", "actuator_number", "position"),
        UniqueConstraint("core_id", "actuator_number", "neuron_number"),
        CheckConstraint("position >= 0", name="position"),
        ForeignKeyConstraint(
            ["core_id", "actuator_number"],
            ["actuator.core_id", "actuator.number"],
            ondelete="CASCADE",
        ),
        ForeignKeyConstraint(
            ["core_id", "neuron_number"], ["neuron.core_id", "neuron.number"], ondelete="CASCADE"
        ),
        Index(None, "core_id", "neuron_number"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    core_id: Mapped[int]  # the composite foreign keys imply the core: no third check per row
    actuator_number: Mapped[int]
    position: Mapped[int]
    neuron_number: Mapped[int]


# Exactly one source, matching the link type; the element index only for single links.
SYNAPSE_SOURCE = (
    "(link_type = 'neuron' AND from_neuron IS NOT NULL AND from_sensor IS NULL"
    " AND sensor_list IS NULL)"
    " OR (link_type IN ('single', 'block') AND from_sensor IS NOT NULL AND from_neuron IS NULL"
    " AND sensor_list IS NULL)"
    " OR (link_type = 'all' AND sensor_list IS NOT NULL AND from_neuron IS NULL"
    " AND from_sensor IS NULL)"
)


class Synapse(Base):
    """An InputList entry {From_Id, Vector_Length} of neuron `to_neuron`, with its weights."""

    __tablename__ = "synapse"
    __table_args__ = (
        UniqueConstraint("core_id", "number"),
        CheckConstraint(one_of("link_type", LINK_TYPES), name="link_type"),
        CheckConstraint(SYNAPSE_SOURCE, name="one_source"),
        CheckConstraint(
            "(link_type = 'single') = (sensor_index IS NOT NULL)", name="index_iff_single"
        ),
        CheckConstraint("sensor_index IS NULL OR sensor_index >= 0", name="sensor_index"),
        CheckConstraint(
            "vector_length > 0 AND (link_type IN ('block', 'all') OR vector_length = 1)",
            name="vector_length",
        ),
        CheckConstraint("json_array_length(weights) = vector_length", name="weight_count"),
        ForeignKeyConstraint(
            ["core_id", "to_neuron"], ["neuron.core_id", "neuron.number"], ondelete="CASCADE"
        ),
        ForeignKeyConstraint(
            ["core_id", "from_neuron"], ["neuron.core_id", "neuron.number"], ondelete="CASCADE"
        ),
        ForeignKeyConstraint(
            ["core_id", "from_sensor"], ["sensor.core_id", "sensor.number"], ondelete="CASCADE"
        ),
        Index(None, "core_id", "to_neuron"),
        Index(None, "core_id", "from_neuron"),
        Index(None, "core_id", "from_sensor"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    core_id: Mapped[int]  # implied by the foreign key to `to_neuron`: no extra check per row
    number: Mapped[int]
    to_neuron: Mapped[int]
    link_type: Mapped[str] = mapped_column(String(16))
    from_neuron: Mapped[int | None]
    from_sensor: Mapped[int | None]
    sensor_list: Mapped[list[Any] | None] = mapped_column(
        JSON(none_as_null=True)
    )  # sensor numbers of an `all` link, in order
    sensor_index: Mapped[int | None]  # element of the sensor's vector, for `single`
    vector_length: Mapped[int]
    weights: Mapped[list[Any]]
    modulatory: Mapped[bool] = mapped_column(default=False)


class Substrate(Base):
    """What a substrate core is besides its CPPN (genotype.SubstrateGene): one row per substrate
    core; its CPPs and CEP are the core's sensor and actuator rows."""

    __tablename__ = "substrate"
    __table_args__ = (
        CheckConstraint(one_of("link_form", SUBSTRATE_LINK_FORMS), name="link_form"),
        CheckConstraint(one_of("plasticity", SUBSTRATE_PLASTICITY), name="plasticity"),
        # depth, then at least one resolution per coordinate (D = port dimensions + 2 >= 3)
        CheckConstraint("json_array_length(densities) >= 3", name="densities"),
        CheckConstraint("weight_threshold >= 0 AND weight_threshold < 1", name="weight_threshold"),
        CheckConstraint("weight_scale > 0", name="weight_scale"),
        CheckConstraint("weight_saturation > 0", name="weight_saturation"),
    )

    core_id: Mapped[int] = mapped_column(
        ForeignKey("core.id", ondelete="CASCADE"), primary_key=True
    )
    densities: Mapped[list[Any]]  # DXNN2's densities: (depth, 1, hidden resolutions…)
    link_form: Mapped[str] = mapped_column(String(32))
    plasticity: Mapped[str] = mapped_column(String(32))
    weight_threshold: Mapped[float]
    weight_scale: Mapped[float]
    weight_saturation: Mapped[float]


SUBSTRATE_SIDES = ("input", "output")


class SubstratePort(Base):
    """A real sensor (side 'input') or actuator ('output') of a substrate core: a sheet of
    neurodes laid out by its geometry (resolutions, first varying fastest; [] is no_geo)."""

    __tablename__ = "substrate_port"
    __table_args__ = (
        CheckConstraint(one_of("side", SUBSTRATE_SIDES), name="side"),
        CheckConstraint("vector_length >= 1", name="vector_length"),
    )

    core_id: Mapped[int] = mapped_column(
        ForeignKey("substrate.core_id", ondelete="CASCADE"), primary_key=True
    )
    side: Mapped[str] = mapped_column(String(8), primary_key=True)
    number: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(100))
    vector_length: Mapped[int]
    geometry: Mapped[list[Any]]


GENOME_TABLES = (Substrate, SubstratePort, Sensor, Actuator, Neuron, Synapse, ActuatorInput)
"""The per-core element tables, in an order that satisfies the foreign keys when inserting."""
