"""The world Generator with doubles drawn ahead of it, for the compiled moves' respawns.

Passing a numpy Generator into compiled code costs more than a whole world step, so the compiled
move phase reads its random doubles from `pool` (advancing `used[0]`) instead. The doubles are
the Generator's next ones: `ensure` saves the Generator's state and draws the pool;
`generator()` hands the Generator back exactly where the doubles used leave it (the saved state,
advanced by `used[0]` draws: `Generator.random(n)` draws what n calls of `random()` would), so
every other draw (spawn spots, headings, the reference path's respawns, `state()`) sees the same
sequence as if the moves had drawn one double at a time.
"""

from __future__ import annotations

from typing import Any

import numpy as np


class Draws:
    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self.pool = np.zeros(0)
        self.used = np.zeros(1, np.int64)
        self._start: dict[str, Any] | None = None  # the state before the pool; None: no pool

    def generator(self) -> np.random.Generator:
        """The Generator, exactly where the draws so far leave it."""
        self.rewind()
        return self._rng

    def rewind(self) -> None:
        if self._start is not None:
            self._rng.bit_generator.state = self._start
            self._rng.random(int(self.used[0]))
            self._start, self.pool = None, np.zeros(0)
            self.used[0] = 0

    def ensure(self, needed: int) -> None:
        """At least `needed` unused doubles in the pool."""
        if self._start is not None and len(self.pool) - self.used[0] >= needed:
            return
        self.rewind()
        self._start = self._rng.bit_generator.state
        self.pool = self._rng.random(max(256, 2 * needed))
        self.used[0] = 0
