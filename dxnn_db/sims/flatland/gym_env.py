"""Gymnasium environment over the Flatland world; importing this module registers it.

import gymnasium
env = gymnasium.make("dxnn_db.sims.flatland.gym_env:dxnn/Flatland-v0", predators=2)
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .config import N_RAYS, OBSERVATION_LENGTH, PREDATOR, PREY, FlatlandConfig
from .policies import forager, hunter
from .world import World

ENV_ID = "dxnn/Flatland-v0"
LEARNER = 0  # the serial of the prey the agent drives


class FlatlandEnv(gym.Env[np.ndarray, np.ndarray]):
    """One life of prey 0 in a Flatland world with scripted neighbours.

    Options: `prey` scripted foragers beside the learner (default 3; `policies.forager`: steer to
    the nearest plant in sight, else cruise), `predators` scripted hunters (default 0;
    `policies.hunter`: the same toward prey), `config` a `FlatlandConfig` (default: the spec's,
    10 plants, no poison; e.g. `config.DANGEROUS` adds 10 poison), `max_steps` (default 20,000,
    the maximum age). A scripted robot that dies is replaced at the end of the step by a new one
    of the next serial, so the world stays populated.

    Observation: the learner's range(5) and color(5), float64 in [0, 1]^5 × [-1, 1]^5. Action:
    [wl, wr] in [-1, 1]^2 (the two_wheels actuator). Rewards are chosen so the episode return is
    the learner's life fitness (up to floating-point summation): 1/alive_steps for each of the
    first alive_steps steps lived, plus 1 per plant eaten. terminated = the learner died;
    truncated = `max_steps` steps without dying. reset(seed=...) seeds the world Generator.
    `info`: "energy", "steps" (lived), "plants", "poison", "events" (the learner's events of the
    step), and on the final step "fitness" (of the life, also when truncated) and "cause".
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        prey: int = 3,
        predators: int = 0,
        config: FlatlandConfig | None = None,
        max_steps: int | None = None,
    ) -> None:
        self.config = config or FlatlandConfig()
        self.n_prey, self.n_predators = int(prey), int(predators)
        self.max_steps = int(max_steps if max_steps is not None else self.config.max_age)
        if self.max_steps < 1 or self.n_prey < 0 or self.n_predators < 0:
            raise ValueError("max_steps must be >= 1 and the robot counts >= 0")
        low = np.concatenate([np.zeros(N_RAYS), -np.ones(N_RAYS)])
        self.observation_space = spaces.Box(low, np.ones(OBSERVATION_LENGTH), dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)
        self._action = np.zeros(2)
        self._world: World | None = None
        self._obs = np.zeros(OBSERVATION_LENGTH)
        self._done = True

    def _drive(self, obs: np.ndarray) -> np.ndarray:
        return self._action

    def _info(self) -> dict[str, Any]:
        robot = self._world.robot(PREY, LEARNER)
        return {
            "energy": robot.energy,
            "steps": robot.age,
            "plants": robot.plants,
            "poison": robot.poison,
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._world = World(self.config, rng=self.np_random)
        self._world.add_robot(PREY, LEARNER, self._drive)
        self._next_serial = {PREY: 1, PREDATOR: 0}
        for species, count in ((PREY, self.n_prey), (PREDATOR, self.n_predators)):
            for _ in range(count):
                self._add_scripted(species)
        self._steps = 0
        self._done = False
        self._obs = self._world.observation(PREY, LEARNER).astype(np.float64)
        return self._obs.copy(), {**self._info(), "events": ()}

    def _add_scripted(self, species: str) -> None:
        serial = self._next_serial[species]
        self._next_serial[species] += 1
        policy = forager(self.config) if species == PREY else hunter(self.config)
        self._world.add_robot(species, serial, policy)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._done:
            raise RuntimeError("the episode is over: call reset() before step()")
        self._action = np.asarray(action, dtype=np.float64).reshape(2)
        report = self._world.step()
        self._steps += 1
        mine = tuple(e for e in report.events if e.species == PREY and e.serial == LEARNER)
        life = next((d for d in report.deaths if d.species == PREY and d.serial == LEARNER), None)
        for death in report.deaths:
            if death is not life:
                self._add_scripted(death.species)
        if life is not None:
            steps, plants = life.steps, life.plants
            info: dict[str, Any] = {
                "energy": life.energy,
                "steps": steps,
                "plants": plants,
                "poison": life.poison,
            }
        else:
            info = self._info()
            steps, plants = info["steps"], info["plants"]
            self._obs = self._world.observation(PREY, LEARNER).astype(np.float64)
        eaten = sum(1 for e in mine if e.kind == "ate_plant")
        reward = 1.0 / self.config.alive_steps if steps <= self.config.alive_steps else 0.0
        reward += eaten
        terminated = life is not None
        truncated = not terminated and self._steps >= self.max_steps
        info["events"] = mine
        if terminated or truncated:
            self._done = True
            info["fitness"] = life.fitness if life else self._world.robot(PREY, LEARNER).fitness
            info["cause"] = life.cause if life else None
        return self._obs.copy(), float(reward), terminated, truncated, info


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point=f"{__name__}:FlatlandEnv")
