"""The tuning phase (spec §3): NGN, MaxMistakes, the hill climber's counting and stopping, the
perturbations, the champion test and determinism. (Ask/tell and checkpoints: test_ask_tell.py.)"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import dxnn_db.evolution.tuning as tuning
from dxnn_db.config import Config
from dxnn_db.evolution.tuning import Episodes, TuningJob, TuningProblem, targeted_neurons
from dxnn_db.evolution.tuning.rim import Rim, sample
from dxnn_db.evolution.tuning.rim import perturb as rim_perturb
from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from dxnn_db.rng import round_half_away
from dxnn_db.runtime.phenotype import Phenotype, compile_genotype
from dxnn_db.sims.base import Evaluation, Scape
from dxnn_db.sims.xor import Xor

LEARNING_PARAMETERS = {"none": 0, "hebbian": 1, "oja": 1, "neuromodulation": 5}


# --- hand-made genotypes ------------------------------------------------------------------------


def neuron(
    number: int,
    generation: int,
    *,
    layer: float | None = None,
    bias: float | None = None,
    learning: str = "none",
) -> NeuronGene:
    """A tanh neuron; by default higher numbers sit in lower layers, so that a neuron's index in
    the phenotype (ordered by layer, then number) is not its number."""
    return NeuronGene(
        number=number,
        layer=(0.5 - number / 100) if layer is None else layer,
        activation="tanh",
        learning=learning,
        generation=generation,
        bias=bias,
        parameters=tuple(0.1 * (k + 1) for k in range(LEARNING_PARAMETERS[learning])),
    )


def genotype(
    neurons: Sequence[NeuronGene],
    *,
    sensor_length: int = 2,
    links: Sequence[tuple[int, int]] = (),
    weight: float = 0.3,
) -> Genotype:
    """Each neuron reads the whole sensor (one block synapse of `sensor_length` weights), plus
    one-weight links (from, to) between neurons; the actuator reads the first neuron."""
    synapses = [
        SynapseGene(i, n.number, "block", (weight,) * sensor_length, from_sensor=0)
        for i, n in enumerate(neurons)
    ]
    synapses += [
        SynapseGene(len(synapses) + i, to, "neuron", (weight,), from_neuron=source)
        for i, (source, to) in enumerate(links)
    ]
    return Genotype(
        label="t/0",
        kind="neural",
        generation=max(n.generation for n in neurons),
        sensors=(SensorGene(0, "s", sensor_length),),
        actuators=(ActuatorGene(0, "a", 1, (neurons[0].number,)),),
        neurons=tuple(neurons),
        synapses=tuple(synapses),
    )


def compiled(*neurons: NeuronGene, **kwargs) -> Phenotype:
    return compile_genotype(genotype(neurons, **kwargs))


def ngn_numbers(phenotype: Phenotype, generations: int = 3) -> list[int]:
    return [int(phenotype.neuron_numbers[i]) for i in targeted_neurons(phenotype, generations)]


def params_of_neuron(phenotype: Phenotype, number: int) -> np.ndarray:
    """Indices into params that belong to the neuron with that number (phenotype layout)."""
    index = list(phenotype.neuron_numbers).index(number)
    return np.flatnonzero(phenotype.param_neuron == index)


# --- NGN ----------------------------------------------------------------------------------------


def test_ngn_all_neurons_within_the_three_newest_generations():
    # Generations 5, 4, 2 only: all four are NGN, newest first, ties by higher number first.
    phenotype = compiled(neuron(0, 4), neuron(1, 2), neuron(2, 5), neuron(3, 4))
    assert ngn_numbers(phenotype) == [2, 3, 0, 1]


def test_ngn_with_more_than_three_generations():
    # Generations 4, 3, 2 are current; 1 and 0 remain: round(sqrt(2)) = 1 of them, the newest.
    phenotype = compiled(*(neuron(n, n) for n in range(5)))
    assert ngn_numbers(phenotype) == [4, 3, 2, 1]


def test_ngn_tail_is_newest_first_then_higher_number_first():
    current = [neuron(10, 7), neuron(11, 9), neuron(12, 8)]
    # Seven older neurons: round(sqrt(7)) = round(2.65) = 3 of them. By (generation desc,
    # number desc): 5 (g3), 1 (g3), 6 (g2), 2 (g2), 0 (g2), 4 (g1), 3 (g1).
    older = [neuron(n, g) for n, g in [(0, 2), (1, 3), (2, 2), (3, 1), (4, 1), (5, 3), (6, 2)]]
    phenotype = compiled(*current, *older)
    assert ngn_numbers(phenotype) == [11, 12, 10, 5, 1, 6]


@pytest.mark.parametrize(
    "older, tail",
    [(0, 0), (1, 1), (2, 1), (3, 2), (6, 2), (7, 3), (12, 3), (13, 4), (20, 4), (21, 5)],
)
def test_ngn_tail_size_is_round_sqrt_of_the_rest(older, tail):
    # sqrt: 1 -> 1, 2 -> 1.41, 3 -> 1.73, 6 -> 2.45, 7 -> 2.65, 12 -> 3.46, 13 -> 3.61,
    # 20 -> 4.47, 21 -> 4.58.
    current = [neuron(100, 12), neuron(101, 11), neuron(102, 10)]
    phenotype = compiled(*current, *(neuron(n, 0) for n in range(older)))
    expected = [100, 101, 102] + list(range(older - 1, older - 1 - tail, -1))
    assert ngn_numbers(phenotype) == expected


def test_ngn_generations_is_configurable():
    phenotype = compiled(*(neuron(n, n) for n in range(5)))
    # One current generation (4); four remain: round(sqrt(4)) = 2 of them, 3 and 2.
    assert ngn_numbers(phenotype, generations=1) == [4, 3, 2]


# --- MaxMistakes --------------------------------------------------------------------------------


def mixed_network() -> Phenotype:
    """NGN parameters, by hand (block synapse = 2 weights):
    n0 (g5): 2 + bias                        = 3
    n1 (g4): 2 + bias + oja (1)              = 4
    n2 (g3): 2 + bias + neuromodulation (5)  = 8
    n3 (g3): 2 + link from n0 + bias         = 4
    n10..n13 (g0): 2 + bias each; round(sqrt(4)) = 2 of them, n13 and n12 = 6
    total 25; the two left out (n11, n10) have 6 more."""
    return compiled(
        neuron(0, 5, bias=0.1),
        neuron(1, 4, bias=0.1, learning="oja"),
        neuron(2, 3, bias=0.1, learning="neuromodulation"),
        neuron(3, 3, bias=0.1),
        *(neuron(n, 0, bias=0.1) for n in (10, 11, 12, 13)),
        links=[(0, 3)],
    )


MIXED_NGN = (0, 1, 2, 3, 13, 12)


def problem_for(phenotype: Phenotype, budget: int = 10_000, **config) -> TuningProblem:
    return TuningProblem.of(phenotype, Config(**config), budget)


def test_max_mistakes_counts_weights_biases_and_learning_parameters_of_ngn():
    phenotype = mixed_network()
    assert ngn_numbers(phenotype) == [0, 1, 3, 2, 13, 12]  # n3 before n2: same generation
    # 10 + round(sqrt(25)) = 15. (Weights only: 13 -> 4; no learning parameters: 19 -> 4;
    # every neuron: 31 -> 6.)
    assert problem_for(phenotype).max_mistakes == 15
    assert problem_for(phenotype, base_max_mistakes=3).max_mistakes == 8


@pytest.mark.parametrize("sensor_length, max_mistakes", [(1, 11), (2, 11), (3, 12), (7, 13)])
def test_max_mistakes_of_a_single_neuron(sensor_length, max_mistakes):
    # round(sqrt(1)) = 1, sqrt(2) = 1.41 -> 1, sqrt(3) = 1.73 -> 2, sqrt(7) = 2.65 -> 3.
    phenotype = compiled(neuron(0, 0), sensor_length=sensor_length)
    assert problem_for(phenotype).max_mistakes == max_mistakes


# --- fake scapes --------------------------------------------------------------------------------


class Recording(Scape):
    """Counts evaluate() calls and keeps a copy of every parameter vector it was shown."""

    name = "fake"

    def __init__(self):
        super().__init__()
        self.calls = 0
        self.seen: list[np.ndarray] = []
        self.seeds: list[int] = []

    def evaluate(self, net, episode_seed: int) -> Evaluation:
        self.calls += 1
        self.seen.append(np.array(net.params, copy=True))
        self.seeds.append(episode_seed)
        return self.result(self.calls)

    def result(self, call: int) -> Evaluation:
        raise NotImplementedError


class Constant(Recording):
    """Fitness never improves after the first evaluation."""

    def result(self, call: int) -> Evaluation:
        return Evaluation(1.0)


class Scripted(Recording):
    """Returns the scripted fitnesses (floats or Evaluations) in order, then `after`."""

    def __init__(self, script: Sequence[float | Evaluation], after: float = 0.0):
        super().__init__()
        self.script = [s if isinstance(s, Evaluation) else Evaluation(s) for s in script]
        self.after = after

    def result(self, call: int) -> Evaluation:
        return self.script[call - 1] if call <= len(self.script) else Evaluation(self.after)


class Rising(Recording):
    """Evaluations 1, 3, 6, 9 … up to 60 improve; remembers the best vector before each call."""

    def __init__(self):
        super().__init__()
        self.best: list[np.ndarray | None] = []
        self.best_fitness = -math.inf
        self.current_best: np.ndarray | None = None

    def result(self, call: int) -> Evaluation:
        self.best.append(self.current_best)
        fitness = float(call) if call == 1 or (call % 3 == 0 and call <= 60) else 0.0
        if fitness > self.best_fitness:
            self.best_fitness, self.current_best = fitness, self.seen[-1]
        return Evaluation(fitness)


class WithChampionTest(Recording):
    """Every evaluation asks for a champion test; fitnesses and test verdicts are scripted."""

    def __init__(self, script: Sequence[float], verdicts: Sequence[bool], always: bool = False):
        super().__init__()
        self.script = list(script)
        self.verdicts = list(verdicts)
        self.always = always
        self.tested_at: list[int] = []  # the evaluation each champion test followed

    def result(self, call: int) -> Evaluation:
        fitness = self.script[call - 1] if call <= len(self.script) else 0.0
        return Evaluation(fitness, needs_test=True, always_test=self.always)

    def champion_test(self, net):
        self.tested_at.append(self.calls)
        test = len(self.tested_at)
        return test <= len(self.verdicts) and self.verdicts[test - 1], {"test": test}


def four_parameters() -> Phenotype:
    """One neuron with four weights: MaxMistakes = base + round(sqrt(4)) = base + 2."""
    return compiled(neuron(0, 0), sensor_length=4)


def tune_phase(scape: Scape, phenotype: Phenotype | None = None, **kwargs) -> tuple[Rim, Episodes]:
    """A whole RIM phase on `scape` (episode seed 99), as tuning.run runs one."""
    phenotype = phenotype or four_parameters()
    tuner = Rim(problem_for(phenotype, **kwargs), np.random.default_rng(12345))
    episodes = Episodes(phenotype, scape, episode_seed=99)
    tuning.tune(tuner, episodes)
    return tuner, episodes


def tune(scape: Scape, phenotype: Phenotype | None = None, **kwargs) -> Rim:
    return tune_phase(scape, phenotype, **kwargs)[0]


# --- counting and stopping ----------------------------------------------------------------------


@pytest.mark.parametrize("base, expected", [(3, 5), (10, 12), (1, 3)])
def test_no_improvement_uses_exactly_max_mistakes_evaluations(base, expected):
    # The first evaluation, then MaxMistakes - 1 failures (AttemptCounter 1 -> MaxMistakes).
    scape = Constant()
    tuner = tune(scape, base_max_mistakes=base)
    assert tuner.problem.max_mistakes == expected
    assert tuner.evaluations == scape.calls == expected
    assert tuner.goal_evaluation is None
    assert tuner.best_fitness == 1.0


@pytest.mark.parametrize("strategy", ["rim", "cmaes"])
def test_early_give_up_ends_a_phase_that_found_nothing_and_only_such_a_phase(strategy):
    if strategy == "cmaes":
        pytest.importorskip("cma")
    for script, expected in (([], 3), ([1.0, 2.0], 2 + 11)):  # MaxMistakes 12 once improved
        scape = Scripted(script, after=0.5) if script else Constant()
        problem = problem_for(
            four_parameters(), tuning=strategy, base_max_mistakes=10, early_give_up=3
        )
        tuner = tuning.start(problem, np.random.default_rng(1))
        tuning.tune(tuner, Episodes(four_parameters(), scape, episode_seed=99))
        assert tuner.evaluations == scape.calls == expected


def test_equal_fitness_is_not_an_improvement():
    scape = Scripted([2.0], after=2.0)
    assert tune(scape, base_max_mistakes=3).evaluations == 5


def test_an_improvement_resets_the_attempt_counter():
    # MaxMistakes 5. Evaluation 1 sets the best (counter 1); 2, 3, 4 fail (counter 4);
    # 5 improves (counter 1); 6, 7, 8, 9 fail (counter 5): 9 evaluations. Without the reset
    # the phase would end at evaluation 5.
    scape = Scripted([1.0, 0.5, 0.0, 0.9, 2.0])
    tuner = tune(scape, base_max_mistakes=3)
    assert tuner.evaluations == scape.calls == 9
    assert tuner.best_fitness == 2.0
    np.testing.assert_array_equal(tuner.best_params, scape.seen[4])


def test_the_best_parameters_are_those_of_the_best_evaluation():
    scape = Scripted([1.0, 3.0, 2.0])
    tuner = tune(scape, base_max_mistakes=3)
    # Evaluations: 1 (best), 2 improves (counter 1), then 3..6 fail: 6 in all.
    assert tuner.evaluations == 6
    np.testing.assert_array_equal(tuner.best_params, scape.seen[1])
    assert tuner.best_fitness == 3.0


@pytest.mark.parametrize("goal_at", [1, 2, 4])
def test_the_goal_stops_tuning_at_once(goal_at):
    script = [1.0, 2.0, 0.5, 3.0][: goal_at - 1] + [Evaluation(5.0, goal=True)]
    scape = Scripted(script, after=10.0)  # would keep improving if tuning went on
    tuner = tune(scape, base_max_mistakes=10)
    assert tuner.goal_evaluation == goal_at  # 1-based index of the evaluation
    assert tuner.evaluations == scape.calls == goal_at
    assert tuner.done


@pytest.mark.parametrize("budget", [1, 3, 4])
def test_the_budget_caps_evaluations(budget):
    scape = Constant()  # MaxMistakes 5 would allow 5
    tuner = tune(scape, budget=budget, base_max_mistakes=3)
    assert tuner.evaluations == scape.calls == budget
    assert tuner.done


def test_the_budget_caps_a_climber_that_keeps_improving():
    scape = Scripted([float(k) for k in range(1, 100)])
    tuner = tune(scape, budget=7, base_max_mistakes=3)
    assert tuner.evaluations == scape.calls == 7
    assert tuner.best_fitness == 7.0


def test_asking_after_the_end_is_refused():
    scape = Scripted([Evaluation(1.0, goal=True)])
    tuner = tune(scape)
    with pytest.raises(RuntimeError):
        tuner.ask()
    assert tuner.evaluations == scape.calls == 1


def test_a_network_without_parameters_is_evaluated_once():
    phenotype = compile_genotype(
        Genotype(
            "t/0",
            "neural",
            0,
            (SensorGene(0, "s", 2),),
            (ActuatorGene(0, "a", 1, (0,)),),
            (neuron(0, 0),),
            (),
        )
    )
    scape = Constant()
    tuner = tune(scape, phenotype)
    assert tuner.problem.max_mistakes == 10  # 10 + round(sqrt(0))
    assert tuner.evaluations == scape.calls == 1


def test_one_episode_seed_per_tuning_phase():
    scape = Constant()
    tune(scape)
    assert set(scape.seeds) == {99}


# --- perturbations -----------------------------------------------------------------------------


def owner_numbers(phenotype: Phenotype, changed: np.ndarray) -> set[int]:
    return {int(phenotype.neuron_numbers[phenotype.param_neuron[i]]) for i in changed}


def test_perturbations_touch_only_ngn_parameters_and_stay_within_half_the_limit():
    phenotype = mixed_network()
    scape = Rising()
    weight_limit = 1.0
    tuner = tune(scape, phenotype, base_max_mistakes=100, weight_limit=weight_limit)
    assert tuner.evaluations == 60 + tuner.problem.max_mistakes - 1  # last improvement: 60
    np.testing.assert_array_equal(scape.seen[0], phenotype.params)  # first: the genotype's
    touched: dict[int, int] = dict.fromkeys(MIXED_NGN, 0)
    for best, candidate in zip(scape.best[1:], scape.seen[1:], strict=True):
        delta = candidate - best  # perturbations start from the best so far
        changed = np.flatnonzero(delta)
        assert changed.size >= 1
        assert owner_numbers(phenotype, changed) <= set(MIXED_NGN)
        assert np.all(np.abs(delta) <= weight_limit / 2)
        for number in owner_numbers(phenotype, changed):
            touched[number] += 1
            own = params_of_neuron(phenotype, number)
            # k of its parameters, k <= max(1, round(sqrt(count))): 3 -> 2, 4 -> 2, 8 -> 3.
            limit = {3: 2, 4: 2, 8: 3}[own.size]
            assert np.count_nonzero(delta[own]) <= limit
    # Each NGN neuron (current and tail alike) is chosen with probability 1/sqrt(6) = 0.41.
    attempts = len(scape.seen) - 1
    assert all(count > 0.25 * attempts for count in touched.values()), touched


def test_perturbed_parameters_are_clamped():
    # Weights at 0.9 with clamp 1 and perturbations up to ±pi/2: many would leave [-1, 1].
    phenotype = compiled(neuron(0, 0, bias=0.9), neuron(1, 0, bias=-0.9), weight=0.9)
    scape = Constant()
    tune(scape, phenotype, base_max_mistakes=200, weight_clamp=1.0)
    candidates = np.array(scape.seen[1:])
    assert np.all(np.abs(candidates) <= 1.0)
    assert np.any(np.abs(candidates) == 1.0)  # some were clamped
    deltas = candidates - phenotype.params
    assert np.all(np.abs(deltas) <= math.pi / 2 + 1e-12)


# --- champion test ------------------------------------------------------------------------------


def test_champion_test_runs_only_after_improving_evaluations_and_is_not_counted():
    # Improvements at evaluations 1, 3 and 5 (5 > 2 after 2 = 2 does not improve).
    scape = WithChampionTest([1.0, 0.5, 2.0, 2.0, 3.0], verdicts=[False, False, False])
    tuner, episodes = tune_phase(scape, base_max_mistakes=3)
    assert scape.tested_at == [1, 3, 5]
    # 5 evaluations, then MaxMistakes - 1 = 4 failures after the last improvement.
    assert tuner.evaluations == scape.calls == 9
    assert tuner.goal_evaluation is None
    assert episodes.champion_test == {"test": 3}


def test_always_test_tests_every_evaluation_that_asks_and_a_pass_wins_unimproved():
    # scape option champion_test = "every": evaluation 2 (0.5, no improvement) is tested too, and
    # its passed test makes its parameters the agent's although 1.0 scored higher.
    scape = WithChampionTest([1.0, 0.5, 2.0], verdicts=[False, True], always=True)
    tuner, episodes = tune_phase(scape, base_max_mistakes=3)
    assert scape.tested_at == [1, 2]
    assert tuner.goal_evaluation == tuner.evaluations == 2
    assert tuner.best_fitness == 0.5 and episodes.champion_test == {"test": 2}


def test_a_passed_champion_test_is_the_goal():
    scape = WithChampionTest([1.0, 0.5, 2.0, 2.0, 3.0, 4.0], verdicts=[False, False, True])
    tuner, episodes = tune_phase(scape, base_max_mistakes=3)
    assert scape.tested_at == [1, 3, 5]
    assert tuner.goal_evaluation == 5
    assert tuner.evaluations == scape.calls == 5
    assert episodes.champion_test == {"test": 3}
    assert tuner.best_fitness == 3.0


# --- a whole tuning phase: tuning.run(TuningJob) ------------------------------------------------


def xor_network() -> Phenotype:
    return compiled(neuron(0, 1, bias=0.2), neuron(1, 1), neuron(2, 0), links=[(1, 0), (2, 0)])


def job(serial: int = 0, generation: int = 3, seed: int = 7, **config) -> TuningJob:
    return TuningJob(
        serial=serial,
        generation=generation,
        seed=seed,
        phenotype=xor_network(),
        scape="xor",
        scape_options={},
        config=Config(**config),
        budget=10_000,
    )


def same_result(a, b) -> bool:
    return (
        a.serial == b.serial
        and np.array_equal(a.params, b.params)
        and a.fitness == b.fitness
        and a.evaluations == b.evaluations
        and a.goal_evaluation == b.goal_evaluation
        and a.max_mistakes == b.max_mistakes
        and a.champion_test == b.champion_test
    )


def test_run_counts_every_call_of_the_real_xor_scape(monkeypatch):
    calls = []
    original = Xor.evaluate

    def counting(self, net, episode_seed):
        calls.append(episode_seed)
        return original(self, net, episode_seed)

    monkeypatch.setattr(Xor, "evaluate", counting)
    result = tuning.run(job())
    assert result.evaluations == len(calls) >= result.max_mistakes
    assert len(set(calls)) == 1  # one episode seed per phase


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_run_counts_every_call_of_a_scape(monkeypatch, seed):
    rng = np.random.default_rng(seed)

    class Noisy(Recording):
        """Random fitness: improvements come at random times."""

        def result(self, call):
            return Evaluation(float(rng.random()))

    scape = Noisy()
    monkeypatch.setattr(tuning, "_scape", lambda name, options: scape)
    result = tuning.run(job(seed=seed))
    assert result.evaluations == scape.calls
    assert result.goal_evaluation is None


def test_run_is_capped_by_the_job_budget(monkeypatch):
    scape = Scripted([float(k) for k in range(1, 1000)])
    monkeypatch.setattr(tuning, "_scape", lambda name, options: scape)
    result = tuning.run(replace(job(), budget=11))
    assert result.evaluations == scape.calls == 11


def test_run_is_deterministic_per_seed_generation_and_serial():
    first = tuning.run(job(serial=4))
    again = tuning.run(job(serial=4))
    assert same_result(first, again)
    assert not np.array_equal(first.params, xor_network().params)  # it did tune something
    other_serial = tuning.run(job(serial=5))
    assert not np.array_equal(first.params, other_serial.params)
    other_generation = tuning.run(job(serial=4, generation=4))
    assert not np.array_equal(first.params, other_generation.params)
    other_seed = tuning.run(job(serial=4, seed=8))
    assert not np.array_equal(first.params, other_seed.params)


@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 60),
    k=st.integers(1, 6),
)
def test_rim_samples_parameters_exactly_as_numpy_choice_does(seed, n, k):
    """The same parameters, and the stream left where choice leaves it: stored runs stay
    reproducible whichever draws the sample."""
    k = min(k, n)
    group = np.arange(7, 7 + n)
    ours, numpy = np.random.default_rng(seed), np.random.default_rng(seed)
    assert sample(ours, group, k).tolist() == numpy.choice(group, size=k, replace=False).tolist()
    assert ours.random() == numpy.random()


def _perturb_with_numpy_choice(problem, rng, params) -> None:
    """rim.perturb as first written (spec §3 in numpy's own calls): the stream stored runs used."""
    groups = problem.groups
    chosen = np.flatnonzero(rng.random(len(groups)) < 1 / math.sqrt(len(groups))).tolist()
    if not chosen:
        chosen = [int(rng.integers(len(groups)))]
    for i in chosen:
        group = groups[i]
        if problem.config.perturbation == "dxnn2":
            spread = problem.config.weight_limit * problem.config.annealing ** problem.ages[i]
            picked = group[rng.random(len(group)) < 1 / math.sqrt(len(group))]
            params[picked] += rng.uniform(-spread, spread, size=len(picked))
            continue
        k = int(rng.integers(1, max(1, round_half_away(math.sqrt(len(group)))) + 1))
        picked = rng.choice(group, size=k, replace=False)
        half = problem.config.weight_limit / 2
        params[picked] += rng.uniform(-half, half, size=k)
    problem.clamp(params)


@given(
    seed=st.integers(0, 2**32 - 1),
    sizes=st.lists(st.integers(1, 40), min_size=1, max_size=6),
    start=st.sampled_from([0.0, 0.9, 3.0]),
    perturbation=st.sampled_from(["paper", "dxnn2"]),
)
def test_rim_perturbs_exactly_as_with_numpy_choice(seed, sizes, start, perturbation):
    """With a clamp of 1 the perturbations reach it; parameters starting at ±0.9 are within it,
    at ±3 outside it (the whole array is clamped after a perturbation)."""
    bounds = np.cumsum([0, *sizes])
    groups = tuple(np.arange(a, b) for a, b in zip(bounds, bounds[1:], strict=False))
    problem = problem_for(four_parameters())
    params = start * np.where(np.arange(bounds[-1]) % 2, 1.0, -1.0)
    config = replace(problem.config, weight_clamp=1.0, perturbation=perturbation)
    ages = tuple(range(len(groups)))
    problem = replace(problem, params=params, groups=groups, ages=ages, config=config)
    ours, numpy = np.random.default_rng(seed), np.random.default_rng(seed)
    mine, theirs = params.copy(), params.copy()
    for _ in range(4):
        rim_perturb(problem, ours, mine)
        _perturb_with_numpy_choice(problem, numpy, theirs)
    np.testing.assert_array_equal(mine, theirs)
    assert ours.random() == numpy.random()


# --- lockstep groups ----------------------------------------------------------------------------


def dpb_jobs(seed: int, agents: int = 6) -> list[TuningJob]:
    """Generation 0 of a dpb-v run (seed agents 0 … agents-1), each with the paper's budget."""
    from dxnn_db.config import resolve
    from dxnn_db.evolution.initialize import seed_genotypes
    from dxnn_db.sims.registry import scape_spec

    config = resolve("dpb-v", sets=["scape.generalization=none"])
    genomes = seed_genotypes(scape_spec("dpb-v"), config, seed, "t", 0, range(agents))
    return [
        TuningJob(serial, 0, seed, compile_genotype(g), "dpb-v", config.scape, config, 50_000)
        for serial, g in genomes
    ]


def outcome(result: tuning.TuningResult) -> tuple:
    """A result without its wall time."""
    return (
        result.serial,
        result.params.tolist(),
        result.fitness,
        result.evaluations,
        result.goal_evaluation,
        result.best_evaluation,
        result.max_mistakes,
        result.champion_test,
    )


@pytest.mark.parametrize("seed", [11, 1])  # a seed agent reaches the goal at 24; none does
def test_a_lockstep_group_is_every_phase_cut_at_the_first_goal(seed):
    """Each agent's result in a group is its phase alone run to the group's first goal tick,
    i.e. its phase given that many evaluations as budget; without a goal, its whole phase."""
    jobs = dpb_jobs(seed)
    alone = [tuning.run(job) for job in jobs]
    goals = [r.goal_evaluation for r in alone if r.goal_evaluation is not None]
    tick = min(goals, default=None)
    assert (tick is not None) == (seed == 11)
    together = tuning.run_group(jobs)
    expected = [
        tuning.run(replace(job, budget=tick)) if tick and full.evaluations > tick else full
        for job, full in zip(jobs, alone, strict=True)
    ]
    assert [outcome(r) for r in together] == [outcome(r) for r in expected]
    if tick:
        assert max(r.evaluations for r in together) == tick < max(r.evaluations for r in alone)


def test_lockstep_groups_are_consecutive_slices_in_order():
    assert tuning.lockstep_groups(list(range(7)), 3) == [[0, 1, 2], [3, 4, 5], [6]]
    assert tuning.lockstep_groups(list(range(7)), 10) == [list(range(7))]
    assert tuning.lockstep_groups([], 2) == []
