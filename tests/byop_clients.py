"""ONNX actors made the way their users make them, for the bring-your-own-policy tests.

Each builder writes MODEL.onnx (and a contract file where the client has one) into a folder and
returns (onnx path, contract path or None). SB3 trains for a few hundred steps only: the
weights need not fly, they must be the weights those libraries produce, exported by their
documented recipe. The test-only packages come from the `byop` extra (`make test`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

F32 = np.float32
SB3_STEPS = 128


def _sb3_export(module, n_obs: int, path: Path) -> Path:
    """SB3's documentation recipe: torch.onnx.export of a wrapper on a (1, n_obs) dummy, opset
    17, input named "input" (the TorchScript exporter the recipe was written for)."""
    import torch as th
    th.onnx.export(module, th.randn(1, n_obs), str(path), opset_version=17,
                   input_names=["input"], dynamo=False)
    return path


def _log_into(model, folder: Path) -> None:
    """SB3 otherwise makes a log folder under the system's temp dir on every learn()."""
    from stable_baselines3.common.logger import configure

    model.set_logger(configure(str(folder / "sb3-log"), []))


def sb3_ppo(folder: Path) -> tuple[Path, None]:
    """PPO MlpPolicy on quadpilot/Hover-v0; deterministic action = the Gaussian mean. The
    recipe's wrapper returns (actions, values, log_prob): values and log_prob are dropped."""
    import gymnasium as gym
    import torch as th
    from stable_baselines3 import PPO

    import quadpilot
    gym.register_envs(quadpilot)  # quadpilot/Hover-v0

    class OnnxableSB3Policy(th.nn.Module):
        def __init__(self, policy):
            super().__init__()
            self.policy = policy

        def forward(self, observation):
            return self.policy(observation, deterministic=True)

    model = PPO("MlpPolicy", gym.make("quadpilot/Hover-v0"), n_steps=64, batch_size=32,
                n_epochs=1, seed=0, device="cpu")
    _log_into(model, folder)
    model.learn(SB3_STEPS)
    n_obs = model.observation_space.shape[0]
    return _sb3_export(OnnxableSB3Policy(model.policy), n_obs, folder / "ppo.onnx"), None


def sb3_sac(folder: Path) -> tuple[Path, None]:
    """SAC MlpPolicy actor (tanh-squashed mean) on quadpilot/Hover-v0."""
    import gymnasium as gym
    import torch as th
    from stable_baselines3 import SAC

    import quadpilot
    gym.register_envs(quadpilot)

    class OnnxablePolicy(th.nn.Module):
        def __init__(self, actor):
            super().__init__()
            self.actor = actor

        def forward(self, observation):
            return self.actor(observation, deterministic=True)

    model = SAC("MlpPolicy", gym.make("quadpilot/Hover-v0"), learning_starts=SB3_STEPS - 16,
                batch_size=32, buffer_size=1000, seed=0, device="cpu")
    _log_into(model, folder)
    model.learn(SB3_STEPS)
    n_obs = model.observation_space.shape[0]
    return _sb3_export(OnnxablePolicy(model.policy.actor), n_obs, folder / "sac.onnx"), None


def cleanrl(folder: Path) -> tuple[Path, None]:
    """CleanRL's ppo_continuous_action actor_mean (64-64 tanh, orthogonal init) with the
    NormalizeObservation statistics baked in as constants: clip((obs - mean) /
    sqrt(var + 1e-8), -10, 10), exported by torch's default exporter with a dynamic batch."""
    import torch
    from torch import nn

    def layer_init(layer, std=np.sqrt(2), bias_const=0.0):
        torch.nn.init.orthogonal_(layer.weight, std)
        torch.nn.init.constant_(layer.bias, bias_const)
        return layer

    class Actor(nn.Module):
        def __init__(self, n_obs, n_act, mean, var):
            super().__init__()
            self.register_buffer("obs_mean", torch.tensor(mean))
            self.register_buffer("obs_var", torch.tensor(var))
            self.actor_mean = nn.Sequential(
                layer_init(nn.Linear(n_obs, 64)), nn.Tanh(), layer_init(nn.Linear(64, 64)),
                nn.Tanh(), layer_init(nn.Linear(64, n_act), std=0.01))

        def forward(self, obs):
            x = torch.clamp((obs - self.obs_mean) / torch.sqrt(self.obs_var + 1e-8), -10, 10)
            return self.actor_mean(x)

    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    actor = Actor(18, 4, rng.normal(0, 0.5, 18).astype(F32),
                  rng.uniform(0.2, 3.0, 18).astype(F32)).eval()
    path = folder / "cleanrl.onnx"
    batch = torch.export.Dim("batch", min=1)
    torch.onnx.export(actor, (torch.zeros(4, 18),), str(path), input_names=["obs"],
                      output_names=["action"], dynamic_shapes=({0: batch},), opset_version=18)
    return path, None


def sklearn_mlp(folder: Path) -> tuple[Path, None]:
    """scikit-learn MLPRegressor (12 -> 32 -> 16 -> 1, tanh) converted by skl2onnx. (With
    several targets skl2onnx 1.20 ends the graph in Reshape(y, [-1, 1]), which moves the
    targets into the batch; export c refuses that graph.)"""
    from skl2onnx import convert_sklearn
    from skl2onnx.common.data_types import FloatTensorType
    from sklearn.neural_network import MLPRegressor
    rng = np.random.default_rng(0)
    x = rng.normal(0, 1, (400, 12)).astype(F32)
    y = np.sin(x[:, 0]) + x[:, 1] * x[:, 2]
    reg = MLPRegressor(hidden_layer_sizes=(32, 16), activation="tanh", max_iter=50,
                       random_state=0).fit(x, y)
    onx = convert_sklearn(reg, initial_types=[("X", FloatTensorType([None, 12]))],
                          target_opset=15)
    path = folder / "sklearn_mlp.onnx"
    path.write_bytes(onx.SerializeToString())
    return path, None


PX4_CONTRACT = """\
# A 15-input actor in the observation layout of PX4's neural controller (mc_nn_control):
# position error, orientation as two rotation-matrix columns, velocity, body rates.
failsafe = [0.0, 0.0, 0.0, 0.0]   # top-level keys come before the first table

[[input]]
name = "pos_error"
size = 3
unit = "m"
frame = "world NED"
meaning = "setpoint minus vehicle position"

[[input]]
name = "rotation_6d"
size = 6
unit = "1"
frame = "body FRD -> world NED"
meaning = "first two columns of the rotation matrix"

[[input]]
name = "lin_vel"
size = 3
unit = "m/s"
frame = "world NED"

[[input]]
name = "ang_vel"
size = 3
unit = "rad/s"
frame = "body FRD"

[[output]]
name = "motor"
size = 4
unit = "1"
frame = "motors 0..3"
meaning = "normalised thrust command"

[output_mapping]
kind = "affine"      # network output in [-1, 1] -> motor command in [0, 1]
target = "unit"
scale = 0.5
offset = 0.5
"""


def px4_neural(folder: Path) -> tuple[Path, Path]:
    """15-64-64-4 ELU actor with a tanh output (Aerial Gym's rl-games style), plain
    torch.onnx.export (dynamo, fixed batch 1), and the contract file that declares it."""
    import torch
    from torch import nn
    torch.manual_seed(1)
    actor = nn.Sequential(nn.Linear(15, 64), nn.ELU(), nn.Linear(64, 64), nn.ELU(),
                          nn.Linear(64, 4), nn.Tanh()).eval()
    path = folder / "px4_neural.onnx"
    torch.onnx.export(actor, (torch.zeros(1, 15),), str(path), input_names=["obs"],
                      output_names=["motors"], opset_version=18)
    contract = folder / "px4_neural.toml"
    contract.write_text(PX4_CONTRACT)
    return path, contract


CLIENTS = {"sb3_ppo": sb3_ppo, "sb3_sac": sb3_sac, "cleanrl": cleanrl, "sklearn_mlp": sklearn_mlp,
           "px4_neural": px4_neural}
