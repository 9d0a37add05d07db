"""The retina's peer: abrain's ES-HyperNEAT with LEO (PyPI `abrain`, `pip install
'dxnn_db[bench]'`), on the same 256 retinas, error, fitness and budget (docs/retina.md).

abrain ships no retina example, so it runs as its own examples and tests evolve (examples/
evolution.py, tests/test_evolution.py of 1.0rc0): `Genome.Data.create_for_eshn_cppn(dimension=3,
seed=…)` (its defaults: input bias, input length, LEO and output bias on), `Genome.random`, a
population of 100, each generation 100 children `champion.mutated(data)` of tournaments of 5,
its Config's defaults untouched. An individual's ANN is `ANN3D.build(inputs, outputs, genome)`
with the substrate convention of the ES-HyperNEAT retina: the pixels on the plane y = -1, the left
half at x < 0 (x = -1, -1/3, 1/3, 1, as DXNN's substrate puts them; the top row at z = 1, the
bottom at z = -1), the answers at (-0.5, 1, 0) and (0.5, 1, 0). Per retina: `reset()`, the pixels
into its input buffer, `ann(inputs, outputs, substeps=depth)` (depth = its ANN's depth, so the
pixels reach the answers), the answers thresholded at 0.5 as for DXNN. One ANN build and 256
retinas are one evaluation; the run stops at the first evaluation that answers all 256 right.
The runs are not stored (run again by each command).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import UserError
from . import retina

POPULATION = 100
TOURNAMENT = 5
X = (-1.0, -1 / 3, 1 / 3, 1.0)  # pixel x = k % 4
Z = (1.0, -1.0)  # pixel y = k // 4: the top row first
ANSWERS = ((-0.5, 1.0, 0.0), (0.5, 1.0, 0.0))


def require():
    """abrain's classes, or one line saying how to install it."""
    try:
        import abrain
    except ImportError:
        raise UserError(
            "the abrain peer needs the abrain package: pip install 'dxnn_db[bench]'"
        ) from None
    return abrain


def version() -> str:
    return require().__version__


@dataclass
class AbrainResult:
    seed: int
    solved: bool
    evaluations: int
    fitness: float
    errors: int
    report: dict[str, Any] = field(default_factory=dict)  # the champion's modularity


def _points(abrain):
    inputs = [abrain.Point3D(X[k % 4], -1.0, Z[k // 4]) for k in range(8)]
    outputs = [abrain.Point3D(*p) for p in ANSWERS]
    return inputs, outputs


def errors(ann, pixels: np.ndarray, targets: np.ndarray) -> tuple[int, float]:
    """(E, S) of an abrain ANN over the retinas: its wrong thresholded answers, and HANDS's raw
    squared error with targets ±1 (as `retina.retina_errors`)."""
    inputs, outputs = ann.buffers()
    substeps = max(1, ann.stats().depth)
    wrong = 0
    squared = 0.0
    for k in range(len(pixels)):
        ann.reset()
        inputs[:] = pixels[k].tolist()
        ann(inputs, outputs, substeps=substeps)
        for i in range(2):
            wrong += int((outputs[i] >= retina.THRESHOLD) != bool(targets[k, i]))
            squared += (outputs[i] - (2.0 * targets[k, i] - 1.0)) ** 2
    return wrong, squared


def graph(ann) -> tuple[np.ndarray, list[int], list[int]]:
    """(A, left nodes, right nodes) of an abrain ANN: |w| between linked neurons (summed over
    both directions), and the indices of the left pixels and answer, the right ones."""
    neurons = list(ann.neurons())
    index = {n.pos.tuple(): i for i, n in enumerate(neurons)}
    a = np.zeros((len(neurons), len(neurons)))
    for i, n in enumerate(neurons):
        for link in n.links():
            j = index[link.src().pos.tuple()]
            if i != j and link.weight != 0.0:
                a[i, j] += abs(link.weight)
                a[j, i] += abs(link.weight)
    inputs, outputs = _points(require())
    pixel = [index[p.tuple()] for p in inputs]
    answer = [index[p.tuple()] for p in outputs]
    left = [pixel[k] for k in range(8) if k % 4 < 2] + [answer[0]]
    right = [pixel[k] for k in range(8) if k % 4 >= 2] + [answer[1]]
    return a, left, right


def modularity_report(ann) -> dict[str, Any]:
    """Q of the ANN's best split and whether it separates the sides (as `retina_modularity`)."""
    from ..analysis.modularity import best_partition

    a, left, right = graph(ann)
    linked = np.flatnonzero(a.sum(axis=1) > 0)
    q, labels, method = best_partition(a[np.ix_(linked, linked)])
    community = dict(zip(linked.tolist(), labels.tolist(), strict=True))
    sides = [{community[v] for v in side if v in community} for side in (left, right)]
    return {
        "modularity_q": q,
        "modularity_method": method,
        "communities": int(labels.max() + 1) if len(labels) else 0,
        "graph_nodes": len(linked),
        "graph_edges": int(np.count_nonzero(np.triu(a))),
        "left_right_separate": bool(sides[0] and sides[1] and not sides[0] & sides[1]),
        "hidden": ann.stats().hidden,
    }


def run(
    seed: int, max_evaluations: int, encoding: str = "binary", error: str = "thresholded"
) -> AbrainResult:
    """One run: evolve until an evaluation answers every retina or the budget is spent; the
    fitness 1000/(1 + E) with E the scape option `error`'s (sims/retina.py)."""
    abrain = require()
    pixels, targets = retina.retinas(encoding)
    inputs, outputs = _points(abrain)
    data = abrain.Genome.Data.create_for_eshn_cppn(dimension=3, seed=seed)
    evaluations = 0
    best = (-1.0, None, None)  # fitness, genome, errors
    solved = False

    def evaluate(genome) -> float:
        nonlocal evaluations, best, solved
        ann = abrain.ANN3D.build(inputs, outputs, genome)
        wrong, squared = errors(ann, pixels, targets)
        evaluations += 1
        value = retina.fitness(wrong if error == "thresholded" else squared)
        if wrong == 0 and not solved:  # the first evaluation that solves ends the run
            solved, best = True, (value, genome, wrong)
        elif value > best[0] and not solved:
            best = (value, genome, wrong)
        return value

    population = []
    for _ in range(POPULATION):
        genome = abrain.Genome.random(data)
        population.append((genome, evaluate(genome)))
        if solved or evaluations >= max_evaluations:
            break
    while not solved and evaluations < max_evaluations:
        children = []
        for _ in range(POPULATION):
            contest = data.rng.sample(population, TOURNAMENT)
            parent = max(contest, key=lambda member: member[1])[0]
            child = parent.mutated(data)
            children.append((child, evaluate(child)))
            if solved or evaluations >= max_evaluations:
                break
        population = children
    fitness, genome, wrong = best
    report = modularity_report(abrain.ANN3D.build(inputs, outputs, genome))
    return AbrainResult(seed, solved, evaluations, fitness, wrong, report)
