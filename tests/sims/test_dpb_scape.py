"""The double-pole scapes: compiled episodes against a plain loop over the reference network, the
damped fitness, the champion test and the generalization score of a real solution."""

from __future__ import annotations

import numpy as np
import pytest
from genotype_strategies import genotypes
from hypothesis import given, settings
from sqlalchemy import select

from dxnn_db.config import resolve
from dxnn_db.evolution.generational import GenerationalDriver
from dxnn_db.evolution.initialize import create_population
from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from dxnn_db.models import Agent, Population, Tuning
from dxnn_db.models.convert import load_genotype
from dxnn_db.runtime.phenotype import compile_genotype
from dxnn_db.runtime.reference import ReferenceNetwork
from dxnn_db.sims import make_scape
from dxnn_db.sims.dpb import physics as P


def two_recurrent_neurons(inputs: int, rng: np.random.Generator) -> Genotype:
    """Neuron 0 drives the cart; both read the sensor and each other (recurrent links)."""
    weights = lambda n: tuple(rng.uniform(-1.5, 1.5, n).tolist())  # noqa: E731
    return Genotype(
        label="test/0",
        kind="neural",
        generation=0,
        sensors=(SensorGene(0, "pole_angles" if inputs == 3 else "pole_state", inputs),),
        actuators=(ActuatorGene(0, "cart_force", 1, (0,)),),
        neurons=(NeuronGene(0, 0.5, "tanh", "none", 0), NeuronGene(1, 0.0, "tanh", "none", 0)),
        synapses=(
            SynapseGene(0, 0, "block", weights(inputs), from_sensor=0),
            SynapseGene(1, 0, "neuron", weights(1), from_neuron=1),
            SynapseGene(2, 1, "block", weights(inputs), from_sensor=0),
            SynapseGene(3, 1, "neuron", weights(1), from_neuron=0),
            SynapseGene(4, 1, "neuron", weights(1), from_neuron=1),
        ),
    )


def plain_episode(genotype: Genotype, velocities: bool, max_steps: int, start=P.START_STATE):
    """specs/dpb.md read literally: observe, one reference cycle, force 10·y, step, test.
    Returns (steps balanced, the wiggles of the balanced post-step states)."""
    network = ReferenceNetwork(genotype)
    network.reset()
    p = P.params("gomez")
    state = np.array(start, dtype=float)
    observation = np.zeros(6 if velocities else 3)
    wiggles = []
    for t in range(max_steps):
        P.observe(state, velocities, observation)
        (force,) = network.step(list(observation))
        P.control_step(state, 10.0 * force, p)
        if P.failed(state):
            return t, wiggles
        wiggles.append(abs(state[0]) + abs(state[1]) + abs(state[2]) + abs(state[3]))
    return max_steps, wiggles


@pytest.mark.parametrize("task", ["dpb-v", "dpb-nv", "dpb-nv-damped"])
def test_compiled_episodes_equal_the_plain_loop(task):
    rng = np.random.default_rng(11)
    scape = make_scape(task)
    velocities = task == "dpb-v"
    for _ in range(20):
        genotype = two_recurrent_neurons(6 if velocities else 3, rng)
        net = compile_genotype(genotype).net
        result = scape.evaluate(net, 0)
        if task == "dpb-nv-damped":
            steps, wiggles = plain_episode(genotype, velocities, 1_000)
            f2 = 0.0 if steps <= 100 else 0.75 / sum(wiggles[-100:])
            assert result.fitness == pytest.approx(0.1 * steps / 1_000 + 0.9 * f2, rel=1e-12)
            assert result.needs_test == (steps == 1_000) and not result.goal
        else:
            steps, _ = plain_episode(genotype, velocities, 100_000)
            assert result.fitness == steps and result.goal == (steps == 100_000)


def test_a_failed_long_run_is_no_goal_and_names_its_steps():
    genotype = two_recurrent_neurons(3, np.random.default_rng(3))
    net = compile_genotype(genotype).net
    passed, info = make_scape("dpb-nv-damped").champion_test(net)
    assert not passed and info == {"long_run": plain_episode(genotype, False, 100_000)[0]}


def test_the_champion_test_option_is_passed_to_every_damped_evaluation():
    net = compile_genotype(two_recurrent_neurons(3, np.random.default_rng(5))).net
    assert not make_scape("dpb-nv-damped").evaluate(net, 0).always_test
    every = make_scape("dpb-nv-damped", {"champion_test": "every"})
    assert every.evaluate(net, 0).always_test


@pytest.mark.slow
def test_a_damped_solution_passes_the_champion_test_it_stored(sqlite_store):
    """A real solution (CMA-ES tuning, seed 77 solves in generation 1): its stored champion test
    is the scape's, 100,000 plain steps, and its generalization (measured when the run ended)
    counts the plain loop's passes."""
    config = resolve("dpb-nv-damped", sets=["tuning=cmaes", "max_evaluations=5000"])
    with sqlite_store.transaction() as session:
        create_population(session, name="damped", scape="dpb-nv-damped", config=config, seed=77)
    summary = GenerationalDriver(sqlite_store, "damped").run()
    assert summary.outcome == "solved"
    with sqlite_store.read() as session:
        population = session.scalar(select(Population).where(Population.name == "damped"))
        champion = session.scalar(
            select(Agent).where(
                Agent.population_id == population.id, Agent.serial == population.champion_serial
            )
        )
        stored = session.scalars(
            select(Tuning.champion_test).where(
                Tuning.agent_id == champion.id, Tuning.goal_evaluation.is_not(None)
            )
        ).one()
        genotype = load_genotype(session, champion.id)
    scape = make_scape("dpb-nv-damped")
    net = compile_genotype(genotype).net
    passed, test = scape.champion_test(net)  # the test, then the champion's full score at the end
    assert passed and stored == {**test, "generalization": stored["generalization"]}
    steps, wiggles = plain_episode(genotype, False, 1_000)  # the damped fitness past 100 steps
    assert steps == 1_000
    assert scape.evaluate(net, 0).fitness == pytest.approx(
        0.1 + 0.9 * 0.75 / sum(wiggles[-100:]), rel=1e-12
    )
    assert stored["long_run"] == plain_episode(genotype, False, 100_000)[0] == 100_000
    starts = P.generalization_starts()
    sample = np.random.default_rng(0).choice(len(starts), 40, replace=False)
    plain = [plain_episode(genotype, False, 1_000, starts[i])[0] == 1_000 for i in sample]
    compiled = [scape.episode(net, 1_000, starts[i]) == 1_000 for i in sample]
    assert plain == compiled
    assert (
        stored["generalization"]
        == sum(scape.episode(net, 1_000, start) == 1_000 for start in starts)
        == _early_exit_agrees(scape, net)
        >= 200
    )


def _early_exit_agrees(scape, net) -> int:
    full = scape.generalization(net)
    for need in (1, 50, 200, 400, 625):
        early = scape.generalization(net, need=need)
        assert (early >= need) == (full >= need) and early <= full
    return full


def test_the_generalization_test_stops_once_it_knows_and_agrees_with_the_full_count():
    """With a threshold the kernel stops as soon as "at least N?" is decided; its answer is the
    full count's (random recurrent networks here; the real solution above passes)."""
    scape = make_scape("dpb-nv-damped")
    rng = np.random.default_rng(5)
    for _ in range(12):
        _early_exit_agrees(scape, compile_genotype(two_recurrent_neurons(3, rng)).net)


def test_solutions_are_scored_for_the_champion_unless_asked_for_every_one():
    net = compile_genotype(two_recurrent_neurons(6, np.random.default_rng(1))).net
    champion_only = make_scape("dpb-v")
    every = make_scape("dpb-v", {"generalization": "every"})
    assert champion_only.describe_solution(net) is None  # nothing during tuning
    score = champion_only.solution_report(net)["generalization"]
    assert every.describe_solution(net) == {"generalization": score} == every.solution_report(net)


# ---- the generalization test: all starts stepped together --------------------------------------
def _one_at_a_time(scape, net, starts, steps=1_000) -> np.ndarray:
    """The reference: the scape's own single episode from each start, one after another."""
    return np.array([scape.episode(net, steps, start) for start in starts])


@pytest.mark.parametrize("task", ["dpb-v", "dpb-nv"])
def test_starts_stepped_together_balance_as_long_as_one_at_a_time(task):
    """Every start's steps balanced are those of its own episode (random recurrent networks,
    each with some starts that fail early, some late and some that pass)."""
    scape = make_scape(task)
    starts = P.generalization_starts()[::7]
    rng = np.random.default_rng(2)
    for _ in range(6):
        net = compile_genotype(two_recurrent_neurons(6 if task == "dpb-v" else 3, rng)).net
        expected = _one_at_a_time(scape, net, starts)
        assert scape.balanced_from(net, starts, 1_000).tolist() == expected.tolist()


@settings(max_examples=25, deadline=None)
@given(
    genotypes(
        sensors=[("pole_angles", 3)], actuators=[("cart_force", 1)], max_neurons=5, weight_limit=2.0
    )
)
def test_plastic_and_any_activation_networks_too(genotype):
    """Random genotypes: plastic and modulated neurons, biases, every activation."""
    scape = make_scape("dpb-nv")
    net = compile_genotype(genotype).net
    starts = P.generalization_starts()[::31]
    expected = _one_at_a_time(scape, net, starts, 300)
    assert scape.balanced_from(net, starts, 300).tolist() == expected.tolist()


@pytest.mark.slow
def test_evolved_champions_generalize_exactly_as_one_start_at_a_time(sqlite_store):
    """Champions of real dpb-nv runs: the score the run stored at its end (all 625 starts stepped
    together) is the count of the one-at-a-time episodes, start by start."""
    scape = make_scape("dpb-nv")
    starts = P.generalization_starts()
    for seed in (6, 7, 10):
        name = f"nv-{seed}"
        with sqlite_store.transaction() as session:
            create_population(
                session, name=name, scape="dpb-nv", config=resolve("dpb-nv"), seed=seed
            )
        assert GenerationalDriver(sqlite_store, name).run().outcome == "solved"
        with sqlite_store.read() as session:
            population = session.scalar(select(Population).where(Population.name == name))
            champion = session.scalar(
                select(Agent).where(
                    Agent.population_id == population.id,
                    Agent.serial == population.champion_serial,
                )
            )
            stored = session.scalars(
                select(Tuning.champion_test).where(
                    Tuning.agent_id == champion.id, Tuning.champion_test.is_not(None)
                )
            ).all()
            genotype = load_genotype(session, champion.id)
        net = compile_genotype(genotype, population.config["weight_clamp"]).net
        expected = _one_at_a_time(scape, net, starts)
        assert scape.balanced_from(net, starts, 1_000).tolist() == expected.tolist()
        score = int((expected == 1_000).sum())
        assert [t["generalization"] for t in stored if "generalization" in t] == [score]
        assert scape.generalization(net) == score > 0
        for need in (1, score, score + 1):
            assert (scape.generalization(net, need=need) >= need) == (score >= need)
