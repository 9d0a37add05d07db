"""The boxes scape: pixel order, Gauci's 75 trials, the fitness, the goal, the scaled fields."""

from __future__ import annotations

import numpy as np
import pytest

from dxnn_db.genotype import check_genotype
from dxnn_db.runtime.kernels import new_state, step
from dxnn_db.runtime.phenotype import compile_genotype
from dxnn_db.runtime.substrate import layout
from dxnn_db.sims import boxes
from dxnn_db.sims.registry import make_scape, scape_spec

from .boxes_cppn import closeness_genotype


def test_pixel_order_value_k_is_cell_x_k_mod_11_y_k_div_11():
    # One lit cell at (x, y) = (3, 7): it is value 7·11 + 3 of the sensor vector, and the input
    # neurode of that index sits at x = (3 - 5)/5, y = (7 - 5)/5 ([layer, depth, y, x]).
    values = boxes.field((3, 7, 8, 2))
    assert values[7 * 11 + 3] == 1.0
    big = [y * 11 + x for y in (1, 2, 3) for x in (7, 8, 9)]
    assert sorted(np.flatnonzero(values)) == sorted([7 * 11 + 3, *big])
    inputs, outputs = layout(closeness_genotype().substrate)
    assert inputs[7 * 11 + 3].tolist() == [-1.0, 0.0, 0.4, -0.4]
    assert outputs[7 * 11 + 3].tolist() == [1.0, 0.0, 0.4, -0.4]
    spec = scape_spec("boxes")
    assert [p.geometry for p in (*spec.sensors, *spec.actuators)] == [(11, 11), (11, 11)]


def test_the_75_trials_as_gauci_coded_them():
    trials = boxes.training_trials()
    assert trials.shape == (75, 4)
    # y outer, x inner; down, right, diagonal for each small position
    assert trials[:3].tolist() == [[1, 1, 1, 6], [1, 1, 6, 1], [1, 1, 6, 6]]
    assert trials[3:6].tolist() == [[3, 1, 3, 6], [3, 1, 8, 1], [3, 1, 8, 6]]
    # x = 5: (5 + 5) mod 11 = 10 is moved to 9; y = 9: (9 + 5) mod 11 = 3
    assert [5, 9, 5, 3] in trials.tolist() and [5, 9, 9, 9] in trials.tolist()
    assert [5, 5, 9, 9] in trials.tolist()
    assert trials[-3:].tolist() == [[9, 9, 9, 3], [9, 9, 3, 9], [9, 9, 3, 3]]
    small = {(x, y) for x, y, _, _ in trials.tolist()}
    assert small == {(x, y) for x in (1, 3, 5, 7, 9) for y in (1, 3, 5, 7, 9)}
    assert trials[:, 2:].min() >= 1 and trials[:, 2:].max() <= 9  # the 3×3 box stays on
    # the shift rule itself (0 cannot occur at 11×11: (x + 5) mod 11 = 0 needs x = 6)
    assert [boxes.onto_field(c) for c in (0, 1, 5, 9, 10)] == [1, 1, 5, 9, 9]
    assert all(len(boxes.lit_cells(t)) == 10 for t in trials)  # the boxes never overlap


def test_fitness_of_a_hand_computed_answer_set():
    trials = boxes.training_trials()[:4]  # big boxes at (1,6), (6,1), (6,6), (3,6)
    answers = np.array([6 * 11 + 1, 1 * 11 + 6, 0, 9 * 11 + 7])  # d² = 0, 0, 72, 9 + 16
    score, distance = boxes.scores(answers, trials)
    assert score.tolist() == [30.0, 30.0, 0.0, 5.0]
    assert distance.tolist() == [0.0, 0.0, pytest.approx(72**0.5), 5.0]


def test_goal_is_0_95_of_2250_without_the_base_10(monkeypatch):
    assert boxes.GOAL == 2137.5
    scape = make_scape("boxes")
    net = compile_genotype(closeness_genotype()).agent_net
    for total, goal in ((2137.5, True), (2137.0, False)):
        monkeypatch.setattr(scape, "total", lambda _net, total=total: total)
        evaluation = scape.evaluate(net, 0)
        assert evaluation.fitness == 10.0 + total and evaluation.goal is goal


def test_a_closeness_cppn_solves_every_trial_and_the_kernel_is_the_nets_step():
    genotype = closeness_genotype()
    check_genotype(genotype)
    net = compile_genotype(genotype).agent_net
    assert boxes.layered_sizes(net) == (121, 121)
    evaluation = make_scape("boxes").evaluate(net, 0)
    assert evaluation.fitness == 2260.0 and evaluation.goal
    # the sparse kernel answers as the Net's own step does, trial by trial
    trials = boxes.generalization_trials()[::97]
    state = new_state(net)
    out = np.zeros(121)
    for trial, answer in zip(trials, boxes.answers(net, trials), strict=True):
        state.buf[:] = 0.0
        step(net, state.buf, state.w, boxes.field(trial), out)
        assert answer == int(np.argmax(out))


def test_depth_1_substrates_and_any_other_net_take_the_same_answers_as_step_many():
    net = compile_genotype(closeness_genotype(depth=1)).agent_net
    assert boxes.layered_sizes(net) == (121, 25, 121)
    trials = boxes.training_trials()
    generic = np.argmax(boxes._generic_outputs(net, trials), axis=1)
    assert np.array_equal(boxes.answers(net, trials), generic)
    # a net the fast path does not recognise (one bias) goes through step_many
    biased = net._replace(bias=np.where(np.arange(net.n_neurons) == 0, 0, -1))
    assert boxes.layered_sizes(biased) is None
    assert boxes.answers(biased, trials).shape == (75,)


def test_the_generalization_set():
    trials = boxes.generalization_trials()
    small, big = trials[:, :2], trials[:, 2:]
    assert big.min() >= 1 and big.max() <= 9 and small.min() >= 0 and small.max() <= 10
    assert ((small - big) ** 2).sum(axis=1).min() == 9  # centres at least 0+1+1+1 apart
    expected = sum(
        (sx - bx) ** 2 + (sy - by) ** 2 >= 9
        for sx in range(11)
        for sy in range(11)
        for bx in range(1, 10)
        for by in range(1, 10)
    )
    assert len(trials) == expected == 7952
    assert {tuple(t) for t in boxes.training_trials().tolist()} <= {
        tuple(t) for t in trials.tolist()
    }


@pytest.mark.parametrize(("multiplier", "small", "big"), [(1, 1, 9), (3, 9, 81), (5, 25, 225)])
def test_scaled_fields_grow_the_boxes_and_carry_11_over_n_squared(multiplier, small, big):
    side = 11 * multiplier
    trial = boxes.scaled(np.array([[0, 10, 9, 1]]), multiplier)[0]
    # each 11×11 cell at the centre of its m×m block
    assert trial.tolist() == [
        (multiplier - 1) // 2,
        10 * multiplier + (multiplier - 1) // 2,
        9 * multiplier + (multiplier - 1) // 2,
        multiplier + (multiplier - 1) // 2,
    ]
    values = boxes.field(trial, multiplier)
    assert values.shape == (side * side,)
    assert np.count_nonzero(values) == small + big
    assert set(values[values > 0]) == {(11 / side) ** 2}
    assert values.sum() == pytest.approx(10.0 * (small + big) / (1 + 9) / multiplier**2)
    grown = boxes.scaled_substrate(closeness_genotype().substrate, multiplier)
    assert [len(layer) for layer in layout(grown)] == [side * side, side * side]
    # distances in 11×11 units: one fine cell off is 1/m
    answers = np.array([trial[3] * side + trial[2] + 1])
    _, distance = boxes.scores(answers, trial[None, :], multiplier)
    assert distance[0] == pytest.approx(1 / multiplier)


def test_the_same_cppn_decoded_at_33_answers_the_training_set():
    genotype = closeness_genotype()
    phenotype = compile_genotype(genotype)
    trials = boxes.training_trials()
    at_11 = boxes.scaled_answers(phenotype.substrate, phenotype.net, phenotype.cpps, 1, trials)
    assert np.array_equal(at_11, boxes.answers(phenotype.agent_net, trials))
    at_33 = boxes.scaled_answers(phenotype.substrate, phenotype.net, phenotype.cpps, 3, trials)
    assert np.array_equal(at_33, (trials[:, 3] * 3 + 1) * 33 + trials[:, 2] * 3 + 1)


def test_dxnn_eval_of_a_boxes_substrate_reports_every_side():
    from dxnn_db.sims.retest import retest

    result = retest(closeness_genotype(), "boxes", {}, 5.0)
    assert result["fitness"] == 2260.0 and result["solved"] is True
    scaled = result["boxes"]["scaled"]
    assert [scaled[side]["links"] for side in ("11", "33", "55")] == [14641, 1185921, 9150625]
    for side in ("11", "33"):
        assert scaled[side]["train"]["mean_distance"] == 0.0
        assert scaled[side]["generalization"]["trials"] == 7952
    assert scaled["55"]["train"]["mean_distance"] == 0.0
    assert result["boxes"]["11"]["generalization"]["mean_distance"] == 0.0
    # the closeness CPPN saturates the big box's centre only: no trial's answer is a tie
    assert result["boxes"]["11"]["tied_train_answers"] == 0.0
    from dxnn_db.cli.evaluate import _boxes_lines

    lines = _boxes_lines(result["boxes"])
    assert [line.split(":")[0].strip() for line in lines[1:4]] == ["11×11", "33×33", "55×55"]
    assert lines[1].endswith("0.000 / 0.000 (7,952 pairs)")


def test_tied_highest_outputs_count_alike_or_the_first_wins():
    """Three outputs tie at 1.0 on one trial (the big box's centre, one cell beside it, a far
    corner): "mean" scores their average, "first" the first in row-major order."""
    trial = boxes.training_trials()[:1]
    big = int(trial[0, 3]) * boxes.SIDE + int(trial[0, 2])
    values = np.zeros((1, boxes.CELLS))
    values[0, [0, big, big + 1]] = 1.0
    score_of = {cell: boxes.scores(np.array([cell]), trial)[0][0] for cell in (0, big, big + 1)}
    mean_score, mean_distance = boxes.judge(values, trial, ties="mean")
    assert mean_score[0] == pytest.approx(sum(score_of.values()) / 3)
    distances = [boxes.scores(np.array([c]), trial)[1][0] for c in (0, big, big + 1)]
    assert mean_distance[0] == pytest.approx(sum(distances) / 3)
    first_score, _ = boxes.judge(values, trial, ties="first")
    assert first_score[0] == score_of[0]  # cell 0 comes first
    assert boxes.Boxes().options["ties"] == "mean"


def _judged_by_numpy(values, trials, multiplier):
    """ "mean" as it was written with numpy (nonzero, then bincount's sums in row-major order)."""
    trial, cell = np.nonzero(values == values.max(axis=1, keepdims=True))
    score, distance = boxes.scores(cell, trials[trial], multiplier)
    count = np.bincount(trial, minlength=len(trials))
    with np.errstate(invalid="ignore"):
        return (
            np.bincount(trial, score, minlength=len(trials)) / count,
            np.bincount(trial, distance, minlength=len(trials)) / count,
        )


@pytest.mark.parametrize("multiplier", boxes.MULTIPLIERS)
def test_the_compiled_mean_of_ties_is_numpys_bit_for_bit(multiplier):
    """Outputs saturated at ±1 in patches (many ties), one row of a single highest value, one
    with a NaN: the compiled pass gives numpy's scores and distances to the last bit."""
    rng = np.random.default_rng(multiplier)
    trials = boxes.scaled(boxes.training_trials(), multiplier)
    cells = (boxes.SIDE * multiplier) ** 2
    values = np.clip(rng.normal(0.0, 2.0, (len(trials), cells)), -1.0, 1.0)
    values[1] = rng.uniform(-0.5, 0.5, cells)
    values[2, 7] = np.nan
    want = _judged_by_numpy(values, trials, multiplier)
    got = boxes.judge(values, trials, multiplier, ties="mean")
    for a, b in zip(got, want, strict=True):
        known = ~np.isnan(b)  # (numpy's 0/0 and numba's NaN differ in the sign bit)
        assert np.array_equal(np.isnan(a), ~known) and a[known].tobytes() == b[known].tobytes()
    assert np.isnan(got[0][2]) and np.isfinite(np.delete(got[0], 2)).all()
    assert (values == values.max(axis=1, keepdims=True)).sum(axis=1).max() > 10
