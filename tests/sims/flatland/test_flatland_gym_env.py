"""The Gymnasium Flatland environment: API conformance, seeding, return = life fitness."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from dxnn_db.sims.flatland.config import FlatlandConfig
from dxnn_db.sims.flatland.gym_env import ENV_ID, FlatlandEnv
from dxnn_db.sims.flatland.policies import forager

MAKE_ID = f"dxnn_db.sims.flatland.gym_env:{ENV_ID}"


def episode(env: gym.Env, policy, seed: int):
    obs, info = env.reset(seed=seed)
    total, observations = 0.0, [obs]
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += reward
        observations.append(obs)
        if terminated or truncated:
            return total, terminated, truncated, info, np.array(observations)


def test_check_env_passes():
    check_env(FlatlandEnv(prey=2, predators=1, max_steps=300), skip_render_check=True)


def test_make_by_id_and_spaces():
    env = gym.make(MAKE_ID, prey=1)
    obs, info = env.reset(seed=0)
    assert env.observation_space.shape == (10,) and env.action_space.shape == (2,)
    assert env.observation_space.contains(obs)
    assert info["energy"] == 1000.0 and info["steps"] == 0


def test_the_return_is_the_life_fitness_and_death_terminates():
    env = FlatlandEnv(prey=3, predators=2)
    total, terminated, truncated, info, _ = episode(env, forager(), seed=3)
    assert terminated and not truncated
    assert info["cause"] in ("energy", "eaten")
    expected = min(info["steps"], 1000) / 1000 + info["plants"]
    assert info["fitness"] == pytest.approx(expected)
    assert total == pytest.approx(info["fitness"], abs=1e-9)
    assert info["plants"] > 0  # the forager does eat


def test_truncation_by_max_steps_returns_the_fitness_so_far():
    env = FlatlandEnv(prey=0, max_steps=50)
    total, terminated, truncated, info, _ = episode(env, lambda obs: np.zeros(2), seed=1)
    assert truncated and not terminated
    assert info["steps"] == 50
    assert total == pytest.approx(0.05) and info["fitness"] == pytest.approx(0.05)


def test_a_learner_out_of_energy_dies():
    env = FlatlandEnv(prey=0, config=FlatlandConfig(plants=0, start_energy=10.0))
    total, terminated, _, info, _ = episode(env, lambda obs: np.ones(2), seed=0)
    assert terminated and info["cause"] == "energy"
    assert info["steps"] == 10  # 10 - 9 × 1.1 > 0, 10 - 10 × 1.1 < 0
    assert total == pytest.approx(10 / 1000)


def test_seeding_decides_the_episode():
    env = FlatlandEnv(prey=3, predators=1, max_steps=400)
    first = episode(env, forager(), seed=11)[-1]
    again = episode(env, forager(), seed=11)[-1]
    other = episode(env, forager(), seed=12)[-1]
    np.testing.assert_array_equal(first, again)
    assert first.shape != other.shape or not np.array_equal(first, other)


def test_stepping_after_the_end_is_an_error():
    env = FlatlandEnv(prey=0, max_steps=1)
    env.reset(seed=0)
    env.step(np.zeros(2))
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))
