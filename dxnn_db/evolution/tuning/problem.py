"""What a tuning phase works on (spec §3): the agent's stored parameters, which of them it may
change (the NGN neurons'), MaxMistakes and the evaluation budget — plain data, no scape."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ...config import Config
from ...rng import round_half_away
from ...runtime.phenotype import Phenotype


def targeted_neurons(phenotype: Phenotype, generations: int = 3) -> list[int]:
    """NGN (spec §3): neuron indices, newest first (ties: higher number first) — all neurons of
    the `generations` most recent generations present, then round(sqrt(rest)) of the others."""
    order = sorted(
        range(len(phenotype.neuron_numbers)),
        key=lambda i: (-phenotype.neuron_generations[i], -phenotype.neuron_numbers[i]),
    )
    recent = sorted(set(phenotype.neuron_generations.tolist()), reverse=True)[:generations]
    current = [i for i in order if phenotype.neuron_generations[i] in recent]
    rest = [i for i in order if phenotype.neuron_generations[i] not in recent]
    return current + rest[: round_half_away(math.sqrt(len(rest)))]


@dataclass(frozen=True, eq=False)
class TuningProblem:
    """One agent's tuning phase before it starts. Rebuilt from the genotype and the
    configuration, it is the same every time, so a tuner's checkpoint need not store it."""

    params: np.ndarray  # the stored parameters: evaluated first, perturbed from then on
    # Per targeted neuron (NGN order, neurons without parameters left out), the indices into
    # params it owns (weights in, bias, learning parameters) and its age: generations since it
    # was created or last touched by a mutation.
    groups: tuple[np.ndarray, ...]
    ages: tuple[int, ...]
    config: Config
    budget: int  # evaluations this phase may use at most (what is left of the run's)

    @classmethod
    def of(cls, phenotype: Phenotype, config: Config, budget: int) -> TuningProblem:
        ngn = [
            i
            for i in targeted_neurons(phenotype, config.ngn_generations)
            if len(phenotype.parameters_of(i))
        ]
        return cls(
            params=phenotype.params.copy(),
            groups=tuple(phenotype.parameters_of(i) for i in ngn),
            ages=tuple(phenotype.generation - int(phenotype.neuron_generations[i]) for i in ngn),
            config=config,
            budget=budget,
        )

    def __post_init__(self) -> None:
        if self.budget < 1:
            raise ValueError(f"a tuning phase needs a budget of at least 1, not {self.budget}")

    @cached_property
    def targeted(self) -> np.ndarray:
        """Every targeted parameter index, in NGN order."""
        return np.concatenate(self.groups) if self.groups else np.zeros(0, np.int64)

    @cached_property
    def max_mistakes(self) -> int:
        """BaseMaxMistakes + round(sqrt(targeted parameters)), biases and learning included."""
        return self.config.base_max_mistakes + round_half_away(math.sqrt(len(self.targeted)))

    @cached_property
    def spans(self) -> tuple[int, ...]:
        """Per group, the most parameters the paper's perturbation changes at once:
        max(1, round(sqrt(its count)))."""
        return tuple(max(1, round_half_away(math.sqrt(len(g)))) for g in self.groups)

    @cached_property
    def within_clamp(self) -> bool:
        """Whether the stored parameters are all within ±weight_clamp already, so that a
        perturbation need clamp only what it changed."""
        return bool(np.all(np.abs(self.params) <= self.config.weight_clamp))

    def clamp(self, params: np.ndarray) -> np.ndarray:
        """In place, to ±weight_clamp (spec §3: after every perturbation)."""
        return params.clip(-self.config.weight_clamp, self.config.weight_clamp, out=params)
