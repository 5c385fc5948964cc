"""Classical baseline: a cascaded geometric PID controller on the policy's own interface.

Same input (the 18-float observation), same 20 Hz, same output (four PWM percentages), so every
comparison with the learned controller is like for like. Outer loop: PID on position error ->
desired acceleration -> collective thrust and desired body z axis. Inner loop: attitude error on
SO(3) (Lee, Leok, McClamroch 2010) -> body torques. Mixer: invert the airframe's allocation (rotor
positions, spin, reaction torque) and its thrust curve. Gains are sized for the slow 20 Hz
zero-order-hold loop (attitude bandwidth well under the 10 Hz Nyquist rate) as closed-loop
dynamics, not as vehicle numbers: position gains are accelerations per metre, the attitude
loop's torques are the wanted angular accelerations times the airframe's inertia, thrust is the
wanted acceleration times its mass (plus the airframe's linear drag, cancelled), and PWM
comes from inverting its thrust curve within its motor limits. So the same controller is
derived for any airframe, with nothing retuned.
"""

from __future__ import annotations

import math

import numpy as np

from quadpilot.sim import constants as C
from quadpilot.sim.airframe import Airframe, default_airframe
from quadpilot.sim.contract import field_slices
from quadpilot.sim.fixed_order import dot, inverse, matmul, matvec, norm

POS_KP = 4.0      # 1/s^2: position stiffness (natural frequency 2 rad/s)
POS_KD = 3.2      # 1/s:   velocity damping (zeta 0.8)
POS_KI = 1.0      # 1/s^3: removes steady-state error
INTEGRAL_LIMIT_M_S = 1.0  # anti-windup bound on the integral term (m*s)
INTEGRATE_WITHIN_M = 0.2  # integrate only this close to the target
ATT_OMEGA = 7.0   # rad/s: attitude loop natural frequency
ATT_ZETA = 0.8
YAW_OMEGA = 2.0   # rad/s: slow heading hold to the initial-frame x axis
MAX_TILT_RAD = math.radians(35)
MIN_THRUST_FRACTION = 0.35  # of the weight: floor on collective thrust


class CascadedPID:
    """Callable controller: `pwm = ctrl(obs)`; call `reset()` at each episode start."""

    def __init__(self, control_hz: int = C.CONTROL_HZ, mass_kg: float | None = None,
                 airframe: Airframe | None = None):
        self.airframe = af = airframe or default_airframe()
        self.dt = 1.0 / control_hz
        self.mass = af.mass_kg if mass_kg is None else mass_kg
        self.drag_per_kg = af.linear_drag_n_per_m_s / self.mass  # cancelled in the outer loop
        self.inertia = np.array(af.inertia_kg_m2)
        # Rows: total thrust, roll torque, pitch torque, yaw torque per motor thrust.
        alloc = np.concatenate([np.ones((1, 4)), af.torque_per_thrust().T])
        self.mix = inverse(alloc)
        self.reset()

    def reset(self) -> None:
        self.integral = np.zeros(3)

    def __call__(self, obs) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        at = field_slices("base")
        err, rot = obs[at["pos_error"]], obs[at["rotation"]].reshape(3, 3)
        vel, omega_world = obs[at["lin_vel"]], obs[at["ang_vel"]]
        if (
            norm(err) < INTEGRATE_WITHIN_M
        ):  # conditional integration: no windup in transients
            self.integral = np.clip(
                self.integral + err * self.dt, -INTEGRAL_LIMIT_M_S, INTEGRAL_LIMIT_M_S
            )
        acc = POS_KP * err - POS_KD * vel + POS_KI * self.integral
        if self.drag_per_kg > 0:  # the airframe's linear drag, cancelled (none on ardrone2)
            acc = acc + self.drag_per_kg * vel
        # Limit tilt: keep the horizontal demand inside the cone around vertical.
        acc_z = max(acc[2] + C.GRAVITY, 0.3 * C.GRAVITY)
        horiz = acc[:2]
        max_h = acc_z * math.tan(MAX_TILT_RAD)
        norm_h = float(norm(horiz))
        if norm_h > max_h:
            horiz = horiz * (max_h / norm_h)
        a_des = np.array([horiz[0], horiz[1], acc_z])
        b3 = rot[:, 2]
        # Keep some collective thrust when tilted far (or inverted): the differential thrust
        # that rights the vehicle needs motors above zero.
        thrust = max(self.mass * float(dot(a_des, b3)), MIN_THRUST_FRACTION * self.mass * C.GRAVITY)
        # Desired attitude: z along a_des, heading towards world x.
        z_d = a_des / norm(a_des)
        y_d = np.cross(z_d, np.array([1.0, 0.0, 0.0]))
        y_d /= norm(y_d)
        r_des = np.stack([np.cross(y_d, z_d), y_d, z_d], axis=1)
        e_mat = matmul(r_des.T, rot) - matmul(rot.T, r_des)
        e_rot = 0.5 * np.array([e_mat[2, 1], e_mat[0, 2], e_mat[1, 0]])
        omega = matvec(rot.T, omega_world)  # body rates
        k_r = np.array([ATT_OMEGA**2, ATT_OMEGA**2, YAW_OMEGA**2]) * self.inertia
        k_w = (
            np.array([2 * ATT_ZETA * ATT_OMEGA, 2 * ATT_ZETA * ATT_OMEGA, 2 * YAW_OMEGA])
            * self.inertia
        )
        torque = -k_r * e_rot - k_w * omega
        motor_thrust = matvec(self.mix, np.concatenate([[thrust], torque]))
        return self.airframe.pwm_for_thrust(motor_thrust).astype(np.float32)
