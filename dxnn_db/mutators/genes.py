"""Random new genes, drawn the same way by seed construction and by the mutation operators."""

from __future__ import annotations

import numpy as np

from ..catalog import modulated, parameter_count
from ..config import Config


def choose(rng: np.random.Generator, options):
    """A uniform choice from a sequence (by index, so any element type works)."""
    return options[int(rng.integers(len(options)))]


def new_weights(rng: np.random.Generator, count: int, config: Config) -> tuple[float, ...]:
    r = config.init_weight_range
    return tuple(float(w) for w in rng.uniform(-r, r, count))


def new_learning_parameters(rng: np.random.Generator, learning: str) -> tuple[float, ...]:
    """Learning parameters (eta, A, B, C, D …) start uniform in [-0.5, 0.5] (spec §1)."""
    return tuple(float(p) for p in rng.uniform(-0.5, 0.5, parameter_count(learning)))


def new_modulatory_flag(rng: np.random.Generator, target_learning: str) -> bool:
    """A synapse into a neuromodulation neuron is modulatory with probability 1/2 (spec §1)."""
    return bool(modulated(target_learning) and rng.random() < 0.5)
