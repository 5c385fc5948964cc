"""Observation builder and action mapping: small pure float32 functions.

These are the seams the C runtime mirrors, so they work on float32 only and do each
operation in a fixed order. They take batches: arrays of shape (N, ...).
"""

from __future__ import annotations

import numpy as np

from quadpilot.sim.contract import (INTEGRAL_BAND_M, INTEGRAL_LIMIT_M_S, POSITION_SATURATION_M,
                                    field_slices, obs_dim)

F32 = np.float32
SATURATION = F32(POSITION_SATURATION_M)
INTEGRAL_LIMIT = F32(INTEGRAL_LIMIT_M_S)
INTEGRAL_BAND = F32(INTEGRAL_BAND_M)


def saturate_error(err: np.ndarray) -> np.ndarray:
    """Scale each row of `err` (N, 3) onto the saturation sphere when it is longer."""
    err = np.asarray(err, dtype=F32)
    sq = err[:, 0] * err[:, 0] + err[:, 1] * err[:, 1] + err[:, 2] * err[:, 2]
    norm = np.sqrt(sq)
    outside = norm > SATURATION
    scale = np.ones_like(norm)
    scale[outside] = SATURATION / norm[outside]
    return err * scale[:, None]


def assemble(values: dict[str, np.ndarray], layout: str = "base") -> np.ndarray:
    """(N, obs_dim(layout)) float32 observations: each field's (N, size) values placed where
    the contract puts that field."""
    spans = field_slices(layout)
    obs = np.empty((len(next(iter(values.values()))), obs_dim(layout)), dtype=F32)
    for name, span in spans.items():
        obs[:, span] = values[name]
    return obs


def field_values(obs: np.ndarray, layout: str = "base") -> dict[str, np.ndarray]:
    """The fields of observations (N, obs_dim(layout)) by name (views, (N, size) each)."""
    return {name: obs[:, span] for name, span in field_slices(layout).items()}


def build_observation(target, position, rotation, lin_vel, ang_vel) -> np.ndarray:
    """(N, obs_dim("base")) float32 observation, in contract order, from world-frame state.

    rotation is (N, 9) row-major body->world; the other inputs are (N, 3).
    """
    target = np.asarray(target, dtype=F32)
    position = np.asarray(position, dtype=F32)
    n = position.shape[0]
    return assemble({"pos_error": saturate_error(target - position),
                     "rotation": np.asarray(rotation, dtype=F32).reshape(n, -1),
                     "lin_vel": lin_vel, "ang_vel": ang_vel})


def integrate_error(integral: np.ndarray, pos_error: np.ndarray, dt: np.float32) -> np.ndarray:
    """One integrator step in float32: clamp(integral + (pos_error * dt if |pos_error| <= band
    else 0), +-limit), per component.

    The firmware mirrors this op for op: two comparisons, a product, a sum, then the clamp."""
    err = np.asarray(pos_error, dtype=F32)
    in_band = (err >= -INTEGRAL_BAND) & (err <= INTEGRAL_BAND)
    step = np.where(in_band, err * F32(dt), F32(0.0))
    return np.clip(np.asarray(integral, dtype=F32) + step, -INTEGRAL_LIMIT, INTEGRAL_LIMIT)


def action_to_pwm(action) -> np.ndarray:
    """Action in [0, 1] (clipped) -> PWM percent in [0, 100], float32."""
    return np.clip(np.asarray(action, dtype=F32), F32(0.0), F32(1.0)) * F32(100.0)


def quaternion_to_rotation(quat_xyzw: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (x, y, z, w) -> (N, 9) row-major rotation matrices (float64)."""
    q = np.asarray(quat_xyzw, dtype=np.float64)
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return np.stack([
        1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy),
        2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx),
        2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy),
    ], axis=1)
