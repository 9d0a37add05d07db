"""The peer of `dxnn bench boxes`: MultiNEAT's HyperNEAT (PyPI `multineat` 0.12) on the boxes task.

Same task, fitness and budget as DXNN (sims/boxes.py): the 75 trials, fitness 10 + Σ max(0,
30 - d²), solved by the first evaluation with Σ ≥ 0.95 · 2,250, evaluations counted one by one up
to and including it, at most `max_evaluations`.

MultiNEAT is run as its users run it: the parameters of its own HyperNEAT example
(examples/TestHyperNEAT_xor.py: population 120, its speciation and mutation rates, CPPN neurons
drawn from tanh, signed step, signed gaussian, signed sine and linear), a `Substrate()` whose
coordinate lists are assigned as `DoublesList2D` (its list constructor rejects Python lists), the
genome's `BuildHyperNEATPhenotype(net, substrate, RNG())`, and per trial `Flush`, `Input`, one
`Activate` (input sheet straight to output sheet), `Output`.

The substrate is Gauci's: an 11×11 input sheet at (x, y) = ((i - 5)/5, (j - 5)/5) straight to an
11×11 output sheet at the same coordinates, every input linked to every output (14,641 links).
MultiNEAT 0.12's mapping has no threshold: with `m_query_weights_only` every link is made and its
weight is the CPPN output times `m_max_weight_and_bias` (3.0, Gauci's scale); its CPPN reads
x1, y1, x2, y2 and a bias of 1.0.

Scaling: the champion's CPPN is queried again on a 33×33 substrate (1,185,921 links, built by
MultiNEAT and read back as a dense matrix). A 55×55 substrate (9,150,625 links) would hold every
link as a C++ object and a Python one when read back (about 1.5 GB), so it is not measured.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from . import boxes

# MultiNEAT's HyperNEAT example (examples/TestHyperNEAT_xor.py), all but the population's size
# taken as it is.
EXAMPLE_PARAMETERS = {
    "PopulationSize": 120,
    "DynamicCompatibility": True,
    "CompatTreshold": 2.0,
    "YoungAgeTreshold": 15,
    "SpeciesDropoffAge": 100,  # the example's SpeciesMaxStagnation, renamed in 0.12
    "OldAgeTreshold": 35,
    "MinSpecies": 5,
    "MaxSpecies": 25,
    "RouletteWheelSelection": False,
    "MutateRemLinkProb": 0.02,
    "RecurrentProb": 0.0,
    "OverallMutationRate": 0.15,
    "MutateAddLinkProb": 0.08,
    "MutateAddNeuronProb": 0.01,
    "MutateWeightsProb": 0.90,
    "MaxWeight": 8.0,
    "WeightMutationMaxPower": 0.2,
    "WeightReplacementMaxPower": 1.0,
    "MutateActivationAProb": 0.0,
    "ActivationAMutationMaxPower": 0.5,
    "MinActivationA": 0.05,
    "MaxActivationA": 6.0,
    "MutateNeuronActivationTypeProb": 0.03,
    "ActivationFunction_SignedSigmoid_Prob": 0.0,
    "ActivationFunction_UnsignedSigmoid_Prob": 0.0,
    "ActivationFunction_Tanh_Prob": 1.0,
    "ActivationFunction_TanhCubic_Prob": 0.0,
    "ActivationFunction_SignedStep_Prob": 1.0,
    "ActivationFunction_UnsignedStep_Prob": 0.0,
    "ActivationFunction_SignedGauss_Prob": 1.0,
    "ActivationFunction_UnsignedGauss_Prob": 0.0,
    "ActivationFunction_Abs_Prob": 0.0,
    "ActivationFunction_SignedSine_Prob": 1.0,
    "ActivationFunction_UnsignedSine_Prob": 0.0,
    "ActivationFunction_Linear_Prob": 1.0,
}
WEIGHT_SCALE = 3.0  # Gauci's


class Result(NamedTuple):
    seed: int
    solved: bool
    evaluations: int  # to solve, or all spent
    fitness: float  # the best evaluation's
    report: dict[str, Any]  # the champion's errors (boxes.measure_* layout)


def _neat():
    from ..optional import import_without_plotting

    try:
        return import_without_plotting("multineat")
    except ImportError:
        from ..errors import UserError

        raise UserError(
            "the MultiNEAT peer needs the multineat package: pip install 'dxnn_db[bench]'"
        ) from None


def parameters():
    neat = _neat()
    params = neat.Parameters()
    for key, value in EXAMPLE_PARAMETERS.items():
        setattr(params, key, value)
    return params


def substrate(side: int = boxes.SIDE):
    """Gauci's layout: side×side input sheet straight to a side×side output sheet."""
    neat = _neat()
    sheet = neat.DoublesList2D()
    for y in range(side):
        for x in range(side):
            point = neat.DoublesList()
            point.append((2.0 * x - (side - 1)) / (side - 1))
            point.append((2.0 * y - (side - 1)) / (side - 1))
            sheet.append(point)
    result = neat.Substrate()
    result.m_input_coords = sheet
    result.m_output_coords = neat.DoublesList2D(sheet)
    result.m_hidden_coords = neat.DoublesList2D()
    for kind in (
        "input_hidden",
        "hidden_hidden",
        "hidden_output",
        "output_hidden",
        "output_output",
        "looped_hidden",
        "looped_output",
    ):
        setattr(result, f"m_allow_{kind}_links", False)
    result.m_allow_input_output_links = True
    result.m_query_weights_only = True
    result.m_hidden_nodes_activation = neat.ActivationFunction.TANH
    result.m_output_nodes_activation = neat.ActivationFunction.UNSIGNED_SIGMOID
    result.m_max_weight_and_bias = WEIGHT_SCALE
    return result


class _Task:
    """The trials as MultiNEAT networks read them, built once per process."""

    def __init__(self):
        self.neat = _neat()
        self.substrate = substrate()
        self.train = boxes.training_trials()
        self.fields = [boxes.field(t).tolist() for t in self.train]

    def network(self, genome):
        net = self.neat.NeuralNetwork()
        genome.BuildHyperNEATPhenotype(net, self.substrate, self.neat.RNG())
        return net

    def outputs(self, net, fields) -> np.ndarray:
        """The network's outputs (T, 121), one activation from a flushed state per field."""
        result = np.empty((len(fields), boxes.CELLS))
        for k, values in enumerate(fields):
            net.Flush()
            net.Input(values)
            net.Activate()
            result[k] = net.Output()
        return result

    def total(self, genome) -> float:
        values = self.outputs(self.network(genome), self.fields)
        return float(boxes.judge(values, self.train)[0].sum())  # ties as DXNN's runs count them


def run(seed: int, max_evaluations: int) -> Result:
    """One MultiNEAT HyperNEAT run: generations until an evaluation solves or the budget ends."""
    task = _Task()
    neat = task.neat
    params = parameters()
    start = neat.Genome(
        0,
        task.substrate.GetMinCPPNInputs(),
        0,
        task.substrate.GetMinCPPNOutputs(),
        False,
        neat.ActivationFunction.SIGNED_GAUSS,
        neat.ActivationFunction.SIGNED_GAUSS,
        0,
        params,
        0,
    )
    population = neat.Population(start, params, True, 1.0, seed)
    evaluations = 0
    best, champion = -1.0, None
    solved = False
    while evaluations < max_evaluations and not solved:
        genomes = neat.GetGenomeList(population)
        for genome in genomes:
            if evaluations == max_evaluations or solved:
                genome.SetFitness(0.0)  # not evaluated: this generation is the last
                continue
            total = task.total(genome)
            evaluations += 1
            fitness = boxes.FITNESS_BASE + total
            genome.SetFitness(fitness)
            if fitness > best:
                best, champion = fitness, neat.Genome(genome)
            solved = total >= boxes.GOAL
        if not solved and evaluations < max_evaluations:
            population.Epoch()
    return Result(seed, solved, evaluations, best, measure(task, champion))


def measure(task: _Task, genome) -> dict[str, Any]:
    """The champion's errors: at 11×11 through its MultiNEAT network, and its CPPN queried again
    on 33×33 (distances in 11×11 units; see the module for 55×55)."""
    train, general = boxes.training_trials(), boxes.generalization_trials()
    net = task.network(genome)
    report: dict[str, Any] = {
        "11": {
            "train": boxes.errors(task.outputs(net, task.fields), train),
            "generalization": boxes.errors(
                task.outputs(net, [boxes.field(t).tolist() for t in general]), general
            ),
        }
    }
    both = np.concatenate([train, general])
    values = _scaled_outputs(task, genome, 3, both)
    report["33"] = {
        "train": boxes.errors(values[: len(train)], boxes.scaled(train, 3), 3),
        "generalization": boxes.errors(values[len(train) :], boxes.scaled(general, 3), 3),
    }
    return report


def _scaled_outputs(task: _Task, genome, multiplier: int, trials: np.ndarray) -> np.ndarray:
    """Output pre-activations (T, cells) on the field of side 11·m: MultiNEAT builds the
    substrate, its links are read back as a dense (outputs, inputs) matrix and run as
    boxes.scaled_outputs runs ours."""
    side = boxes.SIDE * multiplier
    cells = side * side
    net = task.neat.NeuralNetwork()
    genome.BuildHyperNEATPhenotype(net, substrate(side), task.neat.RNG())
    links = net.connections
    weights = np.zeros((cells, cells))
    source = np.fromiter((c.source_neuron_idx for c in links), np.int64, len(links))
    target = np.fromiter((c.target_neuron_idx for c in links), np.int64, len(links))
    weights[target - cells, source] = np.fromiter((c.weight for c in links), float, len(links))
    del links, net
    placed = boxes.scaled(trials, multiplier)
    x = np.zeros((cells, len(trials)))
    value = boxes.lit_value(multiplier)
    for k, trial in enumerate(placed):
        x[boxes.lit_cells(trial, multiplier), k] = value
    # The output sheet's activation is monotone: the highest pre-activation is the answer (a tie
    # the sigmoid's saturation would make is not reproduced).
    return (weights @ x).T
