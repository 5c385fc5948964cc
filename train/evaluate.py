"""Fly a controller through a scenario and measure it (used by eval, SITL and the report).

A controller is any object with `reset()` and `__call__(obs) -> pwm`, obs float32 (18,) in
contract order, pwm float32 (4,) in percent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.vec_env import TaskConfig, VecQuadEnv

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
