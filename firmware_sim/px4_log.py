"""The module's step log (quadpilot_control -l FILE) and its bit-exact replay.

One line per control step: integers, then floats as C99 hex literals (exact), columns named in
the file's second line. `replay` runs each accepted step's logged PX4 inputs through the numpy
mirror of the module (export/px4/reference.py) and the policy's reference (export.quantize.saved.
policy_reference: float or integer, as policy.c is) and counts every observation, output or
motor command whose bits differ from what the module logged.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadpilot.export.px4.generate import LOG_FORMAT, log_columns
from quadpilot.export.px4.reference import px4_motors, px4_observation_batch
from quadpilot.sim.constants import CONTROL_HZ
from quadpilot.sim.contract import field_slices
from quadpilot.sim.observation import integrate_error

F32 = np.float32
STEP_OK = 0
STEP_NAMES = ("ok", "nonfinite_state", "bad_quaternion", "stale_state", "no_target",
              "stale_target", "overflow", "policy_failsafe", "failsafe")
"""qp_px4_core.h QP_PX4_STEP_* in order."""


@dataclass(frozen=True)
class StepLog:
    timestamp_us: np.ndarray   # (N,) PX4 time of each step
    step: np.ndarray
    status: np.ndarray
    inference_us: np.ndarray
    step_us: np.ndarray
    state: np.ndarray          # (N, 13) float32: pos NED, vel NED, q wxyz, rates FRD
    target: np.ndarray         # (N, 3) float32 NED
    obs: np.ndarray            # (N, obs_dim)
    act: np.ndarray            # (N, 4)
    control: np.ndarray        # (N, 4)


def read_log(path, n_obs: int) -> StepLog:
    path = Path(path)
    lines = path.read_text().splitlines()
    if len(lines) < 2 or lines[0] != f"# {LOG_FORMAT}":
        raise ValueError(f"{path}: not a {LOG_FORMAT!r} file")
    columns = log_columns(n_obs)
    if lines[1] != "# " + " ".join(columns):
        raise ValueError(f"{path}: its columns are not those of a {n_obs}-input policy")
    rows = [line.split() for line in lines[2:] if line.strip()]
    bad = [i for i, r in enumerate(rows) if len(r) != len(columns)]
    if bad:
        raise ValueError(f"{path}: line {bad[0] + 3} has {len(rows[bad[0]])} fields, "
                         f"expected {len(columns)}")
    ints = np.array([[int(v) for v in r[:5]] for r in rows], dtype=np.int64).reshape(-1, 5)
    floats = np.array([[float.fromhex(v) for v in r[5:]] for r in rows],
                      dtype=np.float64).reshape(-1, len(columns) - 5).astype(F32)
    o = 16 + n_obs
    return StepLog(ints[:, 0], ints[:, 1], ints[:, 2], ints[:, 3], ints[:, 4],
                   floats[:, :13], floats[:, 13:16], floats[:, 16:o], floats[:, o:o + 4],
                   floats[:, o + 4:o + 8])


@dataclass(frozen=True)
class Replay:
    checked_steps: int
    mismatches: int
    first_mismatch: dict | None


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=F32).view(np.uint32)


POS_ERROR = field_slices("base")["pos_error"]
STATE_SPLITS = (3, 6, 10)
"""The log's state columns: position NED | velocity NED | quaternion wxyz | rates FRD."""


def replay(log: StepLog, policy, motor_sources, command_scale, has_integral: bool) -> Replay:
    """Re-run every accepted step (status ok) through the Python reference, in order (the
    integral advances once per accepted step and restarts where the step count does)."""
    dt = F32(1.0 / CONTROL_HZ)
    integral = np.zeros((1, 3), F32)
    mismatches, first, checked = 0, None, 0
    for i in range(len(log.step)):
        if log.step[i] == 1:
            integral[:] = 0.0            # the mode was (re-)entered
        if log.status[i] != STEP_OK:
            continue
        pos, vel, quat, rates = np.split(log.state[i], STATE_SPLITS)
        status, obs = px4_observation_batch(pos, vel, quat, rates, log.target[i])
        if has_integral:
            integral = integrate_error(integral, obs[:, POS_ERROR], dt)
            obs = np.concatenate([obs, integral], axis=1)
        _, act = policy.run(obs[0])
        control = px4_motors(act, motor_sources, command_scale)
        checked += 1
        parts = {"observation": (obs[0], log.obs[i]), "output": (act, log.act[i]),
                 "control": (control, log.control[i])}
        bad = [name for name, (ref, got) in parts.items() if
               status[0] != 0 or not np.array_equal(_bits(ref), _bits(got))]
        if bad:
            mismatches += 1
            if first is None:
                first = {"step": int(log.step[i]), "parts": bad,
                         "reference_output": [float(v) for v in act],
                         "logged_output": [float(v) for v in log.act[i]]}
    return Replay(checked, mismatches, first)
