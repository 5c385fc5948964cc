"""Vectorised quadrotor environment: N vehicles in one PyBullet world, stepped together.

Joins the physics (`sim.vehicle`) with the task: target trajectory, start state, reward,
termination (beyond the 3.2 m sphere or touching the ground) and truncation (time limit).
Observations, rewards and flags are numpy arrays; finished vehicles are reset in place
(auto-reset) and their last observation is kept in `info["final_obs"]` for bootstrapping.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quadpilot.sim import constants as C
from quadpilot.sim.contract import POSITION_SATURATION_M, check_layout, obs_dim
from quadpilot.sim.fixed_order import norm
from quadpilot.sim.observation import (action_to_pwm, assemble, build_observation, field_values,
                                       integrate_error, quaternion_to_rotation)
from quadpilot.sim.rewards import (LEAD_REWARDS, LEAD_S, R_ALIVE, DistanceHistory, check_reward,
                                   reward)
from quadpilot.sim.trajectories import (Wander, fixed_start, make_trajectory, thesis_start,
                                         wide_start)
from quadpilot.sim.vehicle import DomainRandomization, QuadrotorWorld, VehicleParams, check_rates

EPISODE_STEPS = 250
"""Thesis: 250 control steps = 12.5 s at 20 Hz."""


@dataclass(frozen=True)
class TaskConfig:
    """What a vehicle is asked to do, and under which physics."""

    reward: str = "rp"
    """Reward name: rp, rpi or rpid (thesis sec. 4.2.2/4.3.2), rpl (rp with a precision term) or
    rpl_lead (rpl, rp's term on the led position p + LEAD_S v: sim/rewards.py)."""
    trajectory: str = "fixed"
    """Target trajectory: fixed, step, line, square, sine or recovery90."""
    speed: float = 0.2
    """Target speed along the trajectory in m/s."""
    random_start: bool = True
    """True: the thesis's training distribution around the target; False: the scenario's start."""
    observation: str = "base"
    """Observation layout (sim.contract.LAYOUTS): "base" (thesis, 18) or "integral" (21)."""
    wide_start_fraction: float = 0.0
    """Of the random starts, this fraction is drawn uniformly in a 3 m ball instead (training
    aid)."""
    moving_target_fraction: float = 0.0
    """Of the episodes, this fraction chases a randomly drawn `Wander` target instead of the
    trajectory (training aid: the fixed-target thesis task never shows a moving one)."""
    max_steps: int = EPISODE_STEPS
    """Truncation after this many control steps."""
    physics_hz: int = C.PHYSICS_HZ
    control_hz: int = C.CONTROL_HZ
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    domain_rand: DomainRandomization | None = None
    """None: every vehicle is `vehicle`. Otherwise mass, thrust gain, motor lag, observation noise
    and wind are drawn per vehicle at every episode start from these ranges (robustness
    training)."""

    def __post_init__(self):
        # Checkpoints store the task as a plain dict (dataclasses.asdict): rebuild the dataclass.
        if isinstance(self.domain_rand, dict):
            object.__setattr__(self, "domain_rand", DomainRandomization(**self.domain_rand))

    def validate(self) -> None:
        check_reward(self.reward)
        check_layout(self.observation)
        make_trajectory(self.trajectory, self.speed)
        check_rates(self.physics_hz, self.control_hz)
        for name in ("wide_start_fraction", "moving_target_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)!r}")
        if not (isinstance(self.max_steps, int) and self.max_steps > 0):
            raise ValueError(f"max_steps must be a positive integer, got {self.max_steps!r}")


def lowest_hull_z(position: np.ndarray, rotation: np.ndarray,
                  hull_half_extents_m) -> np.ndarray:
    """World z of the lowest corner of each vehicle's hull box (N,)."""
    hx, hy, hz = hull_half_extents_m
    r = rotation.reshape(-1, 3, 3)
    return position[:, 2] - (
        np.abs(r[:, 2, 0]) * hx + np.abs(r[:, 2, 1]) * hy + np.abs(r[:, 2, 2]) * hz
    )


def flown_pwm(pwm) -> tuple[np.ndarray, np.ndarray]:
    """(the PWM the vehicles fly, which rows were finite): a row with a non-finite value flies
    as motors off, so no NaN or Inf ever reaches the physics."""
    pwm = np.asarray(pwm)
    finite = np.isfinite(pwm).all(axis=-1)
    if not finite.all():
        pwm = np.where(finite[..., None], pwm, np.zeros((), pwm.dtype))
    return pwm, finite


class VecQuadEnv:
    """N independent episodes in one world; `step` takes actions in [0, 1] of shape (N, 4)."""

    def __init__(self, n: int = 32, task: TaskConfig = TaskConfig(), seed: int = 0,
                 autoreset: bool = True, force_model: str = "wrench"):
        task.validate()
        self.n = n
        self.task = task
        self.autoreset = autoreset
        self.trajectory = make_trajectory(task.trajectory, task.speed)
        self.trajectories = [self.trajectory] * n  # per vehicle: moving training targets differ
        self._moving = (task.trajectory in ("line", "square", "sine")
                        or task.moving_target_fraction > 0)
        self.world = QuadrotorWorld(n, task.physics_hz, task.control_hz, task.vehicle, force_model)
        self.rng = np.random.default_rng(seed)
        self.rngs: list[np.random.Generator] | None = None
        """Per-vehicle streams (evaluation): vehicle i's starts, draws and noise come from its own
        stream, so a batch flight and the same episodes flown one by one are the same episodes."""
        self.steps = np.zeros(n, dtype=np.int64)
        self.episode_return = np.zeros(n)
        self.target = np.zeros((n, 3))
        self.history = DistanceHistory(n)
        self.rotation = np.zeros((n, 9))
        self.noise_std = np.zeros(
            (n, obs_dim("base")), np.float32
        )  # base-observation noise per vehicle (DR)
        self.integral = np.zeros((n, 3), np.float32)
        self._dt32 = np.float32(1.0 / task.control_hz)
        self._hull = task.vehicle.airframe.hull_half_extents_m

    # -- episodes ----------------------------------------------------------------------------
    def _rng(self, i: int) -> np.random.Generator:
        return self.rng if self.rngs is None else self.rngs[i]

    def _start(self, i: int) -> None:
        rng = self._rng(i)
        if self.task.domain_rand is not None:
            v = self.task.vehicle
            mass, gain, tau, self.noise_std[i], wind = self.task.domain_rand.draw(rng)
            self.world.set_vehicle(i, v.mass_kg * mass, v.thrust_gain * gain,
                                   v.motor_time_constant_s + tau, wind)
        if self.task.random_start:
            wide = (
                self.task.wide_start_fraction > 0 and rng.random() < self.task.wide_start_fraction
            )
            pos, quat = wide_start(rng) if wide else thesis_start(rng)
        else:
            pos, quat = fixed_start(self.task.trajectory)
        self.world.reset_vehicle(i, pos, quat)
        if self.task.moving_target_fraction > 0:  # drawn only when on, so other streams stay
            moving = rng.random() < self.task.moving_target_fraction
            self.trajectories[i] = Wander.draw(rng) if moving else self.trajectory
        self.steps[i] = 0
        self.episode_return[i] = 0.0
        self.target[i] = self.trajectories[i].position(0.0)
        self.integral[i] = 0.0
        self.history.reset(i, float(norm(self.target[i] - pos)))

    def reset(self, seed: int | None = None, seeds=None) -> np.ndarray:
        """Start every vehicle. `seed` reseeds the env's one stream (training); `seeds` (one per
        vehicle) gives each vehicle a stream of its own (evaluation)."""
        if seeds is not None:
            if len(seeds) != self.n:
                raise ValueError(f"seeds: {len(seeds)} given for {self.n} vehicles")
            self.rngs = [np.random.default_rng(s) for s in seeds]
        elif seed is not None:
            self.rng, self.rngs = np.random.default_rng(seed), None
        for i in range(self.n):
            self._start(i)
        return self._policy_obs(self.observe(), slice(None))

    def observe(self) -> np.ndarray:
        """The base (thesis) observation of the current state; changes no episode state (with
        domain randomisation it adds sensor noise, drawn from the env's random stream)."""
        w = self.world
        self.rotation = quaternion_to_rotation(w.quaternion)
        obs = build_observation(self.target, w.position, self.rotation, w.lin_vel, w.ang_vel)
        if self.task.domain_rand is not None:  # sensor noise (advances the random streams)
            if self.rngs is None:
                noise = self.rng.standard_normal(obs.shape)
            else:
                noise = np.stack([r.standard_normal(obs.shape[1]) for r in self.rngs])
            obs += (noise * self.noise_std).astype(np.float32)
        return obs

    def _policy_obs(self, base: np.ndarray, rows) -> np.ndarray:
        """Base observation, plus the error integral (advanced once for `rows`) when the layout
        has it."""
        if self.task.observation == "base":
            return base
        fields = field_values(base)
        self.integral[rows] = integrate_error(self.integral[rows], fields["pos_error"][rows],
                                              self._dt32)
        return assemble({**fields, "pos_error_integral": self.integral}, self.task.observation)

    # -- stepping ----------------------------------------------------------------------------
    def step(self, action: np.ndarray):
        """Actions in [0, 1] (N, 4); see `step_pwm` for the return values."""
        return self.step_pwm(action_to_pwm(action))

    def step_pwm(self, pwm: np.ndarray):
        """Hold PWM percent (N, 4) for one control period -> obs, reward, terminated, truncated,
        info. A vehicle commanded a non-finite PWM flies motors off and is terminated (a crash)."""
        w = self.world
        pwm, commanded = flown_pwm(pwm)
        w.step(pwm)
        self.steps += 1
        if self._moving:
            dt = 1.0 / self.task.control_hz
            for i in range(self.n):
                self.target[i] = self.trajectories[i].position(self.steps[i] * dt)
        obs = self._policy_obs(self.observe(), slice(None))
        e = norm(self.target - w.position)
        self.history.push(e)
        e_lead = (norm(self.target - (w.position + LEAD_S * w.lin_vel))
                  if self.task.reward in LEAD_REWARDS else None)
        rew = reward(self.task.reward, e, self.history, e_lead)
        grounded = lowest_hull_z(w.position, self.rotation, self._hull) <= 0.0
        inside = (e <= POSITION_SATURATION_M) & ~grounded
        terminated = ~(inside & commanded & np.isfinite(obs).all(axis=1))   # NaN is a crash
        truncated = (self.steps >= self.task.max_steps) & ~terminated
        self.episode_return += rew
        info = {}
        done = terminated | truncated
        if done.any():
            idx = np.flatnonzero(done)
            info["final_obs"] = obs.copy()
            info["done_index"] = idx
            info["episode_return"] = self.episode_return[idx].copy()
            info["episode_length"] = self.steps[idx].copy()
            if self.autoreset:
                for i in idx:
                    self._start(int(i))
                obs = self._policy_obs(self.observe(), idx)
        return obs, rew, terminated, truncated, info

    def close(self) -> None:
        self.world.close()


def max_return(task: TaskConfig = TaskConfig()) -> float:
    """Upper bound on the return: r_alive every step at zero error."""
    return R_ALIVE * task.max_steps
