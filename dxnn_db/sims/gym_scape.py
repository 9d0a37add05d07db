"""Any Gymnasium environment as a scape: `dxnn run gym:ENV_ID`.

Ports are sized from the spaces: one sensor `observation` (the flattened observation), one
actuator `action` (a Box's flattened size, or one output per choice of a Discrete space, the
largest output choosing). Observations are scaled to [-1, 1]: a component with finite bounds
linearly, an unbounded one by tanh (option `squash = "none"` passes them raw). A Box action maps
each output in [-1, 1] linearly onto its finite bounds (unbounded: the raw output). Fitness is the
episode return; an evaluation reaches the goal when its return is at least the environment's
reward threshold (option `goal` overrides it). Every agent gets one episode seed per tuning phase.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import UserError
from ..runtime.network import Network
from .base import Evaluation, Scape
from .registry import Option, Port, ScapeSpec

OPTIONS = {
    "squash": Option("tanh", "unbounded observations: 'tanh' or 'none'", ("tanh", "none")),
    "goal": Option(None, "return that solves the task (default: the env's reward threshold)"),
    "max_episode_steps": Option(None, "cut episodes at this many steps (default: the env's)"),
}


def _gymnasium():
    try:
        import gymnasium
    except ModuleNotFoundError:
        raise UserError("gym: scapes need gymnasium: pip install 'dxnn_db[gym]'") from None
    from .dpb import gym_env  # noqa: F401 - registers dxnn/DoublePole-v0

    return gymnasium


def make_env(env_id: str, max_episode_steps: int | None = None):
    gymnasium = _gymnasium()
    try:
        return gymnasium.make(env_id, max_episode_steps=max_episode_steps)
    except Exception as err:  # noqa: BLE001 - an unknown id, an unimportable module: one line
        raise UserError(f"gymnasium cannot make {env_id!r}: {type(err).__name__}: {err}") from None


def _action_size(space) -> tuple[str, int]:
    from gymnasium import spaces

    if isinstance(space, spaces.Discrete):
        return "discrete", int(space.n)
    if isinstance(space, spaces.Box):
        return "box", int(np.prod(space.shape))
    raise UserError(f"gym scapes support Box and Discrete action spaces, not {space}")


def describe(env_id: str) -> ScapeSpec:
    """The spec of gym:ENV_ID (port sizes read from the environment's spaces)."""
    from gymnasium import spaces

    env = make_env(env_id)
    try:
        if not isinstance(env.observation_space, spaces.Box | spaces.Discrete):
            raise UserError(
                f"gym scapes support Box and Discrete observations, not {env.observation_space}"
            )
        observations = int(spaces.flatdim(env.observation_space))
        _, outputs = _action_size(env.action_space)
    finally:
        env.close()
    return ScapeSpec(
        f"gym:{env_id}",
        (Port("observation", observations),),
        (Port("action", outputs),),
        entry_point=f"{__name__}:GymScape",
        options=OPTIONS,
        doc=f"the Gymnasium environment {env_id}",
        kwargs={"env_id": env_id},
    )


class GymScape(Scape):
    def __init__(self, options: dict[str, Any] | None = None, *, env_id: str):
        super().__init__(options)
        self.env_id = env_id
        self.env = make_env(self.env_id, self.options.get("max_episode_steps"))
        from gymnasium import spaces

        observation = self.env.observation_space
        self.flatten = lambda o: spaces.flatten(observation, o).astype(np.float64)
        low = (
            spaces.flatten(observation, observation.low)
            if isinstance(observation, spaces.Box)
            else np.zeros(spaces.flatdim(observation))
        )
        high = (
            spaces.flatten(observation, observation.high)
            if isinstance(observation, spaces.Box)
            else np.ones(spaces.flatdim(observation))
        )
        self.bounded = np.isfinite(low) & np.isfinite(high) & (high > low)
        self.low, self.high = np.where(self.bounded, low, 0.0), np.where(self.bounded, high, 1.0)
        self.squash = self.options.get("squash", "tanh") == "tanh"
        self.kind, _ = _action_size(self.env.action_space)
        goal = self.options.get("goal")
        threshold = self.env.spec.reward_threshold if self.env.spec else None
        self.goal = float(goal) if goal is not None else threshold

    def observe(self, observation) -> np.ndarray:
        x = self.flatten(observation)
        scaled = 2.0 * (x - self.low) / (self.high - self.low) - 1.0
        free = np.tanh(x) if self.squash else x
        return np.where(self.bounded, scaled, free)

    def act(self, outputs: np.ndarray):
        if self.kind == "discrete":
            return int(np.argmax(outputs))
        space = self.env.action_space
        low, high = space.low.ravel(), space.high.ravel()
        finite = np.isfinite(low) & np.isfinite(high)
        action = np.where(finite, low + (outputs + 1.0) * 0.5 * (high - low), outputs)
        return action.reshape(space.shape).astype(space.dtype)

    def evaluate(self, net, episode_seed: int) -> Evaluation:
        network = Network(net)
        observation, _ = self.env.reset(seed=episode_seed % 2**32)
        total = 0.0
        while True:
            outputs = network.step(self.observe(observation))
            observation, reward, terminated, truncated, _ = self.env.step(self.act(outputs))
            total += float(reward)
            if terminated or truncated:
                break
        return Evaluation(total, goal=self.goal is not None and total >= self.goal)
