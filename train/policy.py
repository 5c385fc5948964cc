"""The networks: running observation normaliser, Beta actor, critic, and the deployed function.

The actor has two linear heads (alpha and beta pre-activations) rather than one split layer, so
the deployed graph needs only the ops the C generator supports (Gemm/MatMul, Add, Softplus, Div...).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from quadpilot.sim.airframe import Airframe, default_airframe

ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU}
NORM_EPS = 1e-8


class RunningNorm:
    """Running mean/variance of observations (parallel Welford), float64, part of the policy."""

    def __init__(self, dim: int, clip: float = 10.0):
        self.mean = np.zeros(dim)
        self.var = np.ones(dim)
        self.count = 1e-4
        self.clip = float(clip)

    def update(self, batch: np.ndarray) -> None:
        batch = np.asarray(batch, dtype=np.float64)
        b_mean, b_var, b_n = batch.mean(axis=0), batch.var(axis=0), batch.shape[0]
        delta, total = b_mean - self.mean, self.count + b_n
        self.mean = self.mean + delta * b_n / total
        m2 = self.var * self.count + b_var * b_n + delta**2 * self.count * b_n / total
        self.var, self.count = m2 / total, total

    def std32(self) -> np.ndarray:
        """The float32 scale the deployed graph divides by."""
        return np.sqrt(self.var + NORM_EPS).astype(np.float32)

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        x = (np.asarray(obs, np.float32) - self.mean.astype(np.float32)) / self.std32()
        return np.clip(x, -self.clip, self.clip).astype(np.float32)

    def state_dict(self) -> dict:
        return {"mean": self.mean.tolist(), "var": self.var.tolist(), "count": self.count,
                "clip": self.clip}

    @classmethod
    def from_state(cls, state: dict) -> "RunningNorm":
        norm = cls(len(state["mean"]), state["clip"])
        norm.mean = np.array(state["mean"], dtype=np.float64)
        norm.var = np.array(state["var"], dtype=np.float64)
        norm.count = float(state["count"])
        return norm




def action_thrust_curve(airframe: Airframe) -> tuple[float, float]:
    """(a, b) of the airframe's thrust curve T = a*x^2 + b*x + c in action units (x in 0..1 is
    0..100 % PWM): what `thrust_mean_shift` needs."""
    a, b, _ = airframe.thrust_coeffs
    return a * 100.0**2, b * 100.0


DEFAULT_CURVE = action_thrust_curve(default_airframe())
ACTION_EPS = 1e-6
"""Actions whose log-density is taken are kept inside (0, 1) so that it stays finite."""


def thrust_mean_shift(alpha, beta, curve: tuple[float, float] = DEFAULT_CURVE):
    """How far (in action units) to move a Beta sample down so that, on average, the motor makes
    the thrust of the Beta mean (to second order in the spread; numpy or torch).

    The thrust curve is convex, so zero-mean exploration noise raises the mean thrust by
    T''/2 * Var (Jensen). A policy trained that way hovers with less than hover PWM at its mean,
    and the deployed Beta mean then sits centimetres low. Shifting each sample by
    T''/2 * Var / T'(mean) keeps the training's mean thrust equal to the deployed thrust. A
    linear curve (a = 0) needs no shift: it gives 0."""
    curve_a, curve_b = curve
    total = alpha + beta
    mean = alpha / total
    var = alpha * beta / (total * total * (total + 1.0))
    return curve_a * var / (2.0 * curve_a * mean + curve_b)


def mlp(in_dim: int, hidden: tuple[int, ...], activation: str) -> nn.Sequential:
    layers, d = [], in_dim
    for h in hidden:
        layers += [nn.Linear(d, h), ACTIVATIONS[activation]()]
        d = h
    return nn.Sequential(*layers)


class BetaActor(nn.Module):
    """obs (normalised) -> Beta concentrations alpha, beta = softplus(.) + 1 per motor."""

    def __init__(self, obs_dim: int, act_dim: int, hidden=(64, 64), activation: str = "tanh"):
        super().__init__()
        self.body = mlp(obs_dim, tuple(hidden), activation)
        self.alpha_head = nn.Linear(hidden[-1], act_dim)
        self.beta_head = nn.Linear(hidden[-1], act_dim)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.body(obs)
        alpha = nn.functional.softplus(self.alpha_head(h)) + 1.0
        beta = nn.functional.softplus(self.beta_head(h)) + 1.0
        return alpha, beta

    def log_prob(self, obs: torch.Tensor, action: torch.Tensor,
                 thrust_curve: tuple[float, float] | None) -> tuple:
        """(summed log-density of the applied `action`, the Beta) under this policy; with a
        `thrust_curve`, the applied action is a Beta sample minus `thrust_mean_shift` on it."""
        alpha, beta = self(obs)
        # validate_args=False: the support checks cost more than the network on these batches.
        dist = torch.distributions.Beta(alpha, beta, validate_args=False)
        if thrust_curve is not None:
            action = (action + thrust_mean_shift(alpha, beta, thrust_curve)).clamp(
                ACTION_EPS, 1 - ACTION_EPS)
        return dist.log_prob(action).sum(-1), dist

    def mean_action(self, obs: torch.Tensor) -> torch.Tensor:
        alpha, beta = self(obs)
        return alpha / (alpha + beta)


class Critic(nn.Module):
    def __init__(self, obs_dim: int, hidden=(64, 64), activation: str = "tanh"):
        super().__init__()
        self.body = mlp(obs_dim, tuple(hidden), activation)
        self.head = nn.Linear(hidden[-1], 1)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.head(self.body(obs)).squeeze(-1)


class DeployedPolicy(nn.Module):
    """The function that flies: raw obs -> normalise -> clip -> actor -> Beta mean -> PWM %."""

    def __init__(self, actor: BetaActor, norm: RunningNorm):
        super().__init__()
        self.actor = actor
        self.register_buffer("obs_mean", torch.tensor(norm.mean.astype(np.float32)))
        self.register_buffer("obs_std", torch.tensor(norm.std32()))
        self.clip = norm.clip

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = torch.clamp((obs - self.obs_mean) / self.obs_std, -self.clip, self.clip)
        return self.actor.mean_action(x) * 100.0
