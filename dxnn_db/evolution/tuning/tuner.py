"""The ask/tell protocol of every tuning strategy, and the bookkeeping they all share.

A tuner advances one agent's tuning phase one evaluation at a time: `ask()` gives the parameters
to evaluate next, `tell(fitness, goal)` reports how they did. The generational driver loops over
a private scape (tuning.run); the steady-state driver tells one life at a time. The tuner counts
evaluations and keeps the best parameters, the evaluation that found them and the one that
reached the goal, and stops at the goal or the budget; a strategy (a subclass) only proposes
candidates, learns from their fitness and decides when it has given up (MaxMistakes).

`state()` is a JSON-ready checkpoint and `from_state(problem, state)` rebuilds a tuner that
continues exactly (the same future asks), even between an ask and its tell.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Self

import numpy as np

from .problem import TuningProblem


def encode(value: float) -> float | str:
    """A float for JSON: non-finite ones as "inf", "-inf", "nan" (JSON has no such numbers and
    PostgreSQL refuses them); `float()` reads both forms back exactly."""
    value = float(value)
    return value if math.isfinite(value) else repr(value)


def _generator(state: dict[str, Any]) -> np.random.Generator:
    """A Generator continuing from a `bit_generator.state` dict."""
    kind = getattr(np.random, state["bit_generator"], None)
    if not (isinstance(kind, type) and issubclass(kind, np.random.BitGenerator)):
        raise ValueError(f"unknown bit generator {state['bit_generator']!r}")
    bits = kind()
    bits.state = state
    return np.random.Generator(bits)


class Tuner:
    """One agent's tuning phase. The first ask returns the stored parameters (spec §3 step 3:
    evaluated once, then perturbed); the strategy proposes every later candidate."""

    name: ClassVar[str] = ""  # the strategy's registered name (set by @strategy)

    def __init__(self, problem: TuningProblem, rng: np.random.Generator) -> None:
        self.problem = problem
        self.rng = rng  # the agent's tuning stream: the only source of the strategy's randomness
        self.best_params = problem.params.copy()
        self.best_fitness = -math.inf
        self.evaluations = 0
        self.best_evaluation = 0  # which evaluation found the best (1-based)
        self.goal_evaluation: int | None = None
        self.gave_up = False  # the strategy's own stopping rule has fired
        self._asked: np.ndarray | None = None  # asked and not yet told

    # --- the protocol ---------------------------------------------------------------------------

    @property
    def done(self) -> bool:
        """The strategy gave up, the goal is reached or the budget is used up."""
        return (
            self.gave_up
            or self.goal_evaluation is not None
            or self.evaluations >= self.problem.budget
        )

    @property
    def mistake_limit(self) -> int:
        """MaxMistakes of the stopping rule now: the problem's, or the smaller early_give_up
        while the phase has found nothing better than its first evaluation."""
        early = self.problem.config.early_give_up
        if early and self.best_evaluation <= 1:
            return min(early, self.problem.max_mistakes)
        return self.problem.max_mistakes

    def ask(self) -> np.ndarray:
        """The parameters to evaluate next (a copy, the caller's to keep). Asking again before
        telling returns the same candidate."""
        if self.done:
            raise RuntimeError("the tuning phase is over (it gave up, or goal or budget reached)")
        if self._asked is None:
            first = self.evaluations == 0
            self._asked = self.problem.params.copy() if first else self.propose()
        return self._asked.copy()

    def tell(self, fitness: float, goal: bool = False) -> None:
        """How the asked parameters did: one evaluation. They become the best when they improve
        on it strictly, or when they reach the goal (which ends the phase, and the run)."""
        if self._asked is None:
            raise RuntimeError("tell() without a pending ask()")
        candidate, self._asked = self._asked, None
        self.evaluations += 1
        improved = fitness > self.best_fitness
        if improved or goal:
            self.best_params = candidate
            self.best_fitness = fitness
            self.best_evaluation = self.evaluations
        if goal:
            self.goal_evaluation = self.evaluations
        if self.evaluations == 1:
            self.gave_up = not self.problem.groups  # nothing to tune: one evaluation is all
        elif not self.done:
            self.observe(fitness, improved)

    def state(self) -> dict[str, Any]:
        """A JSON-ready checkpoint (lists, ints, floats, strings, None)."""
        return {
            "strategy": self.name,
            "rng": self.rng.bit_generator.state,
            "evaluations": self.evaluations,
            "best_params": self.best_params.tolist(),
            "best_fitness": encode(self.best_fitness),
            "best_evaluation": self.best_evaluation,
            "goal_evaluation": self.goal_evaluation,
            "gave_up": self.gave_up,
            "asked": None if self._asked is None else self._asked.tolist(),
            "search": self.search_state(),
        }

    @classmethod
    def from_state(cls, problem: TuningProblem, state: dict[str, Any]) -> Self:
        """The tuner `state()` described, on the same problem (rebuilt from the same genotype
        and configuration): it continues with the same asks the original would have made."""
        if state["strategy"] != cls.name:
            raise ValueError(f"a {state['strategy']!r} checkpoint given to {cls.name!r}")
        if len(state["best_params"]) != len(problem.params):
            raise ValueError("the checkpoint's parameters do not fit this problem's network")
        tuner = cls(problem, _generator(state["rng"]))
        dtype = problem.params.dtype
        tuner.evaluations = state["evaluations"]
        tuner.best_params = np.array(state["best_params"], dtype=dtype)
        tuner.best_fitness = float(state["best_fitness"])
        tuner.best_evaluation = state["best_evaluation"]
        tuner.goal_evaluation = state["goal_evaluation"]
        tuner.gave_up = state["gave_up"]
        if state["asked"] is not None:
            tuner._asked = np.array(state["asked"], dtype=dtype)
        tuner.load_search_state(state["search"])
        return tuner

    # --- what a strategy implements -------------------------------------------------------------

    def propose(self) -> np.ndarray:
        """The next candidate (every ask after the first), drawn from `self.rng` only."""
        raise NotImplementedError

    def observe(self, fitness: float, improved: bool) -> None:
        """Learn from a candidate's evaluation (the bookkeeping is already updated; not called
        for the first evaluation, nor once the goal or the budget ends the phase). Set
        `self.gave_up` to end the phase."""
        raise NotImplementedError

    def search_state(self) -> dict[str, Any]:
        """The strategy's own part of the checkpoint (JSON-ready)."""
        return {}

    def load_search_state(self, state: dict[str, Any]) -> None:
        """Restore `search_state()`; `self.rng` already holds the checkpoint's stream."""
