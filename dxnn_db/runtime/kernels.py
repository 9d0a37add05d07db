"""The compiled network step (docs/network.md), callable from a simulation's own compiled loop.

State is two arrays the caller owns: `buf` (net.buffer_length values: inputs, outputs of this
cycle, outputs of the last cycle, modulation) and `w` (the plastic copy of the edge weights).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba.extending import overload

from ..jit import njit
from .dispatch import activate, learn
from .net import ABCN, Net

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
        substrate_rule(net, buf, w)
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


@njit(**_NO_REFCOUNTS)
def substrate_learning(net, buf, w):
    """A plastic substrate's weight changes after a step (net.rule; docs/substrate.md,
    "Plasticity"): link e into neurode j reads I = the value it read, O = j's new output, W =
    its weight, and W becomes clamp(W + change, ±weight_clamp). Each neurode's links change only
    its own sum, so changing them all after the step is changing each after its neurode's
    output, as DXNN2 does. `buf` and `w` are one copy's (a column of step_many's)."""
    rule = net.rule
    n_in = net.n_inputs
    n = net.n_neurons
    clamp = net.weight_clamp
    scratch = buf[n_in + 3 * n :]  # iterative: [CPPN inputs | CPPN neurons | 0]
    n_features = rule.features.shape[0]
    for j in range(n):
        o = buf[n_in + j]
        for e in range(net.edge_ptr[j], net.edge_ptr[j + 1]):
            i = buf[net.edge_src[e]]
            if rule.mode == ABCN:
                change = rule.abcn[e, 3] * (
                    rule.abcn[e, 0] * i * o + rule.abcn[e, 1] * i + rule.abcn[e, 2] * o
                )
            else:
                for r in range(n_features):
                    scratch[r] = rule.features[r, e]
                if rule.iow >= 0:
                    scratch[rule.iow] = i
                    scratch[rule.iow + 1] = o
                    scratch[rule.iow + 2] = w[e]
                change = weight_of(cppn_value(rule, scratch), rule.threshold, rule.scale, clamp)
            w[e] = min(max(w[e] + change, -clamp), clamp)


def substrate_rule(net, buf, w) -> None:
    """`substrate_learning` for a PlasticSubstrateNet, nothing for a Net: chosen when numba
    compiles the caller for the network's type, so a fixed network's step has no such branch."""


@overload(substrate_rule, jit_options=_NO_REFCOUNTS)
def _substrate_rule(net, buf, w):
    if "rule" in net.fields:
        return lambda net, buf, w: substrate_learning(net, buf, w)
    return lambda net, buf, w: None


@njit(**_NO_REFCOUNTS)
def cppn_value(rule, v):
    """The CEP's value of one step of the CPPN from reset on v[:F] (its inputs): per neuron in
    order, the sum from +0.0 of its terms in order, + its bias, the activation, the clamp to
    [-1, 1] (runtime.substrate's `_cppn_pass` for one column, but with libm's tanh where the
    decode uses the pinned one: runtime/pinned_tanh.py). v's last row is 0."""
    n_features = rule.features.shape[0]
    n_cppn = rule.cppn_act.shape[0]
    v[n_features + n_cppn] = 0.0
    for j in range(n_cppn):
        total = 0.0
        for t in range(rule.cppn_ptr[j], rule.cppn_ptr[j + 1]):
            total += rule.cppn_weights[t] * v[rule.cppn_rows[t]]
        total += rule.cppn_bias[j]
        o = activate(rule.cppn_act[j], total)
        v[n_features + j] = min(max(o, -1.0), 1.0)
    return v[rule.cep]


@njit(**_NO_REFCOUNTS)
def weight_of(o, threshold, scale, saturation):
    """The CEP mapping (docs/substrate.md §4): sign(o)·min((|o| - t)/(1 - t)·s, S) where
    |o| > t, else 0 (a NaN too)."""
    a = abs(o)
    if a > threshold:
        weight = min((a - threshold) / (1.0 - threshold) * scale, saturation)
        return weight if o > 0.0 else -weight
    return 0.0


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
        for c in range(m):
            substrate_rule(net, buf[:, c], w[:, c])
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
