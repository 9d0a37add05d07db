"""The paper's tuning: hill climbing with Parametric RIM over the targeted neurons (spec §3)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import strategy
from .problem import TuningProblem
from .tuner import Tuner


def perturb(problem: TuningProblem, rng: np.random.Generator, params: np.ndarray) -> None:
    """Each targeted neuron is chosen with probability 1/sqrt(|NGN|) (one at random if none is).

    paper (spec §3): a chosen neuron perturbs k of its parameters, k uniform in
    1..max(1, round(sqrt(its count))), each by a value uniform in [-WeightLimit/2, WeightLimit/2].
    dxnn2 (the reference Erlang system): each parameter of a chosen neuron is perturbed with
    probability 1/sqrt(its count), by a value uniform in [-S, S], S = WeightLimit·annealing^age,
    age = generations since the neuron was last created or touched — old neurons move less.
    """
    groups = problem.groups
    if len(groups) == 1:  # chosen with probability 1, but its draw is made all the same
        rng.random()
        chosen: list[int] = [0]
    else:  # one uniform draw per neuron (the same numbers as drawing them one at a time)
        p = 1 / math.sqrt(len(groups))
        chosen = [i for i, u in enumerate(rng.random(len(groups)).tolist()) if u < p]
        if not chosen:
            chosen = [int(rng.integers(len(groups)))]
    config = problem.config
    clamp = config.weight_clamp
    for i in chosen:
        group = groups[i]
        if config.perturbation == "dxnn2":
            spread = config.weight_limit * config.annealing ** problem.ages[i]
            picked = group[rng.random(len(group)) < 1 / math.sqrt(len(group))]
            params[picked] += rng.uniform(-spread, spread, size=len(picked))
        else:
            # integers(low, low + 1) draws nothing, so a draw with one outcome is left out.
            span = problem.spans[i]
            k = 1 if span == 1 else int(rng.integers(1, span + 1))
            half = config.weight_limit / 2
            if k == 1:  # numpy's uniform(-half, half) is -half + (half + half) * random()
                j = group[0] if len(group) == 1 else group[int(rng.integers(0, len(group)))]
                value = float(params[j]) + (-half + (half + half) * rng.random())
                params[j] = min(max(value, -clamp), clamp)
                continue
            picked = sample(rng, group, k)
            params[picked] += rng.uniform(-half, half, size=k)
        params[picked] = params[picked].clip(-clamp, clamp)
    if not problem.within_clamp:  # else only the perturbed parameters can be outside it
        problem.clamp(params)


def sample(rng: np.random.Generator, group: np.ndarray, k: int) -> np.ndarray:
    """`rng.choice(group, size=k, replace=False)`, the same numbers from the same stream.

    For the few parameters a neuron perturbs, numpy's set-up costs more than its draws (10 µs a
    call, the largest part of a tuning step), so they are drawn as numpy draws them: Floyd's
    algorithm, then a Fisher-Yates shuffle, each draw an `integers(0, j + 1)` (numpy's bounded
    draw in both). A test holds it to `choice`.
    """
    n = len(group)
    if k > 3 or n > 10_000:  # more draws than set-up, or numpy's other algorithm
        return rng.choice(group, size=k, replace=False)
    picked: list[int] = []
    for j in range(n - k, n):
        drawn = int(rng.integers(0, j + 1))
        picked.append(j if drawn in picked else drawn)
    for i in range(k - 1, 0, -1):
        j = int(rng.integers(0, i + 1))
        picked[i], picked[j] = picked[j], picked[i]
    return group[picked]


@strategy("rim")
class Rim(Tuner):
    """Perturb the best parameters; keep a candidate only if it improves. Gives up when the
    AttemptCounter (1 after every improvement, +1 after every failure) reaches MaxMistakes."""

    def __init__(self, problem: TuningProblem, rng: np.random.Generator) -> None:
        super().__init__(problem, rng)
        self.attempt = 1  # AttemptCounter

    def propose(self) -> np.ndarray:
        candidate = self.best_params.copy()  # perturb from the backed-up best
        perturb(self.problem, self.rng, candidate)
        return candidate

    def observe(self, fitness: float, improved: bool) -> None:
        self.attempt = 1 if improved else self.attempt + 1
        self.gave_up = self.attempt >= self.mistake_limit

    def search_state(self) -> dict[str, Any]:
        return {"attempt": self.attempt}  # the rest is the Generator, in the common state

    def load_search_state(self, state: dict[str, Any]) -> None:
        self.attempt = state["attempt"]
