"""The Gymnasium environment: one vehicle, the thesis's interface.

`quadpilot/Hover-v0` is the thesis training set-up (fixed target, random start);
`quadpilot/Track-v0` flies a named scenario (`trajectory=`, `speed=`) from its fixed start.
Actions are four numbers in [0, 1] (PWM percent / 100); one that is not finite is refused.
`render_mode="rgb_array"` renders PyBullet's TinyRenderer image of the vehicle (no display).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from quadpilot.sim.bullet import bullet
from quadpilot.sim.contract import ACT_DIM, obs_dim
from quadpilot.sim.vec_env import TaskConfig, VecQuadEnv


RENDER_SIZE = (320, 240)
"""Width and height of a rendered frame, pixels."""


class QuadEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, reward: str = "rp", trajectory: str = "fixed", speed: float = 0.2,
                 random_start: bool = True, render_mode: str | None = None, **task_kwargs):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise gym.error.Error(f"render_mode={render_mode!r} is not one of this environment's "
                                  f"render_modes {self.metadata['render_modes']} (or None)")
        self.render_mode = render_mode
        self.task = TaskConfig(reward=reward, trajectory=trajectory, speed=speed,
                               random_start=random_start, **task_kwargs)
        self.task.validate()
        self.observation_space = gym.spaces.Box(
            -np.inf, np.inf, (obs_dim(self.task.observation),), np.float32
        )
        self.action_space = gym.spaces.Box(0.0, 1.0, (ACT_DIM,), np.float32)
        self._env = VecQuadEnv(1, self.task, seed=0, autoreset=False)
        self.metadata = {**self.metadata, "render_fps": self.task.control_hz}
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
        a = np.asarray(action, dtype=np.float32)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action {a.tolist()}: expected shape {self.action_space.shape}, "
                             f"got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action {a.tolist()} is not finite: give four numbers in [0, 1]")
        obs, rew, term, trunc, _ = self._env.step(a[None, :])
        self._needs_reset = bool(term[0] or trunc[0])
        return obs[0], float(rew[0]), bool(term[0]), bool(trunc[0]), {
            "distance_m": float(self._env.history.values[0, -1])}

    def render(self):
        """An RGB frame (height, width, 3) uint8 looking at the vehicle, in rgb_array mode."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode: pass render_mode='rgb_array' "
                            "to gymnasium.make")
            return None
        return render_frame(self.world, self.target, *RENDER_SIZE)

    def close(self):
        self._env.close()


def render_frame(world, target, width: int, height: int) -> np.ndarray:
    """PyBullet's software renderer (works in DIRECT mode, without a display): a camera 2 m
    behind and above the vehicle, looking at the point between it and the target."""
    p = bullet()
    look_at = (world.position[0] + np.asarray(target)) / 2
    view = p.computeViewMatrixFromYawPitchRoll(look_at.tolist(), 2.5, 30.0, -25.0, 0.0, 2,
                                               physicsClientId=world.cid)
    proj = p.computeProjectionMatrixFOV(60.0, width / height, 0.05, 50.0, physicsClientId=world.cid)
    _, _, rgba, _, _ = p.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER,
                                        physicsClientId=world.cid)
    return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()
