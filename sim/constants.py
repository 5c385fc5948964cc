"""Physical constants of the simulated Parrot AR.Drone 2.0, each with its source.

Everything the physics needs lives here and nowhere else. Where the thesis is vague the
choice is ours and is marked "our choice" with the reason.
"""

from __future__ import annotations

import math

GRAVITY = 9.81
"""m/s^2, standard gravity (PyBullet world gravity is set from this)."""

MASS_KG = 0.420
"""AR.Drone 2.0 with the indoor hull: 420 g (Parrot's published specification; thesis
sec. 4.1.1)."""

ARM_LENGTH_M = 0.18
"""Distance rotor hub -> centre of mass. Piskorski et al., "AR.Drone Developer Guide" (Parrot, 2012)
and the thesis's V-REP model: about 0.18 m."""

INERTIA_KG_M2 = (2.237568e-3, 2.985236e-3, 4.80374e-3)
"""Principal moments (Ixx, Iyy, Izz) identified on an AR.Drone 2.0 by Q. Li, "Grey-box system
identification of a quadrotor unmanned aerial vehicle", MSc thesis, TU Delft, 2014."""

THRUST_COEFFS = (1.5618e-4, 1.0395e-2, 0.13894)
"""Thrust of one propeller in newtons from PWM duty in percent: T = a*pwm^2 + b*pwm + c
(thesis eq. 4.1, fitted to the measurements of its reference [13])."""

PWM_MIN, PWM_MAX = 0.0, 100.0
"""PWM duty range in percent (thesis sec. 4.2)."""

YAW_TORQUE_PER_THRUST_M = 0.016
"""Reaction torque of a rotor per newton of its thrust (N*m/N). Our choice: the thesis only says
yaw comes from reaction torque; 0.016 m is a typical drag-to-thrust ratio of 8-inch propellers
and gives the AR.Drone a yaw authority close to its roll authority."""

ROTOR_ANGLES_RAD = (math.pi / 4, 3 * math.pi / 4, 5 * math.pi / 4, 7 * math.pi / 4)
"""X layout in the body frame (x forward, y left, z up): motor 0 front-left, 1 rear-left,
2 rear-right, 3 front-right, counted counter-clockwise seen from above."""

ROTOR_SPIN = (+1, -1, +1, -1)
"""Spin direction of each rotor about body +z (+1: counter-clockwise seen from above). Reaction
torque on the body is opposite to the spin, so motor 0 and 2 yaw the body clockwise."""

ROTOR_POSITIONS_M = tuple(
    (ARM_LENGTH_M * math.cos(a), ARM_LENGTH_M * math.sin(a), 0.0) for a in ROTOR_ANGLES_RAD
)

HULL_HALF_EXTENTS_M = (0.26, 0.26, 0.06)
"""Collision box of the indoor hull (our choice: the hull is about 52 cm square, 12 cm high)."""

MOTOR_TIME_CONSTANT_S = 0.0
"""First-order motor lag, off by default (0 s). Set > 0 to low-pass the commanded PWM per
physics step with this time constant (AR.Drone motors: roughly 0.03-0.05 s)."""

LINEAR_DRAG_N_PER_M_S = 0.0
"""Linear translational drag coefficient, off by default. When > 0 a force -k*v (world frame)
acts on the centre of mass every physics step."""

PHYSICS_HZ = 240
"""Physics rate (PyBullet's default step of 1/240 s)."""

CONTROL_HZ = 20
"""Control rate of the thesis: 250 steps = 12.5 s, i.e. 0.05 s a step."""


def thrust_newtons(pwm):
    """Thesis eq. 4.1 for one propeller; works on floats and numpy arrays alike."""
    a, b, c = THRUST_COEFFS
    return (a * pwm + b) * pwm + c


def hover_pwm(mass_kg: float = MASS_KG) -> float:
    """PWM percent at which four motors together carry `mass_kg` (about 49 % at 0.42 kg)."""
    a, b, c = THRUST_COEFFS
    per_motor = mass_kg * GRAVITY / 4.0
    return (-b + math.sqrt(b * b - 4 * a * (c - per_motor))) / (2 * a)
