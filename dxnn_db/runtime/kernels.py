"""The compiled network step (docs/network.md), callable from a simulation's own compiled loop.

State is two arrays the caller owns: `buf` (net.buffer_length values: inputs, outputs of this
cycle, outputs of the last cycle, modulation) and `w` (the plastic copy of the edge weights). A
batch of networks of different topologies is one network: `concat` joins them, and one `step` call
advances all of them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ..jit import njit
from .dispatch import activate, learn
from .phenotype import Net

# The kernels allocate nothing, so they run without numba's reference counting (NRT): with it,
# every call would increment and decrement the count of each of the Net's arrays, which costs
# more than a whole cycle of a small network (benchmarks/runtime.py measured about 2x).
_NO_REFCOUNTS = {"_nrt": False}


@njit(**_NO_REFCOUNTS)
def reset(net, buf, w):
    """Last-cycle outputs to zero, plastic weights back to the genotype's (tuned) weights."""
    for i in range(buf.shape[0]):
        buf[i] = 0.0
    for e in range(w.shape[0]):
        w[e] = net.params[e]


@njit(**_NO_REFCOUNTS)
def step(net, buf, w, x, out):
    """One Sense-Think-Act cycle: read inputs x, compute every neuron, learn, write outputs."""
    n_in = net.n_inputs
    n = net.n_neurons
    current = n_in
    previous = n_in + n
    modulation = n_in + 2 * n
    for i in range(n_in):
        buf[i] = x[i]
    for j in range(n):
        buf[previous + j] = buf[current + j]
    for j in range(n):
        total = 0.0
        modulating = 0.0
        for e in range(net.edge_ptr[j], net.edge_ptr[j + 1]):
            if net.edge_mod[e]:
                modulating += w[e] * buf[net.edge_src[e]]
            else:
                total += w[e] * buf[net.edge_src[e]]
        if net.bias[j] >= 0:
            total += net.params[net.bias[j]]
        o = activate(net.act[j], total)
        buf[current + j] = min(max(o, -1.0), 1.0)
        if net.plastic:  # M only matters to learning; tanh is most of a small network's cost
            buf[modulation + j] = math.tanh(modulating)
    if net.plastic:
        clamp = net.weight_clamp
        for j in range(n):
            code = net.lm[j]
            if code == 0:
                continue
            o = buf[current + j]
            m = buf[modulation + j]
            for e in range(net.edge_ptr[j], net.edge_ptr[j + 1]):
                if not net.edge_mod[e]:
                    new = learn(code, w[e], buf[net.edge_src[e]], o, m, net.params, net.lp[j])
                    w[e] = min(max(new, -clamp), clamp)
    for k in range(out.shape[0]):
        source = net.out_src[k]
        out[k] = buf[source] if source >= 0 else 0.0


class State(NamedTuple):
    buf: np.ndarray
    w: np.ndarray


def new_state(net: Net) -> State:
    """Fresh working arrays for `net`, already reset."""
    state = State(np.zeros(net.buffer_length), np.empty(net.n_edges))
    reset(net, state.buf, state.w)
    return state


class Batch(NamedTuple):
    """B networks joined into one: member b reads inputs[input_offsets[b]:input_offsets[b+1]]."""

    net: Net
    input_offsets: np.ndarray  # int64[B + 1]
    output_offsets: np.ndarray  # int64[B + 1]


def _shift_buffer(index: np.ndarray, net: Net, at_input: int, at_neuron: int, n_in: int, n: int):
    """A buffer index of `net` -> the joined buffer [all inputs | N outputs | N last | N mod]."""
    local = np.asarray(index, dtype=np.int64) - net.n_inputs
    block, within = np.divmod(local, max(net.n_neurons, 1))
    joined = np.where(
        local < 0, at_input + local + net.n_inputs, n_in + block * n + at_neuron + within
    )
    return np.where(local + net.n_inputs >= 0, joined, -1)


def concat(nets: Sequence[Net]) -> Batch:
    """Join networks into one whose single step advances all of them (they share no edges)."""
    if not nets:
        raise ValueError("an empty batch")
    if len({net.weight_clamp for net in nets}) != 1:
        raise ValueError("networks of one batch must share the weight clamp")
    sizes = np.array(
        [
            (net.n_inputs, net.n_neurons, net.n_edges, len(net.params) - net.n_edges, net.n_outputs)
            for net in nets
        ],
        dtype=np.int64,
    )
    starts = np.vstack([np.zeros(5, np.int64), np.cumsum(sizes, axis=0)])
    n_in, n, n_edges = (int(v) for v in starts[-1, :3])
    parts: dict[str, list[np.ndarray]] = {
        key: [] for key in ("edge_ptr", "edge_src", "bias", "lp", "out_src")
    }
    for net, (at_input, at_neuron, at_edge, at_extra, _) in zip(nets, starts[:-1], strict=True):
        # Weights stay first in the joined params; biases and learning parameters follow them.
        extra_shift = n_edges + at_extra - net.n_edges
        parts["edge_ptr"].append(net.edge_ptr[1:] + at_edge)
        parts["edge_src"].append(_shift_buffer(net.edge_src, net, at_input, at_neuron, n_in, n))
        parts["out_src"].append(_shift_buffer(net.out_src, net, at_input, at_neuron, n_in, n))
        parts["bias"].append(np.where(net.bias >= 0, net.bias + extra_shift, -1))
        parts["lp"].append(np.where(net.lp >= 0, net.lp + extra_shift, -1))
    joined = Net(
        n_inputs=n_in,
        n_neurons=n,
        params=np.concatenate(
            [net.params[: net.n_edges] for net in nets]
            + [net.params[net.n_edges :] for net in nets]
        ),
        edge_ptr=np.concatenate([np.zeros(1, np.int64), *parts["edge_ptr"]]),
        edge_src=np.concatenate(parts["edge_src"]).astype(np.int64),
        edge_mod=np.concatenate([net.edge_mod for net in nets]).astype(np.bool_),
        bias=np.concatenate(parts["bias"]).astype(np.int64),
        act=np.concatenate([net.act for net in nets]).astype(np.int64),
        lm=np.concatenate([net.lm for net in nets]).astype(np.int64),
        lp=np.concatenate(parts["lp"]).astype(np.int64),
        out_src=np.concatenate(parts["out_src"]).astype(np.int64),
        weight_clamp=nets[0].weight_clamp,
        plastic=any(net.plastic for net in nets),
    )
    return Batch(joined, starts[:, 0].copy(), starts[:, 4].copy())
