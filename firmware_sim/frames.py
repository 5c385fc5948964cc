"""Sim state <-> MAVLink ODOMETRY fields: the one place on the Python side where frames change.

The simulator is world ENU (x east, y north, z up) with body FLU (x forward, y left, z up) and
quaternions (x, y, z, w). MAVLink ODOMETRY (#331) with frame_id LOCAL_NED and child_frame_id
BODY_FRD carries position in NED, the attitude as (w, x, y, z) rotating body FRD into NED, and
linear velocity and angular rates in body FRD. The conversions run in float64 and round once to
float32, which is what goes on the wire; everything downstream uses those float32 values. Their
products and norms are sim.fixed_order's (no BLAS), so the wire values are the same on any CPU.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadpilot.sim.fixed_order import matvec, norm

F32 = np.float32

# ENU -> NED swaps x/y and negates z; as a rotation it is 180 deg about (1, 1, 0)/sqrt(2).
ENU_TO_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
# Body FLU <-> FRD is 180 deg about body x (its own inverse).
FLU_TO_FRD = np.diag([1.0, -1.0, -1.0])
_H = float(np.sqrt(0.5))
Q_NED_FROM_ENU = np.array([0.0, _H, _H, 0.0])  # (w, x, y, z)
Q_FLU_FROM_FRD = np.array([0.0, 1.0, 0.0, 0.0])


@dataclass(frozen=True)
class OdometryFields:
    """The float32 ODOMETRY payload fields (one vehicle)."""

    pos_ned: np.ndarray  # (3,) m, LOCAL_NED
    q_wxyz: np.ndarray  # (4,) body FRD -> LOCAL_NED
    vel_frd: np.ndarray  # (3,) m/s, body FRD
    rates_frd: np.ndarray  # (3,) rad/s, body FRD (rollspeed, pitchspeed, yawspeed)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (w, x, y, z) quaternions, float64."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])


def quat_to_matrix_wxyz(q: np.ndarray) -> np.ndarray:
    """(w, x, y, z) unit quaternion -> 3x3 rotation matrix, float64."""
    w, x, y, z = np.asarray(q, dtype=np.float64)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def enu_to_ned(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return np.array([v[1], v[0], -v[2]])


ned_to_enu = enu_to_ned  # the swap is its own inverse


def quat_sim_to_ned_frd(quat_xyzw) -> np.ndarray:
    """Sim attitude (x, y, z, w), body FLU -> ENU, as (w, x, y, z) body FRD -> NED, float64."""
    x, y, z, w = np.asarray(quat_xyzw, dtype=np.float64)
    q = quat_mul(quat_mul(Q_NED_FROM_ENU, np.array([w, x, y, z])), Q_FLU_FROM_FRD)
    q = q / norm(q)
    return q if q[0] >= 0.0 else -q  # same rotation; w >= 0 keeps the wire value unique


def quat_ned_frd_to_sim(q_wxyz) -> np.ndarray:
    """Inverse of quat_sim_to_ned_frd: (w, x, y, z) FRD -> NED to sim (x, y, z, w)."""
    def conj(q):
        return np.array([q[0], -q[1], -q[2], -q[3]])

    q = quat_mul(quat_mul(conj(Q_NED_FROM_ENU), np.asarray(q_wxyz, dtype=np.float64)),
                 conj(Q_FLU_FROM_FRD))
    return np.array([q[1], q[2], q[3], q[0]])


def sim_state_to_odometry(position_enu, quat_xyzw, lin_vel_enu, ang_vel_enu) -> OdometryFields:
    """Sim state (world-frame velocities, as the sim keeps them) -> float32 ODOMETRY fields."""
    q = quat_sim_to_ned_frd(quat_xyzw)
    r_ned_frd = quat_to_matrix_wxyz(q)
    vel_frd = matvec(r_ned_frd.T, enu_to_ned(lin_vel_enu))
    rates_frd = matvec(r_ned_frd.T, enu_to_ned(ang_vel_enu))
    return OdometryFields(enu_to_ned(position_enu).astype(F32), q.astype(F32),
                          vel_frd.astype(F32), rates_frd.astype(F32))


def odometry_to_sim_state(o: OdometryFields):
    """Float32 ODOMETRY fields -> (position ENU, quat xyzw, lin_vel ENU, ang_vel ENU), float64."""
    q = np.asarray(o.q_wxyz, dtype=np.float64)
    r_ned_frd = quat_to_matrix_wxyz(q / norm(q))
    lin = ned_to_enu(matvec(r_ned_frd, o.vel_frd))
    ang = ned_to_enu(matvec(r_ned_frd, o.rates_frd))
    return ned_to_enu(o.pos_ned), quat_ned_frd_to_sim(q), lin, ang


def target_enu_to_ned(target_enu) -> np.ndarray:
    """Target position ENU -> float32 NED (SET_POSITION_TARGET_LOCAL_NED x, y, z)."""
    return enu_to_ned(target_enu).astype(F32)
