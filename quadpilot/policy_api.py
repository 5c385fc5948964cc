"""`quadpilot.load_policy`: a trained policy as a plain Python callable.

The deployed function (the one exported to ONNX and C) maps an observation to motor PWM in
percent. The Gymnasium envs take actions in [0, 1] (PWM percent / 100): `as_action()` gives the
same policy in the env's units, so it can fly `quadpilot/Hover-v0` directly.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

F32 = np.float32


class PwmPercentPolicy:
    """obs -> motor PWM in percent (0..100), float32 (4,) for one observation of the policy's
    layout (`observation`, `obs_dim`), (N, 4) for (N, obs_dim). Deterministic: the Beta mean.
    For the envs' [0, 1] actions use `as_action()`."""

    unit = "PWM percent (0..100)"

    def __init__(self, checkpoint):
        from quadpilot.train.checkpoint import deployed_policy, load_checkpoint
        import torch
        self.checkpoint = Path(checkpoint)
        ck = load_checkpoint(self.checkpoint)
        self.observation: str = ck["observation"]
        self.obs_dim: int = int(ck["actor_arch"]["obs_dim"])
        self._module = deployed_policy(ck).eval()
        self._torch = torch

    def __call__(self, obs) -> np.ndarray:
        x = np.asarray(obs, dtype=F32)
        if x.shape[-1:] != (self.obs_dim,) or x.ndim > 2:
            raise ValueError(f"obs: expected shape ({self.obs_dim},) or (N, {self.obs_dim}) "
                             f"for the {self.observation!r} layout, got {x.shape}")
        with self._torch.no_grad():
            pwm = self._module(self._torch.from_numpy(x.reshape(-1, self.obs_dim))).numpy()
        return pwm.astype(F32).reshape(*x.shape[:-1], 4)

    def as_action(self) -> "ActionPolicy":
        """The same policy in the envs' units: obs -> action in [0, 1] (PWM percent / 100)."""
        return ActionPolicy(self)

    def __repr__(self) -> str:
        return f"PwmPercentPolicy({str(self.checkpoint)!r}, observation={self.observation!r})"


class ActionPolicy:
    """obs -> env action in [0, 1] (PWM percent / 100), float32: what `env.step` takes."""

    unit = "action in [0, 1] (PWM percent / 100)"

    def __init__(self, pwm_policy: PwmPercentPolicy):
        self.pwm_policy = pwm_policy

    def __call__(self, obs) -> np.ndarray:
        return np.clip(self.pwm_policy(obs) / F32(100.0), F32(0.0), F32(1.0))


def load_policy(path=None) -> PwmPercentPolicy:
    """The policy in checkpoint `path` (default: the shipped policy) as obs -> PWM percent."""
    from quadpilot.base.resources import shipped_policy
    return PwmPercentPolicy(shipped_policy() if path is None else path)
