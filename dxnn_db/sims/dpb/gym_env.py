"""Gymnasium environment over the compiled DPB physics; importing this module registers it.

import gymnasium
env = gymnasium.make("dxnn_db.sims.dpb.gym_env:dxnn/DoublePole-v0", velocities=False)
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from dxnn_db.sims.dpb import physics

ENV_ID = "dxnn/DoublePole-v0"


class DoublePoleEnv(gym.Env[np.ndarray, np.ndarray]):
    """Double pole balancing (docs/scapes.md), one `step` per 0.02 s control step.

    Options: `velocities` (6 scaled observations, else 3: x, θ1, θ2), `damped` (Gruau's fitness),
    `variant` ("gomez" or "neat", see `physics`), `max_steps` (default 100 000, 1000 when damped).

    Action: the force in newtons, shape (1,); the physics applies the spec's rules (clip to
    [-10, 10], minimum force in the gomez variant, NaN -> +10). Observation: `physics.observe`.
    The episode starts at `physics.START_STATE`, or at `options["state"]` given to `reset` (e.g. a
    row of `physics.generalization_starts()`); it is deterministic, so the seed changes nothing.
    terminated = the step failed; truncated = `max_steps` steps without failure.

    Rewards are chosen so the episode return is the spec's fitness of one evaluation (up to
    floating-point summation):
    - undamped: +1 per balanced step, 0 for the failing step, so return = steps balanced;
    - damped: 0.1/1000 per balanced step, plus 0.9·f2 on the episode's final step (failure or
      truncation), so return = 0.1·t/1000 + 0.9·f2 = `physics.damped_fitness`.
    `info` holds "state" (a copy of the raw SI state), "steps" (control steps taken),
    "steps_balanced", on `step` also "force" (the force applied), and on the final step "fitness".
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        velocities: bool = True,
        damped: bool = False,
        variant: str = "gomez",
        max_steps: int | None = None,
    ) -> None:
        self.velocities = bool(velocities)
        self.damped = bool(damped)
        self.variant = variant
        self.max_steps = int(
            max_steps if max_steps is not None else physics.DAMPED_STEPS if damped else 100_000
        )
        if self.max_steps < 1:
            raise ValueError("max_steps must be at least 1")
        self._p = physics.params(variant)
        n_obs = 6 if self.velocities else 3
        # Unbounded: velocities have no limit and the failing state lies beyond the track/angles.
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n_obs,), dtype=np.float64)
        self.action_space = spaces.Box(-10.0, 10.0, shape=(1,), dtype=np.float64)
        self._state = physics.START_STATE.copy()
        self._wiggle = np.zeros(physics.WIGGLE_WINDOW)
        self._steps = 0
        self._balanced = 0
        self._done = True

    def _obs(self) -> np.ndarray:
        out = np.empty(self.observation_space.shape, dtype=np.float64)
        physics.observe(self._state, self.velocities, out)
        return out

    def _info(self) -> dict[str, Any]:
        return {"state": self._state.copy(), "steps": self._steps, "steps_balanced": self._balanced}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        start = (options or {}).get("state")
        if start is None:
            self._state = physics.START_STATE.copy()
        else:
            self._state = np.array(start, dtype=np.float64).reshape(6)
        self._wiggle[:] = 0.0
        self._steps = 0
        self._balanced = 0
        self._done = False
        return self._obs(), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._done:
            raise RuntimeError("the episode is over: call reset() before step()")
        force = float(np.asarray(action, dtype=np.float64).reshape(()))
        applied = physics.control_step(self._state, force, self._p)
        self._steps += 1
        terminated = bool(physics.failed(self._state))
        if terminated:
            reward = 0.0
        else:
            self._balanced += 1
            if self.damped:
                physics.wiggle_record(self._wiggle, self._balanced, self._state)
                reward = 0.1 / physics.DAMPED_STEPS
            else:
                reward = 1.0
        truncated = not terminated and self._steps >= self.max_steps
        info = self._info()
        info["force"] = applied
        if terminated or truncated:
            self._done = True
            if self.damped:
                wiggle_sum = float(self._wiggle.sum())
                reward += 0.9 * physics.damped_f2(self._balanced, wiggle_sum)
                info["fitness"] = physics.damped_fitness(self._balanced, wiggle_sum)
            else:
                info["fitness"] = float(self._balanced)
        return self._obs(), reward, terminated, truncated, info


if ENV_ID not in gym.registry:
    # The default task (velocities, standard fitness) is solved by a return of 100,000 steps.
    gym.register(id=ENV_ID, entry_point=f"{__name__}:DoublePoleEnv", reward_threshold=100_000.0)
