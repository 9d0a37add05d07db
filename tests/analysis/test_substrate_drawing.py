"""Pictures of a substrate core: its CPPN labelled as CPPs and CEP, the decoded weights' heat maps,
the output for a sample input of two boxes, and the report's champion figures."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image
from substrate_genotypes import grid_port, random_cppn_substrate

from dxnn_db.analysis import substrate_drawing as pictures
from dxnn_db.analysis.drawing import to_dot
from dxnn_db.analysis.run_report import _champion_figures
from dxnn_db.genotype import (
    ActuatorGene,
    Genotype,
    NeuronGene,
    PortGene,
    SensorGene,
    SubstrateGene,
    SynapseGene,
    check_genotype,
)
from dxnn_db.runtime.substrate import layout


def boxes_like(width: int = 11, height: int = 11, densities=(0, 1, 1, 1)) -> Genotype:
    return random_cppn_substrate(
        (grid_port(1, width, height, "field"),),
        (grid_port(1, width, height, "answer"),),
        densities,
        cpps=("cartesian", "cartesian_distance"),
        mapping="gauci",
        seed=5,
        label="boxes-1/7",
    )


def local_copier(width: int, height: int) -> Genotype:
    """A CPPN whose weights are large between neurodes at the same place and fall off with the
    distance (tanh(e^-dy² + e^-dx² − 1.2)): the output copies the input, blurred, so the big
    box's centre, with the most input around it, is the answer."""
    substrate = SubstrateGene(
        densities=(0, 1, 1, 1),
        inputs=(grid_port(1, width, height, "field"),),
        outputs=(grid_port(1, width, height, "answer"),),
        weight_threshold=0.2,
        weight_scale=3.0,
    )
    genotype = Genotype(
        label="copier/0",
        kind="substrate",
        generation=0,
        sensors=(SensorGene(1, "cartesian_gaussed_coord_diffs", 4),),
        actuators=(ActuatorGene(1, "set_weight", 1, (1,)),),
        neurons=(NeuronGene(1, 0.0, "tanh", "none", 0, bias=-1.2),),
        synapses=(SynapseGene(1, 1, "block", (0.0, 0.0, 1.0, 1.0), from_sensor=1),),
        substrate=substrate,
    )
    check_genotype(genotype)
    return genotype


def _looks_drawn(path, min_width=800):
    with Image.open(path) as image:
        assert image.format == "PNG"
        assert image.size[0] >= min_width and image.size[1] >= 400
        darkest, lightest = image.convert("L").getextrema()
        assert darkest < 100 and lightest > 200


def test_a_boxes_substrate_is_drawn_as_its_cppn_weights_and_sample_output(tmp_path):
    written = pictures.draw_substrate(boxes_like(), tmp_path / "agent.png")
    assert written == [
        tmp_path / "agent.png",
        tmp_path / "agent-weights.png",
        tmp_path / "agent-activation.png",
    ]
    for path in written:
        _looks_drawn(path)


def test_a_no_geo_substrate_has_no_sample_output(tmp_path):
    genotype = random_cppn_substrate((PortGene(1, "s", 3),), (PortGene(1, "a", 1),), (1, 1, 5))
    written = pictures.draw_substrate(genotype, tmp_path / "dpb.png")
    assert written == [tmp_path / "dpb.png", tmp_path / "dpb-weights.png"]
    assert not (tmp_path / "dpb-activation.png").exists()
    assert not pictures.has_plane_input(genotype)


def test_svg_by_format(tmp_path):
    written = pictures.draw_substrate(boxes_like(5, 5), tmp_path / "agent.svg")
    assert [p.suffix for p in written] == [".svg"] * 3
    assert all(p.read_text().lstrip().startswith("<?xml") for p in written)


def test_the_cppn_reads_cpps_and_feeds_the_cep():
    dot = to_dot(boxes_like(5, 5))
    assert '"CPP cartesian\\n8 values"' in dot
    assert '"CPP cartesian_distance\\n1 value"' in dot
    assert '"CEP set_weight\\n1 value"' in dot


def test_the_sample_field_is_the_boxes_tasks_at_11_and_grows_with_the_field():
    sample = pictures.sample_field(11, 11)
    assert (sample.small, sample.big, sample.small_radius, sample.big_radius) == (
        (2, 2),
        (7, 7),
        0,
        1,
    )
    assert sample.values.sum() == 10 and sample.values.max() == 1.0
    assert sample.values[2, 2] == 1 and sample.values[6:9, 6:9].sum() == 9
    big = pictures.sample_field(33, 33)
    assert (big.small_radius, big.big_radius) == (1, 4)
    assert np.count_nonzero(big.values) == 9 + 81
    assert big.values.max() == pytest.approx((11 / 33) ** 2)
    largest = pictures.sample_field(55, 55)
    assert (largest.small_radius, largest.big_radius) == (2, 7)


def test_the_sample_output_answers_at_the_big_box_on_a_field_that_is_not_square():
    """Pins the pixel order of the pictures to the decode's: on a 9 x 7 field (x fastest) a
    copying substrate answers at the big box's (x, y); a transposed image could not."""
    port, sample, out, plane = pictures.sample_output(local_copier(9, 7))
    assert port.geometry == (9, 7)
    out_port, values, answer = plane
    assert values.shape == (7, 9)
    assert answer == sample.big
    assert sample.big[0] != sample.big[1]
    inputs = layout(local_copier(9, 7).substrate)[0]
    x, y = sample.big
    assert inputs[y * 9 + x].tolist()[2:] == [(2 * y - 6) / 6, (2 * x - 8) / 8]


def test_the_weight_maps_show_what_the_runtime_decodes():
    genotype = boxes_like(5, 5, densities=(1, 1, 3, 3))
    net, weights = pictures.decode(genotype)
    assert [w.shape for w in weights] == [(9, 25), (25, 9)]
    assert net.n_inputs == 25 and net.n_outputs == 25
    assert np.array_equal(net.params, np.concatenate([w.ravel() for w in weights]))


def test_a_neural_core_is_refused():
    neural = Genotype(
        label="xor/0",
        kind="neural",
        generation=0,
        sensors=(SensorGene(0, "xor_input", 2),),
        actuators=(ActuatorGene(0, "xor_output", 1, (0,)),),
        neurons=(NeuronGene(0, 0.0, "tanh", "none", 0),),
        synapses=(SynapseGene(0, 0, "block", (1.0, -1.0), from_sensor=0),),
    )
    with pytest.raises(ValueError, match="not a substrate"):
        pictures.decode(neural)


def test_the_report_draws_a_substrate_champion_three_times(tmp_path):
    captions = []

    def png(file, caption):
        captions.append((file, caption))
        return tmp_path / file

    _champion_figures(boxes_like(), "boxes-1/7", "champion", png)
    assert [file for file, _ in captions] == [
        "champion.png",
        "champion-weights.png",
        "champion-activation.png",
    ]
    assert "CPPN" in captions[0][1] and "sample input" in captions[2][1]
    for file, _ in captions:
        _looks_drawn(tmp_path / file)


def test_a_large_matrix_is_drawn_as_block_means(monkeypatch):
    monkeypatch.setattr(pictures, "MATRIX_PIXELS", 2)
    w = np.arange(25, dtype=float).reshape(5, 5)
    shown, block = pictures._pooled(w)
    assert block == 3 and shown.shape == (2, 2)
    assert shown[0, 0] == w[:3, :3].mean() and shown[1, 1] == w[3:, 3:].mean()
    assert shown[0, 1] == w[:3, 3:].mean()  # a partial block: the mean of what it holds
    monkeypatch.setattr(pictures, "MATRIX_PIXELS", 800)
    same, one = pictures._pooled(w)
    assert one == 1 and same is w


def _plastic(plasticity: str, link_form: str = "l2l_feedforward") -> Genotype:
    cep = {"iterative": "delta_weight", "abcn": "set_abcn", "none": "set_weight"}[plasticity]
    cpps = ("cartesian",) if plasticity == "none" else ("iow", "cartesian")
    return random_cppn_substrate(
        (PortGene(1, "s", 4),),
        (PortGene(1, "a", 2),),
        (1, 1, 3),
        cpps=cpps,
        link_form=link_form,
        plasticity=plasticity,
        cep=cep,
        seed=4,
        label="plastic/3",
    )


@pytest.mark.parametrize("plasticity", ["iterative", "abcn"])
def test_a_plastic_substrates_weights_are_followed_through_its_steps(plasticity):
    genotype = _plastic(plasticity, "jordan_recurrent")
    net, _ = pictures.decode(genotype)
    inputs = pictures.generic_inputs(net.n_inputs, steps=6)
    history = pictures.weights_over_time(net, inputs)
    assert history.shape == (7, net.n_edges)
    assert np.array_equal(history[0], net.params[: net.n_edges])  # step 0: as decoded
    assert not np.array_equal(history[1], history[-1])  # they do change
    if plasticity == "iterative":
        assert not history[0].any()  # an iterative substrate starts at 0
    # the same run again from reset gives the same weights
    assert np.array_equal(history, pictures.weights_over_time(net, inputs))


def test_a_fixed_substrates_weights_do_not_change():
    genotype = _plastic("none", "neuronself_recurrent")
    net, _ = pictures.decode(genotype)
    history = pictures.weights_over_time(net, pictures.generic_inputs(net.n_inputs, steps=4))
    assert (history == history[0]).all()


def test_a_plastic_substrate_gets_its_strip_of_heat_maps(tmp_path):
    genotype = _plastic("iterative")
    written = pictures.draw_substrate(genotype, tmp_path / "p.png")
    assert [path.name for path in written] == ["p.png", "p-weights.png", "p-plasticity.png"]
    strip = Image.open(tmp_path / "p-plasticity.png")
    assert strip.width > 3 * strip.height  # a strip: the snapshots side by side
    assert len(np.unique(np.asarray(strip.convert("RGB")).reshape(-1, 3), axis=0)) > 20
    fixed = pictures.draw_substrate(_plastic("none"), tmp_path / "f.png")
    assert "f-plasticity.png" not in [path.name for path in fixed]


@pytest.mark.parametrize("genotype", [local_copier(11, 11), boxes_like()], ids=["long", "short"])
def test_every_cpp_and_cep_box_of_the_cppn_is_inside_the_picture(genotype):
    """The margin beside the columns is as wide as the widest box needs: "CPP
    cartesian_gaussed_coord_diffs" is not cut off at the left edge."""
    from dxnn_db.analysis import drawing
    from dxnn_db.analysis.network_layout import layout as network_layout

    canvas = drawing._Canvas(genotype, network_layout(genotype), None)
    canvas.draw_links()
    drawing._draw_nodes(canvas.axis, genotype, canvas.nodes, canvas.scale)
    canvas.figure.canvas.draw()  # places each text's box
    renderer = canvas.figure.canvas.get_renderer()
    width = canvas.figure.bbox.width
    boxes = [t.get_bbox_patch() for t in canvas.axis.texts if t.get_text()[:4] in ("CPP ", "CEP ")]
    assert len(boxes) == len(genotype.sensors) + len(genotype.actuators)
    for box in boxes:
        extent = box.get_window_extent(renderer)
        assert extent.x0 >= 0 and extent.x1 <= width, (extent, width)
