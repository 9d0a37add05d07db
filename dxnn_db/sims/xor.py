"""XOR: one sensor of 2 values, one actuator of 1 value, inputs and targets in {-1, 1}.

The network is reset before each of the 4 patterns and runs one cycle on it, so recurrence cannot
memorise the presentation order. Fitness = 1 / (sum of squared errors + 1e-5); solved when every
output is within 0.5 of its target. A single tanh neuron cannot solve it: the topology must grow.
"""

from __future__ import annotations

import numpy as np

from ..jit import njit
from ..runtime.kernels import new_state, reset, step
from .base import Evaluation, Scape

INPUTS = np.array([[-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]])
TARGETS = np.array([-1.0, 1.0, 1.0, -1.0])
TOLERANCE = 0.5


@njit
def xor_episode(net, buf, w, inputs, targets, out):
    """(sum of squared errors, largest absolute error) over the four patterns."""
    total = 0.0
    worst = 0.0
    for p in range(inputs.shape[0]):
        reset(net, buf, w)
        step(net, buf, w, inputs[p], out)
        error = out[0] - targets[p]
        total += error * error
        worst = max(worst, abs(error))
    return total, worst


class Xor(Scape):
    def evaluate(self, net, episode_seed: int) -> Evaluation:
        state = new_state(net)
        sse, worst = xor_episode(net, state.buf, state.w, INPUTS, TARGETS, np.zeros(1))
        return Evaluation(fitness=1.0 / (sse + 1e-5), goal=worst <= TOLERANCE)
