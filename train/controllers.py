"""Controllers built from checkpoints, for the flight engine (`quadpilot.sim.flight`)."""

from __future__ import annotations

import numpy as np
import torch

from quadpilot.train.checkpoint import actor_from_checkpoint, checkpoint_airframe, deployed_policy
from quadpilot.train.config import PPOConfig
from quadpilot.train.policy import DeployedPolicy, RunningNorm, action_thrust_curve
from quadpilot.train.rollout import NumpyActor


class TorchPolicy:
    """The deterministic policy (Beta mean) of a checkpoint, in torch: a batch controller,
    obs (N, D) float32 -> PWM percent (N, 4) float32, and a single one, obs (D,) -> (4,)."""

    def __init__(self, policy: DeployedPolicy, observation: str = "base"):
        self.policy = policy.eval()
        self.observation = observation

    @classmethod
    def from_checkpoint(cls, ckpt: dict) -> "TorchPolicy":
        return cls(deployed_policy(ckpt), ckpt["observation"])

    def reset(self, n: int = 1) -> None:
        """Stateless."""

    def batch(self, obs) -> np.ndarray:
        with torch.no_grad():
            return self.policy(torch.from_numpy(np.asarray(obs, np.float32))).numpy()

    def __call__(self, obs) -> np.ndarray:
        return self.batch(np.asarray(obs, np.float32)[None, :])[0]


class StochasticController:
    """Samples each motor as during training: from the policy's Beta (seeded), shifted where the
    run was trained with `thrust_shift`."""

    def __init__(self, ckpt: dict, seed: int = 0):
        actor = actor_from_checkpoint(ckpt)
        self.actor = NumpyActor({k: v.numpy() for k, v in actor.state_dict().items()},
                                ckpt["actor_arch"]["activation"])
        norm = RunningNorm.from_state(ckpt["obs_norm"])
        self.mean, self.std, self.clip = norm.mean.astype(np.float32), norm.std32(), norm.clip
        shift = PPOConfig.from_dict(ckpt.get("config", {})).thrust_shift
        self.thrust_curve = action_thrust_curve(checkpoint_airframe(ckpt)) if shift else None
        self.observation = ckpt["observation"]
        self.seed = seed
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def __call__(self, obs):
        x = np.clip(
            (np.asarray(obs, np.float32)[None, :] - self.mean) / self.std, -self.clip, self.clip
        )
        return (self.actor.sample(x, self.rng, self.thrust_curve)[0] * 100).astype(np.float32)
