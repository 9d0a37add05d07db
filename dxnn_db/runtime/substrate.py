"""Decoding a substrate core: its CPPN queried for every (pre, post) pair of neurodes, the
outputs mapped to weights, the substrate as a `Net` any scape runs (docs/substrate.md).

- `layout(substrate)`: the coordinates of every layer of neurodes, built once per substrate shape
  and cached (input sheet, hidden layers, output sheet; one row per neurode, D columns).
- `layer_weights(substrate, cppn, cpps)`: per link layer, the dense (n_post, n_pre) weight matrix
  (float64, or float32 to halve a large substrate's memory).
- `decode(substrate, cppn, cpps, cep)`: the substrate as a `Net` of tanh neurodes without
  biases, each neurode's edges in its link form's order (`link_layers`: a recurrent link reads the
  last step's value), so one step of it is one pass through the layers; a plastic substrate's is
  a `PlasticSubstrateNet`, which carries its `SubstrateRule`. Its structure arrays are built
  once per shape and shared; a decode allocates only the weights (and abcn's rule rows).

What a weight is, exactly (plain float64 in a fixed order; only the libm functions may differ
in the last bit from one C library to another, docs/substrate.md "Reproducibility"; the CPPN's
tanh is not one of them: it is the pinned tanh, runtime/pinned_tanh.py):
- pair k of a link layer is post neurode k // n_pre, pre neurode k % n_pre;
- its CPPN inputs are the CPPs' vectors in sensor-number order (`_features`; a norm or a distance
  sums its squares in axis order, from 0.0);
- the CPPN's output is one step from reset on them, `kernels.step`'s arithmetic: per neuron in
  index order, the sum from 0.0 of weight × value over its edges in edge order, then + bias, the
  activation (a tanh neuron's the pinned tanh, so it vectorises and is the same everywhere; any
  other libm's, as in `kernels.step`), the clamp to [-1, 1]; a value not yet computed in that
  step (a recurrent link) is 0;
- the CEP maps the output o to sign(o)·min((|o| − t)/(1 − t)·scale, saturation) for |o| > t, else 0.

How it is fast: the pairs run a chunk of CHUNK at a time through a feedforward pass written for
many columns (`_cppn_pass`): the CPP features of a run of pairs sharing a post neurode are slices
of the pre coordinates and constants, each neuron's activation is dispatched once per chunk, and
the working arrays are the chunk's, whatever the substrate's size (a 55×55 decode needs
(CPPN inputs + neurons + 1) × CHUNK floats besides its output). `_cppn_pass` is bit for bit
a step from reset per column with the pinned tanh (tests/runtime/test_substrate.py checks it
against an independent numpy step, against `kernels.step` to 1e-13, and against a plain-Python
reference).
"""

from __future__ import annotations

import functools
import itertools
import math
from typing import NamedTuple

import numpy as np

from .. import catalog
from ..catalog import CPPS
from ..genotype import SensorGene, SubstrateGene
from ..jit import njit
from .activations import ACTIVATIONS
from .dispatch import activate_many
from .kernels import weight_of
from .net import ABCN, FIXED, ITERATIVE, NO_RULE, AnyNet, Net, PlasticSubstrateNet, SubstrateRule
from .pinned_tanh import pinned_tanh_many

# CPP codes of the compiled feature kernel, in catalog order.
CPP_CODES = {name: code for code, name in enumerate(CPPS)}
CPPS_BY_CODE = tuple(CPPS)
# `_features` has one branch per code, in this order: a CPP added to the catalogue needs its own
# branch (an unknown code would write the wrong number of rows), so the order is checked here.
_FEATURE_KERNEL = (
    "cartesian",
    "centripetal_distances",
    "cartesian_distance",
    "cartesian_coord_diffs",
    "cartesian_gaussed_coord_diffs",
    "spherical",
    "iow",
)
if CPPS_BY_CODE != _FEATURE_KERNEL:
    raise ImportError(
        f"runtime/substrate.py's _features computes {_FEATURE_KERNEL}, not {CPPS_BY_CODE}"
    )
# Pairs queried per chunk: large enough to amortise the per-neuron loop set-up, small enough
# that a chunk's rows (CPPN inputs + neurons, 8 bytes a pair each) stay in the core's cache, and
# a 55×55 decode needs no 9-million-column arrays.
CHUNK = 512
_TANH = ACTIVATIONS.code("tanh")
# What the CPPN's outputs become (catalog.CEPS): the codes of the compiled mapping.
CEP_CODES = {name: code for code, name in enumerate(catalog.CEPS)}
_WEIGHT_EXPRESSION = CEP_CODES["weight_expression"]
_SET_ABCN = CEP_CODES["set_abcn"]


def coordinate_list(n: int) -> np.ndarray:
    """DXNN2's build_CoordList: n evenly spaced points from -1 to 1, or [0.0] for n = 1. Point i is
    (2i - (n - 1))/(n - 1), one correctly rounded division (for 11 points: (i - 5)/5)."""
    if n == 1:
        return np.zeros(1)
    return (2.0 * np.arange(n) - (n - 1)) / (n - 1)


def _grid(resolutions_slowest_first) -> np.ndarray:
    """Every point of a grid, the last axis varying fastest: (prod, len(resolutions))."""
    axes = [coordinate_list(r) for r in resolutions_slowest_first]
    return np.array(list(itertools.product(*axes)), dtype=np.float64).reshape(-1, len(axes))


def _sheet(layer: float, ports, dimensions: int) -> np.ndarray:
    """The neurodes of an input or output sheet: per port (in number order, each with its own
    depth coordinate), per element of its vector in order, [layer, depth, 0…, tail] where the tail
    holds the element's grid coordinates, the port's first resolution last (an image's (11, 11) is
    [y, x]: x, the first, varies fastest)."""
    depths = coordinate_list(len(ports))
    rows = []
    for depth, port in zip(depths, sorted(ports, key=lambda p: p.number), strict=True):
        tail = _grid(tuple(reversed(port.resolutions)))
        block = np.zeros((len(tail), dimensions))
        block[:, 0] = layer
        block[:, 1] = depth
        block[:, dimensions - tail.shape[1] :] = tail
        rows.append(block)
    return np.concatenate(rows)


def layout(substrate: SubstrateGene) -> tuple[np.ndarray, ...]:
    """The coordinates of each layer of neurodes: input sheet, hidden layers, output sheet."""
    return _layout(substrate.densities, substrate.inputs, substrate.outputs)


@functools.lru_cache(maxsize=64)
def _layout(densities: tuple, inputs: tuple, outputs: tuple) -> tuple[np.ndarray, ...]:
    dimensions = len(densities)
    layers = [_sheet(-1.0, inputs, dimensions)]
    depth = densities[0]
    positions = coordinate_list(depth + 2)  # the hidden layers at the interior points
    plane = _grid(densities[2:])
    for h in range(1, depth + 1):
        hidden = np.zeros((len(plane), dimensions))
        hidden[:, 0] = positions[h]
        hidden[:, 1] = 0.0  # densities[1] is 1: coordinate_list(1)
        hidden[:, 2:] = plane
        layers.append(hidden)
    layers.append(_sheet(1.0, outputs, dimensions))
    for coordinates in layers:
        coordinates.setflags(write=False)
    return tuple(layers)


@functools.lru_cache(maxsize=256)
def cpp_codes(cpps: tuple[SensorGene, ...]) -> np.ndarray:
    """The CPPs in the order the CPPN reads them (sensor-number order, as `flatten` lays them)."""
    codes = np.array(
        [CPP_CODES[s.name] for s in sorted(cpps, key=lambda s: s.number)], dtype=np.int64
    )
    codes.setflags(write=False)
    return codes


@njit(cache=True)
def _endpoint_features(points):
    """What the CPP vectors need of each neurode alone: |v| (its squares summed in axis order),
    and for D = 3 its spherical coordinates [rho, theta, phi] from [z, y, x]."""
    n, d = points.shape
    norm = np.zeros(n)
    spherical = np.zeros((n, 3))
    for k in range(n):
        v = points[k]
        s = 0.0
        for i in range(d):
            s += v[i] * v[i]
        norm[k] = math.sqrt(s)
        if d == 3:
            rho = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            spherical[k, 0] = rho
            spherical[k, 1] = math.atan2(v[1], v[2])
            spherical[k, 2] = math.acos(v[0] / rho) if rho > 0.0 else 0.0
    return norm, spherical


@njit(cache=True, inline="always")
def _gaussed(q, p):
    """cartesian_gaussed_coord_diffs of one axis: exp(-(q - p)^2), the difference clamped to ±10."""
    delta = min(max(q - p, -10.0), 10.0)
    return math.exp(-delta * delta)


@njit(cache=True)
def _gauss_table(pre_t, post):
    """Per axis, exp(-(q - p)^2) of every distinct post value q and pre value p of the layer
    (gauss[i, a, b], a and b indices into the sorted distinct values of axis i), and each
    neurode's indices (gauss_pre[i, k], gauss_post[k, i]). On a grid an axis has few distinct
    values (11 on an 11×11 sheet), so this is a few hundred exp calls instead of one per pair
    and axis. A pair reads the exp of the same difference as when computed in place (a value
    -0.0 found as 0.0 changes no difference but one of ±0, whose square is the same): the
    same bits. Empty when the table would not be smaller than the pairs."""
    d, n_pre = pre_t.shape
    n_post = post.shape[0]
    gauss_pre = np.zeros((d, n_pre), dtype=np.int64)
    gauss_post = np.zeros((n_post, d), dtype=np.int64)
    pre_values = []
    post_values = []
    size = 0
    widest_pre = 1
    widest_post = 1
    for i in range(d):
        ups = np.unique(pre_t[i])
        uqs = np.unique(post[:, i])
        pre_values.append(ups)
        post_values.append(uqs)
        size += ups.shape[0] * uqs.shape[0]
        widest_pre = max(widest_pre, ups.shape[0])
        widest_post = max(widest_post, uqs.shape[0])
    if 2 * size > n_pre * n_post * d:
        return gauss_pre, gauss_post, np.zeros((0, 1, 1))
    gauss = np.zeros((d, widest_post, widest_pre))
    for i in range(d):
        ups = pre_values[i]
        uqs = post_values[i]
        gauss_pre[i] = np.searchsorted(ups, pre_t[i])
        gauss_post[:, i] = np.searchsorted(uqs, post[:, i])
        for a in range(uqs.shape[0]):
            for b in range(ups.shape[0]):
                gauss[i, a, b] = _gaussed(uqs[a], ups[b])
    return gauss_pre, gauss_post, gauss


@njit(cache=True)
def _ends(codes, pre, post, pre_t):
    """What `_features` reads of the two layers' neurodes besides their coordinates."""
    pre_norm, pre_spherical = _endpoint_features(pre)
    post_norm, post_spherical = _endpoint_features(post)
    if np.any(codes == 4):
        gauss_pre, gauss_post, gauss = _gauss_table(pre_t, post)
    else:
        gauss_pre = np.zeros((0, 0), dtype=np.int64)
        gauss_post = np.zeros((0, 0), dtype=np.int64)
        gauss = np.zeros((0, 1, 1))
    return pre_norm, pre_spherical, post_norm, post_spherical, gauss_pre, gauss_post, gauss


@njit(cache=True)
def _features(codes, pre_t, post, ends, first, count, x):
    """The CPPN's inputs for pairs first … first+count-1 (pair k: post k // n_pre, pre k % n_pre),
    one column each: the CPPs' vectors, concatenated in order (docs/substrate.md, "CPPs"). The
    pairs are filled a run of one post neurode at a time (its coordinates are constants there,
    the pre coordinates a contiguous slice of `pre_t`, the layer's coordinates transposed);
    `ends` (`_ends`) holds the per-neurode parts (norms, spherical coordinates) of the pre and
    post side, and where it pays the gaussed differences of every pair of coordinate values.
    Each row of a run is written through a view by a plain loop, which vectorises."""
    pre_norm, pre_spherical, post_norm, post_spherical, gauss_pre, gauss_post, gauss = ends
    d, n_pre = pre_t.shape
    done = 0
    while done < count:
        k = first + done
        q = k // n_pre
        p0 = k - q * n_pre
        run = min(n_pre - p0, count - done)
        row = 0
        for code in codes:
            if code == 0:  # cartesian: P ++ Q
                for i in range(d):
                    _copy_row(pre_t[i, p0 : p0 + run], x[row + i, done : done + run])
                    _set_row(post[q, i], x[row + d + i, done : done + run])
                row += 2 * d
            elif code == 1:  # centripetal distances: |P|, |Q|
                _copy_row(pre_norm[p0 : p0 + run], x[row, done : done + run])
                _set_row(post_norm[q], x[row + 1, done : done + run])
                row += 2
            elif code == 2:  # cartesian distance: |Q - P|, the squares summed in axis order
                out = x[row, done : done + run]
                _set_row(0.0, out)
                for i in range(d):
                    v = post[q, i]
                    p = pre_t[i, p0 : p0 + run]
                    for t in range(run):
                        delta = v - p[t]
                        out[t] += delta * delta
                for t in range(run):
                    out[t] = math.sqrt(out[t])
                row += 1
            elif code == 3:  # coordinate differences: Q - P
                for i in range(d):
                    v = post[q, i]
                    p = pre_t[i, p0 : p0 + run]
                    out = x[row + i, done : done + run]
                    for t in range(run):
                        out[t] = v - p[t]
                row += d
            elif code == 4:  # gaussed differences: exp(-(q - p)^2), the difference clamped to ±10
                for i in range(d):
                    out = x[row + i, done : done + run]
                    if gauss.shape[0] > 0:  # looked up: the same exp of the same difference
                        values = gauss[i, gauss_post[q, i]]
                        index = gauss_pre[i, p0 : p0 + run]
                        for t in range(run):
                            out[t] = values[index[t]]
                        continue
                    v = post[q, i]
                    p = pre_t[i, p0 : p0 + run]
                    for t in range(run):
                        out[t] = _gaussed(v, p[t])
                row += d
            elif code == 5:  # spherical (D = 3): [rho, theta, phi] of P, then of Q
                for i in range(3):
                    _copy_row(pre_spherical[p0 : p0 + run, i], x[row + i, done : done + run])
                    _set_row(post_spherical[q, i], x[row + 3 + i, done : done + run])
                row += 6
            else:  # iow: [I, O, W], 0 before the substrate runs (a plastic step writes them)
                for i in range(3):
                    _set_row(0.0, x[row + i, done : done + run])
                row += 3
        done += run


@njit(cache=True)
def _copy_row(source, target):
    for t in range(target.shape[0]):
        target[t] = source[t]


@njit(cache=True)
def _set_row(value, target):
    for t in range(target.shape[0]):
        target[t] = value


@njit(cache=True)
def _terms(cppn):
    """Each CPPN neuron's sum as one step from reset computes it: its (weight, buffer row) terms
    in edge order, rows 0 … n_in - 1 the inputs, n_in + j neuron j. Modulatory edges feed only
    learning, which comes after the outputs: left out. An edge reading a value that is still 0
    from reset (last cycle's output, or a neuron not yet computed: a recurrent link) reads the
    zero row n_in + n; with a finite weight it adds w·0 = ±0 to a sum that is never -0.0, so it
    is dropped (same result, less work)."""
    n_in = cppn.n_inputs
    n = cppn.n_neurons
    zero = n_in + n
    ptr = np.zeros(n + 1, dtype=np.int64)
    weights = np.zeros(cppn.edge_src.shape[0])
    rows = np.zeros(cppn.edge_src.shape[0], dtype=np.int64)
    k = 0
    for j in range(n):
        for e in range(cppn.edge_ptr[j], cppn.edge_ptr[j + 1]):
            if cppn.edge_mod[e]:
                continue
            w = cppn.params[e]
            source = cppn.edge_src[e]
            if 0 <= source < n_in + j:
                rows[k] = source
            elif math.isfinite(w):
                continue
            else:
                rows[k] = zero
            weights[k] = w
            k += 1
        ptr[j + 1] = k
    return ptr, weights, rows


@njit(cache=True)
def _cppn_pass(cppn, terms, buf, total, m):
    """One step of the CPPN from reset over the first m columns of `buf` (rows: its inputs, its
    neurons, a zero row): `kernels.step`'s arithmetic in its order (the sum from +0.0 over the
    terms in edge order, then the bias, the activation, the clamp to [-1, 1]), so each column is
    bit for bit one `step` from reset, except that a tanh neuron's activation is the pinned tanh
    (libm's in `step`). The terms are added four per pass over the columns, each column's sum
    still left to right."""
    ptr, weights, rows = terms
    n_in = cppn.n_inputs
    for j in range(cppn.n_neurons):
        acc = total[:m]
        acc[:] = 0.0
        e = ptr[j]
        end = ptr[j + 1]
        while end - e >= 4:
            w0, w1, w2, w3 = weights[e], weights[e + 1], weights[e + 2], weights[e + 3]
            b0, b1 = buf[rows[e], :m], buf[rows[e + 1], :m]
            b2, b3 = buf[rows[e + 2], :m], buf[rows[e + 3], :m]
            for c in range(m):
                acc[c] = (((acc[c] + w0 * b0[c]) + w1 * b1[c]) + w2 * b2[c]) + w3 * b3[c]
            e += 4
        while e < end:
            w0 = weights[e]
            b0 = buf[rows[e], :m]
            for c in range(m):
                acc[c] += w0 * b0[c]
            e += 1
        if cppn.bias[j] >= 0:
            bias = cppn.params[cppn.bias[j]]
            for c in range(m):
                acc[c] += bias
        out = buf[n_in + j, :m]
        if cppn.act[j] == _TANH:  # the pinned tanh, not libm's: vectorised, the same bits anywhere
            pinned_tanh_many(acc, out, m)
        else:
            activate_many(cppn.act[j], acc, out, m)
        for c in range(m):
            out[c] = min(max(out[c], -1.0), 1.0)


@njit(cache=True)
def _cep_rows(cppn):
    """The buffer rows the CEP reads (its vector, in order): a missing input reads the zero row."""
    n_rows = cppn.n_inputs + cppn.n_neurons
    rows = np.empty(cppn.out_src.shape[0], dtype=np.int64)
    for k in range(rows.shape[0]):
        source = cppn.out_src[k]
        rows[k] = source if 0 <= source < n_rows else n_rows
    return rows


@njit(cache=True)
def _query(cppn, codes, pre, post, cep, threshold, scale, saturation, out, abcn):
    """Every weight of one block of links into `out` (flat, n_post·n_pre, pair k at k; float64,
    or float32: each weight computed in float64 and rounded as it is stored), a chunk of pairs
    at a time; the working arrays are (inputs + neurons + 1) × CHUNK, whatever the block.
    `cep` (CEP_CODES) says what the CPPN's outputs become: set_weight maps o; LEO maps W where
    E > 0, else 0; set_abcn saturates W and writes [A, B, C, N] to abcn[k]."""
    n_pairs = pre.shape[0] * post.shape[0]
    width = min(CHUNK, n_pairs)
    n_in = cppn.n_inputs
    buf = np.zeros((n_in + cppn.n_neurons + 1, width))
    total = np.zeros(width)
    terms = _terms(cppn)
    pre_t = np.ascontiguousarray(pre.T)
    ends = _ends(codes, pre, post, pre_t)
    rows = _cep_rows(cppn)
    first = 0
    while first < n_pairs:
        m = min(width, n_pairs - first)
        _features(codes, pre_t, post, ends, first, m, buf)
        _cppn_pass(cppn, terms, buf, total, m)
        values = buf[rows[0], :m]
        weights = out[first : first + m]
        if cep == _SET_ABCN:
            for c in range(m):
                weights[c] = min(max(values[c], -saturation), saturation)
                for r in range(4):
                    abcn[first + c, r] = buf[rows[r + 1], c]
        elif cep == _WEIGHT_EXPRESSION:
            expressed = buf[rows[1], :m]
            for c in range(m):
                w = weight_of(values[c], threshold, scale, saturation)
                weights[c] = w if expressed[c] > 0.0 else 0.0
        else:
            for c in range(m):
                weights[c] = weight_of(values[c], threshold, scale, saturation)
        first += m


def _check_inputs(cppn: Net, codes: np.ndarray, dimensions: int) -> None:
    width = sum(catalog.cpp_vector_length(CPPS_BY_CODE[code], dimensions) or 0 for code in codes)
    if width != cppn.n_inputs:
        raise ValueError(
            f"the CPPN reads {cppn.n_inputs} inputs but its CPPs give {width} on a "
            f"{dimensions}-dimensional substrate"
        )


def _cep_code(substrate: SubstrateGene, cppn: Net, cep: str) -> int:
    if cep not in catalog.CEPS_OF_PLASTICITY[substrate.plasticity]:
        raise ValueError(f"a substrate of plasticity {substrate.plasticity} has no CEP {cep}")
    if cppn.n_outputs != catalog.CEPS[cep]:
        raise ValueError(f"the CEP {cep} reads {catalog.CEPS[cep]} values, not {cppn.n_outputs}")
    return CEP_CODES[cep]


def _query_block(substrate, cppn, codes, cep, pre, post, out, abcn) -> None:
    """`_query` of every (pre, post) pair of two lists of neurodes, pair k = (post k // n_pre,
    pre k % n_pre), into the flat `out` (and `abcn` for set_abcn)."""
    _query(
        cppn,
        codes,
        np.ascontiguousarray(pre, dtype=np.float64),
        np.ascontiguousarray(post, dtype=np.float64),
        cep,
        substrate.weight_threshold,
        substrate.weight_scale,
        substrate.weight_saturation,
        out,
        abcn,
    )


_NO_ABCN = np.zeros((0, 4))


def layer_weights(
    substrate: SubstrateGene,
    cppn: Net,
    cpps: tuple[SensorGene, ...],
    layers: tuple[np.ndarray, ...] | None = None,
    dtype=np.float64,
    cep: str = "set_weight",
) -> list[np.ndarray]:
    """Per feed-forward link layer, its (n_post, n_pre) weights as decoded before a run: the
    CPPN (`cppn`, reading `cpps`, its outputs read by `cep`) queried on every pair of `layers`
    (default: the substrate's own `layout`). A weight is computed in float64 and stored in
    `dtype` (float32 halves the memory of a large substrate). An iterative substrate's weights
    start at 0; set_abcn's are its W. The recurrent links of a recurrent link form are in
    `link_layer_weights`."""
    layers = layout(substrate) if layers is None else layers
    codes = cpp_codes(cpps)
    _check_inputs(cppn, codes, layers[0].shape[1])
    code = _cep_code(substrate, cppn, cep)
    weights = []
    for pre, post in itertools.pairwise(layers):
        if substrate.plasticity == "iterative":  # its weights start at 0
            weights.append(np.zeros((len(post), len(pre)), dtype=dtype))
            continue
        out = np.empty((len(post), len(pre)), dtype=dtype)
        abcn = np.empty((out.size, 4)) if code == _SET_ABCN else _NO_ABCN
        # Written straight into `out` whatever its dtype: each weight is computed in float64 and
        # rounded once as it is stored, so a float32 decode needs no float64 copy of the layer.
        _query_block(substrate, cppn, codes, code, pre, post, out.reshape(-1), abcn)
        weights.append(out)
    return weights


# ---- the wiring of each link form ---------------------------------------------------------------


class LinkLayer(NamedTuple):
    """The links into one processing layer: each of its neurodes (`post`) reads, in this order,
    its own last output (`self_link`: neuronself_recurrent), then every neurode of `pre`: the
    layer below (this step's values), and for jordan_recurrent's first processing layer also
    the output sheet's last values (`pre_sources` are their buffer indices in the Net)."""

    post: np.ndarray
    pre: np.ndarray
    pre_sources: np.ndarray
    self_link: bool

    @property
    def fan_in(self) -> int:
        return len(self.pre) + int(self.self_link)


def link_layers(substrate: SubstrateGene) -> tuple[LinkLayer, ...]:
    """The substrate's link layers, input side first (docs/substrate.md §2)."""
    return _link_layers(
        substrate.densities, substrate.inputs, substrate.outputs, substrate.link_form
    )


@functools.lru_cache(maxsize=64)
def _link_layers(densities, inputs, outputs, link_form) -> tuple[LinkLayer, ...]:
    layers = _layout(densities, inputs, outputs)
    sizes = [len(layer) for layer in layers]
    n_inputs, n = sizes[0], sum(sizes[1:])
    starts = [0] + [n_inputs + sum(sizes[1:k]) for k in range(1, len(sizes))]
    last_outputs = np.arange(n_inputs + n - sizes[-1], n_inputs + n) + n  # "last cycle" block
    wiring = []
    for k in range(1, len(layers)):
        pre = layers[k - 1]
        sources = np.arange(starts[k - 1], starts[k - 1] + sizes[k - 1], dtype=np.int64)
        if link_form == "jordan_recurrent" and k == 1:
            pre = np.concatenate([pre, layers[-1]])
            sources = np.concatenate([sources, last_outputs])
        pre.setflags(write=False)
        sources.setflags(write=False)
        wiring.append(LinkLayer(layers[k], pre, sources, link_form == "neuronself_recurrent"))
    return tuple(wiring)


def link_layer_weights(
    substrate: SubstrateGene, cppn: Net, cpps: tuple[SensorGene, ...], cep: str = "set_weight"
) -> list[np.ndarray]:
    """Per link layer, its (n_post, fan_in) weights as decoded before a run, columns in the
    link order of `LinkLayer` (its own last output first where there is one). For
    l2l_feedforward this is `layer_weights`."""
    params, _ = _decode_links(substrate, cppn, cpps, cep)
    weights, offset = [], 0
    for links in link_layers(substrate):
        count = len(links.post) * links.fan_in
        weights.append(params[offset : offset + count].reshape(len(links.post), links.fan_in))
        offset += count
    return weights


def _decode_links(substrate, cppn, cpps, cep) -> tuple[np.ndarray, np.ndarray | None]:
    """Every link's weight as decoded before a run, in Net edge order (each post neurode's
    links in `LinkLayer` order, layer after layer), written straight into one array; and for
    set_abcn each link's [A, B, C, N] (edges, 4), else None. An iterative substrate's weights
    start at 0."""
    wiring = link_layers(substrate)
    codes = cpp_codes(cpps)
    _check_inputs(cppn, codes, wiring[0].pre.shape[1])
    code = _cep_code(substrate, cppn, cep)
    n_links = sum(len(links.post) * links.fan_in for links in wiring)
    if substrate.plasticity == "iterative":
        return np.zeros(n_links), None
    params = np.empty(n_links)
    abcn = np.empty((n_links, 4)) if code == _SET_ABCN else None
    offset = 0
    for links in wiring:
        n_post, fan_in = len(links.post), links.fan_in
        count = n_post * fan_in
        rows = params[offset : offset + count]
        rules = abcn[offset : offset + count] if abcn is not None else _NO_ABCN
        if not links.self_link:  # pair k of the block is edge k: query in place
            _query_block(substrate, cppn, codes, code, links.pre, links.post, rows, rules)
        else:  # each neurode's own last output comes first: query the block, then itself
            block = np.empty(n_post * len(links.pre))
            block_abcn = np.empty((block.size, 4)) if abcn is not None else _NO_ABCN
            _query_block(substrate, cppn, codes, code, links.pre, links.post, block, block_abcn)
            rows.reshape(n_post, fan_in)[:, 1:] = block.reshape(n_post, -1)
            if abcn is not None:
                rules.reshape(n_post, fan_in, 4)[:, 1:] = block_abcn.reshape(n_post, -1, 4)
            for j in range(n_post):
                one = links.post[j : j + 1]
                cell = rows[j * fan_in : j * fan_in + 1]
                cell_abcn = rules[j * fan_in : j * fan_in + 1] if abcn is not None else _NO_ABCN
                _query_block(substrate, cppn, codes, code, one, one, cell, cell_abcn)
        offset += count
    return params, abcn


@functools.lru_cache(maxsize=16)
def _features_of_links(densities, inputs, outputs, link_form, codes: tuple) -> np.ndarray:
    """An iterative substrate's fixed CPPN inputs per link, (F, E) in Net edge order, the
    [I, O, W] rows 0 (the CPPN's weights do not change them, so they are cached per shape)."""
    wiring = _link_layers(densities, inputs, outputs, link_form)
    code_array = np.array(codes, dtype=np.int64)
    dimensions = len(densities)
    width = sum(catalog.cpp_vector_length(CPPS_BY_CODE[c], dimensions) for c in codes)
    columns = []
    for links in wiring:
        n_post, n_pre = len(links.post), len(links.pre)
        block = np.zeros((width, n_post * n_pre))
        _pair_features(code_array, np.ascontiguousarray(links.pre), links.post, block)
        block = block.reshape(width, n_post, n_pre)
        if links.self_link:
            own = np.zeros((width, n_post, 1))
            for j in range(n_post):
                one = np.ascontiguousarray(links.post[j : j + 1])
                cell = np.zeros((width, 1))
                _pair_features(code_array, one, one, cell)
                own[:, j] = cell
            block = np.concatenate([own, block], axis=2)
        columns.append(block.reshape(width, -1))
    features = np.concatenate(columns, axis=1)
    features.setflags(write=False)
    return features


@njit(cache=True)
def _pair_features(codes, pre, post, x):
    """The CPP features of every (pre, post) pair (pair k = post k // n_pre, pre k % n_pre)
    into the columns of x, as `_query` computes them."""
    pre_t = np.ascontiguousarray(pre.T)
    ends = _ends(codes, pre, post, pre_t)
    _features(codes, pre_t, post, ends, 0, pre.shape[0] * post.shape[0], x)


@functools.lru_cache(maxsize=16)
def _structure(densities, inputs, outputs, link_form) -> dict[str, np.ndarray]:
    """The arrays of a substrate Net that depend only on its shape and link form (shared,
    read-only): neurodes hidden layers then outputs, each one's edges in `LinkLayer` order."""
    layers = _layout(densities, inputs, outputs)
    if link_form == "l2l_feedforward":
        return layered_structure(tuple(len(layer) for layer in layers))
    wiring = _link_layers(densities, inputs, outputs, link_form)
    n_inputs = len(layers[0])
    n = sum(len(links.post) for links in wiring)
    edge_ptr, edge_src = [0], []
    first = n_inputs  # this layer's first neurode in the buffer
    for links in wiring:
        for j in range(len(links.post)):
            if links.self_link:
                edge_src.append(np.array([first + j + n], dtype=np.int64))  # its last output
            edge_src.append(links.pre_sources)
            edge_ptr.append(edge_ptr[-1] + links.fan_in)
        first += len(links.post)
    arrays = dict(layered_structure(tuple(len(layer) for layer in layers)))
    arrays["edge_ptr"] = np.array(edge_ptr, dtype=np.int64)
    arrays["edge_src"] = np.concatenate(edge_src)
    arrays["edge_mod"] = np.zeros(edge_ptr[-1], dtype=np.bool_)
    for array in arrays.values():
        array.setflags(write=False)
    return arrays


@functools.lru_cache(maxsize=8)
def layered_structure(sizes: tuple[int, ...]) -> dict[str, np.ndarray]:
    """The arrays of an l2l_feedforward substrate Net that depend only on its layer sizes,
    built once per shape and shared (read-only) by every Net of that shape: each decode
    allocates only its params (and the boxes scape recognises a layered Net by them)."""
    return _chain_structure(sizes)


def _chain_structure(sizes: tuple[int, ...]) -> dict[str, np.ndarray]:
    n_inputs = sizes[0]
    n = sum(sizes[1:])
    edge_ptr = [0]
    edge_src: list[np.ndarray] = []
    first = 0  # buffer index of the previous layer's first value
    for k in range(1, len(sizes)):
        n_pre, n_post = sizes[k - 1], sizes[k]
        block = np.arange(first, first + n_pre, dtype=np.int64)
        edge_src += [block] * n_post
        edge_ptr += [edge_ptr[-1] + n_pre * (i + 1) for i in range(n_post)]
        first = n_inputs + sum(sizes[1:k])  # where this layer's values are, for the next
    n_out = sizes[-1]
    n_edges = edge_ptr[-1]
    arrays = {
        "edge_ptr": np.array(edge_ptr, dtype=np.int64),
        "edge_src": np.concatenate(edge_src) if edge_src else np.zeros(0, np.int64),
        "edge_mod": np.zeros(n_edges, dtype=np.bool_),
        "bias": np.full(n, -1, dtype=np.int64),
        "act": np.full(n, _TANH, dtype=np.int64),
        "lm": np.zeros(n, dtype=np.int64),
        "lp": np.full(n, -1, dtype=np.int64),
        "out_src": np.arange(n_inputs + n - n_out, n_inputs + n, dtype=np.int64),
    }
    for array in arrays.values():
        array.setflags(write=False)
    return arrays


def _net(n_inputs: int, structure, params: np.ndarray, saturation: float, rule=NO_RULE) -> AnyNet:
    fields = dict(
        n_inputs=n_inputs,
        n_neurons=len(structure["act"]),
        params=params,
        weight_clamp=float(saturation),
        **structure,
    )
    if rule.mode == FIXED:
        return Net(**fields, plastic=False)
    return PlasticSubstrateNet(**fields, plastic=True, rule=rule)


def as_net(sizes: tuple[int, ...], weights: list[np.ndarray], saturation: float) -> Net:
    """A layered (l2l_feedforward, fixed) substrate as a Net: tanh neurodes without biases,
    hidden layers then outputs, each reading the whole previous layer (this cycle's values),
    its edges in pre order."""
    params = np.concatenate([np.asarray(w, dtype=np.float64).ravel() for w in weights])
    return _net(sizes[0], layered_structure(tuple(sizes)), params, saturation)


def decode(
    substrate: SubstrateGene, cppn: Net, cpps: tuple[SensorGene, ...], cep: str = "set_weight"
) -> AnyNet:
    """The substrate a CPPN encodes, as a Net (one step of it is one pass through the layers,
    recurrent links reading the last step's values). A plastic substrate's PlasticSubstrateNet
    carries its rule: abcn its [A, B, C, N] per link; iterative its CPPN and each link's fixed
    CPP features (its weights start at 0)."""
    key = (substrate.densities, substrate.inputs, substrate.outputs, substrate.link_form)
    structure = _structure(*key)
    n_inputs = len(_layout(*key[:3])[0])
    params, abcn = _decode_links(substrate, cppn, cpps, cep)
    rule = NO_RULE
    if substrate.plasticity == "abcn":
        rule = NO_RULE._replace(mode=ABCN, abcn=abcn)
    elif substrate.plasticity == "iterative":
        codes = cpp_codes(cpps)
        ptr, term_weights, rows = _terms(cppn)
        dimensions = len(substrate.densities)
        names = [s.name for s in sorted(cpps, key=lambda s: s.number)]
        iow = -1
        if "iow" in names:
            before = names[: names.index("iow")]
            iow = sum(catalog.cpp_vector_length(name, dimensions) for name in before)
        rule = SubstrateRule(
            mode=ITERATIVE,
            abcn=NO_RULE.abcn,
            features=_features_of_links(*key, tuple(int(c) for c in codes)),
            iow=iow,
            cppn_ptr=ptr,
            cppn_weights=term_weights,
            cppn_rows=rows,
            cppn_bias=np.array([cppn.params[b] if b >= 0 else 0.0 for b in cppn.bias]),
            cppn_act=np.asarray(cppn.act, dtype=np.int64),
            cep=int(_cep_rows(cppn)[0]),
            threshold=float(substrate.weight_threshold),
            scale=float(substrate.weight_scale),
        )
    return _net(n_inputs, structure, params, substrate.weight_saturation, rule)


def link_count(substrate: SubstrateGene) -> int:
    """How many links the substrate has (one CPPN query each)."""
    return sum(len(links.post) * links.fan_in for links in link_layers(substrate))
