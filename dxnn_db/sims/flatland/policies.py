"""Scripted controllers: plain functions of the observation [range(5) | color(5)] -> [wl, wr].

They populate the Gymnasium environment around the learning prey, drive demonstrations and
replays, and exercise the world in tests. None draws random numbers, so they add nothing to the
world's random streams.

`seeker(code)`: of the rays whose nearest hit has colour `code`, steer toward the nearest (turn by
the ray's angle: wl = s − f, wr = s + f with f = angle/90°, s = 1 − |f|, so the 0° ray means full
speed ahead); with no such ray, cruise in a wide left curve ([1.0, 0.8]) to sweep the world.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .config import N_RAYS, RAY_ANGLES_DEG, FlatlandConfig

_FRACTIONS = np.array(RAY_ANGLES_DEG) / 90.0
CRUISE = np.array([1.0, 0.8])

Policy = Callable[[np.ndarray], np.ndarray]


def seeker(code: float) -> Policy:
    """Steer toward the nearest thing of colour `code` in sight, else cruise."""

    def policy(obs: np.ndarray) -> np.ndarray:
        ranges, colors = obs[:N_RAYS], obs[N_RAYS : 2 * N_RAYS]
        seen = np.flatnonzero(colors == code)
        if seen.size == 0:
            return CRUISE.copy()
        f = _FRACTIONS[seen[np.argmin(ranges[seen])]]
        s = 1.0 - abs(f)
        return np.array([s - f, s + f])

    return policy


def forager(config: FlatlandConfig | None = None) -> Policy:
    """A prey that seeks plants (and never tells poison apart: it does not seek it either)."""
    return seeker((config or FlatlandConfig()).color_plant)


def hunter(config: FlatlandConfig | None = None) -> Policy:
    """A predator that seeks prey."""
    return seeker((config or FlatlandConfig()).color_prey)


def still(obs: np.ndarray) -> np.ndarray:
    """Stand still (costs the use of the drive only)."""
    return np.zeros(2)
