"""Any Gymnasium environment as a scape (`gym:ENV_ID`), and our double pole through that path."""

from __future__ import annotations

import numpy as np
import pytest

from dxnn_db.config import resolve
from dxnn_db.errors import UserError
from dxnn_db.evolution.generational import GenerationalDriver
from dxnn_db.evolution.initialize import create_population, seed_genotype
from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from dxnn_db.runtime.phenotype import compile_genotype
from dxnn_db.sims import make_scape
from dxnn_db.sims.dpb.physics import START_STATE, params
from dxnn_db.sims.dpb.scape import balance
from dxnn_db.sims.registry import scape_spec

CARTPOLE_BUDGET = 1_000  # evaluations (lockstep) allowed per CartPole run


def test_ports_are_sized_from_the_spaces():
    cartpole = scape_spec("gym:CartPole-v1")
    assert [(p.name, p.vector_length) for p in cartpole.sensors] == [("observation", 4)]
    assert [(p.name, p.vector_length) for p in cartpole.actuators] == [("action", 2)]
    pendulum = scape_spec("gym:Pendulum-v1")
    assert pendulum.sensors[0].vector_length == 3 and pendulum.actuators[0].vector_length == 1


def test_observations_are_scaled_and_actions_mapped():
    pendulum = make_scape("gym:Pendulum-v1")  # observation bounds (1, 1, 8), action in [-2, 2]
    np.testing.assert_allclose(pendulum.observe(np.array([1.0, -1.0, 4.0])), [1.0, -1.0, 0.5])
    assert pendulum.act(np.array([0.5])).tolist() == [1.0]
    cartpole = make_scape("gym:CartPole-v1")  # velocities are unbounded: squashed by tanh
    x = np.array([1.2, 3.0, 0.1, -2.0], dtype=np.float32)
    observed = cartpole.observe(x)
    assert observed[1] == pytest.approx(np.tanh(3.0)) and observed[3] == pytest.approx(
        np.tanh(-2.0)
    )
    assert observed[0] == pytest.approx(2 * (1.2 + 4.8) / 9.6 - 1, rel=1e-6)
    assert cartpole.act(np.array([0.1, 0.7])) == 1 and cartpole.act(np.array([0.9, 0.7])) == 0
    raw = make_scape("gym:CartPole-v1", {"squash": "none"})
    assert raw.observe(x)[1] == pytest.approx(3.0)


def test_unknown_environments_are_one_clear_error(dxnn, sqlite_url):
    with pytest.raises(UserError, match="gymnasium cannot make 'NoSuchEnv-v9'"):
        scape_spec("gym:NoSuchEnv-v9")
    result = dxnn("run", "gym:NoSuchEnv-v9", "--db", sqlite_url)
    assert result.returncode == 2 and result.stderr.count("\n") == 1


def test_cartpole_reaches_its_reward_threshold_in_four_of_five_seeds(sqlite_store):
    """Measured: all five seeds reach 475 within a few dozen evaluations."""
    config = resolve("gym:CartPole-v1", sets=[f"max_evaluations={CARTPOLE_BUDGET}"])
    solved = 0
    for seed in range(1, 6):
        name = f"cartpole-{seed}"
        with sqlite_store.transaction() as session:
            create_population(session, name=name, scape="gym:CartPole-v1", config=config, seed=seed)
        summary = GenerationalDriver(sqlite_store, name).run()
        if summary.outcome == "solved":
            assert summary.champion_fitness >= 475 and summary.evaluations <= CARTPOLE_BUDGET
            solved += 1
    assert solved >= 4


def _one_neuron(weights) -> Genotype:
    return Genotype(
        label="t/0",
        kind="neural",
        generation=0,
        sensors=(SensorGene(0, "observation", 6),),
        actuators=(ActuatorGene(0, "action", 1, (0,)),),
        neurons=(NeuronGene(0, 0.0, "tanh", "none", 0),),
        synapses=(SynapseGene(0, 0, "block", tuple(weights), from_sensor=0),),
    )


def test_double_pole_through_gymnasium_equals_the_native_episode():
    gym_scape = make_scape("gym:dxnn/DoublePole-v0", {"squash": "none"})
    native = make_scape("dpb-v")
    rng = np.random.default_rng(0)
    for _ in range(5):
        net = compile_genotype(_one_neuron(rng.uniform(-1, 1, 6))).net
        state = START_STATE.copy()
        steps = balance(
            net,
            np.zeros(net.buffer_length),
            np.empty(net.n_edges),
            params("gomez"),
            state,
            True,
            100_000,
            np.zeros(0),
            np.zeros(6),
            np.zeros(1),
        )
        assert steps < 1_000  # random weights fail early: both paths give the same count
        assert gym_scape.evaluate(net, 1).fitness == native.evaluate(net, 1).fitness == steps


def test_double_pole_runs_through_the_gym_path(sqlite_store):
    name = "gym-dpb"
    config = resolve(
        "gym:dxnn/DoublePole-v0",
        sets=["max_evaluations=60", "population_size=4", "scape.max_episode_steps=2000"],
    )
    with sqlite_store.transaction() as session:
        create_population(session, name=name, scape="gym:dxnn/DoublePole-v0", config=config, seed=3)
    summary = GenerationalDriver(sqlite_store, name).run()
    assert summary.outcome in ("solved", "max_evaluations")
    assert 60 <= summary.evaluations <= 64
    seed = seed_genotype(
        scape_spec("gym:dxnn/DoublePole-v0"), config, np.random.default_rng(0), "x"
    )
    assert len(seed.neurons) == 1 and seed.synapses[0].vector_length == 6
