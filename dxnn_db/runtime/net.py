"""`Net`: a network as the compiled kernels read it — flat arrays, picklable, cheap to send to a
process. `runtime/phenotype.py` makes one of a neural core, `runtime/substrate.py` one of a
decoded substrate; a plastic substrate's is a `PlasticSubstrateNet`, a Net that also carries its
`SubstrateRule`. Two types rather than one with a rule always present: numba compiles the
kernels once per type, so a fixed network neither carries nor tests a rule (carrying one cost
every network's step about 10%)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# SubstrateRule.mode: how a decoded substrate's weights change while it runs (catalog order).
FIXED, ITERATIVE, ABCN = 0, 1, 2


class SubstrateRule(NamedTuple):
    """How a plastic substrate learns (docs/substrate.md, "Plasticity"), for the kernels.

    `abcn`: after each step, link e into neurode j gets W += N·(A·I·O + B·I + C·O), [A, B, C, N]
    = abcn[e], I the value it read, O neurode j's output. `iterative`: after each step, link e
    gets W += the CEP mapping of its CPPN's output on [I, O, W] and its fixed CPP features
    (`features[:, e]`, the [I, O, W] rows from `iow`). Both saturate at ±Net.weight_clamp. The
    CPPN is compacted as `runtime.substrate` queries it (terms per neuron, bias 0.0 where none)."""

    mode: int
    abcn: np.ndarray  # float64[E, 4]: abcn only
    features: np.ndarray  # float64[F, E]: iterative only, the CPPN's inputs per link
    iow: int  # the row of features where [I, O, W] go (-1: the CPPN does not read them)
    cppn_ptr: np.ndarray  # int64[NC + 1]: each CPPN neuron's terms
    cppn_weights: np.ndarray  # float64[T]
    cppn_rows: np.ndarray  # int64[T]: scratch row each term reads
    cppn_bias: np.ndarray  # float64[NC]
    cppn_act: np.ndarray  # int64[NC]
    cep: int  # the scratch row the CEP reads
    threshold: float
    scale: float

    @property
    def scratch_length(self) -> int:
        """Values an iterative substrate's step needs besides its own (CPPN inputs, neurons, 0)."""
        if self.mode != ITERATIVE:
            return 0
        return self.features.shape[0] + len(self.cppn_act) + 1


NO_RULE = SubstrateRule(
    FIXED,
    np.zeros((0, 4)),
    np.zeros((0, 0)),
    -1,
    np.zeros(1, np.int64),
    np.zeros(0),
    np.zeros(0, np.int64),
    np.zeros(0),
    np.zeros(0, np.int64),
    0,
    0.0,
    0.0,
)


def _n_edges(net) -> int:
    return len(net.edge_src)


def _n_outputs(net) -> int:
    return len(net.out_src)


def _buffer_length(net) -> int:
    return net.n_inputs + 3 * net.n_neurons + net.rule.scratch_length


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

    rule = NO_RULE  # a class attribute, not a field: Python code may ask any network its rule
    n_edges = property(_n_edges)
    n_outputs = property(_n_outputs)
    buffer_length = property(_buffer_length)


class PlasticSubstrateNet(NamedTuple):
    """A decoded iterative or abcn substrate: Net's fields (in Net's order) and its rule."""

    n_inputs: int
    n_neurons: int
    params: np.ndarray
    edge_ptr: np.ndarray
    edge_src: np.ndarray
    edge_mod: np.ndarray
    bias: np.ndarray
    act: np.ndarray
    lm: np.ndarray
    lp: np.ndarray
    out_src: np.ndarray
    weight_clamp: float
    plastic: bool  # always True: the rule changes its weights
    rule: SubstrateRule

    n_edges = property(_n_edges)
    n_outputs = property(_n_outputs)
    buffer_length = property(_buffer_length)


NETS = (Net, PlasticSubstrateNet)
AnyNet = Net | PlasticSubstrateNet
assert PlasticSubstrateNet._fields[:-1] == Net._fields, "the kernels read both types alike"
