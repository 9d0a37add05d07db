"""The double-pole scapes (specs/dpb.md): dpb-v, dpb-nv and dpb-nv-damped.

An episode runs entirely in compiled code: observe, one network cycle, force = 10·output,
integrate, test for failure. The damped task's champion test (100,000 steps, then 625 starts) and
the generalization score of every solution run here too; they are not evaluations.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...jit import njit
from ...runtime.kernels import new_state, reset, step
from ..base import Evaluation, Scape
from .physics import (
    DAMPED_STEPS,
    START_STATE,
    WIGGLE_WINDOW,
    control_step,
    damped_fitness,
    failed,
    generalization_starts,
    observe,
    params,
    wiggle_record,
)

_STARTS = generalization_starts()  # the 625 standard starts, made once per process
LONG_RUN = 100_000
GENERALIZATION_STEPS = 1_000
GENERALIZATION_PASS = 200  # of 625 starts (the damped task's goal)
FORCE = 10.0


@njit
def balance(net, buf, w, p, state, velocities, max_steps, wiggles):
    """Steps balanced from `state` (advanced in place); fills the wiggle ring buffer if given."""
    reset(net, buf, w)
    x = np.zeros(6 if velocities else 3)
    out = np.zeros(net.out_src.shape[0])
    for t in range(max_steps):
        observe(state, velocities, x)
        step(net, buf, w, x, out)
        control_step(state, FORCE * out[0], p)
        if failed(state):
            return t
        if wiggles.shape[0] > 0:
            wiggle_record(wiggles, t + 1, state)
    return max_steps


@njit
def generalization(net, buf, w, p, starts, velocities, steps, need):
    """How many of the starts the network balances for `steps` steps (reset before each). With
    `need` > 0 it stops as soon as the answer to "at least `need`?" is known: the count returned
    is then exact only up to that question."""
    passed = 0
    no_wiggles = np.zeros(0)
    n = starts.shape[0]
    for i in range(n):
        state = starts[i].copy()
        if balance(net, buf, w, p, state, velocities, steps, no_wiggles) >= steps:
            passed += 1
        if need > 0 and (passed >= need or passed + (n - 1 - i) < need):
            break
    return passed


class DoublePole(Scape):
    """Standard fitness: control steps balanced, at most 100,000; solved at 100,000."""

    def __init__(self, options: dict[str, Any] | None = None, *, velocities: bool, damped: bool):
        super().__init__(options)
        self.velocities = velocities
        self.damped = damped
        self.p = params(self.options.get("variant", "gomez"))
        self._starts = _STARTS
        self.test_every = self.options.get("champion_test", "improving") == "every"
        self.scoring = self.options.get("generalization", "champion")

    def episode(
        self,
        net,
        max_steps: int,
        start: np.ndarray = START_STATE,
        wiggles: np.ndarray | None = None,
    ) -> int:
        """Steps balanced from `start` (at most `max_steps`), filling `wiggles` if given."""
        state = new_state(net)
        return int(
            balance(
                net,
                state.buf,
                state.w,
                self.p,
                np.array(start, dtype=np.float64),
                self.velocities,
                max_steps,
                np.zeros(0) if wiggles is None else wiggles,
            )
        )

    def evaluate(self, net, episode_seed: int) -> Evaluation:
        if self.damped:
            wiggles = np.zeros(WIGGLE_WINDOW)
            steps = self.episode(net, DAMPED_STEPS, wiggles=wiggles)
            fitness = float(damped_fitness(steps, wiggles.sum()))
            return Evaluation(
                fitness, needs_test=steps == DAMPED_STEPS, always_test=self.test_every
            )
        steps = self.episode(net, LONG_RUN)
        return Evaluation(float(steps), goal=steps == LONG_RUN)

    def generalization(self, net, need: int = 0) -> int:
        """Starts of the 625 balanced for 1,000 steps (see the kernel for `need`)."""
        state = new_state(net)
        return int(
            generalization(
                net,
                state.buf,
                state.w,
                self.p,
                self._starts,
                self.velocities,
                GENERALIZATION_STEPS,
                need,
            )
        )

    def champion_test(self, net) -> tuple[bool, dict[str, Any]]:
        """Damped task: 100,000 steps from the start state, then at least 200 of the 625 starts
        (stopping as soon as that is decided; the champion's full score is its solution report)."""
        long_run = self.episode(net, LONG_RUN)
        if long_run < LONG_RUN:
            return False, {"long_run": long_run}
        passed = self.generalization(net, need=GENERALIZATION_PASS) >= GENERALIZATION_PASS
        return passed, {"long_run": long_run, "generalization_test": passed}

    def describe_solution(self, net) -> dict[str, Any] | None:
        """Option generalization = "every": the score of every evaluation that solves."""
        return {"generalization": self.generalization(net)} if self.scoring == "every" else None

    def solution_report(self, net) -> dict[str, Any] | None:
        """The champion's generalization score (unless option generalization = "none")."""
        return None if self.scoring == "none" else {"generalization": self.generalization(net)}
