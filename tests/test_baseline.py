"""The classical baseline controller flies on the policy's interface."""

import numpy as np

from quadpilot.sim.airframe import default_airframe
from quadpilot.sim.baseline import CascadedPID
from quadpilot.sim import constants as C
from quadpilot.sim.vec_env import TaskConfig
from quadpilot.sim.flight import fly
from quadpilot.sim.metrics import flight_metrics
from quadpilot.sim.scenarios import scenario_task


def test_thrust_to_pwm_inverts_the_thrust_curve():
    pwm = np.array([0.0, 20.0, 49.0, 100.0])
    pwm_for = default_airframe().pwm_for_thrust
    np.testing.assert_allclose(pwm_for(C.thrust_newtons(pwm)), pwm, atol=1e-9)


def test_baseline_holds_the_fixed_target_within_5cm():
    # Thesis starts; a few start nearly inverted 1.7 m up, which the baseline may not survive
    # (seed 2 is one): at least 9 of 10 must fly the whole episode, and those hold within 5 cm.
    ctrl = CascadedPID()
    flown = 0
    for seed in range(10):
        trace = fly(ctrl, TaskConfig(random_start=True), seed=seed)
        if trace.terminated:
            continue
        flown += 1
        last_5s = np.linalg.norm(trace.target[-100:] - trace.position[-100:], axis=1)
        assert last_5s.max() < 0.05, (seed, last_5s.max())
    assert flown >= 9


def test_baseline_step_response_and_recovery_stay_inside_the_sphere():
    ctrl = CascadedPID()
    for scenario in ("step", "recovery90"):
        m = flight_metrics(fly(ctrl, scenario_task(scenario)))
        assert m["steps"] == 250 and not m["terminated"]
        assert max(m["ss_abs_error_m"]) < 0.05
