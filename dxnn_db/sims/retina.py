"""The left & right retina problem (Kashtan & Alon 2005), the GOES/HANDS objects (docs/retina.md).

A 4×2 retina is two 2×2 halves. Each half shows one of the 16 patterns of 2×2 pixels; 8 of them
are "left objects" and 8 "right objects" (some are both). The network answers, on two outputs,
"the left half shows a left object" and "the right half shows a right object". One evaluation is
all 256 retinas (16 left patterns × 16 right patterns), the network reset before each.

Which patterns are objects is pinned to the set of goESHyperNEAT `examples/retina/dataset.go` and
of Hands-on-Neuroevolution-with-Python `Chapter8/retina_environment.py` (they agree): the empty
pattern and the four single pixels are objects of both sides, the bottom row and the bottom row
with one top pixel are left objects, the top row and the top row with one bottom pixel right
objects. Their loops present a 16-entry list that holds the both-side objects twice and lacks 5
patterns; here every half shows each of the 16 patterns once, so the 256 retinas are every image
of 8 pixels and split 64/64/64/64 by (left valid, right valid), as the task is defined (TASK_ID).

Ports: sensor `retina` (8 values, geometry (4, 2): value k is pixel x = k % 4, y = k // 4; the
left half is x = 0, 1), sensor `retina_bias` (1 value, always 1.0) and actuator `retina_answer`
(2 values, geometry (2,): left, right). A substrate core lays the pixels at x = -1, -1/3 (left) and
1/3, 1 (right) and the answers at x = -1 and 1. The bias sensor exists because a substrate's
neurodes have no bias: without a constant input the empty retina (all 0) gives outputs of exactly
0, which read as "not an object", and the empty pattern is an object of both sides.

Pixels are 1 (on) and 0 (off), as in GOES (scape option `encoding = "signed"`: 1 and -1).
Error (GOES's): each output is 1 if it is at least 0.5, else 0; E = Σ over the 256 retinas of the
squared differences from the targets (1 for an object, 0 for not), i.e. the number of wrong
answers (0 … 512). Fitness F = 1000 / (1 + E); solved when all 256 retinas are right (E = 0).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..jit import njit
from ..runtime.kernels import new_state, reset, step
from .base import Evaluation, Scape

# The task as defined here: which objects (GOES/HANDS), which retinas (all 256 images).
TASK_ID = "retina-goes-hands-256"
MAX_FITNESS = 1000.0
THRESHOLD = 0.5  # an output of at least this says "object" (GOES's evaluatePredictions)
ENCODINGS = {"binary": (1.0, 0.0), "signed": (1.0, -1.0)}  # (on, off)


def task_id(encoding: str = "binary", error: str = "thresholded") -> str:
    """The task's id with the options that change it: TASK_ID for GOES's 1/0 pixels and
    thresholded error, else TASK_ID-ENCODING-ERROR (e.g. retina-goes-hands-256-signed-squared)."""
    if (encoding, error) == ("binary", "thresholded"):
        return TASK_ID
    return f"{TASK_ID}-{encoding}-{error}"


# The objects as GOES writes them: "top row\nbottom row", "o" on, "." off.
BOTH_SIDES = (". .\n. .", ". .\n. o", ". .\no .", ". o\n. .", "o .\n. .")
LEFT_ONLY = (". .\no o", ". o\no o", "o .\no o")
RIGHT_ONLY = ("o o\n. .", "o o\no .", "o o\n. o")


def parse(text: str) -> tuple[int, int, int, int]:
    """A 2×2 pattern "a b\\nc d" as its pixels (a, b, c, d): top left, top right, bottom left,
    bottom right; 1 on, 0 off."""
    cells = text.split()
    if len(cells) != 4 or set(cells) - {"o", "."}:
        raise ValueError(f"not a 2×2 pattern of 'o' and '.': {text!r}")
    return tuple(int(c == "o") for c in cells)  # type: ignore[return-value]


def half_patterns() -> np.ndarray:
    """The 16 patterns of a half, (16, 4) pixels (a, b, c, d); pattern i has pixel a = bit 3 of
    i, b = bit 2, c = bit 1, d = bit 0 (so 0 is empty and 15 all on)."""
    return np.array([[(i >> (3 - p)) & 1 for p in range(4)] for i in range(16)], dtype=np.int64)


def _index(pixels) -> int:
    a, b, c, d = pixels
    return 8 * a + 4 * b + 2 * c + d


LEFT_OBJECTS = frozenset(_index(parse(t)) for t in BOTH_SIDES + LEFT_ONLY)
RIGHT_OBJECTS = frozenset(_index(parse(t)) for t in BOTH_SIDES + RIGHT_ONLY)


def retinas(encoding: str = "binary") -> tuple[np.ndarray, np.ndarray]:
    """The 256 retinas as sensor vectors (256, 8) in the `retina` port's order and their targets
    (256, 2) in {0, 1}; retina 16·l + r shows left pattern l and right pattern r."""
    on, off = ENCODINGS[encoding]
    halves = half_patterns()
    inputs = np.empty((256, 8))
    targets = np.empty((256, 2))
    for left in range(16):
        for right in range(16):
            la, lb, lc, ld = halves[left]
            ra, rb, rc, rd = halves[right]
            # row y = 0 (the top): left a, b, right a, b; row y = 1: left c, d, right c, d
            pixels = (la, lb, ra, rb, lc, ld, rc, rd)
            k = 16 * left + right
            inputs[k] = [on if p else off for p in pixels]
            targets[k] = (left in LEFT_OBJECTS, right in RIGHT_OBJECTS)
    return inputs, targets


def with_bias(inputs: np.ndarray) -> np.ndarray:
    """The network's input vectors: the `retina` values, then `retina_bias` (1.0)."""
    return np.hstack([inputs, np.ones((len(inputs), 1))])


@njit(cache=True)
def retina_errors(net, buf, w, inputs, targets, out, wrong):
    """(E, S): the wrong thresholded answers over every retina, each from a reset network and
    one step, and HANDS's raw squared error Σ (o - t)² with targets ±1; `wrong[k]` gets retina
    k's count of wrong answers (0, 1 or 2)."""
    total = 0
    squared = 0.0
    for k in range(inputs.shape[0]):
        reset(net, buf, w)
        step(net, buf, w, inputs[k], out)
        count = 0
        for i in range(2):
            answer = 1.0 if out[i] >= 0.5 else 0.0
            if answer != targets[k, i]:
                count += 1
            d = out[i] - (2.0 * targets[k, i] - 1.0)
            squared += d * d
        wrong[k] = count
        total += count
    return total, squared


def fitness(error: float) -> float:
    return MAX_FITNESS / (1.0 + error)


class Retina(Scape):
    """The retina task (see the module): one evaluation is the 256 retinas."""

    def __init__(self, options: dict[str, Any] | None = None):
        super().__init__({"encoding": "binary", "error": "thresholded", **(options or {})})
        pixels, self.targets = retinas(self.options["encoding"])
        self.inputs = with_bias(pixels)

    def wrong_answers(self, net) -> np.ndarray:
        """Per retina, how many of its two answers are wrong."""
        return self._run(net)[0]

    def _run(self, net) -> tuple[np.ndarray, float]:
        if net.n_inputs != 9 or net.n_outputs != 2:
            raise ValueError(
                f"retina needs a network of 9 inputs (8 pixels, the bias) and 2 outputs, got "
                f"{net.n_inputs} -> {net.n_outputs}"
            )
        state = new_state(net)
        wrong = np.zeros(len(self.inputs), dtype=np.int64)
        _, squared = retina_errors(
            net, state.buf, state.w, self.inputs, self.targets, np.zeros(2), wrong
        )
        return wrong, squared

    def evaluate(self, net, episode_seed: int) -> Evaluation:
        wrong, squared = self._run(net)
        errors = int(wrong.sum())
        error = errors if self.options["error"] == "thresholded" else squared
        return Evaluation(fitness=fitness(error), goal=errors == 0)

    def solution_report(self, net) -> dict[str, Any]:
        """The champion's errors and the modularity of its network (analysis/modularity.py)."""
        from ..analysis.modularity import retina_modularity

        wrong, squared = self._run(net)
        return {
            "task": task_id(self.options["encoding"], self.options["error"]),
            "errors": int(wrong.sum()),
            "squared_error": squared,
            "retinas_right": int((wrong == 0).sum()),
            **retina_modularity(net),
        }
