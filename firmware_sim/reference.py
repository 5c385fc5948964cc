"""The Python reference controller on the message-rounded state.

The reference sees exactly what the firmware sees: the float32 ODOMETRY and target fields. It
builds the observation with export.reference_observation (the bit-exact mirror of c_runtime's
builder) and runs the bit-exact mirror of the generated C: export.reference.ReferencePolicy,
or for a quantised policy its integer reference (export/quantize/saved.py). Flown by the
flight engine (a `StateController`), it is the in-process flight that the SITL flight must
equal bit for bit.
"""

from __future__ import annotations

from enum import Enum
from pathlib import Path

import numpy as np

from quadpilot.firmware_sim import frames
from quadpilot.sim.constants import CONTROL_HZ
from quadpilot.sim.contract import obs_dim
from quadpilot.sim.observation import assemble, field_values, integrate_error
from quadpilot.sim.flight import VehicleState

F32 = np.float32
QUAT_NORM_SQ_TOL = F32(2.0 ** -10)  # fw_core.h FW_QUAT_NORM_SQ_TOL (a test holds them equal)
SAFE_PWM = np.zeros(4, F32)  # fw_core.h FW_SAFE_PWM on every motor


class StateRejection(Enum):
    """Why the firmware drops a state (its counter's JSON name)."""

    NONFINITE = "dropped_nonfinite"
    QUATERNION = "dropped_bad_quaternion"
    TARGET = "dropped_target_rejected"


def state_rejection(odo: frames.OdometryFields, target_ned) -> StateRejection | None:
    """fw_core's state check, float32 op for op: every field finite, then
    |((w*w + x*x) + y*y) + z*z - 1| <= QUAT_NORM_SQ_TOL; and its target finite (fw_link)."""
    fields = (odo.pos_ned, odo.q_wxyz, odo.vel_frd, odo.rates_frd)
    if not all(np.isfinite(np.asarray(f, dtype=F32)).all() for f in fields):
        return StateRejection.NONFINITE
    w, x, y, z = np.asarray(odo.q_wxyz, dtype=F32)
    with np.errstate(over="ignore", invalid="ignore"):
        d = (((w * w + x * x) + y * y) + z * z) - F32(1.0)
    if not (d <= QUAT_NORM_SQ_TOL and d >= -QUAT_NORM_SQ_TOL):
        return StateRejection.QUATERNION
    if not np.isfinite(np.asarray(target_ned, dtype=F32)).all():
        return StateRejection.TARGET
    return None


class MessageReference:
    """pwm float32 (4,) from ODOMETRY fields and a NED target, as the firmware computes it.

    For a policy of the "integral" layout it keeps the error integral as the firmware does
    (zero after `reset()`, advanced once per call); call `reset()` at the start of a flight."""

    def __init__(self, policy_dir):
        from quadpilot.export.quantize.saved import policy_reference
        from quadpilot.export.reference_observation import build_observation_from_state
        onnx_path = Path(policy_dir) / "policy.onnx"
        if not onnx_path.is_file():
            raise ValueError(f"{policy_dir} has no policy.onnx: export it with "
                             f"`quadpilot export all CKPT --out {policy_dir}`")
        self.policy = policy_reference(policy_dir)    # integer or float, as policy.c is
        self._build = build_observation_from_state
        n_inputs = self.policy.program.size(self.policy.program.input)
        if n_inputs not in (obs_dim("base"), obs_dim("integral")):
            raise ValueError(f"{onnx_path} takes {n_inputs} observations: no known layout")
        self.integral = np.zeros(3, F32) if n_inputs == obs_dim("integral") else None
        self.dt = F32(1.0 / CONTROL_HZ)
        self.rejected: dict[StateRejection, int] = {}

    def reset(self) -> None:
        if self.integral is not None:
            self.integral[:] = 0.0

    def observation(self, odo: frames.OdometryFields, target_ned) -> np.ndarray:
        """The policy's input; advances the integral (when the layout has one)."""
        base = np.asarray(self._build(odo.pos_ned, odo.q_wxyz, odo.vel_frd, odo.rates_frd,
                                      np.asarray(target_ned, dtype=F32)), dtype=F32)
        if self.integral is None:
            return base
        fields = field_values(base[None, :])
        self.integral = integrate_error(self.integral[None, :], fields["pos_error"], self.dt)[0]
        return assemble({**fields, "pos_error_integral": self.integral[None, :]}, "integral")[0]

    def from_message(self, odo: frames.OdometryFields, target_ned) -> np.ndarray:
        """PWM from the decoded ODOMETRY fields and NED target (advances the integral). A state
        the firmware refuses gets the safe output (what the vehicle ends with: the firmware
        answers nothing and its failsafe stops the motors), counted in `rejected`."""
        why = state_rejection(odo, target_ned)
        if why is not None:
            self.rejected[why] = self.rejected.get(why, 0) + 1
            return SAFE_PWM.copy()
        _, pwm = self.policy.run(self.observation(odo, target_ned))
        return np.asarray(pwm, dtype=F32).reshape(4)

    def from_state(self, state: VehicleState) -> np.ndarray:
        """The flight engine's entry: the state as it goes on the wire, then `from_message`."""
        return self.from_message(*message_state(state))


def message_state(state: VehicleState) -> tuple[frames.OdometryFields, np.ndarray]:
    """ODOMETRY fields and NED target, float32, as they go on the wire (and decode exactly:
    MAVLink carries these fields as float32)."""
    odo = frames.sim_state_to_odometry(state.position, state.quaternion_xyzw, state.lin_vel,
                                       state.ang_vel)
    return odo, frames.target_enu_to_ned(state.target)
