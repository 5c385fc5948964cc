"""The numpy reference executor of a lowered ONNX policy: bit-exact with the generated C.

It runs the same `Program` steps as codegen/ emits, with the kernels of reference_kernels.py,
vectorised across the batch only. A row with a non-finite observation gets the failsafe
output and status STATUS_NONFINITE_INPUT, exactly as quadpilot_policy() does.
"""

from __future__ import annotations

import numpy as np

from quadpilot.export import reference_kernels as K
from quadpilot.export.onnx_graph import Program, Step, load_program
from quadpilot.sim.contract import ACT_DIM

F32 = np.float32
STATUS_OK = 0
STATUS_NONFINITE_INPUT = 1
STATUS_NONFINITE_OUTPUT = 2
FAILSAFE_PWM = F32(0.0)
"""Motors off: the only output that is safe without knowing the vehicle's state."""

_UNARY = {"tanh": K.tanhf, "relu": K.relu, "sigmoid": K.sigmoidf, "exp": K.expf}
_BINARY = {"add": np.add, "sub": np.subtract, "mul": np.multiply, "div": np.divide}


def _finite_rows(x: np.ndarray) -> np.ndarray:
    exp_field = x.view(np.uint32) & np.uint32(0x7F800000)
    return np.all(exp_field != np.uint32(0x7F800000), axis=1)


def run_step(step: Step, buffers: dict[str, np.ndarray]) -> np.ndarray:
    def value(operand):
        return buffers[operand.tensor] if operand.tensor is not None else operand.const
    x = value(step.inputs[0])
    if step.kind == "dense":
        return K.dense(x, step.params["w_t"], step.params["bias"])
    if step.kind == "binary":
        return _BINARY[step.op](x, value(step.inputs[1])).astype(F32, copy=False)
    if step.kind == "clip":
        return K.clip(x, step.params["lo"], step.params["hi"])
    if step.op == "softplus":
        return K.softplusf(x, step.params["threshold"])
    return _UNARY[step.op](x)


def execute(program: Program, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(status int32[N], pwm float32[N, 4]) for obs float32[N, obs_dim]."""
    obs = np.ascontiguousarray(obs, dtype=F32)
    n = obs.shape[0]
    ok = _finite_rows(obs)
    safe_obs = np.where(ok[:, None], obs, F32(0.0))
    buffers = {program.input: safe_obs}
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for step in program.steps:
            buffers[step.output] = run_step(step, buffers)
    pwm = buffers[program.output].reshape(n, ACT_DIM).astype(F32, copy=True)
    status = np.where(ok, STATUS_OK, STATUS_NONFINITE_INPUT).astype(np.int32)
    bad_out = ok & ~_finite_rows(pwm)
    status[bad_out] = STATUS_NONFINITE_OUTPUT
    pwm[status != STATUS_OK] = FAILSAFE_PWM
    return status, pwm


class ReferencePolicy:
    """Callable numpy policy of an ONNX file: obs (18,) or (N, 18) -> pwm (4,) or (N, 4)
    (the observation width is the file's layout: 18 for "base")."""

    def __init__(self, onnx_path):
        self.program = load_program(onnx_path)

    def run(self, obs) -> tuple[np.ndarray, np.ndarray]:
        """(status, pwm) with the shapes of obs: status () or (N,), pwm (4,) or (N, 4)."""
        obs = np.asarray(obs, dtype=F32)
        single = obs.ndim == 1
        batch = obs.reshape(-1, self.program.size(self.program.input))
        status, pwm = execute(self.program, batch)
        return (status[0], pwm[0]) if single else (status, pwm)

    def __call__(self, obs) -> np.ndarray:
        return self.run(obs)[1]

    # The flight engine's BatchController.
    def reset(self, n: int = 1) -> None:
        """Stateless."""

    def batch(self, obs) -> np.ndarray:
        return self.run(np.asarray(obs, dtype=F32).reshape(-1, self.program.size(self.program.input)))[1]
