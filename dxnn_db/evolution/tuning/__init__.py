"""The tuning phase (spec §3): targeted local search over an agent's newest neurons.

A strategy is a function `(problem: TuningProblem) -> None` that calls `problem.evaluate` until it
decides to stop (or `problem.done`); `problem` counts every evaluation, tracks the best parameters,
the goal and the budget, so every strategy is counted and stopped the same way. Adding a strategy
is one module with one `@strategy("name")` function (see rim.py) and its name in
dxnn_db/catalog.py, which configuration validation reads without importing this package.
"""

from __future__ import annotations

import importlib
import pkgutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ... import catalog
from ...config import Config
from ...rng import Purpose, generator
from ...runtime.phenotype import Phenotype
from ...sims.registry import make_scape
from .problem import TuningProblem, targeted_neurons

Strategy = Callable[[TuningProblem], None]
_STRATEGIES: dict[str, Strategy] = {}


def strategy(name: str) -> Callable[[Strategy], Strategy]:
    def register(function: Strategy) -> Strategy:
        if name not in catalog.TUNING_STRATEGIES:
            raise ValueError(f"tuning strategy {name!r} is not in dxnn_db/catalog.py")
        _STRATEGIES[name] = function
        return function

    return register


def strategies() -> tuple[str, ...]:
    """The registered strategies: every module of this package registers its own."""
    for module in pkgutil.iter_modules(__path__):
        if module.name != "problem":
            importlib.import_module(f"{__name__}.{module.name}")
    return tuple(_STRATEGIES)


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


def run(job: TuningJob) -> TuningResult:
    """One tuning phase, in memory: no database access (a top-level function, for process pools)."""
    strategies()
    started = time.perf_counter()
    episode_seed = int(
        generator(job.seed, job.generation, job.serial, Purpose.EPISODE).integers(2**63 - 1)
    )
    problem = TuningProblem(
        phenotype=job.phenotype,
        scape=make_scape(job.scape, job.scape_options),
        config=job.config,
        rng=generator(job.seed, job.generation, job.serial, Purpose.TUNING),
        budget=job.budget,
        episode_seed=episode_seed,
    )
    _STRATEGIES[job.config.tuning](problem)
    return TuningResult(
        serial=job.serial,
        params=problem.best_params,
        fitness=problem.best_fitness,
        evaluations=problem.evaluations,
        goal_evaluation=problem.goal_evaluation,
        best_evaluation=problem.best_evaluation,
        max_mistakes=problem.max_mistakes,
        champion_test=problem.champion_test,
        wall_time=time.perf_counter() - started,
    )


__all__ = [
    "TuningJob",
    "TuningProblem",
    "TuningResult",
    "run",
    "strategies",
    "strategy",
    "targeted_neurons",
]
