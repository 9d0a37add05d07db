"""A compiled network for Python callers: `reset()` and `step(inputs) -> outputs`.

Hot loops (the scapes' episodes) call the kernels directly from compiled code; this is what a
person, a fitness function or a Python scape drives: `dxnn_db.load(...)` returns one.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..genotype import Genotype
from .kernels import new_state, reset, step
from .phenotype import DEFAULT_WEIGHT_CLAMP, Net, compile_genotype


class Network:
    def __init__(self, net: Net, genotype: Genotype | None = None):
        self.net = net
        self.genotype = genotype  # what it was compiled from, when known
        self.state = new_state(net)
        self._out = np.zeros(net.n_outputs)

    @classmethod
    def from_genotype(
        cls, genotype: Genotype, weight_clamp: float = DEFAULT_WEIGHT_CLAMP
    ) -> Network:
        return cls(compile_genotype(genotype, weight_clamp).agent_net, genotype)

    @property
    def n_inputs(self) -> int:
        return self.net.n_inputs

    @property
    def n_outputs(self) -> int:
        return self.net.n_outputs

    def reset(self) -> None:
        """Recurrent state to zero and learned weights back to the genotype's."""
        reset(self.net, self.state.buf, self.state.w)

    def step(self, inputs: Sequence[float] | np.ndarray) -> np.ndarray:
        """One sense-think-act cycle: the sensors' values in, the actuators' values out."""
        x = np.ascontiguousarray(inputs, dtype=np.float64)
        if x.shape != (self.net.n_inputs,):
            raise ValueError(f"expected {self.net.n_inputs} inputs, got shape {x.shape}")
        step(self.net, self.state.buf, self.state.w, x, self._out)
        return self._out.copy()

    def __repr__(self) -> str:
        label = f" {self.genotype.label}" if self.genotype is not None else ""
        return (
            f"<Network{label}: {self.n_inputs} inputs, {self.net.n_neurons} neurons, "
            f"{self.n_outputs} outputs>"
        )
