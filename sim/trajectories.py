"""Target trajectories and start states of the thesis's scenarios, as first-class objects.

A trajectory maps time since reset (s) to a target position (world ENU, m). Each takes a speed
in m/s (the thesis flies 0.2 and 1.5). Start states say where the vehicle begins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadpilot.sim.fixed_order import norm

HOME = np.array([0.0, 0.0, 1.7])
"""The thesis's fixed target (sec. 4.2.3)."""

STEP_START = np.array([1.9, -2.3, 1.7])
"""Start of the step-response scenario (thesis sec. 5.1.2)."""

SQUARE_SIDE_M = 1.0
SINE_AMPLITUDE_M = 0.5
"""Our choice: the thesis shows a sinusoid in z without its numbers; 0.5 m amplitude ..."""
SINE_WAVELENGTH_M = 4.0
"""... and 4 m wavelength along x keep it flyable at both thesis speeds."""


def _check_speed(speed: float) -> float:
    speed = float(speed)
    if not (speed >= 0 and math.isfinite(speed)):
        raise ValueError(f"speed must be a finite number >= 0 m/s, got {speed!r}")
    return speed


@dataclass(frozen=True)
class Fixed:
    """Target at `HOME`, never moving."""
    speed: float = 0.0

    def position(self, t: float) -> np.ndarray:
        return HOME.copy()


@dataclass(frozen=True)
class Line:
    """From HOME along +x at `speed`."""
    speed: float = 0.2

    def position(self, t: float) -> np.ndarray:
        return HOME + np.array([self.speed * t, 0.0, 0.0])


@dataclass(frozen=True)
class Square:
    """Around a 1 m x 1 m square at `speed`: HOME -> +x -> +y -> -x -> -y, repeating."""
    speed: float = 0.2

    def position(self, t: float) -> np.ndarray:
        s = (self.speed * t) % (4 * SQUARE_SIDE_M)
        side, u = int(s // SQUARE_SIDE_M), s % SQUARE_SIDE_M
        corners = SQUARE_SIDE_M * np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], float)
        xy = corners[side] + (corners[side + 1] - corners[side]) * (u / SQUARE_SIDE_M)
        return HOME + np.array([xy[0], xy[1], 0.0])


@dataclass(frozen=True)
class Sine:
    """Along +x at `speed` with z = 1.7 + A sin(2 pi x / wavelength)."""
    speed: float = 0.2

    def position(self, t: float) -> np.ndarray:
        x = self.speed * t
        return HOME + np.array(
            [x, 0.0, SINE_AMPLITUDE_M * math.sin(2 * math.pi * x / SINE_WAVELENGTH_M)]
        )


MAX_MOVING_SPEED_M_S = 1.5
"""Moving training targets go up to the thesis's faster speed V2 (sec. 5.2)."""
MAX_TURN_RATE_RAD_S = 1.0
MAX_BOB_AMPLITUDE_M, MAX_BOB_RAD_S = 0.5, 2.5
"""Their curvature and vertical bobbing cover the sine's (0.5 m, up to 2.4 rad/s at 1.5 m/s)."""


@dataclass(frozen=True)
class Wander:
    """A training target (not a chapter-5 scenario): from HOME at `speed`, heading turning at a
    constant rate, bobbing sinusoidally in z. A policy that never saw a moving target lags
    behind one; these teach it to follow without telling it where the evaluations go."""
    speed: float
    heading: float = 0.0
    turn_rate: float = 0.0
    bob_amplitude: float = 0.0
    bob_rad_s: float = 0.0

    @classmethod
    def draw(cls, rng: np.random.Generator) -> "Wander":
        u = rng.uniform
        turn = MAX_TURN_RATE_RAD_S
        return cls(u(0.0, MAX_MOVING_SPEED_M_S), u(0.0, 2 * math.pi), u(-turn, turn),
                   u(0.0, MAX_BOB_AMPLITUDE_M), u(0.0, MAX_BOB_RAD_S))

    def position(self, t: float) -> np.ndarray:
        h, r = self.heading, self.turn_rate
        if abs(r * t) < 1e-9:  # straight: the arc's closed form divides by r
            x, y = self.speed * t * math.cos(h), self.speed * t * math.sin(h)
        else:
            x = self.speed / r * (math.sin(h + r * t) - math.sin(h))
            y = -self.speed / r * (math.cos(h + r * t) - math.cos(h))
        return HOME + np.array([x, y, self.bob_amplitude * math.sin(self.bob_rad_s * t)])


TRAJECTORIES = {"fixed": Fixed, "step": Fixed, "line": Line, "square": Square, "sine": Sine,
                "recovery90": Fixed}
"""Scenario name -> target trajectory (step and recovery90 differ only in the start state)."""


def make_trajectory(name: str, speed: float = 0.2):
    if name not in TRAJECTORIES:
        raise ValueError(f"trajectory must be one of {sorted(TRAJECTORIES)}, got {name!r}")
    return TRAJECTORIES[name](speed=_check_speed(speed))


# -- start states ----------------------------------------------------------------------------
START_POS_STD_M = 0.3
START_ANGLE_STD_RAD = 0.6
"""Thesis sec. 4.2.3: position N(0, 0.3) m per axis around the target, roll/pitch/yaw N(0, 0.6)."""


def euler_to_quaternion(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Z-Y-X (yaw, pitch, roll) Euler angles -> unit quaternion (x, y, z, w)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])


def thesis_start(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The training distribution: at rest near HOME with a random attitude."""
    pos = HOME + rng.normal(0.0, START_POS_STD_M, 3)
    roll, pitch, yaw = rng.normal(0.0, START_ANGLE_STD_RAD, 3)
    return pos, euler_to_quaternion(roll, pitch, yaw)


WIDE_START_RADIUS_M = 3.0
"""Wide starts (beyond the thesis): uniform in this ball around the target, which covers the
step-response start (2.98 m away) that the thesis distribution (sd 0.3 m) almost never draws."""
MIN_START_HEIGHT_M = 0.5


def wide_start(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """At rest, uniform inside the wide-start ball (kept above MIN_START_HEIGHT_M), thesis
    attitude."""
    direction = rng.normal(size=3)
    direction /= norm(direction)
    pos = HOME + direction * WIDE_START_RADIUS_M * rng.random() ** (1 / 3)
    pos[2] = max(pos[2], MIN_START_HEIGHT_M)
    roll, pitch, yaw = rng.normal(0.0, START_ANGLE_STD_RAD, 3)
    return pos, euler_to_quaternion(roll, pitch, yaw)


def fixed_start(name: str) -> tuple[np.ndarray, np.ndarray]:
    """Deterministic start of an evaluation scenario."""
    if name == "step":
        return STEP_START.copy(), euler_to_quaternion(0, 0, 0)
    if name == "recovery90":
        return HOME.copy(), euler_to_quaternion(math.pi / 2, 0, 0)
    return HOME.copy(), euler_to_quaternion(0, 0, 0)
