"""The Python reference controller on the message-rounded state, and its in-process flight.

The reference sees exactly what the firmware sees: the float32 ODOMETRY and target fields. It
builds the observation with export.reference_observation (the bit-exact mirror of c_runtime's
builder) and runs the bit-exact mirror of the generated C: export.reference.ReferencePolicy,
or for a quantised policy its integer reference (export/quantize/saved.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadpilot.firmware_sim import frames
from quadpilot.sim.constants import CONTROL_HZ
from quadpilot.sim.contract import obs_dim
from quadpilot.sim.observation import integrate_error
from quadpilot.sim.vec_env import TaskConfig, VecQuadEnv
from quadpilot.train.evaluate import FlightTrace

F32 = np.float32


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

    def reset(self) -> None:
        if self.integral is not None:
            self.integral[:] = 0.0

    def observation(self, odo: frames.OdometryFields, target_ned) -> np.ndarray:
        """The policy's input; advances the integral (when the layout has one)."""
        base = np.asarray(self._build(odo.pos_ned, odo.q_wxyz, odo.vel_frd, odo.rates_frd,
                                      np.asarray(target_ned, dtype=F32)), dtype=F32)
        if self.integral is None:
            return base
        self.integral = integrate_error(self.integral[None, :], base[None, 0:3], self.dt)[0]
        return np.concatenate([base, self.integral])

    def __call__(self, odo: frames.OdometryFields, target_ned) -> np.ndarray:
        _, pwm = self.policy.run(self.observation(odo, target_ned))
        return np.asarray(pwm, dtype=F32).reshape(4)


def message_state(env: VecQuadEnv) -> tuple[frames.OdometryFields, np.ndarray]:
    """ODOMETRY fields and NED target of vehicle 0, float32, as they go on the wire."""
    w = env.world
    odo = frames.sim_state_to_odometry(w.position[0], w.quaternion[0], w.lin_vel[0], w.ang_vel[0])
    return odo, frames.target_enu_to_ned(env.target[0])


def fly_reference(reference: MessageReference, task: TaskConfig, seed: int = 0,
                  through_termination: bool = False) -> FlightTrace:
    """The in-process flight the SITL flight must equal bit for bit (same physics and seed).

    through_termination keeps flying after the episode terminates (up to max_steps), as the
    SITL flight does with the same flag."""
    env = VecQuadEnv(1, task, seed=seed, autoreset=False)
    try:
        env.reset(seed=seed)
        reference.reset()
        pos, tgt, pwms = [env.world.position[0].copy()], [env.target[0].copy()], []
        terminated = False
        for _ in range(task.max_steps):
            odo, target_ned = message_state(env)
            pwm = reference(odo, target_ned)
            _, _, term, trunc, _ = env.step_pwm(pwm[None, :])
            pwms.append(pwm)
            pos.append(env.world.position[0].copy())
            tgt.append(env.target[0].copy())
            terminated = terminated or bool(term[0])
            if (term[0] and not through_termination) or trunc[0]:
                break
        return FlightTrace(np.array(pos), np.array(tgt), np.array(pwms), terminated,
                           task.control_hz)
    finally:
        env.close()
