"""The scenarios of thesis chapter 5, as tasks for the flight engine."""

from __future__ import annotations

from quadpilot.sim.vec_env import TaskConfig

SCENARIOS = ("hover", "step", "recovery90", "line", "square", "sine")
SPEEDS_M_S = (0.2, 1.5)
"""The thesis's two target speeds V1 and V2 (sec. 5.2)."""

CHAPTER5_FLIGHTS = (("hover", 0.2), ("step", 0.2), ("recovery90", 0.2),
                    *((s, v) for s in ("line", "square", "sine") for v in SPEEDS_M_S))
"""(scenario, speed) of every chapter-5 flight from a fixed start (speed matters only for the
moving targets)."""


def scenario_task(scenario: str, speed: float = 0.2, reward: str = "rp", **task_kwargs) -> TaskConfig:
    """The task of a named scenario, flown from its fixed start."""
    if scenario not in SCENARIOS:
        raise ValueError(f"scenario must be one of {list(SCENARIOS)}, got {scenario!r}")
    trajectory = "fixed" if scenario == "hover" else scenario
    task = TaskConfig(reward=reward, trajectory=trajectory, speed=speed, random_start=False, **task_kwargs)
    task.validate()
    return task
