"""The flight engine: every controller kind, batches equal to one-by-one flights, one
definition of random-start success, observers, termination."""

from __future__ import annotations

import numpy as np
import pytest

from quadpilot.sim.baseline import CascadedPID
from quadpilot.sim.flight import Observer, PerVehicle, fly, fly_batch
from quadpilot.sim.metrics import random_start_seeds, random_start_success, succeeded
from quadpilot.sim.scenarios import CHAPTER5_FLIGHTS, scenario_task
from quadpilot.sim.vec_env import TaskConfig
from quadpilot.sim.vehicle import DomainRandomization

HOVER_PWM = np.float32([49.3] * 4)


class Constant:
    """A `Controller` that commands the same PWM whatever it sees."""

    def __init__(self, pwm):
        self.pwm = np.float32(pwm)
        self.resets = 0

    def reset(self):
        self.resets += 1

    def __call__(self, obs):
        return self.pwm


class FromState:
    """A `StateController` that holds hover thrust and records the states it is given."""

    def __init__(self):
        self.states = []

    def reset(self):
        self.states = []

    def from_state(self, state):
        self.states.append(state)
        return HOVER_PWM


def test_batch_flight_equals_the_same_episodes_flown_one_by_one():
    """Domain randomisation and sensor noise too: each episode has its own random stream."""
    task = TaskConfig(random_start=True, domain_rand=DomainRandomization(), max_steps=60)
    seeds = random_start_seeds(6, 100)
    batch = fly_batch(PerVehicle(lambda k: CascadedPID()), task, seeds)
    for seed, b in zip(seeds, batch):
        one = fly(CascadedPID(), task, seed)
        assert one.steps == b.steps and one.terminated == b.terminated
        np.testing.assert_array_equal(one.obs, b.obs)  # same start, same noise, same draws
        np.testing.assert_allclose(one.position, b.position, atol=1e-9)


def test_random_start_success_is_the_same_figure_batched_or_not():
    task = TaskConfig(random_start=True, max_steps=80)
    batched = random_start_success(PerVehicle(lambda k: CascadedPID()), 12, 7, task)
    single = random_start_success(CascadedPID(), 12, 7, task)
    assert batched == single
    assert batched >= 0.9  # the classical controller flies the thesis starts
    assert random_start_success(Constant([0, 0, 0, 0]), 4, 7, task) == 0.0  # motors off: falls


def test_a_trace_records_what_the_controller_saw_and_commanded():
    ctrl = CascadedPID()
    seen = []

    class Spy:
        def reset(self):
            ctrl.reset()

        def __call__(self, obs):
            seen.append(obs.copy())
            return ctrl(obs)
    t = fly(Spy(), scenario_task("step"))
    assert t.steps == 250 and not t.terminated and len(seen) == 250
    np.testing.assert_array_equal(t.obs, np.array(seen))
    assert t.position.shape == (251, 3) and t.pwm.shape == (250, 4) and t.pwm.dtype == np.float32
    assert succeeded(t, scenario_task("step"))


def test_state_controllers_get_the_simulated_state_and_observers_every_step():
    class Count(Observer):
        def __init__(self):
            self.resets, self.steps = 0, []

        def on_reset(self, states):
            self.resets += 1

        def on_step(self, k, states, pwm):
            self.steps.append((k, states[0].step, pwm[0].copy()))
    ctrl, obs = FromState(), Count()
    t = fly(ctrl, scenario_task("line", 1.5, max_steps=20), observers=[obs])
    assert [s.step for s in ctrl.states] == list(range(20)) and obs.resets == 1
    assert [k for k, _, _ in obs.steps] == [s for _, s, _ in obs.steps] == list(range(20))
    # The target moves along +x at 1.5 m/s: the state carries it as the simulation has it.
    assert ctrl.states[10].target[0] == pytest.approx(1.5 * 10 * 0.05, abs=1e-9)
    np.testing.assert_array_equal(ctrl.states[0].position, t.position[0])


def test_termination_ends_the_flight_unless_asked_to_go_through():
    off = Constant([0, 0, 0, 0])
    task = scenario_task("hover")
    t = fly(off, task)
    assert t.terminated and t.steps < 250 and t.terminated_step == t.steps - 1
    through = fly(off, task, through_termination=True)
    assert through.steps == 250 and through.terminated_step == t.terminated_step
    assert not succeeded(t, task) and not succeeded(through, task)


def test_controllers_are_reset_once_per_episode_and_others_refused():
    c = Constant(HOVER_PWM)
    fly_batch(c, scenario_task("hover", max_steps=3), [0, 1, 2])
    assert c.resets == 3
    with pytest.raises(TypeError, match="not a Controller"):
        fly(object(), scenario_task("hover"))


def test_chapter5_flights_are_the_issue_list():
    assert ("hover", 0.2) in CHAPTER5_FLIGHTS and ("sine", 1.5) in CHAPTER5_FLIGHTS
    assert len(CHAPTER5_FLIGHTS) == 9
