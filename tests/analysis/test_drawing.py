"""Network pictures: the pure layout's geometry, the PNG/SVG/PDF files and the DOT text."""

from __future__ import annotations

import random
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from PIL import Image

from dxnn_db.analysis.drawing import crossings, draw_network, layout, to_dot
from dxnn_db.errors import GenotypeError, UserError
from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene


def xor_genotype() -> Genotype:
    """One sensor of 2, three neurons (one recurrent link, one bias), one actuator."""
    return Genotype(
        label="xor-1/7",
        kind="neural",
        generation=4,
        sensors=(SensorGene(0, "xor_input", 2),),
        actuators=(ActuatorGene(0, "xor_output", 1, inputs=(2,)),),
        neurons=(
            NeuronGene(0, 0.0, "tanh", "none", 0),
            NeuronGene(1, 0.0, "tanh", "none", 1, bias=-0.8),
            NeuronGene(2, 0.5, "tanh", "none", 0),
        ),
        synapses=(
            SynapseGene(0, to_neuron=0, link_type="block", weights=(1.2, -0.9), from_sensor=0),
            SynapseGene(
                1, to_neuron=1, link_type="single", weights=(0.7,), from_sensor=0, sensor_index=0
            ),
            SynapseGene(
                2, to_neuron=1, link_type="single", weights=(0.6,), from_sensor=0, sensor_index=1
            ),
            SynapseGene(3, to_neuron=2, link_type="neuron", weights=(-1.4,), from_neuron=0),
            SynapseGene(4, to_neuron=2, link_type="neuron", weights=(1.1,), from_neuron=1),
            SynapseGene(5, to_neuron=1, link_type="neuron", weights=(0.3,), from_neuron=2),
        ),
    )


def rich_genotype() -> Genotype:
    """Every link type, a self-loop, a same-layer link, plasticity and modulation."""
    return Genotype(
        label="rich-2/3",
        kind="neural",
        generation=2,
        sensors=(SensorGene(0, "position", 3), SensorGene(1, "velocity", 2)),
        actuators=(ActuatorGene(0, "force", 2, inputs=(3, 2)),),
        neurons=(
            NeuronGene(0, 0.0, "sigmoid", "hebbian", 0, parameters=(0.1,)),
            NeuronGene(1, 0.0, "gaussian", "none", 0, bias=0.4),
            NeuronGene(2, 0.5, "sin", "neuromodulation", 1, parameters=(0.1, 1, 0, 0, 0)),
            NeuronGene(3, 0.5, "tanh", "oja", 2, bias=-0.2, parameters=(0.05,)),
        ),
        synapses=(
            SynapseGene(0, 0, "single", (0.5,), from_sensor=0, sensor_index=2),
            SynapseGene(1, 0, "block", (0.1, -0.2), from_sensor=1),
            SynapseGene(2, 1, "all", (0.3, -0.1, 0.2, 0.9, 0.4), sensor_list=(0, 1)),
            SynapseGene(3, 2, "neuron", (1.5,), from_neuron=0),
            SynapseGene(4, 2, "neuron", (-0.7,), from_neuron=1, modulatory=True),
            SynapseGene(5, 3, "neuron", (0.8,), from_neuron=1),
            SynapseGene(6, 3, "neuron", (-0.4,), from_neuron=3),  # self-loop
            SynapseGene(7, 2, "neuron", (0.2,), from_neuron=3),  # same layer: recurrent
            SynapseGene(8, 0, "neuron", (-1.9,), from_neuron=2),  # backwards: recurrent
        ),
    )


def large_genotype(neurons: int = 150, seed: int = 3) -> Genotype:
    """A random layered network: a few sensors and actuators, ~3 inputs per neuron, some
    recurrence, every link type."""
    rng = random.Random(seed)
    layers = [0.0, 0.2, 0.4, 0.6, 0.8, 0.9]
    sensors = tuple(SensorGene(i, f"sensor{i}", rng.randint(1, 6)) for i in range(5))
    genes = []
    for number in range(neurons):
        learning = rng.choice(["none"] * 6 + ["hebbian", "neuromodulation"])
        genes.append(
            NeuronGene(
                number,
                rng.choice(layers),
                rng.choice(["tanh", "tanh", "sigmoid", "sin", "gaussian", "linear"]),
                learning,
                0,
                bias=rng.uniform(-1, 1) if rng.random() < 0.3 else None,
            )
        )
    synapses: list[SynapseGene] = []

    def add(**fields) -> None:
        synapses.append(SynapseGene(number=len(synapses), **fields))

    for gene in genes:
        earlier = [g for g in genes if g.layer < gene.layer]
        for _ in range(rng.randint(2, 4)):
            modulatory = gene.learning == "neuromodulation" and rng.random() < 0.3
            roll = rng.random()
            if not earlier or roll < 0.15:
                sensor = rng.choice(sensors)
                kind = rng.choice(["single", "block"])
                if kind == "single":
                    index = rng.randrange(sensor.vector_length)
                    add(
                        to_neuron=gene.number,
                        link_type="single",
                        weights=(rng.uniform(-2, 2),),
                        from_sensor=sensor.number,
                        sensor_index=index,
                        modulatory=modulatory,
                    )
                else:
                    add(
                        to_neuron=gene.number,
                        link_type="block",
                        from_sensor=sensor.number,
                        weights=tuple(rng.uniform(-2, 2) for _ in range(sensor.vector_length)),
                        modulatory=modulatory,
                    )
            elif roll < 0.2:
                listed = rng.sample(range(len(sensors)), 2)
                length = sum(sensors[s].vector_length for s in listed)
                add(
                    to_neuron=gene.number,
                    link_type="all",
                    sensor_list=tuple(listed),
                    weights=tuple(rng.uniform(-2, 2) for _ in range(length)),
                )
            elif roll < 0.27:  # recurrent: any neuron at this layer or later, itself included
                source = rng.choice([g for g in genes if g.layer >= gene.layer])
                add(
                    to_neuron=gene.number,
                    link_type="neuron",
                    from_neuron=source.number,
                    weights=(rng.uniform(-2, 2),),
                    modulatory=modulatory,
                )
            else:
                source = rng.choice(earlier)
                add(
                    to_neuron=gene.number,
                    link_type="neuron",
                    from_neuron=source.number,
                    weights=(rng.uniform(-2, 2),),
                    modulatory=modulatory,
                )
    last = [g.number for g in genes if g.layer == max(layers)]
    actuators = (
        ActuatorGene(0, "left_wheel", 3, inputs=tuple(last[:3])),
        ActuatorGene(1, "right_wheel", 3, inputs=tuple(last[3:6])),
    )
    return Genotype("big-1/99", "neural", 30, sensors, actuators, tuple(genes), tuple(synapses))


GENOTYPES = [xor_genotype, rich_genotype, large_genotype]


@pytest.mark.parametrize("make", GENOTYPES)
def test_layout_places_sensors_left_and_actuators_right(make):
    genotype = make()
    lay = layout(genotype)
    nodes = lay.nodes
    sensors = [n for n in nodes.values() if n.kind == "sensor"]
    neurons = [n for n in nodes.values() if n.kind == "neuron"]
    actuators = [n for n in nodes.values() if n.kind == "actuator"]
    assert len(sensors) == len(genotype.sensors)
    assert len(neurons) == len(genotype.neurons)
    assert len(actuators) == len(genotype.actuators)
    assert max(s.x for s in sensors) < min(n.x for n in neurons)
    assert max(n.x for n in neurons) < min(a.x for a in actuators)
    # neuron columns follow the layers: a higher layer is never left of a lower one
    for a in neurons:
        for b in neurons:
            if a.layer < b.layer:
                assert a.x < b.x
            if a.layer == b.layer:
                assert a.x == b.x
    positions = [(n.x, n.y) for n in nodes.values()]
    assert len(set(positions)) == len(positions)


@pytest.mark.parametrize("make", GENOTYPES)
def test_recurrent_exactly_when_source_layer_is_not_below_target(make):
    genotype = make()
    lay = layout(genotype)
    layer = {n.key: n.layer for n in lay.nodes.values()}
    assert lay.edges
    for edge in lay.edges:
        assert edge.recurrent == (layer[edge.source] >= layer[edge.target])
        assert edge.recurrent == (
            edge.kind == "neuron" and lay.nodes[edge.source].x >= lay.nodes[edge.target].x
        )


def test_every_link_becomes_an_edge_with_its_kind_and_weights():
    genotype = rich_genotype()
    edges = layout(genotype).edges
    kinds = {(e.source, e.target, e.kind) for e in edges}
    assert ("s0", "n0", "single") in kinds
    assert ("s1", "n0", "block") in kinds
    assert {("s0", "n1", "all"), ("s1", "n1", "all")} <= kinds
    assert ("n3", "n3", "neuron") in kinds
    assert {("n3", "a0", "output"), ("n2", "a0", "output")} <= kinds
    # the "all" link's weights are split between its sensors: 3 for position, 2 for velocity
    split = {e.source: e.weights for e in edges if e.kind == "all"}
    assert split == {"s0": (0.3, -0.1, 0.2), "s1": (0.9, 0.4)}
    assert [e.modulatory for e in edges if e.synapse == 4] == [True]
    assert sum(1 for e in edges if e.kind != "output") == len(genotype.synapses) + 1
    positions = [e.position for e in edges if e.kind == "output"]
    assert sorted(positions) == [0, 1]


def test_crossing_reduction_beats_number_order_on_a_large_network():
    genotype = large_genotype()
    naive = crossings(layout(genotype, reduce_crossings=False))
    reduced = crossings(layout(genotype))
    assert reduced < 0.8 * naive, (reduced, naive)


def test_crossing_count_of_a_known_picture():
    # s0 -> n1 and s1 -> n0 with s0 above s1 and n0 above n1 cross once; reordering undoes it
    genotype = Genotype(
        "x",
        "neural",
        0,
        sensors=(SensorGene(0, "a", 1), SensorGene(1, "b", 1)),
        actuators=(ActuatorGene(0, "out", 2, inputs=(0, 1)),),
        neurons=(NeuronGene(0, 0.0, "tanh", "none", 0), NeuronGene(1, 0.0, "tanh", "none", 0)),
        synapses=(
            SynapseGene(0, 1, "single", (1.0,), from_sensor=0, sensor_index=0),
            SynapseGene(1, 0, "single", (1.0,), from_sensor=1, sensor_index=0),
        ),
    )
    assert crossings(layout(genotype, reduce_crossings=False)) == 1
    assert crossings(layout(genotype)) == 0


def test_a_link_to_a_missing_neuron_is_a_genotype_error():
    genotype = xor_genotype()
    broken = Genotype(
        genotype.label,
        genotype.kind,
        genotype.generation,
        genotype.sensors,
        genotype.actuators,
        genotype.neurons,
        (*genotype.synapses, SynapseGene(9, 2, "neuron", (1.0,), from_neuron=42)),
    )
    with pytest.raises(GenotypeError, match="neuron 42"):
        layout(broken)


@pytest.fixture(scope="module")
def pngs(tmp_path_factory) -> dict[str, Path]:
    """Each example genotype drawn once as PNG, shared by the tests that look at the files."""
    directory = tmp_path_factory.mktemp("drawings")
    paths = {}
    for make in GENOTYPES:
        paths[make.__name__] = directory / f"{make.__name__}.png"
        draw_network(make(), paths[make.__name__])
    return paths


@pytest.mark.parametrize("make", GENOTYPES)
def test_draw_png(make, pngs):
    path = pngs[make.__name__]
    with Image.open(path) as image:
        assert image.format == "PNG"
        width, height = image.size
        assert width >= 800 and height >= 300
        darkest, lightest = image.convert("L").getextrema()
        assert darkest < 100 and lightest > 200  # something drawn on a light background
    assert path.stat().st_size > 10_000


def test_large_drawing_grows_with_the_widest_column(pngs):
    with Image.open(pngs["xor_genotype"]) as small, Image.open(pngs["large_genotype"]) as big:
        assert big.size[1] > 2 * small.size[1]
        assert big.size[0] > small.size[0]


def test_draw_svg_and_pdf_by_suffix_or_format(tmp_path):
    svg = tmp_path / "net.svg"
    draw_network(rich_genotype(), svg, title="a rich network")
    root = ET.parse(svg).getroot()
    assert root.tag.endswith("svg")
    assert svg.stat().st_size > 10_000
    forced = tmp_path / "drawing.out"
    draw_network(rich_genotype(), forced, format="svg")
    assert ET.parse(forced).getroot().tag.endswith("svg")
    pdf = tmp_path / "net.pdf"
    draw_network(xor_genotype(), pdf)
    assert pdf.read_bytes().startswith(b"%PDF")


def test_unknown_format_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match="png"):
        draw_network(xor_genotype(), tmp_path / "net.jpg")
    assert not (tmp_path / "net.jpg").exists()


DOT_NODE = re.compile(r'^\s*"([san]\d+)" \[', re.M)
DOT_EDGE = re.compile(r'^\s*"([san]\d+)" -> "([san]\d+)" \[([^\n]*)\];$', re.M)


@pytest.mark.parametrize("make", GENOTYPES)
def test_dot_is_well_formed_and_complete(make):
    genotype = make()
    dot = to_dot(genotype)
    assert dot.startswith(f'digraph "{genotype.label}" {{')
    assert "rankdir=LR" in dot
    # braces and quotes balance (no label contains a brace or an escaped quote here)
    assert dot.count("{") == dot.count("}")
    assert dot.count('"') % 2 == 0
    assert dot.count("[") == dot.count("]")
    nodes = DOT_NODE.findall(dot)
    expected = (
        [f"s{s.number}" for s in genotype.sensors]
        + [f"n{n.number}" for n in genotype.neurons]
        + [f"a{a.number}" for a in genotype.actuators]
    )
    assert sorted(nodes) == sorted(expected)
    edges = [(a, b, attrs) for a, b, attrs in DOT_EDGE.findall(dot) if "invis" not in attrs]
    assert sorted((a, b) for a, b, _ in edges) == sorted(
        (e.source, e.target) for e in layout(genotype).edges
    )
    ranks = re.findall(r"\{ rank=same; ([^}]*) \}", dot)
    assert len(ranks) == 2 + len({n.layer for n in genotype.neurons})
    for a, b, attrs in edges:
        recurrent = (
            a.startswith("n")
            and b.startswith("n")
            and (genotype.neuron(int(a[1:])).layer >= genotype.neuron(int(b[1:])).layer)
        )
        assert ("constraint=false" in attrs) == recurrent


def test_dot_encodings():
    dot = to_dot(rich_genotype())
    edges = {(a, b): attrs for a, b, attrs in DOT_EDGE.findall(dot)}
    assert "style=dashed" in edges[("s0", "n0")]
    assert "style=bold" in edges[("s1", "n0")]
    assert 'style="bold,dotted"' in dot or "style=bold,dotted" in edges[("s0", "n1")]
    assert "arrowhead=tee" in edges[("n1", "n2")]
    assert "×2" in edges[("s1", "n0")]
    assert "bias +0.4" in dot
    assert "hebbian" in dot


def test_dot_quotes_odd_names():
    genotype = xor_genotype()
    odd = Genotype(
        'we"ird\\label',
        genotype.kind,
        genotype.generation,
        (SensorGene(0, 'in"put', 2),),
        genotype.actuators,
        genotype.neurons,
        genotype.synapses,
    )
    dot = to_dot(odd)
    assert dot.startswith('digraph "we\\"ird\\\\label" {')
    assert 'in\\"put' in dot


def test_importing_the_picture_modules_is_cheap():
    code = (
        "import sys; import dxnn_db.analysis.drawing, dxnn_db.analysis.plots, "
        "dxnn_db.analysis.html_report; "
        "assert not {'matplotlib', 'numba'} & set(sys.modules), sorted(sys.modules)"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_require_plotting_names_the_extra(monkeypatch):
    from dxnn_db.analysis.plots import require_plotting

    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib now fails
    with pytest.raises(UserError, match=r"pip install 'dxnn_db\[plot\]'"):
        require_plotting()
    with pytest.raises(UserError, match="matplotlib"):
        draw_network(xor_genotype(), "/nonexistent/net.png")


@pytest.mark.parametrize("make", GENOTYPES)
def test_dot_parses_with_pydot_when_installed(make):
    pydot = pytest.importorskip("pydot")
    genotype = make()
    (graph,) = pydot.graph_from_dot_data(to_dot(genotype))
    edges = [e for e in graph.get_edges() if e.get("style") != "invis"]
    nodes = [n for n in graph.get_nodes() if n.get_name() not in ("node", "edge")]
    assert len(edges) == len(layout(genotype).edges)
    assert len(nodes) == len(genotype.sensors) + len(genotype.neurons) + len(genotype.actuators)


def deep_genotype(neurons: int = 34, layers: int = 19) -> Genotype:
    """A grown network: `neurons` neurons over `layers` layers, a chain through them and random
    skip links (a 34-neuron network of this kind was once drawn 4,968 x 736 pixels)."""
    rng = random.Random(1)
    values = [0.0, *sorted(v / 1000 for v in rng.sample(range(1, 1000), layers - 1))]
    genes = [
        NeuronGene(i, values[i] if i < layers else rng.choice(values), "tanh", "none", 1)
        for i in range(neurons)
    ]
    order = sorted(range(neurons), key=lambda i: genes[i].layer)
    synapses = [SynapseGene(0, order[0], "block", (0.5, -0.5), from_sensor=0)]
    pairs = list(zip(order, order[1:], strict=False))
    pairs += [tuple(rng.sample(range(neurons), 2)) for _ in range(20)]
    for number, (source, target) in enumerate(pairs, start=1):
        synapses.append(
            SynapseGene(number, target, "neuron", (rng.uniform(-2, 2),), from_neuron=source)
        )
    return Genotype(
        "deep/1",
        "neural",
        3,
        (SensorGene(0, "s", 2),),
        (ActuatorGene(0, "a", 1, (order[-1],)),),
        tuple(genes),
        tuple(synapses),
    )


@pytest.mark.parametrize("layers", [19, 34])
def test_a_grown_network_is_folded_into_a_readable_image(layers, tmp_path):
    from dxnn_db.analysis.drawing import WIDEST_IN
    from dxnn_db.analysis.plots import DPI

    path = tmp_path / "deep.png"
    draw_network(deep_genotype(34, layers), path)
    with Image.open(path) as image:
        width, height = image.size
    assert width <= WIDEST_IN * DPI + 2  # bounded, however many layers
    assert width / height < 2.5 and height / width < 2.5  # no strip: page-shaped
    small = tmp_path / "small.png"
    draw_network(xor_genotype(), small)
    with Image.open(small) as image:
        assert image.size[0] / image.size[1] < 3  # a small network is not folded


def test_folding_keeps_each_column_in_its_band():
    from dxnn_db.analysis.drawing import _folded

    lay = layout(deep_genotype(34, 19))
    folded = _folded(lay.nodes, per_band=8, band_rows=10.0)
    for key, node in lay.nodes.items():
        band, column = divmod(node.column, 8)
        assert folded[key].x == column and folded[key].y == node.y - 10.0 * band
    assert _folded(lay.nodes, per_band=len(lay.columns), band_rows=10.0) == lay.nodes


def test_answers_reached_needs_a_link_of_nonzero_weight_into_each_answer():
    """The retina bench's "modular" picture skips champions whose answers no link reaches."""
    import dataclasses

    from dxnn_db.analysis.retina_drawing import answers_reached

    genotype = xor_genotype()
    assert answers_reached(genotype)
    silenced = tuple(
        dataclasses.replace(s, weights=(0.0,)) if s.to_neuron == 2 else s for s in genotype.synapses
    )
    assert not answers_reached(dataclasses.replace(genotype, synapses=silenced))
