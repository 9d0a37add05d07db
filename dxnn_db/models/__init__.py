"""ORM tables: the paper's tuples (population, DXNN, core, neurons …) and their history."""

from .base import Base
from .genome import (
    GENOME_TABLES,
    Actuator,
    ActuatorInput,
    Core,
    Neuron,
    Sensor,
    Substrate,
    SubstratePort,
    Synapse,
)
from .history import GenerationStat, Mutation, OffspringPlan, Tuning
from .population import Agent, Population
from .world import Life, PoolEntry, WorldCheckpoint, WorldStat

__all__ = [
    "GENOME_TABLES",
    "Actuator",
    "ActuatorInput",
    "Agent",
    "Base",
    "Core",
    "GenerationStat",
    "Life",
    "PoolEntry",
    "Mutation",
    "Neuron",
    "OffspringPlan",
    "Population",
    "Sensor",
    "Substrate",
    "SubstratePort",
    "Synapse",
    "Tuning",
    "WorldCheckpoint",
    "WorldStat",
]
