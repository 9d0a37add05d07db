"""The CMA-ES tuning strategy: counted and stopped like RIM, deterministic and resumable."""

from __future__ import annotations

import math

import numpy as np
import pytest
from run_snapshot import snapshot

from dxnn_db.config import resolve
from dxnn_db.evolution.generational import GenerationalDriver
from dxnn_db.evolution.initialize import create_population
from dxnn_db.evolution.tuning import Episodes, TuningJob, TuningProblem, run, tune
from dxnn_db.evolution.tuning.cmaes import CmaEs
from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from dxnn_db.runtime.phenotype import compile_genotype
from dxnn_db.sims.base import Evaluation, Scape

CMAES = ["tuning=cmaes", "population_size=4", "max_generations=4", "cmaes_sigma=2.0"]


def _one_neuron(inputs: int = 6) -> Genotype:
    return Genotype(
        label="t/0",
        kind="neural",
        generation=0,
        sensors=(SensorGene(0, "pole_state", inputs),),
        actuators=(ActuatorGene(0, "cart_force", 1, (0,)),),
        neurons=(NeuronGene(0, 0.0, "tanh", "none", 0),),
        synapses=(SynapseGene(0, 0, "block", (0.0,) * inputs, from_sensor=0),),
    )


class Scripted(Scape):
    """Counts calls; fitness from a script (then constant), goal at a chosen call."""

    def __init__(self, fitness=(), goal_at: int | None = None):
        super().__init__()
        self.fitness, self.goal_at, self.calls = list(fitness), goal_at, 0

    def evaluate(self, net, episode_seed):
        self.calls += 1
        value = self.fitness[self.calls - 1] if self.calls <= len(self.fitness) else 0.0
        return Evaluation(value, goal=self.calls == self.goal_at)


def _tune(scape: Scape, budget: int = 10_000, phenotype=None, **config) -> CmaEs:
    """A whole CMA-ES phase on `scape`, as tuning.run runs one."""
    phenotype = phenotype or compile_genotype(_one_neuron())
    sets = ["tuning=cmaes", *(f"{k}={v}" for k, v in config.items())]
    problem = TuningProblem.of(phenotype, resolve("dpb-v", sets=sets), budget)
    tuner = CmaEs(problem, np.random.default_rng(1))
    tune(tuner, Episodes(phenotype, scape, 0))
    return tuner


def test_stops_after_max_mistakes_without_a_new_best_like_rim():
    scape = Scripted()
    tuner = _tune(scape)
    # MaxMistakes = 10 + round(sqrt(6)) = 12: the first evaluation and 11 without a new best.
    assert tuner.problem.max_mistakes == 12
    assert tuner.evaluations == scape.calls == 12


def test_every_new_best_resets_the_count():
    scape = Scripted(fitness=[1, 2, 0, 3, 0, 0, 4])  # new bests at calls 1, 2, 4 and 7
    tuner = _tune(scape)
    assert tuner.best_evaluation == 7 and tuner.best_fitness == 4
    assert tuner.evaluations == scape.calls == 7 + 11


def test_the_goal_and_the_budget_stop_it_at_once():
    scape = Scripted(fitness=range(1, 100), goal_at=5)
    tuner = _tune(scape)
    assert (tuner.evaluations, tuner.goal_evaluation, scape.calls) == (5, 5, 5)
    scape = Scripted(fitness=range(1, 100))
    tuner = _tune(scape, budget=9)
    assert tuner.evaluations == scape.calls == 9


def test_only_the_targeted_parameters_move_and_stay_clamped():
    genotype = _one_neuron()
    old = NeuronGene(1, 0.5, "tanh", "none", 0, 0.25)  # generation 0 ...
    new = NeuronGene(2, 0.5, "tanh", "none", 4)  # ... while the newest three are 4, 3, 2
    rest = [NeuronGene(3 + i, 0.5, "tanh", "none", 3 - (i % 2)) for i in range(2)]
    genotype = Genotype(
        **{**genotype.__dict__, "generation": 4, "neurons": (*genotype.neurons, old, new, *rest)}
    )
    phenotype = compile_genotype(genotype)
    tuner = _tune(Scripted(fitness=range(100)), 60, phenotype, weight_clamp=0.5)
    untouched = np.setdiff1d(np.arange(len(phenotype.params)), tuner.problem.targeted)
    assert len(untouched)  # neuron 0 (generation 0) is outside the NGN tail of round(sqrt(2))=1
    assert tuner.evaluations == 60
    np.testing.assert_array_equal(tuner.best_params[untouched], phenotype.params[untouched])
    assert np.all(np.abs(tuner.best_params) <= 0.5)


def test_stored_weights_beyond_the_clamp_do_not_stop_cmaes():
    # cma refuses an x0 outside its bounds, so it starts from them clamped; the first
    # evaluation still sees the stored weights as they are.
    genotype = _one_neuron()
    synapse = SynapseGene(0, 0, "block", (2.0, -3.0, 0.1, 0.0, 0.0, 0.0), from_sensor=0)
    phenotype = compile_genotype(Genotype(**{**genotype.__dict__, "synapses": (synapse,)}))
    scape = Scripted()
    tuner = _tune(scape, phenotype=phenotype, weight_clamp=1.0)
    assert tuner.evaluations == scape.calls == 12
    np.testing.assert_array_equal(tuner.best_params, phenotype.params)  # the first, unclamped


def test_one_neuron_solves_dpb_v_with_cmaes_alone():
    """The fixed-topology sanity check: a single tanh neuron, its 6 weights tuned by CMA-ES."""
    job = TuningJob(
        serial=0,
        generation=0,
        seed=7,
        phenotype=compile_genotype(_one_neuron()),
        scape="dpb-v",
        scape_options={},
        config=resolve("dpb-v", sets=["tuning=cmaes", "base_max_mistakes=1000", "cmaes_sigma=2.0"]),
        budget=3_000,
    )
    result = run(job)
    assert result.goal_evaluation is not None and result.fitness == 100_000
    assert result.evaluations == result.goal_evaluation <= 3_000


def test_tuning_ignores_numpy_global_random_state():
    job = TuningJob(
        serial=3,
        generation=2,
        seed=11,
        phenotype=compile_genotype(_one_neuron()),
        scape="dpb-v",
        scape_options={},
        config=resolve("dpb-v", sets=["tuning=cmaes"]),
        budget=400,
    )
    np.random.seed(1)
    first = run(job)
    np.random.seed(2)
    _ = np.random.random(17)
    second = run(job)
    assert first.evaluations == second.evaluations and first.fitness == second.fitness
    np.testing.assert_array_equal(first.params, second.params)


def _start(store, name: str, seed: int = 5) -> None:
    with store.transaction() as session:
        create_population(
            session, name=name, scape="dpb-v", config=resolve("dpb-v", sets=CMAES), seed=seed
        )


def test_a_cmaes_run_is_deterministic(sqlite_store):
    for name in ("a", "b"):
        _start(sqlite_store, name)
        GenerationalDriver(sqlite_store, name).run()
    assert snapshot(sqlite_store, "a") == snapshot(sqlite_store, "b")


class _Stop(Exception):
    pass


@pytest.mark.parametrize("kind, nth", [("tuned", 2), ("offspring", 1), ("generation", 1)])
def test_a_cmaes_run_resumes_to_the_same_result(store, kind, nth):
    _start(store, "whole")
    GenerationalDriver(store, "whole").run()
    _start(store, "cut")
    seen = 0

    def stop(event):
        nonlocal seen
        seen += event["event"] == kind
        if seen == nth:
            raise _Stop

    with pytest.raises(_Stop):
        GenerationalDriver(store, "cut", on_event=stop).run()
    GenerationalDriver(store, "cut").run()
    assert snapshot(store, "cut") == snapshot(store, "whole")
    assert not math.isnan(snapshot(store, "cut")["stats"][-1][3])
