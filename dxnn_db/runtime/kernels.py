"""The compiled network step (docs/network.md), callable from a simulation's own compiled loop.

State is two arrays the caller owns: `buf` (net.buffer_length values: inputs, outputs of this
cycle, outputs of the last cycle, modulation) and `w` (the plastic copy of the edge weights).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..jit import njit
from .dispatch import activate, learn
from .net import Net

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


# ---- many copies of one network at once -------------------------------------------------------
# For many independent episodes of one network (e.g. the double pole's 625 generalization starts):
# every array gets one column per copy, `buf` (buffer_length, S), `w` (n_edges, S), inputs x
# (n_inputs, S), outputs out (n_outputs, S), and the first m columns are stepped. Each column does
# exactly the arithmetic of `step` in the same order, so a copy's outputs are bit for bit those of
# `step`; the loops only run over the copies innermost. `scratch` is (2, S).


@njit(**_NO_REFCOUNTS)
def reset_many(net, buf, w, m):
    """`reset` of the first m columns."""
    for i in range(buf.shape[0]):
        for c in range(m):
            buf[i, c] = 0.0
    for e in range(w.shape[0]):
        for c in range(m):
            w[e, c] = net.params[e]


@njit(**_NO_REFCOUNTS)
def step_many(net, buf, w, m, x, out, scratch):
    """`step` of the first m columns (see the section's comment)."""
    n_in = net.n_inputs
    n = net.n_neurons
    current = n_in
    previous = n_in + n
    modulation = n_in + 2 * n
    total, modulating = scratch[0], scratch[1]
    for i in range(n_in):
        for c in range(m):
            buf[i, c] = x[i, c]
    for j in range(n):
        for c in range(m):
            buf[previous + j, c] = buf[current + j, c]
    for j in range(n):
        for c in range(m):
            total[c] = 0.0
            modulating[c] = 0.0
        for e in range(net.edge_ptr[j], net.edge_ptr[j + 1]):
            source = net.edge_src[e]
            if net.edge_mod[e]:
                for c in range(m):
                    modulating[c] += w[e, c] * buf[source, c]
            else:
                for c in range(m):
                    total[c] += w[e, c] * buf[source, c]
        if net.bias[j] >= 0:
            bias = net.params[net.bias[j]]
            for c in range(m):
                total[c] += bias
        code = net.act[j]
        for c in range(m):
            o = activate(code, total[c])
            buf[current + j, c] = min(max(o, -1.0), 1.0)
        if net.plastic:
            for c in range(m):
                buf[modulation + j, c] = math.tanh(modulating[c])
    if net.plastic:
        clamp = net.weight_clamp
        for j in range(n):
            code = net.lm[j]
            if code == 0:
                continue
            for e in range(net.edge_ptr[j], net.edge_ptr[j + 1]):
                if not net.edge_mod[e]:
                    source = net.edge_src[e]
                    for c in range(m):
                        new = learn(
                            code,
                            w[e, c],
                            buf[source, c],
                            buf[current + j, c],
                            buf[modulation + j, c],
                            net.params,
                            net.lp[j],
                        )
                        w[e, c] = min(max(new, -clamp), clamp)
    for k in range(out.shape[0]):
        source = net.out_src[k]
        for c in range(m):
            out[k, c] = buf[source, c] if source >= 0 else 0.0


class State(NamedTuple):
    buf: np.ndarray
    w: np.ndarray


def new_state(net: Net) -> State:
    """Fresh working arrays for `net`, already reset (as `reset` leaves them; made here with
    numpy, so that a process needing only the episode kernels never loads `reset` on its own)."""
    return State(np.zeros(net.buffer_length), net.params[: net.n_edges].copy())
