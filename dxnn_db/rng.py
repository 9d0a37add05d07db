"""Every random stream of a run: a Generator keyed by (seed, generation, agent serial, purpose).

Never a database id (sequences skip numbers after a rollback), never Python's salted hash(), never
global state: the same seed gives the same run with any number of workers, interrupted or not.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np


class Purpose(IntEnum):
    """The last key of a stream. Values are part of every stored run's randomness: never renumber
    one; a new use takes a new number."""

    SEED_AGENT = 1  # construct a seed agent
    TUNING = 2  # the tuning phase's perturbations
    MUTATION = 3  # the topological mutation phase of an offspring
    EPISODE = 4  # seeds for random scapes (one per agent per tuning phase)
    WORLD = 5  # a steady-state run's shared world (spawns, headings, respawns)
    REPLACEMENT = 6  # a steady-state replacement: its parent, and whether it re-enters


def generator(seed: int, generation: int, serial: int, purpose: Purpose) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, generation, serial, int(purpose)]))


def round_half_away(x: float) -> int:
    """The paper's Erlang `round`: halves go away from zero (Python's round() goes to even)."""
    whole = math.floor(abs(x))
    rounded = whole + (1 if abs(x) - whole >= 0.5 else 0)  # exact: no float addition of 0.5
    return rounded if x >= 0 else -rounded
