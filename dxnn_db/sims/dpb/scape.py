"""The double-pole scapes (specs/dpb.md): dpb-v, dpb-nv and dpb-nv-damped.

An episode runs entirely in compiled code: observe, one network cycle, force = 10·output,
integrate, test for failure. The damped task's champion test (100,000 steps, then 625 starts) and
the generalization score of every solution run here too; they are not evaluations. The
generalization test's 625 episodes of one network are stepped together (`balanced_together`), each
with exactly the arithmetic of its own episode, so the score is the one-at-a-time count.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...jit import njit
from ...runtime.kernels import new_state, reset, reset_many, step, step_many
from ..base import Evaluation, Scape
from .physics import (
    DAMPED_STEPS,
    RK_SCRATCH,
    START_STATE,
    WIGGLE_WINDOW,
    control_step,
    control_steps,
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
NEED_GROUP = 125  # starts stepped together while the champion test's question is open


# The hot loops allocate nothing and run without numba's reference counting (as the network
# kernels, runtime/kernels.py): with it, every call into the physics and the network step counted
# references to each array passed, which cost as much as the network itself (benchmarks/runtime.py
# section 6 measured the episode 1.5-1.9x a hand-written loop of the same network with it).
_NO_REFCOUNTS = {"_nrt": False}


@njit(**_NO_REFCOUNTS)
def balance(net, buf, w, p, state, velocities, max_steps, wiggles, x, out):
    """Steps balanced from `state` (advanced in place); fills the wiggle ring buffer if given.
    `x` (6 or 3) and `out` (the net's outputs) are the observation's and the actions' arrays."""
    reset(net, buf, w)
    for t in range(max_steps):
        observe(state, velocities, x)
        step(net, buf, w, x, out)
        control_step(state, FORCE * out[0], p)
        if failed(state):
            return t
        if wiggles.shape[0] > 0:
            wiggle_record(wiggles, t + 1, state)
    return max_steps


@njit(**_NO_REFCOUNTS)
def _step_together(
    net, p, velocities, max_steps, balanced, states, buf, w, x, out, force, scratch, rk, row, one
):
    """See `balanced_together`; every array given (`one`: (2, 6), a state and an observation)."""
    m = states.shape[1]
    state, observation = one[0], one[1]
    for t in range(max_steps):
        if m == 0:
            break
        for c in range(m):
            for k in range(6):
                state[k] = states[k, c]
            observe(state, velocities, observation)
            for i in range(x.shape[0]):
                x[i, c] = observation[i]
        step_many(net, buf, w, m, x, out, scratch)
        for c in range(m):
            force[c] = FORCE * out[0, c]
        control_steps(states, m, force, p, rk)
        c = 0
        while c < m:
            for k in range(6):
                state[k] = states[k, c]
            if not failed(state):
                c += 1
                continue
            balanced[row[c]] = t
            m -= 1  # the last state still balancing takes this column
            row[c] = row[m]
            for k in range(6):
                states[k, c] = states[k, m]
            for i in range(buf.shape[0]):
                buf[i, c] = buf[i, m]
            for e in range(w.shape[0]):
                w[e, c] = w[e, m]


@njit
def balanced_together(net, p, starts, velocities, max_steps, balanced):
    """Steps balanced (at most `max_steps`) from every row of `starts`, written into `balanced`:
    the episodes of `balance` (network reset before each), all stepped together. The states
    still balancing are the first m columns of every array; a state that fails swaps places with
    the last one still balancing. Each state's arithmetic is exactly that of `balance`."""
    count = starts.shape[0]
    states = np.empty((6, count))
    for i in range(count):
        for k in range(6):
            states[k, i] = starts[i, k]
        balanced[i] = max_steps
    buf = np.empty((net.n_inputs + 3 * net.n_neurons, count))
    w = np.empty((net.edge_src.shape[0], count))
    reset_many(net, buf, w, count)
    _step_together(
        net,
        p,
        velocities,
        max_steps,
        balanced,
        states,
        buf,
        w,
        np.empty((net.n_inputs, count)),
        np.empty((net.out_src.shape[0], count)),
        np.empty(count),
        np.empty((2, count)),
        np.empty((RK_SCRATCH, count)),
        np.arange(count),  # which start each column holds
        np.zeros((2, 6)),
    )


@njit
def generalization(net, p, starts, velocities, steps, need):
    """How many of the starts the network balances for `steps` steps (reset before each). With
    `need` > 0 it stops as soon as the answer to "at least `need`?" is known, deciding after each
    group of NEED_GROUP starts: the count returned is then exact only up to that question."""
    n = starts.shape[0]
    group = n if need <= 0 else NEED_GROUP
    balanced = np.empty(n, dtype=np.int64)
    passed = 0
    for first in range(0, n, group):
        last = min(first + group, n)
        balanced_together(net, p, starts[first:last], velocities, steps, balanced[first:last])
        for i in range(first, last):
            if balanced[i] >= steps:
                passed += 1
        if need > 0 and (passed >= need or passed + (n - last) < need):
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
                np.zeros(6 if self.velocities else 3),
                np.zeros(net.n_outputs),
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
        return int(
            generalization(net, self.p, self._starts, self.velocities, GENERALIZATION_STEPS, need)
        )

    def balanced_from(self, net, starts: np.ndarray, max_steps: int) -> np.ndarray:
        """Steps balanced from each row of `starts` (at most `max_steps`), all stepped together:
        for each row what `episode(net, max_steps, row)` gives."""
        starts = np.ascontiguousarray(starts, dtype=np.float64).reshape(-1, 6)
        balanced = np.empty(len(starts), dtype=np.int64)
        balanced_together(net, self.p, starts, self.velocities, max_steps, balanced)
        return balanced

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
