"""Fly the shipped policy in quadpilot/Hover-v0 for one episode and print how it ended."""

import gymnasium as gym

import quadpilot

policy = quadpilot.load_policy()  # obs -> motor PWM in percent (what the C firmware outputs)
act = policy.as_action()          # obs -> action in [0, 1] (what the env takes)
env = gym.make("quadpilot/Hover-v0", observation=policy.observation)  # its layout: integral
obs, _ = env.reset(seed=1)
steps, done = 0, False
while not done:
    obs, reward, terminated, truncated, info = env.step(act(obs))
    steps, done = steps + 1, terminated or truncated
print(f"{steps} steps, crashed: {terminated}, final distance {info['distance_m']:.3f} m")
env.close()
