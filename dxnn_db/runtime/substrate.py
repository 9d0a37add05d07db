"""Decoding a substrate core: its CPPN queried for every (pre, post) pair of neurodes, the
outputs mapped to weights, the substrate as a `Net` any scape runs (docs/substrate.md).

- `layout(substrate)`: the coordinates of every layer of neurodes, built once per substrate shape
  and cached (input sheet, hidden layers, output sheet; one row per neurode, D columns).
- `layer_weights(substrate, cppn)`: per link layer, the dense (n_post, n_pre) weight matrix. The
  CPPN runs compiled over all pairs at once, a chunk of pairs at a time: each weight is one step of
  the CPPN from reset (`kernels.step_many`, bit for bit `kernels.step`), so a recurrent CPPN link
  reads 0.
- `decode(substrate, cppn)`: the substrate as a `Net` of tanh neurodes without biases, its edges
  in (post, pre) order, so one step of it is one pass through the layers.
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np

from ..catalog import CPPS
from ..genotype import SensorGene, SubstrateGene
from ..jit import njit
from .activations import ACTIVATIONS
from .kernels import reset_many, step_many
from .net import Net

# CPP codes of the compiled feature kernel, in catalog order.
CPP_CODES = {name: code for code, name in enumerate(CPPS)}
# Pairs queried per chunk: large enough to amortise the kernel calls, small enough that a
# chunk's working arrays stay in the cache (and a 55×55 decode needs no 9-million-column arrays).
CHUNK = 2048
_TANH = ACTIVATIONS.code("tanh")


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


def cpp_codes(cpps: tuple[SensorGene, ...]) -> np.ndarray:
    """The CPPs in the order the CPPN reads them (sensor-number order, as `flatten` lays them)."""
    return np.array(
        [CPP_CODES[s.name] for s in sorted(cpps, key=lambda s: s.number)], dtype=np.int64
    )


@njit(cache=True)
def _features(codes, pre, post, first, count, x):
    """The CPPN's inputs for pairs first … first+count-1 (pair k: post k // n_pre, pre k % n_pre),
    one column each: the CPPs' vectors, concatenated in order (docs/substrate.md, "CPPs")."""
    n_pre = pre.shape[0]
    d = pre.shape[1]
    for c in range(count):
        k = first + c
        q = post[k // n_pre]
        p = pre[k % n_pre]
        row = 0
        for code in codes:
            if code == 0:  # cartesian: P ++ Q
                for i in range(d):
                    x[row + i, c] = p[i]
                for i in range(d):
                    x[row + d + i, c] = q[i]
                row += 2 * d
            elif code == 1:  # centripetal distances: |P|, |Q|
                sp = 0.0
                sq = 0.0
                for i in range(d):
                    sp += p[i] * p[i]
                    sq += q[i] * q[i]
                x[row, c] = math.sqrt(sp)
                x[row + 1, c] = math.sqrt(sq)
                row += 2
            elif code == 2:  # cartesian distance: |Q - P|
                s = 0.0
                for i in range(d):
                    s += (q[i] - p[i]) * (q[i] - p[i])
                x[row, c] = math.sqrt(s)
                row += 1
            elif code == 3:  # coordinate differences: Q - P
                for i in range(d):
                    x[row + i, c] = q[i] - p[i]
                row += d
            elif code == 4:  # gaussed differences: exp(-(q - p)^2), the difference clamped to ±10
                for i in range(d):
                    v = min(max(q[i] - p[i], -10.0), 10.0)
                    x[row + i, c] = math.exp(-v * v)
                row += d
            else:  # spherical (D = 3): [rho, theta, phi] of P, then of Q, from [z, y, x]
                for e in range(2):
                    v = p if e == 0 else q
                    rho = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
                    x[row, c] = rho
                    x[row + 1, c] = math.atan2(v[1], v[2])
                    x[row + 2, c] = math.acos(v[0] / rho) if rho > 0.0 else 0.0
                    row += 3


@njit(cache=True)
def _query(cppn, codes, pre, post, threshold, scale, saturation, out):
    """Every weight of one link layer into `out` (n_post, n_pre), a chunk of pairs at a time."""
    n_pairs = pre.shape[0] * post.shape[0]
    width = min(2048, n_pairs)
    buf = np.zeros((cppn.n_inputs + 3 * cppn.n_neurons, width))
    w = np.zeros((cppn.edge_src.shape[0], width))
    x = np.zeros((cppn.n_inputs, width))
    o = np.zeros((cppn.out_src.shape[0], width))
    scratch = np.zeros((2, width))
    flat = out.reshape(-1)
    first = 0
    while first < n_pairs:
        m = min(width, n_pairs - first)
        _features(codes, pre, post, first, m, x)
        reset_many(cppn, buf, w, m)
        step_many(cppn, buf, w, m, x, o, scratch)
        for c in range(m):
            v = o[o.shape[0] - 1, c]  # the CEP's value: its set_weight output
            a = abs(v)
            if a > threshold:
                weight = (a - threshold) / (1.0 - threshold) * scale
                weight = min(weight, saturation)
                flat[first + c] = weight if v > 0.0 else -weight
            else:
                flat[first + c] = 0.0
        first += m


def layer_weights(
    substrate: SubstrateGene,
    cppn: Net,
    cpps: tuple[SensorGene, ...],
    layers: tuple[np.ndarray, ...] | None = None,
    dtype=np.float64,
) -> list[np.ndarray]:
    """Per link layer, its (n_post, n_pre) weights: the CPPN (`cppn`, reading `cpps`) queried
    on every pair of `layers` (default: the substrate's own `layout`)."""
    layers = layout(substrate) if layers is None else layers
    codes = cpp_codes(cpps)
    weights = []
    for pre, post in itertools.pairwise(layers):
        out = np.empty((len(post), len(pre)), dtype=np.float64)
        _query(
            cppn,
            codes,
            np.ascontiguousarray(pre),
            np.ascontiguousarray(post),
            substrate.weight_threshold,
            substrate.weight_scale,
            substrate.weight_saturation,
            out,
        )
        weights.append(out if dtype == np.float64 else out.astype(dtype))
    return weights


@functools.lru_cache(maxsize=64)
def _structure(sizes: tuple[int, ...]) -> tuple[np.ndarray, ...]:
    """The arrays of a layered substrate Net that depend only on its layer sizes."""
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
    arrays = (
        np.array(edge_ptr, dtype=np.int64),
        np.concatenate(edge_src) if edge_src else np.zeros(0, np.int64),
        np.arange(n_inputs + n - n_out, n_inputs + n, dtype=np.int64),
    )
    for array in arrays:
        array.setflags(write=False)
    return arrays


def as_net(sizes: tuple[int, ...], weights: list[np.ndarray], saturation: float) -> Net:
    """A layered substrate as a Net: tanh neurodes without biases, hidden layers then outputs,
    each reading the whole previous layer (this cycle's values), its edges in pre order."""
    edge_ptr, edge_src, out_src = _structure(sizes)
    n = sum(sizes[1:])
    return Net(
        n_inputs=sizes[0],
        n_neurons=n,
        params=np.concatenate([w.ravel() for w in weights]),
        edge_ptr=edge_ptr,
        edge_src=edge_src,
        edge_mod=np.zeros(len(edge_src), dtype=np.bool_),
        bias=np.full(n, -1, dtype=np.int64),
        act=np.full(n, _TANH, dtype=np.int64),
        lm=np.zeros(n, dtype=np.int64),
        lp=np.full(n, -1, dtype=np.int64),
        out_src=out_src,
        weight_clamp=float(saturation),
        plastic=False,
    )


def decode(substrate: SubstrateGene, cppn: Net, cpps: tuple[SensorGene, ...]) -> Net:
    """The substrate a CPPN encodes, as a Net (one step of it is one pass through the layers)."""
    layers = layout(substrate)
    weights = layer_weights(substrate, cppn, cpps, layers)
    return as_net(tuple(len(layer) for layer in layers), weights, substrate.weight_saturation)


def link_count(substrate: SubstrateGene) -> int:
    """How many links the substrate has (one CPPN query each)."""
    sizes = [len(layer) for layer in layout(substrate)]
    return sum(a * b for a, b in itertools.pairwise(sizes))
