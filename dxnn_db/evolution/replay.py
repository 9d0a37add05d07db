"""Replaying a stored steady-state run (`dxnn replay --run`): a stretch of its world stepped again
exactly as it happened, to be watched (sims/flatland/render.py), with nothing written.

Design: the replay is the steady driver itself in its read-only mode (`SteadyDriver(read_only=
True)`), restored from a kept checkpoint and stepped. Nothing of the run is re-implemented, so
the replay is the run by construction: the same restore a resume does, the same world steps,
tuners, pool draws and mutation plans; only the storage side differs (no lease; no write; a
newborn's rows are read back, never made). Rebuilding the world from the stored lives instead
could not be faithful: positions, rays and plants exist only in the checkpoints.

Where it starts: the checkpoints a run keeps (the first after every 500 evaluations, and its last
one); `at` picks the newest at or before it, by default the newest before the run's end (a late
stage). Before the first kept checkpoint it starts where the run did: a new world with the seed
agents.

A run still going (or stopped and not resumed) can be replayed too: the replay takes no lease
and reads in short transactions that never wait for, or block, the writer; it ends where the run
has not yet made the next newborn. Its lives are checked against the stored `life` rows
(`check()`), so a replay that differs from the run (another pymunk, say) says so.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..errors import UserError
from ..models.populations import find_population
from ..sims.flatland.world import StepReport, World
from ..sims.registry import scape_spec
from ..store import Store
from .steady import NotStoredYet, SteadyDriver

# Why a replay stopped before the steps asked for.
RUN_ENDED = "the run ended (its evaluation budget was spent)"
NOT_STORED = "the run has not got further yet (its next newborn is not stored)"


@dataclass(frozen=True)
class Check:
    """The replayed lives beside the stored ones: how many could be compared (a run still going
    has not stored its latest lives yet) and the first evaluation that differs, if any."""

    compared: int
    replayed: int
    first_difference: int | None

    @property
    def faithful(self) -> bool:
        return self.first_difference is None


class RunReplay:
    """A stored run, restored at a kept checkpoint; `step()` steps it as the run did."""

    def __init__(self, store: Store, name: str, at: int | None = None):
        with store.read() as session:
            population = find_population(session, name)
            scape, stage, stored = population.scape, population.stage, population.evaluations
        if scape_spec(scape).driver != "steady":
            raise UserError(
                f"{name} is a generational run (scape {scape}): --run replays the steady-state "
                "runs of a shared world (flatland-food, flatland-poison, flatland-predprey)"
            )
        # The last checkpoint of a finished run is its end: nothing happens after it.
        last = stored - 1 if stage == "done" else stored
        if at is None:
            at = max(stored - 1, 0)
        elif at < 0:
            raise UserError(f"--at {at}: an evaluation count is 0 or more")
        elif at > max(last, 0):
            if stage == "done":
                raise UserError(
                    f"--at {at}: {name} ended at {stored:,} evaluations and nothing happens after "
                    f"its end: choose --at {last} or less"
                )
            raise UserError(
                f"--at {at} is beyond {name}, which has stored {stored:,} evaluations so far: "
                f"choose --at {stored} or less"
            )
        self.name, self.scape = name, scape
        self.driver = SteadyDriver(store, name, read_only=True)
        checkpoint = self.driver.storage.kept_checkpoint(at)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            self.driver.restore_from(checkpoint)
        self.warnings = [str(w.message) for w in caught]  # e.g. another pymunk version
        self.at = at
        self.start_evaluations = self.driver.evaluations
        self.start_step = self.world.step_count
        self.max_evaluations = self.driver.config.max_evaluations
        self.lives: list[dict[str, Any]] = []  # every life replayed, in evaluation order
        self.stopped: str | None = None

    @property
    def world(self) -> World:
        return self.driver.world

    @property
    def evaluations(self) -> int:
        return self.driver.evaluations

    def step(self) -> StepReport | None:
        """One step of the run; None (and `stopped` says why) when the run did not take it."""
        if self.stopped is None and self.driver.evaluations >= self.max_evaluations:
            self.stopped = RUN_ENDED
        if self.stopped is not None:
            return None
        try:
            report = self.driver.step()
        except NotStoredYet:
            self.stopped = NOT_STORED  # that step is left half done: it is not shown
            return None
        self.lives += self.driver.lives
        self.driver.lives, self.driver.stats = [], []
        return report

    def check(self) -> Check:
        """Compare the replayed lives with the stored `life` rows of the same evaluations."""
        if not self.lives:
            return Check(0, 0, None)
        first, last = self.lives[0]["evaluation"], self.lives[-1]["evaluation"]
        stored = {row["evaluation"]: row for row in self.driver.storage.lives_between(first, last)}
        compared, difference = 0, None
        for life in self.lives:
            row = stored.get(life["evaluation"])
            if row is None:
                continue  # a live run writes its lives with its next checkpoint
            compared += 1
            if row != life and difference is None:
                difference = life["evaluation"]
        return Check(compared, len(self.lives), difference)


def replay_run(
    store: Store,
    name: str,
    at: int | None,
    steps: int,
    on_step: Callable[[RunReplay, StepReport], None] | None = None,
) -> RunReplay:
    """Replay up to `steps` steps of run `name` from the kept checkpoint at or before `at`;
    `on_step(replay, report)` after each. Returns the replay (`lives`, `stopped`, `check()`)."""
    replay = RunReplay(store, name, at)
    for _ in range(steps):
        report = replay.step()
        if report is None:
            break
        if on_step is not None:
            on_step(replay, report)
    return replay
