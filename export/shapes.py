"""Policy shapes for the export tests and cross checks: the 18-64-64-4 actor and variants.

Each builder returns (module, metadata): an obs -> pwm torch module with random weights and
the ONNX metadata to stamp on it. The Beta-actor shapes go through a real checkpoint
(random_checkpoint) so they exercise the trainer's DeployedPolicy; `sigmoid_head` is a
normalised tanh MLP with a sigmoid output, for the Sigmoid kernel.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import torch
from torch import nn

from quadpilot.export.onnx_export import export_metadata
from quadpilot.sim.contract import ACT_DIM, OBS_DIM
from quadpilot.train.checkpoint import deployed_policy, load_checkpoint, random_checkpoint

BETA_SHAPES = {
    "tanh_64x64": ((64, 64), "tanh"), "tanh_deep_32x4": ((32, 32, 32, 32), "tanh"),
    "tanh_wide_256": ((256, 128), "tanh"), "relu_64x64": ((64, 64), "relu")
}
SHAPES = tuple(BETA_SHAPES) + ("sigmoid_head",)


class SigmoidHeadPolicy(nn.Module):
    """clamp((obs - mean) / std) -> Linear-tanh -> Linear -> sigmoid -> * 100."""

    def __init__(self, seed: int):
        super().__init__()
        torch.manual_seed(seed)
        rng = np.random.default_rng(seed)
        self.register_buffer("mean", torch.tensor(rng.normal(0, 0.3, OBS_DIM), dtype=torch.float32))
        self.register_buffer(
            "std", torch.tensor(rng.uniform(0.3, 1.5, OBS_DIM), dtype=torch.float32)
        )
        self.body = nn.Sequential(nn.Linear(OBS_DIM, 48), nn.Tanh(), nn.Linear(48, ACT_DIM))

    def forward(self, obs):
        x = torch.clamp((obs - self.mean) / self.std, -10.0, 10.0)
        return torch.sigmoid(self.body(x)) * 100.0


def build(shape: str, seed: int = 0) -> tuple[nn.Module, dict[str, str]]:
    with tempfile.TemporaryDirectory(prefix="qp-shape-") as tmp:
        ckpt_path = Path(tmp) / "ckpt.pt"
        hidden, activation = BETA_SHAPES.get(shape, ((64, 64), "tanh"))
        random_checkpoint(ckpt_path, seed=seed, hidden=hidden, activation=activation)
        ckpt = load_checkpoint(ckpt_path)
        metadata = export_metadata(ckpt, ckpt_path)
        if shape in BETA_SHAPES:
            return deployed_policy(ckpt), metadata
    if shape == "sigmoid_head":
        return SigmoidHeadPolicy(seed).eval(), metadata
    raise ValueError(f"unknown shape {shape!r}; known: {', '.join(SHAPES)}")
