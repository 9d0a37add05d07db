"""The retina scape: the GOES/HANDS objects, the 256 retinas, the ports' coordinates, the error,
hand-built networks scored by hand."""

from __future__ import annotations

import numpy as np
import pytest

from dxnn_db.genotype import PortGene, SubstrateGene
from dxnn_db.runtime.substrate import as_net, layout
from dxnn_db.sims import retina
from dxnn_db.sims.registry import make_scape, scape_spec

# goESHyperNEAT examples/retina/dataset.go, as (a, b, c, d) = top left, top right, bottom left,
# bottom right; written out again here so the test does not read the module's own strings.
GOES_LEFT = {(0, 0, 0, 0), (0, 0, 0, 1), (0, 0, 1, 0), (0, 1, 0, 0), (1, 0, 0, 0)} | {
    (0, 0, 1, 1),
    (0, 1, 1, 1),
    (1, 0, 1, 1),
}
GOES_RIGHT = {(0, 0, 0, 0), (0, 0, 0, 1), (0, 0, 1, 0), (0, 1, 0, 0), (1, 0, 0, 0)} | {
    (1, 1, 0, 0),
    (1, 1, 1, 0),
    (1, 1, 0, 1),
}


def test_the_objects_are_goes_and_hands_set():
    halves = retina.half_patterns()
    assert {tuple(halves[i]) for i in retina.LEFT_OBJECTS} == GOES_LEFT
    assert {tuple(halves[i]) for i in retina.RIGHT_OBJECTS} == GOES_RIGHT
    assert retina.parse("o .\no o") == (1, 0, 1, 1)
    with pytest.raises(ValueError, match="2×2"):
        retina.parse("o o o")


def test_the_256_retinas_are_every_image_split_64_64_64_64():
    inputs, targets = retina.retinas()
    assert inputs.shape == (256, 8) and len({tuple(r) for r in inputs}) == 256
    assert set(np.unique(inputs)) == {0.0, 1.0}
    counts = {(a, b): 0 for a in (0, 1) for b in (0, 1)}
    for t in targets:
        counts[int(t[0]), int(t[1])] += 1
    assert set(counts.values()) == {64}
    # retina 16·l + r: left "o ./o o" (pattern 11, a left object) and right "o o/. ." (12):
    # pixels in the port's order, row y = 0 then y = 1, x = 0 … 3
    k = 16 * 11 + 12
    assert inputs[k].tolist() == [1, 0, 1, 1, 1, 1, 0, 0]
    assert targets[k].tolist() == [1, 1]
    signed, _ = retina.retinas("signed")
    assert set(np.unique(signed)) == {-1.0, 1.0}


def test_substrate_coordinates_left_half_at_negative_x_answers_at_x_minus_1_and_1():
    spec = scape_spec("retina")
    ports = [PortGene(i, p.name, p.vector_length, p.geometry) for i, p in enumerate(spec.sensors)]
    (answer,) = spec.actuators
    substrate = SubstrateGene(
        densities=(1, 1, 3, 3),
        inputs=tuple(ports),
        outputs=(PortGene(0, answer.name, answer.vector_length, answer.geometry),),
    )
    inputs, hidden, outputs = layout(substrate)
    # [layer, depth, y, x]; pixels at depth -1 (first port), the bias at depth 1
    xs = inputs[:8, 3]
    assert xs.tolist() == pytest.approx([-1, -1 / 3, 1 / 3, 1] * 2)
    assert inputs[:8, 2].tolist() == [-1.0] * 4 + [1.0] * 4
    assert all(x < 0 for k, x in enumerate(xs) if k % 4 < 2)
    assert all(x > 0 for k, x in enumerate(xs) if k % 4 >= 2)
    assert (inputs[:8, :2] == [-1.0, -1.0]).all()
    assert inputs[8].tolist() == [-1.0, 1.0, 0.0, 0.0]
    assert outputs.tolist() == [[1.0, 0.0, 0.0, -1.0], [1.0, 0.0, 0.0, 1.0]]
    assert hidden.shape == (9, 4)


def hand_solution() -> object:
    """9 → 5 → 2 tanh layers (no biases) that answer every retina: per side, h = [at most one
    pixel on] and g = [the side's full row on, its other row not full]; an object is h or g. A
    fifth neurode reads only the bias (≈ 1) and lets each answer be OR(h, g)."""
    k = 10.0
    # inputs: L a, L b, R a, R b, L c, L d, R c, R d, bias
    left_pixels, right_pixels = [0, 1, 4, 5], [2, 3, 6, 7]
    w1 = np.zeros((5, 9))
    w1[0, left_pixels] = -k
    w1[0, 8] = 1.5 * k  # left: count <= 1
    w1[1, [4, 5]], w1[1, [0, 1]], w1[1, 8] = k, -k, -0.5 * k  # left: c + d - a - b >= 1
    w1[2, right_pixels] = -k
    w1[2, 8] = 1.5 * k  # right: count <= 1
    w1[3, [2, 3]], w1[3, [6, 7]], w1[3, 8] = k, -k, -0.5 * k  # right: a + b - c - d >= 1
    w1[4, 8] = k  # ≈ 1 always
    w2 = np.zeros((2, 5))
    w2[0, [0, 1, 4]] = 5.0
    w2[1, [2, 3, 4]] = 5.0
    return as_net((9, 5, 2), [w1, w2], 100.0)


def test_a_hand_built_solution_scores_1000_and_solves():
    scape = make_scape("retina")
    result = scape.evaluate(hand_solution(), 0)
    assert result.fitness == 1000.0 and result.goal
    report = scape.solution_report(hand_solution())
    assert report["errors"] == 0 and report["retinas_right"] == 256
    assert report["task"] == retina.TASK_ID
    # the task id records the options that change the task
    signed = make_scape("retina", {"encoding": "signed", "error": "squared"})
    assert signed.solution_report(hand_solution())["task"] == "retina-goes-hands-256-signed-squared"


def test_constant_networks_get_every_other_answer_wrong():
    scape = make_scape("retina")
    # all weights 0: both answers are tanh(0) = 0, "not an object": wrong on the 128 retinas
    # whose left half is an object and the 128 whose right half is one
    silent = as_net((9, 2), [np.zeros((2, 9))], 3.0)
    assert scape.wrong_answers(silent).sum() == 256
    assert scape.evaluate(silent, 0).fitness == pytest.approx(1000 / 257)
    # both answers always "object" (the bias alone, tanh(2) > 0.5): wrong on the other 256
    always = np.zeros((2, 9))
    always[:, 8] = 2.0
    assert scape.wrong_answers(as_net((9, 2), [always], 3.0)).sum() == 256
    # the left answer right everywhere (the hand solution's), the right one always 0: 128 wrong
    left_only = hand_solution()
    params = left_only.params.copy()
    params[9 * 5 + 5 :] = 0.0  # the right answer's weights
    wrong = scape.wrong_answers(left_only._replace(params=params))
    assert wrong.sum() == 128 and not scape.evaluate(left_only._replace(params=params), 0).goal
    assert retina.fitness(128) == pytest.approx(1000 / 129)


def test_the_hand_solution_is_modular_and_a_crossed_one_is_not():
    report = make_scape("retina").solution_report(hand_solution())
    assert report["left_right_separate"] and report["modularity_q"] > 0.3
    crossed = as_net((9, 2), [np.ones((2, 9))], 3.0)  # both answers read every pixel alike
    report = make_scape("retina").solution_report(crossed)
    assert not report["left_right_separate"]


def test_a_network_of_the_wrong_shape_is_refused():
    with pytest.raises(ValueError, match="9 inputs"):
        make_scape("retina").evaluate(as_net((8, 2), [np.zeros((2, 8))], 3.0), 0)


def test_the_squared_error_option_is_hands_raw_error_with_targets_plus_minus_one():
    scape = make_scape("retina", {"error": "squared"})
    # outputs of 0 against targets ±1: 512 squared errors of 1
    silent = as_net((9, 2), [np.zeros((2, 9))], 3.0)
    assert scape.evaluate(silent, 0).fitness == pytest.approx(1000 / 513)
    # the hand solution: every answer right, each output within 1 - tanh(5)·… of its target
    solved = scape.evaluate(hand_solution(), 0)
    assert solved.goal and 1000 / 1.01 < solved.fitness < 1000.0
