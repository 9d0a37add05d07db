"""Boxes visual discrimination (Gauci & Stanley 2007), the 75 trials as the authors coded them.

The field is an 11×11 grid (sensor `boxes_field`, 121 values, row-major: value k is the cell
x = k % 11, y = k // 11); a small box (1 cell) and a big box (3×3) are lit (value 1), the rest is 0.
The answer (`boxes_answer`, 121 values, same order) is the cell of the highest output; outputs
tied at the highest count alike (option `ties` = "mean", the expected score of a random pick
among them) or the first in row-major order wins (`ties` = "first", Gauci's loop). A trial
scores max(0, 30 - d²), d² the squared grid distance from the answer to the big box's centre;
fitness = 10 + Σ over the 75 trials; the goal is Σ ≥ 0.95 · 2,250.

Training set (Gauci's `processGroup`): the small box at x, y ∈ {1, 3, 5, 7, 9} (y outer, x inner),
and for each position the big box "down" (x, (y+5) mod 11), "right" ((x+5) mod 11, y) and
"diagonal" ((x+5) mod 11, (y+5) mod 11), a centre coordinate 0 moved to 1 and 10 to 9.

Generalization set (`processIndividualPostHoc`): every (small, big) pair of the field with both
boxes inside it and centres at least r_small + 1 + r_big + 1 apart.

Scaling without re-evolution: a substrate's CPPN decoded again on a 33×33 or 55×55 field
(multiplier m = 3 or 5), the boxes grown to radius 1/4 or 2/7, lit cells carrying (11/N)², each
11×11 cell c placed at the centre m·c + (m-1)/2 of its m×m block, distances in 11×11 units
(divided by m). docs/boxes.md says what is measured and how.

`evaluate` runs any Net: a decoded layered substrate (tanh neurodes, no biases, one or more link
layers) through a compiled kernel that skips the inputs of 0 (adding w·0 changes no sum, so it is
bit for bit the Net's own step), any other network through `kernels.step_many` over the trials.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ..jit import njit
from ..runtime.activations import ACTIVATIONS
from ..runtime.dispatch import activate
from ..runtime.kernels import reset_many, step_many
from ..runtime.substrate import decode, layer_weights, layered_structure, layout, link_count
from .base import Evaluation, Scape

SIDE = 11
CELLS = SIDE * SIDE
TRIAL_MAX = 30  # the score of a trial answered exactly
TRIALS = 75
FITNESS_BASE = 10.0  # "10 points just for entering the game" (Gauci's processGroup)
GOAL = 0.95 * TRIALS * TRIAL_MAX  # Σ ≥ 2,137.5 solves; the base 10 is left out
MULTIPLIERS = (1, 3, 5)  # 11×11, 33×33, 55×55
SMALL_RADIUS = {1: 0, 3: 1, 5: 2}
BIG_RADIUS = {1: 1, 3: 4, 5: 7}
_TANH = ACTIVATIONS.code("tanh")
# Trials of the generic path per step_many call (bounds its working arrays).
_BATCH = 512


def onto_field(c: int) -> int:
    """A big box centre coordinate kept on the 11×11 field: 0 moves to 1, 10 to 9."""
    return 1 if c == 0 else SIDE - 2 if c == SIDE - 1 else c


def training_trials() -> np.ndarray:
    """The 75 trials as (small x, small y, big x, big y) rows, in Gauci's order."""
    rows = []
    for y in range(1, SIDE, 2):
        for x in range(1, SIDE, 2):
            big_x = onto_field((x + SIDE // 2) % SIDE)
            big_y = onto_field((y + SIDE // 2) % SIDE)
            rows += [(x, y, x, big_y), (x, y, big_x, y), (x, y, big_x, big_y)]
    return np.array(rows, dtype=np.int64)


def generalization_trials() -> np.ndarray:
    """The post-hoc set on the 11×11 field: every (small, big) pair that fits, centres at least
    r_small + 1 + r_big + 1 = 3 apart, in Gauci's loop order (small y, x, then big y, x)."""
    small, big = SMALL_RADIUS[1], BIG_RADIUS[1]
    apart = (small + 1 + big + 1) ** 2
    rows = [
        (sx, sy, bx, by)
        for sy in range(small, SIDE - small)
        for sx in range(small, SIDE - small)
        for by in range(big, SIDE - big)
        for bx in range(big, SIDE - big)
        if (sx - bx) ** 2 + (sy - by) ** 2 >= apart
    ]
    return np.array(rows, dtype=np.int64)


def scaled(trials: np.ndarray, multiplier: int) -> np.ndarray:
    """11×11 positions placed on the field of side 11·m, each at the centre of its m×m block."""
    return trials * multiplier + (multiplier - 1) // 2


def lit_cells(trial, multiplier: int = 1) -> np.ndarray:
    """The input indices (y·N + x, ascending) a trial lights on the field of side N = 11·m,
    `trial` given in that field's coordinates."""
    side = SIDE * multiplier
    sx, sy, bx, by = (int(v) for v in trial)
    cells = set()
    for cx, cy, r in ((sx, sy, SMALL_RADIUS[multiplier]), (bx, by, BIG_RADIUS[multiplier])):
        for y in range(cy - r, cy + r + 1):
            for x in range(cx - r, cx + r + 1):
                if not (0 <= x < side and 0 <= y < side):
                    raise ValueError(f"box at ({cx}, {cy}) radius {r} leaves the {side}-field")
                cells.add(y * side + x)
    return np.array(sorted(cells), dtype=np.int64)


def lit_value(multiplier: int) -> float:
    """What a lit cell carries: (11/N)², so the total input stays about the same."""
    return (SIDE / (SIDE * multiplier)) ** 2


def field(trial, multiplier: int = 1) -> np.ndarray:
    """The sensor vector of a trial (row-major, y·N + x)."""
    side = SIDE * multiplier
    values = np.zeros(side * side)
    values[lit_cells(trial, multiplier)] = lit_value(multiplier)
    return values


def _cell_table(trials: np.ndarray) -> np.ndarray:
    """(T, 10) lit cells of 11×11 trials, ascending per row (the Net's summation order)."""
    return np.stack([lit_cells(t) for t in trials])


def scores(answers: np.ndarray, trials: np.ndarray, multiplier: int = 1) -> np.ndarray:
    """Per trial: max(0, 30 - d²) and d, the distance from the answer to the big box's centre in
    11×11 units; answers are output indices of the field of side 11·m."""
    side = SIDE * multiplier
    dx = (answers % side - trials[:, 2]) / multiplier
    dy = (answers // side - trials[:, 3]) / multiplier
    d2 = dx * dx + dy * dy
    return np.maximum(0.0, TRIAL_MAX - d2), np.sqrt(d2)


# ---- the forward pass --------------------------------------------------------------------------


def layered_sizes(net) -> tuple[int, ...] | None:
    """The layer sizes if `net` is a layered substrate as runtime.substrate.as_net builds it
    (tanh, no biases, not plastic, each layer reading the whole previous one in order), else
    None. Only the 121 → 121 shapes with at most one hidden layer are recognised."""
    n_in, n, n_out = net.n_inputs, net.n_neurons, net.n_outputs
    if net.plastic or n_in != CELLS or n_out != CELLS or n < n_out:
        return None
    hidden = n - n_out
    sizes = (n_in, n_out) if hidden == 0 else (n_in, hidden, n_out)
    if net.n_edges != sum(a * b for a, b in zip(sizes, sizes[1:], strict=False)):
        return None
    if not (np.all(net.act == _TANH) and np.all(net.bias < 0) and not np.any(net.edge_mod)):
        return None
    expected = layered_structure(sizes)
    # A decoded Net shares its shape's structure arrays: the identity is the common answer.
    for name in ("edge_ptr", "edge_src", "out_src"):
        mine, theirs = getattr(net, name), expected[name]
        if mine is not theirs and not np.array_equal(mine, theirs):
            return None
    return sizes


@njit(cache=True)
def _layered_outputs(params, n_hidden, cells, outputs):
    """The outputs (T, 121) of a layered tanh substrate on each trial (inputs: `cells` lit with
    1.0), the same arithmetic in the same order as kernels.step, the inputs of 0 skipped."""
    n_in = 121
    n_out = 121
    first_layer = n_hidden if n_hidden > 0 else n_out
    h = np.zeros(first_layer)
    second = n_hidden * n_in  # where the output layer's weights start
    for t in range(cells.shape[0]):
        for j in range(first_layer):
            total = 0.0
            for c in range(cells.shape[1]):
                total += params[j * n_in + cells[t, c]] * 1.0
            o = activate(_TANH, total)
            h[j] = min(max(o, -1.0), 1.0)
        if n_hidden > 0:
            for j in range(n_out):
                total = 0.0
                for i in range(n_hidden):
                    total += params[second + j * n_hidden + i] * h[i]
                o = activate(_TANH, total)
                outputs[t, j] = min(max(o, -1.0), 1.0)
        else:
            for j in range(n_out):
                outputs[t, j] = h[j]


def _generic_outputs(net, trials: np.ndarray) -> np.ndarray:
    """Any network: one step from reset per trial, step_many over a batch of trials at once;
    the outputs (T, n_outputs)."""
    result = np.empty((len(trials), net.n_outputs))
    width = min(_BATCH, len(trials))
    buf = np.zeros((net.buffer_length, width))
    w = np.zeros((net.n_edges, width))
    out = np.zeros((net.n_outputs, width))
    scratch = np.zeros((2, width))
    for first in range(0, len(trials), width):
        batch = trials[first : first + width]
        m = len(batch)
        x = np.zeros((net.n_inputs, width))
        for c, trial in enumerate(batch):
            x[lit_cells(trial), c] = 1.0
        reset_many(net, buf, w, m)
        step_many(net, buf, w, m, x, out, scratch)
        result[first : first + m] = out[:, :m].T
    return result


def outputs(net, trials: np.ndarray, cells: np.ndarray | None = None) -> np.ndarray:
    """The outputs (T, 121) of `net` on each 11×11 trial."""
    if net.n_inputs != CELLS or net.n_outputs != CELLS:
        raise ValueError(
            f"boxes needs a network of {CELLS} inputs and {CELLS} outputs, got "
            f"{net.n_inputs} -> {net.n_outputs}"
        )
    sizes = layered_sizes(net)
    if sizes is None:
        return _generic_outputs(net, trials)
    result = np.empty((len(trials), CELLS))
    cells = _cell_table(trials) if cells is None else cells
    _layered_outputs(net.params, sizes[1] if len(sizes) == 3 else 0, cells, result)
    return result


def answers(net, trials: np.ndarray, cells: np.ndarray | None = None) -> np.ndarray:
    """The first highest output (row-major) of `net` on each 11×11 trial."""
    return np.argmax(outputs(net, trials, cells), axis=1)


def judge(
    values: np.ndarray, trials: np.ndarray, multiplier: int = 1, ties: str = "mean"
) -> tuple[np.ndarray, np.ndarray]:
    """Per trial, (score, distance) of the answer the outputs `values` (T, cells) give.
    `ties` = "first": the first highest output in row-major order (Gauci's loop); "mean": every
    output tied at the highest counts alike — the expected score and distance of a pick at
    random among them. tanh neurodes saturate to exactly 1.0, so ties are common; under "first"
    evolution learns to saturate a region whose first cell is the answer, which no longer holds
    when the substrate is decoded at another resolution (docs/boxes.md)."""
    if ties == "first":
        return scores(np.argmax(values, axis=1), trials, multiplier)
    score = np.empty(len(trials))
    distance = np.empty(len(trials))
    _mean_of_ties(
        np.ascontiguousarray(values, dtype=np.float64),
        np.ascontiguousarray(trials, dtype=np.int64),
        SIDE * multiplier,
        multiplier,
        score,
        distance,
    )
    return score, distance


@njit(cache=True)
def _mean_of_ties(values, trials, side, multiplier, score, distance):
    """Per trial, the mean score and distance over the outputs tied at its highest value, with
    `scores`' arithmetic, each mean summed from 0.0 over the tied cells in row-major order and
    divided by their count (what numpy's nonzero and bincount gave, in one pass; a row with a
    NaN has no highest value, as numpy's max says, and scores NaN)."""
    for t in range(values.shape[0]):
        row = values[t]
        highest = -np.inf
        for c in range(row.shape[0]):
            if row[c] != row[c]:  # a NaN is the highest, as numpy's max says
                highest = row[c]
                break
            highest = max(highest, row[c])
        total = 0.0
        far = 0.0
        count = 0
        for c in range(row.shape[0]):
            if row[c] == highest:
                dx = (c % side - trials[t, 2]) / multiplier
                dy = (c // side - trials[t, 3]) / multiplier
                d2 = dx * dx + dy * dy
                total += max(0.0, TRIAL_MAX - d2)
                far += math.sqrt(d2)
                count += 1
        score[t] = total / count if count else np.nan
        distance[t] = far / count if count else np.nan


# ---- scaling: the same CPPN decoded on a bigger field ------------------------------------------


def scaled_substrate(substrate, multiplier: int):
    """The substrate gene with its 11×11 ports at side 11·m (nothing else changes)."""
    side = SIDE * multiplier

    def grown(port):
        return dataclasses.replace(port, vector_length=side * side, geometry=(side, side))

    return dataclasses.replace(
        substrate,
        inputs=tuple(grown(p) for p in substrate.inputs),
        outputs=tuple(grown(p) for p in substrate.outputs),
    )


# Output rows of the first link layer decoded at once: 256 rows of a 55×55 sheet are 6 MB.
ROWS_PER_CHUNK = 256


def scaled_outputs(
    substrate, cppn, cpps, multiplier: int, trials: np.ndarray, cep: str = "set_weight"
) -> np.ndarray:
    """Outputs (T, cells) of the substrate the CPPN encodes on the field of side 11·m, for 11×11
    trials (placed by `scaled`), one step from reset. The first link layer is decoded a chunk of
    rows at a time and only its sums over each box are kept, since a trial's input is v·(small
    box + big box): a trial's first-layer pre-activation is v·(Σ_small w + Σ_big w), in float64.
    Later layers are dense. A recurrent link reads 0 in a first step, and a plastic substrate's
    first step uses its decoded weights, so every substrate's first step is this one."""
    grown = scaled_substrate(substrate, multiplier)
    layers = layout(grown)
    side = SIDE * multiplier
    placed = scaled(trials, multiplier)
    small_r, big_r = SMALL_RADIUS[multiplier], BIG_RADIUS[multiplier]
    smalls, small_index = np.unique(placed[:, :2], axis=0, return_inverse=True)
    bigs, big_index = np.unique(placed[:, 2:], axis=0, return_inverse=True)
    pre, post = layers[0], layers[1]
    small_sums = np.empty((len(post), len(smalls)))
    big_sums = np.empty((len(post), len(bigs)))
    for first in range(0, len(post), ROWS_PER_CHUNK):
        rows = slice(first, first + ROWS_PER_CHUNK)
        (w,) = layer_weights(grown, cppn, cpps, (pre, post[rows]), cep=cep)
        image = w.reshape(-1, side, side)  # [row, y, x]
        for target, centres, r in ((small_sums, smalls, small_r), (big_sums, bigs, big_r)):
            for k, (cx, cy) in enumerate(centres):
                box = image[:, cy - r : cy + r + 1, cx - r : cx + r + 1]
                target[rows, k] = box.sum(axis=(1, 2))
    value = lit_value(multiplier)
    activity = np.tanh(
        value * (small_sums[:, small_index.ravel()] + big_sums[:, big_index.ravel()])
    )
    if len(layers) > 2:
        for weights in layer_weights(grown, cppn, cpps, layers[1:], cep=cep):
            activity = np.tanh(weights @ activity)
    return activity.T


def scaled_answers(
    substrate, cppn, cpps, multiplier: int, trials: np.ndarray, cep: str = "set_weight"
) -> np.ndarray:
    """The first highest output (row-major) of the substrate at side 11·m on each trial."""
    return np.argmax(scaled_outputs(substrate, cppn, cpps, multiplier, trials, cep), axis=1)


# ---- the scape ---------------------------------------------------------------------------------


class Boxes(Scape):
    """The boxes task (see the module): one evaluation is the 75 trials."""

    def __init__(self, options: dict[str, Any] | None = None):
        super().__init__({"ties": "mean", **(options or {})})
        self.trials = training_trials()
        self.cells = _cell_table(self.trials)

    def total(self, net) -> float:
        """Σ of the 75 trial scores (the fitness without its base of 10)."""
        values = outputs(net, self.trials, self.cells)
        return float(judge(values, self.trials, 1, self.options["ties"])[0].sum())

    def evaluate(self, net, episode_seed: int) -> Evaluation:
        total = self.total(net)
        return Evaluation(fitness=FITNESS_BASE + total, goal=total >= GOAL)

    def solution_report(self, net) -> dict[str, Any]:
        """The champion's distance errors at 11×11 on the training and generalization sets."""
        return measure_net(net, self.options["ties"])


def errors(
    values: np.ndarray, trials: np.ndarray, multiplier: int = 1, ties: str = "mean"
) -> dict[str, float]:
    """The score and mean distance error over `trials` of the outputs `values` (T, cells)."""
    score, distance = judge(values, trials, multiplier, ties)
    return {
        "score": float(score.sum()),
        "max_score": float(TRIAL_MAX * len(trials)),
        "mean_distance": float(distance.mean()),
        "trials": len(trials),
    }


def measure_net(net, ties: str = "mean") -> dict[str, Any]:
    """Training and generalization errors of a network at 11×11 (its own forward pass)."""
    train = training_trials()
    general = generalization_trials()
    values = outputs(net, train)
    return {
        "train": errors(values, train, 1, ties),
        "generalization": errors(outputs(net, general), general, 1, ties),
        # the share of training trials whose highest output is shared by several (saturated
        # tanh outputs tie at exactly 1.0)
        "tied_train_answers": float(
            np.mean((values == values.max(axis=1, keepdims=True)).sum(axis=1) > 1)
        ),
    }


def measure_substrate(
    substrate, cppn, cpps, multipliers=MULTIPLIERS, ties: str = "mean", cep: str = "set_weight"
) -> dict[str, Any]:
    """Per field side (11, 33, 55): training and generalization errors of the substrate the CPPN
    encodes there, decoded anew without re-evolution (distances in 11×11 units). At 11×11 the
    decoded Net answers; at 33 and 55 `scaled_answers`, whose sums are in another order."""
    train = training_trials()
    general = generalization_trials()
    both = np.concatenate([train, general])
    report = {}
    for m in multipliers:
        if m == 1:  # the Net itself, bit for bit what an evaluation sees
            values = outputs(decode(substrate, cppn, cpps, cep), both)
        else:
            values = scaled_outputs(substrate, cppn, cpps, m, both, cep)
        report[str(SIDE * m)] = {
            "train": errors(values[: len(train)], scaled(train, m), m, ties),
            "generalization": errors(values[len(train) :], scaled(general, m), m, ties),
            "links": link_count(scaled_substrate(substrate, m)),
        }
    return report


def measure_genotype(genotype, weight_clamp: float, ties: str = "mean") -> dict[str, Any]:
    """What `dxnn eval` and `dxnn bench boxes` report of a boxes agent: fitness and errors at
    11×11 through its own network; for a substrate core also the errors at 11, 33 and 55."""
    from ..runtime.phenotype import compile_genotype

    phenotype = compile_genotype(genotype, weight_clamp)
    net = phenotype.agent_net
    total = Boxes({"ties": ties}).total(net)
    result: dict[str, Any] = {
        "fitness": FITNESS_BASE + total,
        "solved": total >= GOAL,
        "11": measure_net(net, ties),
    }
    if phenotype.substrate is not None:
        result["scaled"] = measure_substrate(
            phenotype.substrate, phenotype.net, phenotype.cpps, ties=ties, cep=phenotype.cep
        )
    return result
