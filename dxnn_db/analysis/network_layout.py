"""Where a genotype's elements sit in a layered picture, and what each link is: pure (no
matplotlib), shared by the drawing (analysis/drawing.py) and its tests.

A column per layer (sensors left, each distinct neuron layer, actuators right), nodes ordered
within their column to reduce crossings (barycentre sweeps), and every link as an Edge with its
kind.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import GenotypeError
from ..genotype import Genotype

SENSOR_LAYER = -1.0
ACTUATOR_LAYER = 1.0
SWEEPS = 12  # barycentre sweep pairs; the best order seen is kept


@dataclass(frozen=True)
class Node:
    key: str  # "s0", "n3", "a1": the kind's initial and the element's number within the core
    kind: str  # "sensor" | "neuron" | "actuator"
    number: int
    layer: float  # -1 for sensors, +1 for actuators
    column: int  # 0 = sensors, then one per distinct neuron layer, last = actuators
    x: float  # = column
    y: float  # rows centred on 0, first in the column at the top


@dataclass(frozen=True)
class Edge:
    source: str
    target: str
    kind: str  # a link type ("single", "block", "all", "neuron") or "output" (into an actuator)
    weights: tuple[float, ...]  # what this edge carries: an "all" link's slice for one sensor
    recurrent: bool  # source layer >= target layer: reads the previous cycle's output
    modulatory: bool = False
    synapse: int | None = None  # the synapse's number; an "all" link has an edge per sensor
    sensor_index: int | None = None  # "single": the element of the sensor's vector
    position: int | None = None  # "output": the position in the actuator's vector

    @property
    def mean_abs(self) -> float:
        return sum(abs(w) for w in self.weights) / len(self.weights) if self.weights else 0.0

    @property
    def sign(self) -> int:
        total = sum(self.weights)
        return (total > 0) - (total < 0)


@dataclass(frozen=True)
class Layout:
    nodes: dict[str, Node]
    edges: tuple[Edge, ...]
    columns: tuple[tuple[str, ...], ...]  # node keys per column, top to bottom
    layers: tuple[float, ...]  # the distinct neuron layers, one per neuron column


def _edges(genotype: Genotype) -> list[Edge]:
    layer = {n.number: n.layer for n in genotype.neurons}
    sensors = {s.number: s for s in genotype.sensors}

    def need(table: dict, number: int | None, what: str, synapse: int) -> None:
        if number not in table:
            raise GenotypeError(
                f"{genotype.label}: synapse {synapse} refers to {what} {number}, which is absent"
            )

    edges = []
    for s in sorted(genotype.synapses, key=lambda s: s.number):
        need(layer, s.to_neuron, "neuron", s.number)
        target = f"n{s.to_neuron}"
        common = {"modulatory": s.modulatory, "synapse": s.number}
        if s.link_type == "neuron":
            need(layer, s.from_neuron, "neuron", s.number)
            recurrent = layer[s.from_neuron] >= layer[s.to_neuron]
            edges.append(
                Edge(f"n{s.from_neuron}", target, "neuron", s.weights, recurrent, **common)
            )
        elif s.link_type in ("single", "block"):
            need(sensors, s.from_sensor, "sensor", s.number)
            index = s.sensor_index if s.link_type == "single" else None
            edges.append(
                Edge(
                    f"s{s.from_sensor}",
                    target,
                    s.link_type,
                    s.weights,
                    False,
                    sensor_index=index,
                    **common,
                )
            )
        else:  # "all": one edge per listed sensor, carrying that sensor's slice of the weights
            start = 0
            for number in s.sensor_list or ():
                need(sensors, number, "sensor", s.number)
                stop = start + sensors[number].vector_length
                edges.append(
                    Edge(f"s{number}", target, "all", s.weights[start:stop], False, **common)
                )
                start = stop
    for actuator in genotype.actuators:
        for position, neuron in enumerate(actuator.inputs):
            if neuron not in layer:
                raise GenotypeError(
                    f"{genotype.label}: actuator {actuator.number} reads neuron {neuron}, "
                    "which is absent"
                )
            edges.append(
                Edge(f"n{neuron}", f"a{actuator.number}", "output", (), False, position=position)
            )
    return edges


def _centred(column: list[str]) -> dict[str, float]:
    half = (len(column) - 1) / 2
    return {key: half - rank for rank, key in enumerate(column)}


def _orient(px, py, qx, qy, rx, ry):
    """-1, 0 or 1: which side of the line p->q the point r is on (numpy arrays)."""
    import numpy as np

    return np.sign((qx - px) * (ry - py) - (qy - py) * (rx - px))


def _segment_crossings(segments: list[tuple[str, str, float, float, float, float]]) -> int:
    """Pairs of segments (a, b, x1, y1, x2, y2) that properly cross and share no endpoint."""
    import numpy as np

    if len(segments) < 2:
        return 0
    names = {key for s in segments for key in s[:2]}
    ids = {key: i for i, key in enumerate(sorted(names))}
    ends = np.array([(ids[s[0]], ids[s[1]]) for s in segments])
    p = np.array([s[2:] for s in segments], dtype=float)
    total = 0
    block = 256  # rows at a time: the pair matrix of thousands of edges would not fit at once
    for first in range(0, len(p), block):
        a = p[first : first + block, None, :]
        b = p[None, :, :]

        o1 = _orient(a[..., 0], a[..., 1], a[..., 2], a[..., 3], b[..., 0], b[..., 1])
        o2 = _orient(a[..., 0], a[..., 1], a[..., 2], a[..., 3], b[..., 2], b[..., 3])
        o3 = _orient(b[..., 0], b[..., 1], b[..., 2], b[..., 3], a[..., 0], a[..., 1])
        o4 = _orient(b[..., 0], b[..., 1], b[..., 2], b[..., 3], a[..., 2], a[..., 3])
        cross = (o1 * o2 < 0) & (o3 * o4 < 0)
        ea = ends[first : first + block, None, :]
        eb = ends[None, :, :]
        shared = (
            (ea[..., 0] == eb[..., 0])
            | (ea[..., 0] == eb[..., 1])
            | (ea[..., 1] == eb[..., 0])
            | (ea[..., 1] == eb[..., 1])
        )
        rows = np.arange(first, first + len(a))[:, None]
        later = np.arange(len(p))[None, :] > rows  # count each pair once
        total += int(np.count_nonzero(cross & ~shared & later))
    return total


def _crossings(edges: list[Edge], x: dict[str, float], y: dict[str, float]) -> int:
    return _segment_crossings(
        [
            (e.source, e.target, x[e.source], y[e.source], x[e.target], y[e.target])
            for e in edges
            if not e.recurrent
        ]
    )


def crossings(layout: Layout) -> int:
    """How many pairs of straight (feed-forward) links cross in this layout."""
    x = {k: n.x for k, n in layout.nodes.items()}
    y = {k: n.y for k, n in layout.nodes.items()}
    return _crossings(list(layout.edges), x, y)


def _reduce_crossings(
    columns: list[list[str]], edges: list[Edge], x: dict[str, float]
) -> list[list[str]]:
    """Barycentre sweeps: sort each column by the mean height of its neighbours on one side.

    Left-to-right sweeps look at neighbours in earlier columns, right-to-left at later ones; only
    straight links count (arcs are drawn around the nodes). The order with fewest crossings wins.
    """
    before: dict[str, list[str]] = {k: [] for column in columns for k in column}
    after: dict[str, list[str]] = {k: [] for column in columns for k in column}
    for e in edges:
        if not e.recurrent:
            before[e.target].append(e.source)
            after[e.source].append(e.target)

    def heights(order: list[list[str]]) -> dict[str, float]:
        return {k: v for column in order for k, v in _centred(column).items()}

    def resort(column: list[str], neighbours: dict[str, list[str]], y: dict[str, float]):
        def key(node: str) -> tuple[float, float]:
            near = neighbours[node]
            centre = sum(y[n] for n in near) / len(near) if near else y[node]
            return (-centre, -y[node])  # highest first; ties keep the current order

        column.sort(key=key)
        y.update(_centred(column))

    best = [list(c) for c in columns]
    y = heights(best)
    best_count = _crossings(edges, x, y)
    order = [list(c) for c in columns]
    stale = 0
    for _ in range(SWEEPS):
        if best_count == 0 or stale >= 3:
            break
        for column in order[1:]:
            resort(column, before, y)
        for column in reversed(order[:-1]):
            resort(column, after, y)
        count = _crossings(edges, x, y)
        if count < best_count:
            best, best_count, stale = [list(c) for c in order], count, 0
        else:
            stale += 1
    return best


def layout(genotype: Genotype, *, reduce_crossings: bool = True) -> Layout:
    """Where every element sits and what each link is; pure (no matplotlib).

    Column 0 holds the sensors, then one column per distinct neuron layer in increasing order, then
    the actuators. Within a column elements start in number order; with `reduce_crossings` they are
    reordered by barycentre sweeps.
    """
    layers = tuple(sorted({n.layer for n in genotype.neurons}))
    column_of_layer = {value: i + 1 for i, value in enumerate(layers)}
    last = len(layers) + 1
    columns: list[list[str]] = [[] for _ in range(last + 1)]
    meta: dict[str, tuple[str, int, float, int]] = {}
    for s in sorted(genotype.sensors, key=lambda s: s.number):
        columns[0].append(f"s{s.number}")
        meta[f"s{s.number}"] = ("sensor", s.number, SENSOR_LAYER, 0)
    for n in sorted(genotype.neurons, key=lambda n: n.number):
        column = column_of_layer[n.layer]
        columns[column].append(f"n{n.number}")
        meta[f"n{n.number}"] = ("neuron", n.number, n.layer, column)
    for a in sorted(genotype.actuators, key=lambda a: a.number):
        columns[last].append(f"a{a.number}")
        meta[f"a{a.number}"] = ("actuator", a.number, ACTUATOR_LAYER, last)
    edges = _edges(genotype)
    x = {key: float(m[3]) for key, m in meta.items()}
    if reduce_crossings:
        columns = _reduce_crossings(columns, edges, x)
    nodes = {}
    for column in columns:
        for key, y in _centred(column).items():
            kind, number, node_layer, index = meta[key]
            nodes[key] = Node(key, kind, number, node_layer, index, float(index), y)
    return Layout(nodes, tuple(edges), tuple(tuple(c) for c in columns), layers)
