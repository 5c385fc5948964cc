"""The Python API of the README's "Use from Python": Gymnasium ids on `import quadpilot`,
`quadpilot.load_policy`, the two examples, rendering and refused actions."""

from __future__ import annotations

import runpy
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import quadpilot

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_import_quadpilot_registers_the_envs_and_imports_nothing_heavy():
    code = ("import sys, gymnasium as gym, quadpilot\n"
            "print([i in gym.registry for i in quadpilot.ENV_IDS],"
            " [m for m in ('torch', 'pybullet', 'onnx', 'matplotlib') if m in sys.modules])")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.stdout.strip() == "[True, True] []", res.stderr


def test_load_policy_gives_pwm_percent_and_as_action_the_envs_units():
    policy = quadpilot.load_policy()
    assert "percent" in type(policy).__doc__ and "[0, 1]" in type(policy.as_action()).__doc__
    obs = np.random.default_rng(0).normal(0, 0.3, (8, policy.obs_dim)).astype(np.float32)
    pwm, action = policy(obs), policy.as_action()(obs)
    assert pwm.shape == (8, 4) and pwm.dtype == np.float32 and policy(obs[0]).shape == (4,)
    assert pwm.max() > 1.0  # percent, not [0, 1]
    np.testing.assert_allclose(action, np.clip(pwm / 100, 0, 1), rtol=1e-6)
    with pytest.raises(ValueError, match="obs: expected shape"):
        policy(obs[:, :5])


def test_fly_the_shipped_policy_example(capsys):
    runpy.run_path(str(EXAMPLES / "fly_shipped_policy.py"), run_name="__main__")
    assert capsys.readouterr().out.startswith("250 steps, crashed: False")


def test_sb3_example_trains_on_hover(capsys, monkeypatch, tmp_path):
    pytest.importorskip("stable_baselines3")
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path))  # not a new folder in the system's temp dir
    monkeypatch.setattr(sys, "argv", ["sb3_hover.py", "128"])
    runpy.run_path(str(EXAMPLES / "sb3_hover.py"), run_name="__main__")
    assert capsys.readouterr().out.startswith("trained 128 steps")


def test_rgb_array_renders_pybullet_frames_that_follow_the_vehicle():
    env = gym.make("quadpilot/Hover-v0", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (240, 320, 3) and first.dtype == np.uint8 and first.std() > 10
    for _ in range(10):
        env.step(np.array([0.56, 0.5, 0.5, 0.56], np.float32))  # climbs and turns
    assert np.abs(env.render().astype(int) - first).mean() > 1
    env.close()


def test_other_render_modes_are_refused_and_none_renders_nothing():
    with pytest.raises(gym.error.Error, match="render_mode='ansi'"):
        gym.make("quadpilot/Hover-v0", render_mode="ansi")
    env = gym.make("quadpilot/Hover-v0")
    env.reset(seed=0)
    assert env.render() is None


@pytest.mark.parametrize("bad", [[np.nan, 0.5, 0.5, 0.5], [0.5, np.inf, 0.5, 0.5]])
def test_non_finite_action_is_an_error_naming_it(bad):
    env = gym.make("quadpilot/Hover-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action \[.*(nan|inf).*\] is not finite"):
        env.step(np.array(bad, np.float32))
    with pytest.raises(ValueError, match="expected shape"):
        env.step(np.zeros(3, np.float32))
