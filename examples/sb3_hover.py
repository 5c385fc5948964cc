"""Train Stable-Baselines3's PPO on quadpilot/Hover-v0 (pip install 'quadpilot[byop]').

Usage: python sb3_hover.py [TOTAL_STEPS]. The default budget shows the API, not a good
controller: quadpilot's own trainer (`quadpilot train`) reaches hover in about a minute.
"""

import sys

import gymnasium as gym
from stable_baselines3 import PPO

import quadpilot

gym.register_envs(quadpilot)  # importing quadpilot registers them; this says so to a linter
steps = int(sys.argv[1]) if len(sys.argv) > 1 else 50_000
env = gym.make("quadpilot/Hover-v0")
model = PPO("MlpPolicy", env, n_steps=min(2048, steps), batch_size=64, seed=0, verbose=0)
model.learn(total_timesteps=steps)
obs, _ = env.reset(seed=0)
action, _ = model.predict(obs, deterministic=True)
print(f"trained {model.num_timesteps} steps; first action {action.round(3).tolist()}")
