"""The plain-Python reference decode of a substrate core: docs/substrate.md, read literally.

The yardstick runtime/substrate.py's compiled decode is tested against, written from the page
alone: lists and the math module, one pair of neurodes and one weight at a time. It shares no
code with runtime/substrate.py (the coordinates, the CPP vectors, the CEP mapping and the forward
pass are written again here); the CPPN itself is evaluated by the reference network evaluator
(runtime/reference.py, docs/network.md), one step from reset per pair.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from dxnn_db.genotype import Genotype, PortGene, SubstrateGene

from .reference import ReferenceNetwork

Point = list[float]


def coordinate_list(n: int) -> list[float]:
    """build_CoordList: n evenly spaced points from -1 to 1; [0.0] for one point."""
    if n == 1:
        return [0.0]
    return [(2.0 * i - (n - 1)) / (n - 1) for i in range(n)]


def _grid(resolutions: Sequence[int]) -> list[Point]:
    """Every point of a grid whose axes have these resolutions, the *last* axis fastest."""
    points: list[Point] = [[]]
    for resolution in resolutions:
        points = [point + [c] for point in points for c in coordinate_list(resolution)]
    return points


def _sheet(layer: float, ports: Sequence[PortGene], dimensions: int) -> list[Point]:
    """An input (layer -1) or output (layer 1) sheet: ports in number order, port j at depth
    coordinate_list(#ports)[j], each element [layer, depth, 0 …, grid coordinates], the port's
    geometry reversed so that its first resolution varies fastest."""
    ordered = sorted(ports, key=lambda p: p.number)
    depths = coordinate_list(len(ordered))
    neurodes = []
    for depth, port in zip(depths, ordered, strict=True):
        resolutions = list(port.geometry) if port.geometry else [port.vector_length]
        for tail in _grid(list(reversed(resolutions))):
            padding = [0.0] * (dimensions - 2 - len(tail))
            neurodes.append([layer, depth] + padding + tail)
    return neurodes


def layout(substrate: SubstrateGene) -> list[list[Point]]:
    """The neurodes' coordinates, layer by layer: input sheet, hidden layers, output sheet."""
    dimensions = len(substrate.densities)
    depth = substrate.densities[0]
    layers = [_sheet(-1.0, substrate.inputs, dimensions)]
    positions = coordinate_list(depth + 2)  # hidden layer h at point h of depth + 2
    for h in range(1, depth + 1):
        layers.append([[positions[h], 0.0] + tail for tail in _grid(substrate.densities[2:])])
    layers.append(_sheet(1.0, substrate.outputs, dimensions))
    return layers


def _norm(v: Point) -> float:
    total = 0.0
    for c in v:
        total += c * c
    return math.sqrt(total)


def _spherical(v: Point) -> list[float]:
    """cart2spher of [z, y, x] = v: [rho, theta, phi]."""
    z, y, x = v
    rho = math.sqrt(z * z + y * y + x * x)
    return [rho, math.atan2(y, x), math.acos(z / rho) if rho > 0.0 else 0.0]


def cpp_vector(name: str, p: Point, q: Point) -> list[float]:
    """What CPP `name` gives the CPPN for the pair (pre P, post Q)."""
    if name == "cartesian":
        return list(p) + list(q)
    if name == "centripetal_distances":
        return [_norm(p), _norm(q)]
    if name == "cartesian_distance":
        return [_norm([b - a for a, b in zip(p, q, strict=True)])]
    if name == "cartesian_coord_diffs":
        return [b - a for a, b in zip(p, q, strict=True)]
    if name == "cartesian_gaussed_coord_diffs":
        clamped = [min(max(b - a, -10.0), 10.0) for a, b in zip(p, q, strict=True)]
        return [math.exp(-(d * d)) for d in clamped]
    if name == "spherical":
        return _spherical(p) + _spherical(q)
    raise ValueError(f"unknown CPP {name!r}")


def cep_weight(o: float, substrate: SubstrateGene) -> float:
    """set_weight: sign(o)·(|o| − t)/(1 − t)·scale when |o| > t, else 0; then saturated."""
    t = substrate.weight_threshold
    if abs(o) <= t:
        return 0.0
    magnitude = min((abs(o) - t) / (1.0 - t) * substrate.weight_scale, substrate.weight_saturation)
    return magnitude if o > 0.0 else -magnitude


class ReferenceSubstrate:
    """A substrate core decoded and run exactly as docs/substrate.md says."""

    def __init__(self, genotype: Genotype, layers: list[list[Point]] | None = None):
        if genotype.substrate is None:
            raise ValueError(f"agent {genotype.label} is not a substrate core")
        self.substrate = genotype.substrate
        self.cppn = ReferenceNetwork(genotype)  # its sensors are the CPPs, its actuator the CEP
        self.cpps = sorted(genotype.sensors, key=lambda s: s.number)
        self.layers = layout(self.substrate) if layers is None else layers
        self.weights = [
            self._layer_weights(self.layers[k - 1], self.layers[k])
            for k in range(1, len(self.layers))
        ]

    def features(self, p: Point, q: Point) -> list[float]:
        """The CPPN's input for one pair: every CPP's vector, in sensor-number order."""
        values: list[float] = []
        for cpp in self.cpps:
            values.extend(cpp_vector(cpp.name, p, q))
        return values

    def query(self, p: Point, q: Point) -> float:
        """The weight of the link P -> Q: one CPPN step from reset, its CEP output mapped."""
        self.cppn.reset()
        (o,) = self.cppn.step(self.features(p, q))
        return cep_weight(o, self.substrate)

    def _layer_weights(self, pre: list[Point], post: list[Point]) -> list[list[float]]:
        """weights[j][i]: the link from pre neurode i to post neurode j."""
        return [[self.query(p, q) for p in pre] for q in post]

    def step(self, inputs: Sequence[float]) -> list[float]:
        """One pass through the layers: each neurode tanh(Σ w·x over the previous layer, in
        neurode order, from 0.0), no bias; the output sheet's values in neurode order."""
        values = [float(v) for v in inputs]
        if len(values) != len(self.layers[0]):
            raise ValueError(f"expected {len(self.layers[0])} input values, got {len(values)}")
        for weights in self.weights:
            outputs = []
            for row in weights:
                total = 0.0
                for w, x in zip(row, values, strict=True):
                    total += w * x
                outputs.append(min(max(math.tanh(total), -1.0), 1.0))
            values = outputs
        return values
