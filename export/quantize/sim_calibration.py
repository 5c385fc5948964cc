"""`--calibrate-from-sim N`: calibration observations from chapter-5 flights of the policy
itself (the float reference of the ONNX file), flown by the project's flight engine.

The flights go round the chapter-5 scenarios (hover, step, recovery90, line/square/sine at
both speeds) until N observations are recorded; the recorded rows are then split into
calibration and held-out rows like a calibration file.
"""

from __future__ import annotations

import numpy as np

from quadpilot.export.onnx_graph import Program
from quadpilot.export.quantize.partition import QuantizeError
from quadpilot.export.reference import execute
from quadpilot.sim.contract import LAYOUTS, obs_dim
from quadpilot.train.evaluate import fly, scenario_task

CHAPTER5_FLIGHTS = (("hover", 0.2), ("step", 0.2), ("recovery90", 0.2),
                    *((s, v) for s in ("line", "square", "sine") for v in (0.2, 1.5)))
"""The thesis's chapter-5 flights (quadpilot.evals.FLIGHTS; sim.scenarios after issue 11)."""


class _Recorder:
    """The float policy as a controller, keeping every observation it is given."""

    def __init__(self, program: Program):
        self.program = program
        self.rows: list[np.ndarray] = []

    def reset(self) -> None:
        pass

    def __call__(self, obs) -> np.ndarray:
        obs = np.asarray(obs, np.float32).reshape(1, -1)
        self.rows.append(obs[0].copy())
        return execute(self.program, obs)[1][0]


def observations_from_sim(program: Program, n: int) -> np.ndarray:
    """float32 (n, obs_dim): the first n observations of the chapter-5 flights, in turn."""
    if n < 2:
        raise QuantizeError(f"--calibrate-from-sim needs at least 2 steps, got {n}")
    layout = next(name for name in LAYOUTS if obs_dim(name) == program.size(program.input))
    recorder = _Recorder(program)
    flight = 0
    while len(recorder.rows) < n:
        scenario, speed = CHAPTER5_FLIGHTS[flight % len(CHAPTER5_FLIGHTS)]
        fly(recorder, scenario_task(scenario, speed, observation=layout), seed=flight)
        flight += 1
    return np.array(recorder.rows[:n], dtype=np.float32)
