"""numpy mirror of the module's generated qp_px4_frames.c and qp_px4_core.c, bit for bit.

Observation: export/reference_observation.py's builder (the firmware's) with the attitude and
rates as PX4 gives them and a zero body velocity, then the linear velocity replaced by P v_ned
(swap x and y, negate z). Motors: control[i] = act[source[i]] * scale, clamped to [0, 1].
Core rules (stale state or target, failsafe timing, the integral) in `replay`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadpilot.export.reference_observation import (OBS_NONFINITE_RESULT, OBS_OK,
                                                    build_observation_batch)
from quadpilot.sim.contract import field_slices

F32 = np.float32
QUAT_NORM_SQ_TOL = F32(1e-3)
"""Squared-norm tolerance of the attitude quaternion (qp_px4_frames.h QP_PX4_QUAT_NORM_SQ_TOL)."""

PX4_OK, PX4_NONFINITE, PX4_BAD_QUATERNION, PX4_OVERFLOW = 0, 1, 2, 3
LIN_VEL = field_slices()["lin_vel"]


def _rows(x, width: int) -> np.ndarray:
    return np.asarray(x, dtype=F32).reshape(-1, width)


def _finite(x: np.ndarray) -> np.ndarray:
    return np.all((x.view(np.uint32) & np.uint32(0x7F800000)) != np.uint32(0x7F800000), axis=1)


def px4_observation_batch(pos_ned, vel_ned, q_wxyz, rates_frd, target_ned):
    """(status int32[N] of QP_PX4_*, obs float32[N, 18]); rows with a status are zero."""
    pos, vel, q, rates, target = (_rows(pos_ned, 3), _rows(vel_ned, 3), _rows(q_wxyz, 4),
                                  _rows(rates_frd, 3), _rows(target_ned, 3))
    finite = _finite(pos) & _finite(vel) & _finite(q) & _finite(rates) & _finite(target)
    with np.errstate(all="ignore"):
        norm = ((q[:, 0] * q[:, 0] + q[:, 1] * q[:, 1]) + q[:, 2] * q[:, 2]) + q[:, 3] * q[:, 3]
        d = norm - F32(1.0)
        unit = (d >= -QUAT_NORM_SQ_TOL) & (d <= QUAT_NORM_SQ_TOL)
    built, obs = build_observation_batch(pos, q, np.zeros_like(vel), rates, target)
    obs[:, LIN_VEL] = np.stack([vel[:, 1], vel[:, 0], -vel[:, 2]], axis=1)
    status = np.full(pos.shape[0], PX4_OK, np.int32)
    status[built == OBS_NONFINITE_RESULT] = PX4_OVERFLOW
    status[~unit] = PX4_BAD_QUATERNION
    status[~finite] = PX4_NONFINITE
    obs[status != PX4_OK] = F32(0.0)
    assert OBS_OK == PX4_OK
    return status, obs


def px4_motors(act, sources: tuple[int, ...], scale) -> np.ndarray:
    """actuator_motors control[0..3] from policy outputs (N, 4) or (4,), as qp_px4_motors."""
    act = np.asarray(act, dtype=F32)
    with np.errstate(invalid="ignore"):
        u = act[..., list(sources)] * F32(scale)
        return np.where(u >= F32(0.0), np.where(u <= F32(1.0), u, F32(1.0)), F32(0.0)).astype(F32)


@dataclass(frozen=True)
class ModuleConstants:
    """What one generated module was built with (its export.json)."""
    motor_sources: tuple[int, ...]
    command_scale: float
    has_integral: bool
