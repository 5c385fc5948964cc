"""The hover criterion that says a training run has learnt to hover (issue 3)."""

from __future__ import annotations

from quadpilot.sim.flight import fly
from quadpilot.sim.metrics import flight_metrics, random_start_success
from quadpilot.sim.scenarios import scenario_task
from quadpilot.sim.airframe import Airframe
from quadpilot.sim.vec_env import TaskConfig
from quadpilot.sim.vehicle import VehicleParams

SUCCESS_MIN = 0.95
SS_ERROR_MAX_M = 0.02


def hover_criterion(controller, observation: str = "base",
                    airframe: Airframe | None = None) -> dict:
    """>= 95 % random-start success (`quadpilot.sim.metrics.random_start_success`) and <= 0.02 m
    mean absolute steady-state error on every axis, target and start at (0, 0, 1.7), on the
    airframe (default ardrone2)."""
    vehicle = VehicleParams() if airframe is None else VehicleParams(airframe=airframe)
    starts = TaskConfig(random_start=True, observation=observation, vehicle=vehicle)
    success = random_start_success(controller, task=starts)
    hover = scenario_task("hover", observation=observation, vehicle=vehicle)
    m = flight_metrics(fly(controller, hover))
    ss = m["ss_abs_error_m"]
    return {"success_rate": success, "ss_abs_error_m": ss, "hover_steps": m["steps"],
            "met": bool(success >= SUCCESS_MIN and m["steps"] == 250
                        and all(e <= SS_ERROR_MAX_M for e in ss))}   # a NaN error fails
