"""`--calibrate-from-sim N`: calibration observations from chapter-5 flights of the policy
itself (the float reference of the ONNX file), flown by the flight engine.

The flights go round the chapter-5 scenarios (hover, step, recovery90, line/square/sine at
both speeds) until N observations are recorded (FlightTrace.obs, what the policy was given);
the rows are then split into calibration and held-out rows like a calibration file.
"""

from __future__ import annotations

import numpy as np

from quadpilot.export.quantize.partition import QuantizeError
from quadpilot.export.reference import ReferencePolicy
from quadpilot.sim.contract import LAYOUTS, obs_dim
from quadpilot.sim.flight import fly
from quadpilot.sim.scenarios import CHAPTER5_FLIGHTS, scenario_task


def observations_from_sim(onnx_path, n: int) -> np.ndarray:
    """float32 (n, obs_dim): the first n observations of the chapter-5 flights, in turn, of
    the float reference of onnx_path."""
    if n < 2:
        raise QuantizeError(f"--calibrate-from-sim needs at least 2 steps, got {n}")
    controller = ReferencePolicy(onnx_path)
    program = controller.program
    n_in = program.size(program.input)
    layout = next((name for name in LAYOUTS if obs_dim(name) == n_in), None)
    if layout is None or program.contract.source != "quadpilot metadata":
        raise QuantizeError(f"--calibrate-from-sim flies quadpilot's own policies; "
                            f"{onnx_path} ({n_in} inputs, contract {program.contract.source}) "
                            "needs --calibration OBS.npy")
    rows, flight = [], 0
    while sum(len(r) for r in rows) < n:
        scenario, speed = CHAPTER5_FLIGHTS[flight % len(CHAPTER5_FLIGHTS)]
        rows.append(fly(controller, scenario_task(scenario, speed, observation=layout),
                        seed=flight).obs)
        flight += 1
    return np.concatenate(rows).astype(np.float32)[:n]
