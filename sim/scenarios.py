"""The scenarios of thesis chapter 5, as tasks for the flight engine."""

from __future__ import annotations

from dataclasses import replace

from quadpilot.sim.airframe import Airframe
from quadpilot.sim.vec_env import TaskConfig
from quadpilot.sim.vehicle import DomainRandomization, VehicleParams

SCENARIOS = ("hover", "step", "recovery90", "line", "square", "sine")
SPEEDS_M_S = (0.2, 1.5)
"""The thesis's two target speeds V1 and V2 (sec. 5.2)."""

CHAPTER5_FLIGHTS = (("hover", 0.2), ("step", 0.2), ("recovery90", 0.2),
                    *((s, v) for s in ("line", "square", "sine") for v in SPEEDS_M_S))
"""(scenario, speed) of every chapter-5 flight from a fixed start (speed matters only for the
moving targets)."""


def flight_key(scenario: str, speed: float, stochastic: bool = False) -> str:
    """A flight's key in every results JSON: the scenario, with its speed where the speed
    matters (a fixed-start scenario: "hover_0.2", "sine_1.5"; not "random"), "_stochastic" for
    the sampled policy."""
    key = f"{scenario}_{speed:g}" if scenario in SCENARIOS else scenario
    return key + ("_stochastic" if stochastic else "")


def scenario_task(
    scenario: str, speed: float = 0.2, reward: str = "rp", **task_kwargs
) -> TaskConfig:
    """The task of a named scenario, flown from its fixed start."""
    if scenario not in SCENARIOS:
        raise ValueError(f"scenario must be one of {list(SCENARIOS)}, got {scenario!r}")
    trajectory = "fixed" if scenario == "hover" else scenario
    task = TaskConfig(
        reward=reward, trajectory=trajectory, speed=speed, random_start=False, **task_kwargs
    )
    task.validate()
    return task


# -- the comparison's robustness scenarios (issue 15) ------------------------------------------
STEADY_WIND_N = 0.2
STEADY_WIND = DomainRandomization(
    mass_scale=(1.0, 1.0), thrust_gain=(1.0, 1.0), motor_time_constant_s=(0.0, 0.0),
    noise_pos_m=(0.0, 0.0), noise_rot=(0.0, 0.0), noise_lin_vel_m_s=(0.0, 0.0),
    noise_ang_vel_rad_s=(0.0, 0.0), wind_n=(STEADY_WIND_N, STEADY_WIND_N))
"""The nominal vehicle in a steady 0.2 N horizontal wind whose heading each episode's seed draws
(so the figure is not that of one lucky direction)."""
WEAK_MOTOR = VehicleParams(motor_efficiency=(0.8, 1.0, 1.0, 1.0))
"""Motor 0 (front right) at 80 % of its thrust: a worn motor or a chipped propeller."""

EVAL_SCENARIOS = (*SCENARIOS, "random", "random_perturbed", "wind", "weak_motor")
DEFAULT_EPISODES = {"random": 100, "random_perturbed": 100, "wind": 8}
"""Episodes flown when the eval command is not told (every other scenario: 1)."""

COMPARISON = (*CHAPTER5_FLIGHTS, ("random", 0.2), ("random_perturbed", 0.2), ("wind", 0.2),
              ("weak_motor", 0.2))
"""What `quadpilot eval --compare` flies with `--scenario all`: every chapter-5 flight, random
starts on the nominal vehicle and on the `DomainRandomization()` fleet, wind and a weak motor."""


def eval_task(scenario: str, speed: float = 0.2, observation: str = "base",
              airframe: Airframe | None = None) -> TaskConfig:
    """The task of any eval-command scenario on an airframe (default ardrone2; the random ones
    draw a start per episode seed; wind and weak_motor hover at the target like `hover`)."""
    if scenario not in EVAL_SCENARIOS:
        raise ValueError(f"scenario must be one of {list(EVAL_SCENARIOS)}, got {scenario!r}")
    vehicle = VehicleParams() if airframe is None else VehicleParams(airframe=airframe)
    if scenario in ("random", "random_perturbed"):
        fleet = DomainRandomization() if scenario == "random_perturbed" else None
        return TaskConfig(random_start=True, observation=observation, domain_rand=fleet,
                          vehicle=vehicle)
    if scenario == "wind":
        return scenario_task("hover", speed, observation=observation, domain_rand=STEADY_WIND,
                             vehicle=vehicle)
    if scenario == "weak_motor":
        weak = replace(vehicle, motor_efficiency=WEAK_MOTOR.motor_efficiency)
        return scenario_task("hover", speed, observation=observation, vehicle=weak)
    return scenario_task(scenario, speed, observation=observation, vehicle=vehicle)
