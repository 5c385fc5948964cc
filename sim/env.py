"""The Gymnasium environment: one vehicle, the thesis's interface.

`quadpilot/Hover-v0` is the thesis training set-up (fixed target, random start);
`quadpilot/Track-v0` flies a named scenario (`trajectory=`, `speed=`) from its fixed start.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from quadpilot.sim.contract import ACT_DIM, obs_dim
from quadpilot.sim.vec_env import TaskConfig, VecQuadEnv


class QuadEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, reward: str = "rp", trajectory: str = "fixed", speed: float = 0.2,
                 random_start: bool = True, **task_kwargs):
        self.task = TaskConfig(reward=reward, trajectory=trajectory, speed=speed,
                               random_start=random_start, **task_kwargs)
        self.task.validate()
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim(self.task.observation),), np.float32)
        self.action_space = gym.spaces.Box(0.0, 1.0, (ACT_DIM,), np.float32)
        self._env = VecQuadEnv(1, self.task, seed=0, autoreset=False)
        self._needs_reset = True

    @property
    def world(self):
        return self._env.world

    @property
    def target(self) -> np.ndarray:
        return self._env.target[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # Each episode draws its start from the env's own stream, seeded from Gymnasium's.
        self._env.rng = np.random.default_rng(int(self.np_random.integers(2**63)))
        obs = self._env.reset()
        self._needs_reset = False
        return obs[0], {}

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (the episode has ended)")
        obs, rew, term, trunc, _ = self._env.step(np.asarray(action, dtype=np.float32)[None, :])
        self._needs_reset = bool(term[0] or trunc[0])
        return obs[0], float(rew[0]), bool(term[0]), bool(trunc[0]), {
            "distance_m": float(self._env.history.values[0, -1])}

    def close(self):
        self._env.close()
