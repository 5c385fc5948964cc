"""Issue 19 case 2: non-finite is failure. A controller of any kind (single, batch, state)
that answers NaN or Inf ends its episode as a crash, counted as a failure by every metric,
flies motors off meanwhile (no NaN reaches PyBullet), leaves the other vehicles of a batch
untouched, and the JSON written of it is strict."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quadpilot.base.json_doc import json_text
from quadpilot.sim.flight import fly, fly_batch
from quadpilot.sim.metrics import flight_metrics, success_rate, succeeded
from quadpilot.sim.vec_env import TaskConfig, flown_pwm
from quadpilot.sim.vehicle import QuadrotorWorld

HOVER = np.float32([49.3] * 4)
BAD_AT = 3
TASK = TaskConfig(random_start=True, max_steps=40)


class GoesBad:
    """A `Controller`: hover thrust, then `bad` from step BAD_AT on."""

    def __init__(self, bad):
        self.bad, self.k = np.float32(bad), 0

    def reset(self):
        self.k = 0

    def __call__(self, obs):
        self.k += 1
        return HOVER if self.k <= BAD_AT else np.full(4, self.bad, np.float32)


class BatchGoesBad:
    """A `BatchController`: vehicle 1 turns bad at step BAD_AT, vehicle 0 stays good."""

    def reset(self, n):
        self.k = 0

    def batch(self, obs):
        pwm = np.tile(HOVER, (len(obs), 1))
        if self.k >= BAD_AT:
            pwm[1, 2] = np.nan
        self.k += 1
        return pwm


class StateGoesBad(GoesBad):
    """A `StateController` answering from the state (the firmware's kind)."""

    def __call__(self, obs):  # not an observation controller
        raise AssertionError("flown from the state")

    def from_state(self, state):
        return GoesBad.__call__(self, None)


def assert_crash(trace):
    assert trace.terminated and trace.nonfinite_step == BAD_AT
    assert trace.steps == BAD_AT + 1 and not succeeded(trace, TASK)
    assert np.all(np.isfinite(trace.pwm)) and np.all(trace.pwm[BAD_AT] == 0)
    metrics = flight_metrics(trace)
    assert metrics["terminated"] is True
    json.loads(json_text(metrics), parse_constant=lambda c: pytest.fail(f"bare {c}"))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_case2_nonfinite_controller_crashes(bad):
    assert_crash(fly(GoesBad(bad), TASK, seed=1))
    assert_crash(fly(StateGoesBad(bad), TASK, seed=1))
    assert success_rate(fly_batch(GoesBad(bad), TASK, [1, 2]), TASK) == 0.0


def test_case2_nonfinite_batch_vehicle_crashes_alone():
    traces = fly_batch(BatchGoesBad(), TASK, [1, 2])
    assert_crash(traces[1])
    alone = fly(GoesBad(HOVER[0]), TASK, seed=1)
    assert traces[0].nonfinite_step is None
    np.testing.assert_allclose(traces[0].position, alone.position, atol=1e-9)   # as any batch
    assert np.array_equal(traces[0].pwm, alone.pwm)


def test_case2_nonfinite_through_termination_still_fails():
    trace = fly(GoesBad(np.nan), TASK, seed=1, through_termination=True)
    assert trace.terminated_step == BAD_AT and trace.steps == TASK.max_steps
    assert not succeeded(trace, TASK) and np.all(np.isfinite(trace.pwm))


def test_case2_nan_never_reaches_pybullet():
    pwm, finite = flown_pwm(np.array([[1, 2, 3, 4], [1, np.nan, 3, 4]], np.float32))
    assert finite.tolist() == [True, False] and pwm[1].tolist() == [0, 0, 0, 0]
    world = QuadrotorWorld(1)
    try:
        with pytest.raises(ValueError, match="non-finite PWM never reaches the physics"):
            world.step(np.array([[np.nan, 50, 50, 50]]))
    finally:
        world.close()


def test_case2_strict_json_writer():
    text = json_text({"a": float("nan"), "b": [np.float32(np.inf), np.int64(3)],
                      "c": np.array([1.5, -np.inf])})
    assert json.loads(text) == {"a": None, "b": [None, 3], "c": [1.5, None]}
