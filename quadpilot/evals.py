"""Every evaluation of thesis chapter 5 (plus robustness) on one controller.

`evaluate(controller)` returns (metrics dict for evals.json, traces for traces.npz). The same set
runs on the learned controllers and on the classical baseline, so every table can hold both.
"""

from __future__ import annotations

import io

import numpy as np

from quadpilot.sim.vec_env import TaskConfig
from quadpilot.sim.vehicle import DomainRandomization
from quadpilot.train.evaluate import BatchController, fly, flight_metrics, random_start_success, scenario_task

SPEEDS_M_S = (0.2, 1.5)
"""The thesis's two target speeds V1 and V2 (sec. 5.2)."""

FLIGHTS = (("hover", 0.2), ("step", 0.2), ("recovery90", 0.2),
           *((s, v) for s in ("line", "square", "sine") for v in SPEEDS_M_S))
"""(scenario, speed) flown deterministically; the hover is also flown with the stochastic policy."""

RANDOM_STARTS, RANDOM_SEED = 100, 12345
"""Success rate over the thesis's random starts (the hover criterion's set)."""

PERTURBED_VEHICLES, PERTURBED_SEED = 100, 777
"""Robustness: this many vehicles drawn from `DomainRandomization()` (fixed seed: the same
perturbed fleet for every controller)."""

PERTURBED_HOVERS = 10
"""Hover flights on perturbed vehicles for the steady-state error under perturbation."""


def flight_key(scenario: str, speed: float, stochastic: bool = False) -> str:
    return f"{scenario}_{speed:g}" + ("_stochastic" if stochastic else "")


class Controller:
    """What the evaluations need: a deterministic batch policy, optionally a stochastic single
    controller, and the observation layout it reads."""

    def __init__(self, batch, observation: str = "base", stochastic_factory=None):
        self.batch = batch
        self.observation = observation
        self.stochastic_factory = stochastic_factory

    @classmethod
    def from_checkpoint(cls, ckpt: dict) -> "Controller":
        from quadpilot.train.controllers import StochasticController, batch_policy
        return cls(batch_policy(ckpt), ckpt.get("observation", "base"),
                   lambda seed: StochasticController(ckpt, seed))

    @classmethod
    def baseline(cls) -> "Controller":
        from quadpilot.sim.baseline import CascadedPID
        pids: dict[int, list] = {}

        def batch(obs):  # one PID state per vehicle of the batch, kept across calls
            obs = np.asarray(obs)
            ctrls = pids.setdefault(len(obs), [CascadedPID() for _ in obs])
            return np.stack([c(o) for c, o in zip(ctrls, obs)]).astype(np.float32)

        def reset_batch():
            pids.clear()
        ctrl = cls(batch)
        ctrl.reset_batch = reset_batch
        return ctrl

    def reset_batch(self) -> None:
        """Forget per-vehicle state before a new batch of episodes (the PID integrators)."""


def _single(ctrl: Controller):
    single = BatchController(ctrl.batch)
    single.reset = ctrl.reset_batch
    return single


def evaluate(ctrl: Controller) -> tuple[dict, dict]:
    flights, traces = {}, {}

    def record(key, trace):
        flights[key] = flight_metrics(trace)
        traces[f"{key}/position"], traces[f"{key}/target"], traces[f"{key}/pwm"] = \
            trace.position, trace.target, trace.pwm

    for scenario, speed in FLIGHTS:
        record(flight_key(scenario, speed), fly(_single(ctrl), scenario_task(scenario, speed, observation=ctrl.observation)))
    if ctrl.stochastic_factory is not None:
        record(flight_key("hover", 0.2, True),
               fly(ctrl.stochastic_factory(0), scenario_task("hover", observation=ctrl.observation)))

    ctrl.reset_batch()
    nominal = random_start_success(ctrl.batch, RANDOM_STARTS, RANDOM_SEED,
                                   TaskConfig(random_start=True, observation=ctrl.observation))
    ctrl.reset_batch()
    perturbed_task = TaskConfig(random_start=True, observation=ctrl.observation, domain_rand=DomainRandomization())
    perturbed = random_start_success(ctrl.batch, PERTURBED_VEHICLES, PERTURBED_SEED, perturbed_task)
    hover_dr = scenario_task("hover", observation=ctrl.observation, domain_rand=DomainRandomization())
    ss = [flight_metrics(fly(_single(ctrl), hover_dr, seed=PERTURBED_SEED + k))["ss_abs_error_m"]
          for k in range(PERTURBED_HOVERS)]
    robustness = {
        "nominal": {"success_rate": nominal, "ss_abs_error_m": flights[flight_key("hover", 0.2)]["ss_abs_error_m"]},
        "perturbed": {"success_rate": perturbed, "ss_abs_error_m": np.mean(ss, axis=0).tolist(),
                      "n_vehicles": PERTURBED_VEHICLES, "n_hovers": PERTURBED_HOVERS},
    }
    return {"flights": flights, "random_start_success": nominal, "robustness": robustness}, traces


def traces_bytes(traces: dict) -> bytes:
    buf = io.BytesIO()
    np.savez_compressed(buf, **traces)
    return buf.getvalue()


def load_traces(path) -> dict:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}
