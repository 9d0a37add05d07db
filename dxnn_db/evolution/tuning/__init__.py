"""The tuning phase (spec §3): targeted local search over an agent's newest neurons.

A strategy is an ask/tell `Tuner` (tuner.py) over a `TuningProblem` (problem.py): it proposes
one candidate at a time and hears back its fitness, while the base class counts evaluations,
keeps the best parameters and stops at the goal or the budget, so every strategy is counted and
stopped the same way, and checkpoints the same way (`state()` / `restore`). The generational
driver runs a whole phase on a private scape with `run(job)`; the steady-state driver tells a
tuner one life at a time. Adding a strategy is one module with one `@strategy("name")` Tuner
subclass (see rim.py) and its name in dxnn_db/catalog.py, which configuration validation reads
without importing this package.
"""

from __future__ import annotations

import importlib
import json
import pkgutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from ... import catalog
from ...config import Config
from ...records import TuningWrite
from ...rng import Purpose, generator
from ...runtime.phenotype import Phenotype
from ...sims.base import Scape
from ...sims.registry import make_scape
from .problem import TuningProblem, targeted_neurons
from .tuner import Tuner

T = TypeVar("T")
_STRATEGIES: dict[str, type[Tuner]] = {}
_NOT_STRATEGIES = ("problem", "tuner")  # the modules of this package that register nothing
_loaded: list[bool] = []  # whether every strategy module has been imported


def strategy(name: str) -> Callable[[type[Tuner]], type[Tuner]]:
    """Register a Tuner subclass under a name of catalog.TUNING_STRATEGIES."""

    def register(cls: type[Tuner]) -> type[Tuner]:
        if name not in catalog.TUNING_STRATEGIES:
            raise ValueError(f"tuning strategy {name!r} is not in dxnn_db/catalog.py")
        cls.name = name
        _STRATEGIES[name] = cls
        return cls

    return register


def strategies() -> tuple[str, ...]:
    """The registered strategies: every module of this package registers its own (imported on
    the first call: listing the package costs more than a short tuning phase)."""
    if not _loaded:
        for module in pkgutil.iter_modules(__path__):
            if module.name not in _NOT_STRATEGIES:
                importlib.import_module(f"{__name__}.{module.name}")
        _loaded.append(True)
    return tuple(_STRATEGIES)


def start(problem: TuningProblem, rng: np.random.Generator) -> Tuner:
    """A new tuner of the configured strategy (`config.tuning`), drawing from `rng` (the agent's
    tuning stream) and nothing else."""
    strategies()
    return _STRATEGIES[problem.config.tuning](problem, rng)


def restore(problem: TuningProblem, state: dict[str, Any]) -> Tuner:
    """The tuner a `Tuner.state()` checkpoint describes, on the problem rebuilt from the same
    genotype, configuration and budget: it makes the same asks as the original would have."""
    strategies()
    return _STRATEGIES[problem.config.tuning].from_state(problem, state)


class Episodes:
    """Evaluates candidates on a private scape with one episode seed (spec §3: random scapes
    compare like with like). Runs the champion test the scape asks for — after an improving
    evaluation, or after every one when `always_test` — which is not an evaluation; keeps the
    latest test's (or the solution's) description for the tuning row."""

    def __init__(self, phenotype: Phenotype, scape: Scape, episode_seed: int) -> None:
        self.phenotype = phenotype
        self.scape = scape
        self.episode_seed = episode_seed
        self.champion_test: dict[str, Any] | None = None

    def evaluate(self, params: np.ndarray, best_fitness: float) -> tuple[float, bool]:
        """One evaluation of `params`, the tuner's best so far being `best_fitness`: (fitness,
        goal reached)."""
        net = self.phenotype.with_params(params)
        result = self.scape.evaluate(net, self.episode_seed)
        goal = result.goal
        improves = result.fitness > best_fitness
        if result.needs_test and (improves or result.always_test) and not goal:
            goal, self.champion_test = self.scape.champion_test(net)
        elif goal:
            self.champion_test = self.scape.describe_solution(net)
        return result.fitness, goal


def step(tuner: Tuner, episodes: Episodes) -> None:
    """One evaluation of a tuning phase: ask, evaluate, tell."""
    params = tuner.ask()
    fitness, goal = episodes.evaluate(params, tuner.best_fitness)
    tuner.tell(fitness, goal)


def tune(tuner: Tuner, episodes: Episodes) -> None:
    """A whole tuning phase: one step after another, until the tuner is done."""
    while not tuner.done:
        step(tuner, episodes)


@dataclass(frozen=True)
class TuningJob:
    """Everything one agent's tuning phase needs: plain data, so it can go to a worker process."""

    serial: int
    generation: int
    seed: int
    phenotype: Phenotype
    scape: str
    scape_options: dict[str, Any]
    config: Config
    budget: int  # evaluations left in the run: no agent may use more


@dataclass(frozen=True)
class TuningResult:
    serial: int
    params: np.ndarray
    fitness: float
    evaluations: int
    goal_evaluation: int | None
    best_evaluation: int
    max_mistakes: int
    champion_test: dict[str, Any] | None
    wall_time: float


_scapes: dict[tuple[str, str], Scape] = {}


def _scape(name: str, options: dict[str, Any]) -> Scape:
    """The process's simulation of a scape, made once (an evaluation leaves no state in it)."""
    key = (name, json.dumps(options, sort_keys=True, default=str))
    if key not in _scapes:
        _scapes[key] = make_scape(name, options)
    return _scapes[key]


class _Phase:
    """One agent's tuning phase, advanced one evaluation at a time (its own time measured)."""

    def __init__(self, job: TuningJob) -> None:
        started = time.perf_counter()
        self.job = job
        episode_seed = int(
            generator(job.seed, job.generation, job.serial, Purpose.EPISODE).integers(2**63 - 1)
        )
        self.episodes = Episodes(job.phenotype, _scape(job.scape, job.scape_options), episode_seed)
        self.problem = TuningProblem.of(job.phenotype, job.config, job.budget)
        self.tuner = start(
            self.problem, generator(job.seed, job.generation, job.serial, Purpose.TUNING)
        )
        self.wall_time = time.perf_counter() - started

    def step(self) -> None:
        started = time.perf_counter()
        step(self.tuner, self.episodes)
        self.wall_time += time.perf_counter() - started

    def result(self) -> TuningResult:
        tuner = self.tuner
        return TuningResult(
            serial=self.job.serial,
            params=tuner.best_params,
            fitness=tuner.best_fitness,
            evaluations=tuner.evaluations,
            goal_evaluation=tuner.goal_evaluation,
            best_evaluation=tuner.best_evaluation,
            max_mistakes=self.problem.max_mistakes,
            champion_test=self.episodes.champion_test,
            wall_time=self.wall_time,
        )


def run_group(jobs: Sequence[TuningJob]) -> list[TuningResult]:
    """The tuning phases of a lockstep group (config.lockstep_group agents), in memory, no
    database access (a top-level function, for process pools). The paper's agents tune
    concurrently and the population stops at the first solution: here, at each tick every agent
    still tuning performs its next evaluation, and at the tick where one reaches the goal the
    others stop too. An agent's phase is its own (its randomness is keyed by its serial), so
    each result is that phase cut at the group's goal tick, the same in any process."""
    phases = [_Phase(job) for job in jobs]
    tuning = [phase for phase in phases if not phase.tuner.done]
    while tuning:
        for phase in tuning:
            phase.step()
        if any(phase.tuner.goal_evaluation is not None for phase in tuning):
            break
        tuning = [phase for phase in tuning if not phase.tuner.done]
    return [phase.result() for phase in phases]


def run(job: TuningJob) -> TuningResult:
    """One agent's whole tuning phase (a group of one)."""
    return run_group([job])[0]


def tuning_write(
    agent_id: int, core_id: int, phenotype: Phenotype, result: TuningResult
) -> TuningWrite:
    """A tuning phase's result as the rows to write (both drivers and the queue's workers)."""
    changes = phenotype.changes(result.params)
    return TuningWrite(
        agent_id=agent_id,
        core_id=core_id,
        fitness=result.fitness,
        evaluations=result.evaluations,
        goal_evaluation=result.goal_evaluation,
        best_evaluation=result.best_evaluation,
        max_mistakes=result.max_mistakes,
        champion_test=result.champion_test,
        wall_time=result.wall_time,
        synapse_weights=changes.synapse_weights,
        neuron_bias=changes.neuron_bias,
        neuron_parameters=changes.neuron_parameters,
    )


def lockstep_groups(items: Sequence[T], size: int) -> list[Sequence[T]]:
    """`items` (a generation's agents in serial order) cut into lockstep groups of `size`. A
    group's results are written together, so the agents still to tune after a resume are whole
    groups and cut the same way again."""
    return [items[i : i + size] for i in range(0, len(items), size)]


__all__ = [
    "Episodes",
    "Tuner",
    "TuningJob",
    "TuningProblem",
    "TuningResult",
    "lockstep_groups",
    "restore",
    "run",
    "run_group",
    "start",
    "strategies",
    "strategy",
    "targeted_neurons",
    "tune",
    "tuning_write",
]
