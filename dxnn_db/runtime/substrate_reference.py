"""The plain-Python reference decode and run of a substrate core: docs/substrate.md, read literally.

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
    if name == "iow":
        return [0.0, 0.0, 0.0]  # the link's [I, O, W]: `features` writes them while it runs
    raise ValueError(f"unknown CPP {name!r}")


def cep_weight(o: float, substrate: SubstrateGene) -> float:
    """set_weight: sign(o)·(|o| − t)/(1 − t)·scale when |o| > t, else 0; then saturated."""
    t = substrate.weight_threshold
    if not abs(o) > t:  # a NaN output too
        return 0.0
    magnitude = min((abs(o) - t) / (1.0 - t) * substrate.weight_scale, substrate.weight_saturation)
    return magnitude if o > 0.0 else -magnitude


def _saturate(w: float, substrate: SubstrateGene) -> float:
    return min(max(w, -substrate.weight_saturation), substrate.weight_saturation)


class Link:
    """One link into a neurode: what it reads (`source`: ("below", i) the layer below's value
    i this step, ("outputs", i) the output sheet's value i last step, ("self",) the neurode's
    own last value), its pre neurode's coordinates, its weight and abcn's [A, B, C, N]."""

    def __init__(self, source: tuple, pre: Point):
        self.source = source
        self.pre = pre
        self.weight = 0.0
        self.rule = [0.0, 0.0, 0.0, 0.0]
        self.start = (0.0, [0.0, 0.0, 0.0, 0.0])  # what reset restores


class ReferenceSubstrate:
    """A substrate core decoded and run exactly as docs/substrate.md says."""

    def __init__(self, genotype: Genotype, layers: list[list[Point]] | None = None):
        if genotype.substrate is None:
            raise ValueError(f"agent {genotype.label} is not a substrate core")
        self.substrate = genotype.substrate
        self.cppn = ReferenceNetwork(genotype)  # its sensors are the CPPs, its actuator the CEP
        self.cpps = sorted(genotype.sensors, key=lambda s: s.number)
        self.cep = genotype.actuators[0].name
        self.layers = layout(self.substrate) if layers is None else layers
        # links[k][j]: the links into neurode j of processing layer k + 1, in their sum's order.
        self.links = [self._links(k) for k in range(1, len(self.layers))]
        for k, layer in enumerate(self.links):
            for j, links in enumerate(layer):
                q = self.layers[k + 1][j]
                for link in links:
                    link.start = self._decode(link.pre, q)
        self.reset()

    def _links(self, k: int) -> list[list[Link]]:
        """The links into processing layer k (docs/substrate.md §2, the link forms)."""
        form = self.substrate.link_form
        layer = []
        for q in self.layers[k]:
            links = [Link(("self",), q)] if form == "neuronself_recurrent" else []
            links += [Link(("below", i), p) for i, p in enumerate(self.layers[k - 1])]
            if form == "jordan_recurrent" and k == 1:
                links += [Link(("outputs", i), p) for i, p in enumerate(self.layers[-1])]
            layer.append(links)
        return layer

    @property
    def weights(self) -> list[list[list[float]]]:
        """weights[k][j][i]: the current weight of link i into neurode j of processing layer
        k + 1 (links in their sum's order)."""
        return [[[link.weight for link in links] for links in layer] for layer in self.links]

    def features(self, p: Point, q: Point, iow: Sequence[float] = (0.0, 0.0, 0.0)) -> list[float]:
        """The CPPN's input for one pair: every CPP's vector, in sensor-number order (the iow
        CPP gives the link's [I, O, W])."""
        values: list[float] = []
        for cpp in self.cpps:
            values.extend(list(iow) if cpp.name == "iow" else cpp_vector(cpp.name, p, q))
        return values

    def outputs(self, p: Point, q: Point, iow: Sequence[float] = (0.0, 0.0, 0.0)) -> list[float]:
        """The CEP's vector for one pair: one CPPN step from reset."""
        self.cppn.reset()
        return list(self.cppn.step(self.features(p, q, iow)))

    def query(self, p: Point, q: Point) -> float:
        """The weight of the link P -> Q as decoded before a run."""
        return self._decode(p, q)[0]

    def _decode(self, p: Point, q: Point) -> tuple[float, list[float]]:
        """(weight, [A, B, C, N]) of the link P -> Q before a run, by the CEP (§4)."""
        if self.substrate.plasticity == "iterative":
            return 0.0, [0.0] * 4  # weights start at 0
        o = self.outputs(p, q)
        if self.cep == "set_abcn":
            return _saturate(o[0], self.substrate), o[1:5]
        if self.cep == "weight_expression":
            return (cep_weight(o[0], self.substrate) if o[1] > 0.0 else 0.0), [0.0] * 4
        return cep_weight(o[0], self.substrate), [0.0] * 4

    def reset(self) -> None:
        """Every neurode's last value to 0, every weight back to its decoded one."""
        self.last = [[0.0] * len(layer) for layer in self.layers[1:]]
        for layer in self.links:
            for links in layer:
                for link in links:
                    link.weight, rule = link.start
                    link.rule = list(rule)

    def step(self, inputs: Sequence[float]) -> list[float]:
        """One pass through the layers: each neurode tanh(Σ w·x over its links, in order, from
        0.0), no bias, x what its link reads; then a plastic substrate's links change (§6)."""
        values = [float(v) for v in inputs]
        if len(values) != len(self.layers[0]):
            raise ValueError(f"expected {len(self.layers[0])} input values, got {len(values)}")
        read: list[list[tuple[Link, float]]] = []  # per neurode: (link, the value it read)
        now: list[list[float]] = []
        for k, layer in enumerate(self.links):
            outputs = []
            for j, links in enumerate(layer):
                pairs = [(link, self._read(link, values, k, j)) for link in links]
                total = 0.0
                for link, x in pairs:
                    total += link.weight * x
                outputs.append(min(max(math.tanh(total), -1.0), 1.0))
                read.append(pairs)
            now.append(outputs)
            values = outputs
        if self.substrate.plasticity != "none":
            posts = [q for layer in self.layers[1:] for q in layer]
            outs = [o for layer in now for o in layer]
            for pairs, q, o in zip(read, posts, outs, strict=True):
                for link, i in pairs:
                    link.weight = self._learn(link, i, o, q)
        self.last = now
        return values

    def _read(self, link: Link, below: list[float], k: int, j: int) -> float:
        kind = link.source[0]
        if kind == "below":
            return below[link.source[1]]
        if kind == "outputs":
            return self.last[-1][link.source[1]]
        return self.last[k][j]  # self

    def _learn(self, link: Link, i: float, o: float, q: Point) -> float:
        """The link's new weight after a step that read i into a neurode that output o."""
        w = link.weight
        if self.substrate.plasticity == "abcn":
            a, b, c, n = link.rule
            return _saturate(w + n * (a * i * o + b * i + c * o), self.substrate)
        (delta,) = self.outputs(link.pre, q, (i, o, w))[:1]
        return _saturate(w + cep_weight(delta, self.substrate), self.substrate)
