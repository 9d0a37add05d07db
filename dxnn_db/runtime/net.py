"""`Net`: a network as the compiled kernels read it — flat arrays, picklable, cheap to send to a
process. `runtime/phenotype.py` makes one of a neural core, `runtime/substrate.py` one of a
decoded substrate."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Net(NamedTuple):
    """What the compiled kernels read. Plain arrays: picklable and cheap to send to a process."""

    n_inputs: int
    n_neurons: int
    params: np.ndarray  # float64[P]: edge weights, then biases, then learning parameters
    edge_ptr: np.ndarray  # int64[N + 1]
    edge_src: np.ndarray  # int64[E]: index into the working buffer
    edge_mod: np.ndarray  # bool[E]: modulatory
    bias: np.ndarray  # int64[N]: index into params, or -1
    act: np.ndarray  # int64[N]: activation code
    lm: np.ndarray  # int64[N]: learning code (0 = none)
    lp: np.ndarray  # int64[N]: index of the first learning parameter in params, or -1
    out_src: np.ndarray  # int64[K]: buffer index feeding each actuator element, or -1
    weight_clamp: float
    plastic: bool  # whether any neuron learns

    @property
    def n_edges(self) -> int:
        return len(self.edge_src)

    @property
    def n_outputs(self) -> int:
        return len(self.out_src)

    @property
    def buffer_length(self) -> int:
        return self.n_inputs + 3 * self.n_neurons
