"""Recorded flight states: the classical baseline and the shipped policy flying chapter 5.

The "recorded observations" of the export parity tests and of `make -C c_runtime cross`, next
to uniform random and edge-case inputs: what a deployed policy really sees, from the flight
engine. Deterministic for a given (n, seed).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from quadpilot.sim.flight import FlightTrace, PerVehicle, fly, fly_batch
from quadpilot.sim.metrics import random_start_seeds
from quadpilot.sim.scenarios import CHAPTER5_FLIGHTS, scenario_task
from quadpilot.sim.contract import OBS_DIM
from quadpilot.sim.vec_env import TaskConfig


def recording_controllers() -> dict:
    """Name -> controller of the flights recorded: the baseline and the shipped policy."""
    from quadpilot.base.resources import shipped_policy
    from quadpilot.sim.baseline import CascadedPID
    from quadpilot.train.checkpoint import load_checkpoint
    from quadpilot.train.controllers import TorchPolicy
    return {"baseline": PerVehicle(lambda k: CascadedPID()),
            "shipped_policy": TorchPolicy.from_checkpoint(load_checkpoint(shipped_policy()))}


@lru_cache(maxsize=2)
def chapter5_flights() -> dict[tuple[str, str, float], FlightTrace]:
    """(controller, scenario, speed) -> trace, every chapter-5 flight of each recording
    controller, each in its own observation layout."""
    return {
        (name, scenario, speed): fly(
            ctrl, scenario_task(scenario, speed, observation=_layout(ctrl))
        )
        for name, ctrl in recording_controllers().items()
        for scenario, speed in CHAPTER5_FLIGHTS
    }


def _layout(ctrl) -> str:
    return getattr(ctrl, "observation", "base")


@lru_cache(maxsize=4)
def recorded_observations(n: int = 10_000, seed: int = 0) -> np.ndarray:
    """float32 (n, 18): the base observations (the thesis's 18, which every layout starts with)
    of the chapter-5 flights first, then of random-start flights (episodes seeded seed,
    seed + 1, ...) of the same controllers until n rows."""
    rows = [t.obs[:, :OBS_DIM] for t in chapter5_flights().values()]
    have, k = sum(len(r) for r in rows), 0
    controllers = list(recording_controllers().values())
    while have < n:
        batch = max(1, (n - have) // 250 + 1)
        ctrl = controllers[k % len(controllers)]
        for trace in fly_batch(ctrl, TaskConfig(random_start=True, observation=_layout(ctrl)),
                               random_start_seeds(batch, seed + 1000 * k)):
            rows.append(trace.obs[:, :OBS_DIM])
            have += len(trace.obs)
        k += 1
    out = np.concatenate(rows)[:n].astype(np.float32)
    out.setflags(write=False)
    return out
