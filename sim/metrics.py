"""What a flight is worth: the eval command's metrics and the one definition of random-start
success, both read off the flight engine's traces."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from quadpilot.sim.flight import FlightTrace, fly_batch
from quadpilot.sim.vec_env import TaskConfig

STEADY_STATE_S = 5.0
"""Steady-state error is averaged over the last 5 s of the flight (thesis sec. 5.1)."""

RANDOM_STARTS, RANDOM_SEED = 100, 12345
"""The random-start evaluation: 100 thesis starts, seeds 12345 to 12444."""


def flight_metrics(trace: FlightTrace) -> dict:
    """The eval command's JSON keys for one flight."""
    err = trace.target[1:] - trace.position[1:]  # after each control step
    dist = np.linalg.norm(err, axis=1)
    tail = err[-int(STEADY_STATE_S * trace.control_hz):]
    pwm = trace.pwm
    return {
        "steps": int(trace.steps),
        "terminated": bool(trace.terminated),
        "nonfinite_step": trace.nonfinite_step,
        "ss_error_m": tail.mean(axis=0).tolist(),
        "ss_abs_error_m": np.abs(tail).mean(axis=0).tolist(),
        "rms_error_m": float(np.sqrt((dist**2).mean())),
        "max_dist_m": float(dist.max()),
        "pwm_mean": pwm.mean(axis=0).tolist(),
        "pwm_std": pwm.std(axis=0).tolist(),
        "pwm_min": pwm.min(axis=0).tolist(),
        "pwm_max": pwm.max(axis=0).tolist(),
    }


def succeeded(trace: FlightTrace, task: TaskConfig) -> bool:
    """Flew the whole episode (all max_steps) without leaving the sphere, touching the ground
    or meeting a non-finite observation or command."""
    return trace.steps == task.max_steps and not trace.terminated


def success_rate(traces: Sequence[FlightTrace], task: TaskConfig) -> float:
    return float(np.mean([succeeded(t, task) for t in traces]))


def random_start_seeds(n: int = RANDOM_STARTS, seed: int = RANDOM_SEED) -> list[int]:
    """Episode k of a random-start evaluation starts from the stream seeded seed + k."""
    return [seed + k for k in range(n)]


def random_start_success(controller, n: int = RANDOM_STARTS, seed: int = RANDOM_SEED,
                         task: TaskConfig | None = None) -> float:
    """Random-start success: the fraction of the `n` episodes seeded seed, seed + 1, ... (thesis
    starts around the target, or `task`'s) that `succeeded`. A batch controller flies them in
    one world, any other controller one by one: the same episodes, so the same figure."""
    task = task or TaskConfig(random_start=True)
    return success_rate(fly_batch(controller, task, random_start_seeds(n, seed)), task)
