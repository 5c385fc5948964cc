"""Fly a controller through a scenario and measure it (used by eval, SITL and the report).

A controller is any object with `reset()` and `__call__(obs) -> pwm`, obs float32 (18,) in
contract order, pwm float32 (4,) in percent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadpilot.sim.vec_env import TaskConfig, VecQuadEnv

SCENARIOS = ("hover", "step", "recovery90", "line", "square", "sine")
STEADY_STATE_S = 5.0
"""Steady-state error is averaged over the last 5 s of the flight (thesis sec. 5.1)."""


def scenario_task(scenario: str, speed: float = 0.2, reward: str = "rp", **task_kwargs) -> TaskConfig:
    if scenario not in SCENARIOS:
        raise ValueError(f"scenario must be one of {list(SCENARIOS)}, got {scenario!r}")
    trajectory = "fixed" if scenario == "hover" else scenario
    task = TaskConfig(reward=reward, trajectory=trajectory, speed=speed, random_start=False, **task_kwargs)
    task.validate()
    return task


@dataclass
class FlightTrace:
    position: np.ndarray  # (T+1, 3) world ENU, m, from the start state on
    target: np.ndarray  # (T+1, 3)
    pwm: np.ndarray  # (T, 4) percent
    terminated: bool
    control_hz: int

    @property
    def steps(self) -> int:
        return len(self.pwm)


def fly(controller, task: TaskConfig, seed: int = 0, env: VecQuadEnv | None = None) -> FlightTrace:
    """One episode of `controller` on `task` (until termination or truncation)."""
    own = env is None
    env = env or VecQuadEnv(1, task, seed=seed, autoreset=False)
    try:
        obs = env.reset(seed=seed)
        controller.reset()
        pos, tgt, pwms = [env.world.position[0].copy()], [env.target[0].copy()], []
        terminated = False
        for _ in range(task.max_steps):
            pwm = np.asarray(controller(obs[0]), dtype=np.float32).reshape(4)
            obs, _, term, trunc, _ = env.step_pwm(pwm[None, :])
            pwms.append(pwm)
            pos.append(env.world.position[0].copy())
            tgt.append(env.target[0].copy())
            if term[0] or trunc[0]:
                terminated = bool(term[0])
                break
        return FlightTrace(np.array(pos), np.array(tgt), np.array(pwms), terminated, task.control_hz)
    finally:
        if own:
            env.close()


def flight_metrics(trace: FlightTrace) -> dict:
    """The eval command's JSON keys for one flight."""
    err = trace.target[1:] - trace.position[1:]  # after each control step
    dist = np.linalg.norm(err, axis=1)
    tail = err[-int(STEADY_STATE_S * trace.control_hz):]
    pwm = trace.pwm
    return {
        "steps": int(trace.steps),
        "terminated": bool(trace.terminated),
        "ss_error_m": tail.mean(axis=0).tolist(),
        "ss_abs_error_m": np.abs(tail).mean(axis=0).tolist(),
        "rms_error_m": float(np.sqrt((dist**2).mean())),
        "max_dist_m": float(dist.max()),
        "pwm_mean": pwm.mean(axis=0).tolist(),
        "pwm_std": pwm.std(axis=0).tolist(),
        "pwm_min": pwm.min(axis=0).tolist(),
        "pwm_max": pwm.max(axis=0).tolist(),
    }


def random_start_success(policy_batch, n: int = 100, seed: int = 12345, task: TaskConfig | None = None) -> float:
    """Fraction of `n` thesis starts that stay inside the sphere and off the ground for the
    whole episode. `policy_batch(obs (n, 18)) -> pwm (n, 4)`; all vehicles fly in one world."""
    task = task or TaskConfig(random_start=True)
    env = VecQuadEnv(n, task, seed=seed, autoreset=False)
    try:
        obs = env.reset(seed=seed)
        alive = np.ones(n, bool)
        for _ in range(task.max_steps):
            obs, _, term, _, _ = env.step_pwm(np.asarray(policy_batch(obs), dtype=np.float32))
            alive &= ~term
        return float(alive.mean())
    finally:
        env.close()


class BatchController:
    """Adapts a batch policy (obs (N, 18) -> pwm (N, 4)) to the single-vehicle controller API."""

    def __init__(self, policy_batch):
        self.policy_batch = policy_batch

    def reset(self) -> None:
        pass

    def __call__(self, obs):
        return np.asarray(self.policy_batch(np.asarray(obs, np.float32)[None, :]))[0]


def hover_criterion(policy_batch, n: int = 100, seed: int = 12345, observation: str = "base") -> dict:
    """Issue 3's hover criterion: >= 95 % random-start success and <= 0.02 m mean absolute
    steady-state error on every axis with target and start at (0, 0, 1.7)."""
    success = random_start_success(policy_batch, n, seed, TaskConfig(random_start=True, observation=observation))
    m = flight_metrics(fly(BatchController(policy_batch), scenario_task("hover", observation=observation)))
    ss = m["ss_abs_error_m"]
    return {"success_rate": success, "ss_abs_error_m": ss, "hover_steps": m["steps"],
            "met": bool(success >= 0.95 and max(ss) <= 0.02 and m["steps"] == 250)}
