"""numpy mirror of c_runtime/src/qp_observation.c: MAVLink state (NED / FRD) -> observation.

Same float32 operations in the same order as the C, so the two agree bit for bit; see the C
file for the frame algebra. Inputs are ODOMETRY-style: pos_ned (LOCAL_NED), q_wxyz (body FRD
-> NED, used as given), vel_frd and rates_frd (body FRD), target_ned (NED).
"""

from __future__ import annotations

import numpy as np

from quadpilot.sim.contract import OBS_DIM, POSITION_SATURATION_M
from quadpilot.sim.observation import assemble

F32 = np.float32
SATURATION = F32(POSITION_SATURATION_M)
OBS_OK, OBS_NONFINITE_INPUT, OBS_NONFINITE_RESULT = 0, 1, 2
NED_ROW = (1, 0, 2)
ROW_SIGN = (F32(1.0), F32(1.0), F32(-1.0))
COL_SIGN = (F32(1.0), F32(-1.0), F32(-1.0))
ONE, TWO = F32(1.0), F32(2.0)


def _rows(x, width: int) -> np.ndarray:
    return np.asarray(x, dtype=F32).reshape(-1, width)


def _finite(x: np.ndarray) -> np.ndarray:
    return np.all((x.view(np.uint32) & np.uint32(0x7F800000)) != np.uint32(0x7F800000), axis=1)


def quat_to_matrix(q: np.ndarray) -> list[np.ndarray]:
    """R_NED<-FRD row-major as 9 columns (N,), the C's operation order."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return [ONE - TWO * (yy + zz), TWO * (xy - wz), TWO * (xz + wy),
            TWO * (xy + wz), ONE - TWO * (xx + zz), TWO * (yz - wx),
            TWO * (xz - wy), TWO * (yz + wx), ONE - TWO * (xx + yy)]


def _rotate_to_enu(r: list[np.ndarray], v: np.ndarray) -> list[np.ndarray]:
    ned = [(r[3 * i] * v[:, 0] + r[3 * i + 1] * v[:, 1]) + r[3 * i + 2] * v[:, 2] for i in range(3)]
    return [ned[1], ned[0], -ned[2]]


def _saturate(e: list[np.ndarray]) -> list[np.ndarray]:
    sq = (e[0] * e[0] + e[1] * e[1]) + e[2] * e[2]
    norm = np.sqrt(sq)
    outside = norm > SATURATION
    scale = SATURATION / np.where(outside, norm, ONE)
    return [np.where(outside, c * scale, c) for c in e]


def build_observation_batch(pos_ned, q_wxyz, vel_frd, rates_frd, target_ned):
    """(status int32[N], obs float32[N, 18]); rows with a non-zero status are all zero."""
    pos, q, vel, rates, target = (_rows(pos_ned, 3), _rows(q_wxyz, 4), _rows(vel_frd, 3),
                                  _rows(rates_frd, 3), _rows(target_ned, 3))
    ok = _finite(pos) & _finite(q) & _finite(vel) & _finite(rates) & _finite(target)
    with np.errstate(all="ignore"):
        err = _saturate([target[:, 1] - pos[:, 1], target[:, 0] - pos[:, 0],
                         (-target[:, 2]) - (-pos[:, 2])])
        r = quat_to_matrix(q)
        rot = [
            ROW_SIGN[i] * COL_SIGN[j] * r[3 * NED_ROW[i] + j] for i in range(3) for j in range(3)
        ]
        obs = assemble({"pos_error": np.stack(err, axis=1), "rotation": np.stack(rot, axis=1),
                        "lin_vel": np.stack(_rotate_to_enu(r, vel), axis=1),
                        "ang_vel": np.stack(_rotate_to_enu(r, rates), axis=1)})
    status = np.where(ok, OBS_OK, OBS_NONFINITE_INPUT).astype(np.int32)
    status[ok & ~_finite(obs)] = OBS_NONFINITE_RESULT
    obs[status != OBS_OK] = F32(0.0)
    return status, obs


def build_observation_from_state(pos_ned, q_wxyz, vel_frd, rates_frd, target_ned) -> np.ndarray:
    """float32 (18,) observation of one state, bit-exact with qp_build_observation().

    Raises ValueError where the C returns a non-zero status (non-finite input or result)."""
    status, obs = build_observation_batch(pos_ned, q_wxyz, vel_frd, rates_frd, target_ned)
    if status.shape != (1,):
        raise ValueError(
            "build_observation_from_state takes one state; use build_observation_batch"
        )
    if status[0] != OBS_OK:
        reason = "non-finite input" if status[0] == OBS_NONFINITE_INPUT else "overflowing result"
        raise ValueError(f"cannot build an observation: {reason} (C status {int(status[0])})")
    return obs[0].reshape(OBS_DIM)
