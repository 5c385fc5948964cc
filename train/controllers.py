"""Controllers built from checkpoints, on the `train.evaluate` controller interface."""

from __future__ import annotations

import numpy as np
import torch

from quadpilot.train.checkpoint import actor_from_checkpoint, deployed_policy
from quadpilot.train.config import PPOConfig
from quadpilot.train.policy import RunningNorm
from quadpilot.train.rollout import NumpyActor


def batch_policy(ckpt: dict):
    """Deterministic PWM policy (Beta mean) over a batch: obs (N, 18) -> pwm (N, 4) float32."""
    policy = deployed_policy(ckpt)

    def run(obs):
        with torch.no_grad():
            return policy(torch.from_numpy(np.asarray(obs, np.float32))).numpy()
    return run


class StochasticController:
    """Samples each motor as during training: from the policy's Beta (seeded), shifted where the
    run was trained with `thrust_shift`."""

    def __init__(self, ckpt: dict, seed: int = 0):
        actor = actor_from_checkpoint(ckpt)
        self.actor = NumpyActor({k: v.numpy() for k, v in actor.state_dict().items()},
                                ckpt["actor_arch"]["activation"])
        norm = RunningNorm.from_state(ckpt["obs_norm"])
        self.mean, self.std, self.clip = norm.mean.astype(np.float32), norm.std32(), norm.clip
        self.thrust_shift = PPOConfig.from_dict(ckpt.get("config", {})).thrust_shift
        self.seed = seed
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def __call__(self, obs):
        x = np.clip((np.asarray(obs, np.float32)[None, :] - self.mean) / self.std, -self.clip, self.clip)
        return (self.actor.sample(x, self.rng, self.thrust_shift)[0] * 100).astype(np.float32)
