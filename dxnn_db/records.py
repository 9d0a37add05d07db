"""The records the evolution loop and its storage exchange: plain frozen data, no behaviour.

The algorithm (evolution/) decides and the storage (models/storage.py) writes; both import these
and nothing of each other's, so the algorithm calls the storage and never the reverse.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class TunedAgent:
    """A living agent's tuning phase of a generation, as the generation's decision reads it."""

    agent_id: int
    serial: int
    fitness: float
    evaluations: int
    goal_evaluation: int | None
    neurons: int
    fingerprint: str | None
    wall_time: float


@dataclass(frozen=True)
class Selection:
    """The Competition's plan for a generation (evolution/decision.py plans it)."""

    removed: list[int]  # agent ids
    offspring: list[tuple[int, int]]  # (serial, parent agent id)
    next_serial: int
    survivors: int  # how many agents live on


@dataclass(frozen=True)
class Decision:
    """What a finished tuning stage counted (evolution/decision.py decides it)."""

    evaluations: int  # the run's count through this generation
    champion: TunedAgent
    solved: bool
    outcome: str | None  # set when the run ends here
    report: dict[str, Any] | None = None  # the champion's solution report, when it ends


@dataclass(frozen=True)
class GenerationStatistics:
    """A generation's statistics row (evolution/decision.py computes it)."""

    generation: int
    evaluations: int
    population_size: int
    best_fitness: float
    mean_fitness: float
    min_fitness: float
    mean_neurons: float
    diversity: int
    champion_serial: int
    solved: bool
    wall_time: float


@dataclass(frozen=True)
class TuningWrite:
    """One tuning phase's result, as the database stores it."""

    agent_id: int
    core_id: int
    fitness: float
    evaluations: int
    goal_evaluation: int | None
    best_evaluation: int
    max_mistakes: int
    champion_test: dict[str, Any] | None
    wall_time: float
    synapse_weights: dict[int, list[float]]  # changed synapses: number -> all its weights
    neuron_bias: dict[int, float]
    neuron_parameters: dict[int, list[float]]


@dataclass(frozen=True)
class Summary:
    """How a run stands when a driver stops (the `done` event carries the same fields)."""

    name: str
    outcome: str
    generation: int
    evaluations: int
    champion_serial: int | None
    champion_fitness: float | None
    champion_neurons: int | None
