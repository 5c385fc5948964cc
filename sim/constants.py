"""Constants of the simulated world (gravity, rates), each with its source.

A vehicle's numbers are data: `airframes/NAME.toml` (see `sim.airframe`), each with its source.
The names below that describe a vehicle are the default airframe's (ardrone2), read from its
file.
"""

from __future__ import annotations

from quadpilot.sim.airframe import default_airframe

GRAVITY = 9.81
"""m/s^2, standard gravity (PyBullet world gravity is set from this)."""

_DEFAULT = default_airframe()
MASS_KG = _DEFAULT.mass_kg
INERTIA_KG_M2 = _DEFAULT.inertia_kg_m2
THRUST_COEFFS = _DEFAULT.thrust_coeffs
YAW_TORQUE_PER_THRUST_M = _DEFAULT.yaw_torque_per_thrust_m
"""The default airframe's numbers (`airframes/ardrone2.toml`, where each has its source)."""

PHYSICS_HZ = 240
"""Physics rate (PyBullet's default step of 1/240 s)."""

CONTROL_HZ = 20
"""Control rate of the thesis: 250 steps = 12.5 s, i.e. 0.05 s a step."""


def thrust_newtons(pwm):
    """Thesis eq. 4.1 for one propeller of the default airframe; floats and numpy arrays alike."""
    return _DEFAULT.thrust_newtons(pwm)


def hover_pwm(mass_kg: float = MASS_KG) -> float:
    """PWM percent at which the default airframe's four motors carry `mass_kg` (about 49 % at
    0.42 kg)."""
    return _DEFAULT.hover_pwm(mass_kg, GRAVITY)
