"""Every evaluation of thesis chapter 5 (plus robustness) on one controller.

`evaluate(controller)` returns (metrics dict for evals.json, traces for traces.npz). The same set
runs on the learned controllers and on the classical baseline, so every table can hold both.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from typing import Callable

import numpy as np

from quadpilot.base.schema import Doc
from quadpilot.sim.flight import PerVehicle, fly, fly_batch
from quadpilot.sim.metrics import RANDOM_SEED, RANDOM_STARTS, flight_metrics, random_start_success
from quadpilot.sim.scenarios import CHAPTER5_FLIGHTS, flight_key, scenario_task
from quadpilot.sim.vec_env import TaskConfig
from quadpilot.sim.vehicle import DomainRandomization, VehicleParams

FLIGHTS = CHAPTER5_FLIGHTS
"""(scenario, speed) flown deterministically; the hover is also flown with the stochastic policy."""

PERTURBED_VEHICLES, PERTURBED_SEED = 100, 777
"""Robustness: this many vehicles drawn from `DomainRandomization()` (fixed seeds: the same
perturbed fleet for every controller)."""

PERTURBED_HOVERS = 10
"""Hover flights on perturbed vehicles for the steady-state error under perturbation."""


@dataclass
class Candidate:
    """A controller under evaluation: what the engine flies, the observation layout it reads,
    and (for a learned policy) a maker of its stochastic version."""

    controller: object
    observation: str = "base"
    stochastic_factory: Callable[[int], object] | None = None

    @classmethod
    def from_checkpoint(cls, ckpt: dict) -> "Candidate":
        from quadpilot.train.controllers import StochasticController, TorchPolicy
        return cls(TorchPolicy.from_checkpoint(ckpt), ckpt.get("observation", "base"),
                   lambda seed: StochasticController(ckpt, seed))

    @classmethod
    def baseline(cls, airframe=None) -> "Candidate":
        from quadpilot.sim.baseline import CascadedPID
        return cls(PerVehicle(lambda k: CascadedPID(airframe=airframe)))


def evaluate(ctrl: Candidate, airframe=None) -> tuple[dict, dict]:
    """Every evaluation on the airframe (None: ardrone2)."""
    flights, traces = {}, {}
    v = VehicleParams() if airframe is None else VehicleParams(airframe=airframe)

    def record(key, trace):
        flights[key] = flight_metrics(trace)
        traces[f"{key}/position"], traces[f"{key}/target"], traces[f"{key}/pwm"] = \
            trace.position, trace.target, trace.pwm

    layout = ctrl.observation
    for scenario, speed in FLIGHTS:
        record(
            flight_key(scenario, speed),
            fly(ctrl.controller, scenario_task(scenario, speed, observation=layout, vehicle=v)),
        )
    if ctrl.stochastic_factory is not None:
        record(flight_key("hover", 0.2, True),
               fly(ctrl.stochastic_factory(0),
                   scenario_task("hover", observation=layout, vehicle=v)))

    nominal = random_start_success(ctrl.controller, RANDOM_STARTS, RANDOM_SEED,
                                   TaskConfig(random_start=True, observation=layout, vehicle=v))
    perturbed_task = TaskConfig(random_start=True, observation=layout,
                                domain_rand=DomainRandomization(), vehicle=v)
    perturbed = random_start_success(
        ctrl.controller, PERTURBED_VEHICLES, PERTURBED_SEED, perturbed_task
    )
    hover_dr = scenario_task("hover", observation=layout, domain_rand=DomainRandomization(),
                             vehicle=v)
    hovers = fly_batch(
        ctrl.controller, hover_dr, [PERTURBED_SEED + k for k in range(PERTURBED_HOVERS)]
    )
    ss = [flight_metrics(t)["ss_abs_error_m"] for t in hovers]
    robustness = {
        "nominal": {
            "success_rate": nominal,
            "ss_abs_error_m": flights[flight_key("hover", 0.2)]["ss_abs_error_m"],
        },
        "perturbed": {
            "success_rate": perturbed, "ss_abs_error_m": np.mean(ss, axis=0).tolist(),
            "n_vehicles": PERTURBED_VEHICLES, "n_hovers": PERTURBED_HOVERS
        },
    }
    return {"flights": flights, "random_start_success": nominal, "robustness": robustness}, traces


METRIC_SIZES = {"steps": None, "terminated": None, "ss_error_m": 3, "ss_abs_error_m": 3,
                "rms_error_m": 1, "max_dist_m": 1, "pwm_mean": 4, "pwm_std": 4, "pwm_min": 4,
                "pwm_max": 4}
"""The keys of one flight's metrics that readers use, and how many numbers each holds."""


def check_evals(doc: Doc, policy: bool) -> dict:
    """evals.json's structure as the report reads it (a SchemaError naming the key if not)."""
    doc.table()
    for key in ("run", "reward", "variant"):
        doc[key].text()
    doc["seed"].integer()
    doc["random_start_success"].number(0)
    flights = doc["flights"]
    keys = [flight_key(s, v) for s, v in FLIGHTS]
    keys += [flight_key("hover", 0.2, True)] if policy else []
    for key in keys:
        flight = flights[key]
        flight["steps"].integer(0)
        flight["terminated"].flag()
        for name, size in METRIC_SIZES.items():
            if size == 1:
                flight[name].number()
            elif size:
                flight[name].numbers(size)
    for condition in ("nominal", "perturbed"):
        doc["robustness"][condition]["success_rate"].number(0)
        doc["robustness"][condition]["ss_abs_error_m"].numbers(3)
    if policy:
        doc["observation"].text()
        doc["contract_hash"].text()
        deploy = doc.get("deploy", {})
        if deploy.get("export", {}).get("ok", False).flag():
            for key in ("hover_0.2", "square_0.2"):
                sitl = deploy["sitl"].get(key, {})
                if sitl.has("steps"):
                    sitl["steps"].integer(0)
                    sitl["bit_exact_steps"].integer(0)
        deploy.get("footprint", {}).table()
    return doc.value


def traces_bytes(traces: dict) -> bytes:
    buf = io.BytesIO()
    np.savez_compressed(buf, **traces)
    return buf.getvalue()


def load_traces(path) -> dict:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}
