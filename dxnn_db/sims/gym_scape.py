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

import importlib
import math
from typing import Any

import numpy as np

from ..errors import UserError
from ..runtime.network import Network
from .base import Evaluation, Scape
from .registry import Option, Port, ScapeSpec


def _goal_problem(value: Any) -> str | None:
    if value is None or (
        isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    ):
        return None
    return f"must be a finite number (or absent: the env's reward threshold), got {value!r}"


def _steps_problem(value: Any) -> str | None:
    if value is None or (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
        return None
    return f"must be an integer >= 1 (or absent: the env's limit), got {value!r}"


OPTIONS = {
    "squash": Option("tanh", "unbounded observations: 'tanh' or 'none'", ("tanh", "none")),
    "goal": Option(
        None,
        "return that solves the task (default: the env's reward threshold)",
        check=_goal_problem,
    ),
    "max_episode_steps": Option(
        None, "cut episodes at this many steps (default: the env's)", check=_steps_problem
    ),
}


def _gymnasium():
    try:
        import gymnasium
    except ModuleNotFoundError as err:
        if err.name not in (None, "gymnasium"):  # gymnasium is there, but it needs a module
            raise UserError(
                f"gymnasium cannot be imported: it needs {err.name!r} ({err}): "
                "pip install --force-reinstall 'dxnn_db[gym]'"
            ) from None
        raise UserError("gym: scapes need gymnasium: pip install 'dxnn_db[gym]'") from None
    except Exception as err:  # noqa: BLE001 - a broken install: one line, not a traceback
        raise UserError(
            f"gymnasium is installed but cannot be imported ({type(err).__name__}: {err}): "
            "pip install --force-reinstall 'dxnn_db[gym]'"
        ) from None
    from .dpb import gym_env  # noqa: F401 - registers dxnn/DoublePole-v0

    return gymnasium


def _import_env_module(env_id: str) -> None:
    """`gym:module:Env` imports `module` first (it registers Env): an import that fails is the
    user's module, so say so, rather than gymnasium's wrapped message."""
    module, sep, name = env_id.rpartition(":")
    if not sep:
        return
    if not module or not name:
        raise UserError(
            f"gym:{env_id}: expected gym:ENV_ID or gym:MODULE:ENV_ID (e.g. gym:CartPole-v1)"
        )
    try:
        importlib.import_module(module)
    except Exception as err:  # noqa: BLE001 - whatever the module raises, the user gets one line
        raise UserError(
            f"gym:{env_id}: cannot import module {module!r} ({type(err).__name__}: {err}): "
            "check its name and that it is on PYTHONPATH or installed"
        ) from None


def make_env(env_id: str, max_episode_steps: int | None = None):
    gymnasium = _gymnasium()
    _import_env_module(env_id)
    try:
        return gymnasium.make(env_id, max_episode_steps=max_episode_steps)
    except Exception as err:  # noqa: BLE001 - an unknown id, an unimportable module: one line
        raise UserError(
            f"gymnasium cannot make {env_id!r}: {type(err).__name__}: {err} (check the id: "
            "python -c 'import gymnasium; gymnasium.pprint_registry()' lists them)"
        ) from None


def _action_size(space) -> tuple[str, int]:
    from gymnasium import spaces

    if isinstance(space, spaces.Discrete):
        return "discrete", int(space.n)
    if isinstance(space, spaces.Box):
        return "box", int(np.prod(space.shape))
    raise UserError(f"gym scapes support Box and Discrete action spaces, not {space}")


def describe(env_id: str) -> ScapeSpec:
    """The spec of gym:ENV_ID (port sizes read from the environment's spaces)."""
    env = make_env(env_id)  # first: it says so when gymnasium is missing
    from gymnasium import spaces

    try:
        if not isinstance(env.observation_space, spaces.Box | spaces.Discrete):
            raise UserError(
                f"gym scapes support Box and Discrete observations, not {env.observation_space}"
            )
        observations = int(spaces.flatdim(env.observation_space))
        # An image-like Box is flattened in C order, its last axis fastest: that axis comes first
        # in a port's geometry (a substrate core lays the observation out on it).
        shape = getattr(env.observation_space, "shape", ()) or ()
        geometry = tuple(int(n) for n in reversed(shape)) if len(shape) >= 2 else ()
        _, outputs = _action_size(env.action_space)
    finally:
        env.close()
    return ScapeSpec(
        f"gym:{env_id}",
        (Port("observation", observations, geometry),),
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
