"""The flight engine: the one loop that flies every controller through a scenario.

Every flight in quadpilot goes through `fly_batch` (and `fly`, its one-vehicle form): the eval
command, the experiment, the recorded flight states of the export checks, the in-process
reference flight and the SITL flight of the firmware over MAVLink. A controller is one of

- `Controller`: one vehicle; `reset()`, `controller(obs) -> pwm`;
- `BatchController`: many vehicles in one world; `reset(n)`, `batch(obs (N, D)) -> pwm (N, 4)`;
- `StateController`: builds its own observation from the simulated state (the firmware, and the
  Python mirror of what the firmware computes); `reset()`, `from_state(state) -> pwm`.

Observations are float32 in contract order (`sim.contract`), of the task's layout; PWM is float32
percent, four motors. Controllers may have `close()`; the engine does not own them and never
calls it. `Observer`s see each step (the SITL comparison is one); metrics and plots read the
returned `FlightTrace`.

Episode k of a batch flown with seeds S draws its start, its vehicle (domain randomisation) and
its sensor noise from the stream seeded S[k] only, so the same seeds flown in one world or one
by one are the same episodes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence, runtime_checkable

import numpy as np

from quadpilot.sim.vec_env import TaskConfig, VecQuadEnv, flown_pwm

F32 = np.float32


@dataclass(frozen=True)
class VehicleState:
    """One vehicle's simulated state before a control step (float64, world ENU, z up)."""

    step: int
    """Index of the control step about to be taken (0 at the start)."""
    time_s: float
    position: np.ndarray
    quaternion_xyzw: np.ndarray
    lin_vel: np.ndarray
    ang_vel: np.ndarray
    target: np.ndarray


@runtime_checkable
class Controller(Protocol):
    def reset(self) -> None: ...

    def __call__(self, obs: np.ndarray) -> np.ndarray: ...


@runtime_checkable
class BatchController(Protocol):
    def reset(self, n: int) -> None: ...

    def batch(self, obs: np.ndarray) -> np.ndarray: ...


@runtime_checkable
class StateController(Protocol):
    def reset(self) -> None: ...

    def from_state(self, state: VehicleState) -> np.ndarray: ...


class Observer:
    """Hooks into a flight; override what you need (both see every vehicle of the batch)."""

    def on_reset(self, states: list[VehicleState]) -> None:
        pass

    def on_step(self, k: int, states: list[VehicleState], pwm: np.ndarray) -> None:
        """After the controller answered step k, before the physics runs it."""


@dataclass
class FlightTrace:
    position: np.ndarray
    """(T+1, 3) world ENU, m, from the start state on."""
    target: np.ndarray
    """(T+1, 3)."""
    obs: np.ndarray
    """(T, D) float32: what an observation controller was given at each step."""
    pwm: np.ndarray
    """(T, 4) float32 percent: what the vehicle flew (a non-finite command flies motors off)."""
    terminated_step: int | None
    """Index of the first step after which the vehicle had left the sphere, touched the
    ground, or was given or gave a non-finite value (a crash); None if it never did (with
    through_termination the flight goes on after it)."""
    control_hz: int
    nonfinite_step: int | None = None
    """Index of the first step whose observation or command was not finite, if any."""

    @property
    def steps(self) -> int:
        return len(self.pwm)

    @property
    def terminated(self) -> bool:
        return self.terminated_step is not None


def vehicle_states(env: VecQuadEnv, k: int) -> list[VehicleState]:
    w, t = env.world, k / env.task.control_hz
    return [VehicleState(k, t, w.position[i].copy(), w.quaternion[i].copy(), w.lin_vel[i].copy(),
                         w.ang_vel[i].copy(), env.target[i].copy()) for i in range(env.n)]


class _Driver:
    """One interface over the three controller kinds, for a batch of n vehicles."""

    def __init__(self, controller):
        if isinstance(controller, BatchController):
            self.kind = "batch"
        elif isinstance(controller, StateController):
            self.kind = "state"
        elif isinstance(controller, Controller):
            self.kind = "obs"
        else:
            raise TypeError(f"{type(controller).__name__} is not a Controller, BatchController "
                            f"or StateController (see quadpilot.sim.flight)")
        self.controller = controller
        self.one_at_a_time = self.kind != "batch"

    def reset(self, n: int) -> None:
        if self.kind == "batch":
            self.controller.reset(n)
        else:
            self.controller.reset()

    def act(self, obs: np.ndarray, states) -> np.ndarray:
        c = self.controller
        if self.kind == "batch":
            pwm = c.batch(obs)
        elif self.kind == "state":
            pwm = [c.from_state(states()[0])]
        else:
            pwm = [c(obs[0])]
        return np.asarray(pwm, dtype=F32).reshape(len(obs), 4)


def fly_batch(controller, task: TaskConfig, seeds: Sequence[int], observers: Sequence[Observer] = (),
              through_termination: bool = False) -> list[FlightTrace]:
    """Episode k flown from the stream seeded seeds[k], until it terminates or is truncated
    (through_termination: until truncated, recording whether it ever terminated). A batch
    controller flies every episode in one world; the others fly them one after another."""
    driver = _Driver(controller)
    if driver.one_at_a_time and len(seeds) > 1:
        return [t for s in seeds for t in _fly(driver, task, [s], observers, through_termination)]
    return _fly(driver, task, list(seeds), observers, through_termination)


def fly(controller, task: TaskConfig, seed: int = 0, observers: Sequence[Observer] = (),
        through_termination: bool = False) -> FlightTrace:
    """One episode of `controller` on `task`."""
    return fly_batch(controller, task, [seed], observers, through_termination)[0]


def _fly(driver: _Driver, task: TaskConfig, seeds: list[int], observers, through_termination):
    n = len(seeds)
    env = VecQuadEnv(n, task, seed=seeds[0], autoreset=False)
    try:
        obs = env.reset(seeds=seeds)
        driver.reset(n)
        if observers:
            for ob in observers:
                ob.on_reset(vehicle_states(env, 0))
        pos, tgt, obs_log, pwm_log = [env.world.position.copy()], [env.target.copy()], [], []
        length = np.full(n, task.max_steps)
        first_term, first_bad, done = np.full(n, -1), np.full(n, -1), np.zeros(n, bool)
        stop_on_termination = not through_termination
        for k in range(task.max_steps):
            cache = []

            def states(k=k, cache=cache):
                if not cache:
                    cache.append(vehicle_states(env, k))
                return cache[0]
            pwm = driver.act(obs, states)
            for ob in observers:
                ob.on_step(k, states(), pwm)
            flown, finite = flown_pwm(pwm)
            finite &= np.isfinite(obs).all(axis=1)
            first_bad[~finite & (first_bad < 0)] = k
            obs_log.append(obs)
            pwm_log.append(flown)
            obs, _, term, trunc, _ = env.step_pwm(pwm)
            term = term | ~finite
            pos.append(env.world.position.copy())
            tgt.append(env.target.copy())
            first_term[term & ~done & (first_term < 0)] = k
            ending = ~done & ((term & stop_on_termination) | trunc)
            length[ending] = k + 1
            done |= ending
            if done.all():
                break
        pos, tgt = np.stack(pos, axis=1), np.stack(tgt, axis=1)
        obs_log, pwm_log = np.stack(obs_log, axis=1), np.stack(pwm_log, axis=1)
        return [FlightTrace(pos[i, :length[i] + 1], tgt[i, :length[i] + 1], obs_log[i, :length[i]],
                            pwm_log[i, :length[i]], None if first_term[i] < 0 else int(first_term[i]),
                            task.control_hz, None if first_bad[i] < 0 else int(first_bad[i]))
                for i in range(n)]
    finally:
        env.close()


class PerVehicle:
    """A batch controller made of one single-vehicle controller per vehicle, so stateful
    controllers (the PID's integrators) fly a batch in one world: `factory(k)` makes vehicle k's."""

    def __init__(self, factory):
        self.factory = factory
        self.controllers: list = []

    def reset(self, n: int) -> None:
        self.controllers = [self.factory(k) for k in range(n)]
        for c in self.controllers:
            c.reset()

    def batch(self, obs: np.ndarray) -> np.ndarray:
        return np.stack([np.asarray(c(o), dtype=F32) for c, o in zip(self.controllers, obs)])
