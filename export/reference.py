"""The numpy reference executor of a lowered ONNX policy: bit-exact with the generated C.

It runs the same `Program` steps as codegen/ emits, each by its own `reference` (the numpy
mirror of the c_runtime kernels, c_runtime/mirror/kernels.py), vectorised across the batch
only. A row with a non-finite observation gets the failsafe
output and status STATUS_NONFINITE_INPUT, exactly as quadpilot_policy() does.
"""

from __future__ import annotations

import numpy as np

from quadpilot.export.onnx_graph import Program, load_program
from quadpilot.export.ops.step import Step

F32 = np.float32
STATUS_OK = 0
STATUS_NONFINITE_INPUT = 1
STATUS_NONFINITE_OUTPUT = 2


def _finite_rows(x: np.ndarray) -> np.ndarray:
    exp_field = x.view(np.uint32) & np.uint32(0x7F800000)
    return np.all(exp_field != np.uint32(0x7F800000), axis=1)


def run_step(step: Step, buffers: dict[str, np.ndarray]) -> np.ndarray:
    """The step's output from the batches of its input tensors."""
    return step.reference(lambda o: buffers[o.tensor] if o.tensor is not None else o.const)


def execute(program: Program, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(status int32[N], act float32[N, act_dim]) for obs float32[N, obs_dim]; rows with a
    non-finite observation (or output) get the contract's failsafe values."""
    obs = np.ascontiguousarray(obs, dtype=F32)
    n = obs.shape[0]
    ok = _finite_rows(obs)
    safe_obs = np.where(ok[:, None], obs, F32(0.0))
    buffers = {program.input: safe_obs}
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for step in program.steps:
            buffers[step.output] = run_step(step, buffers).reshape(n, -1)
    act = buffers[program.output].reshape(n, program.contract.act_dim).astype(F32, copy=True)
    status = np.where(ok, STATUS_OK, STATUS_NONFINITE_INPUT).astype(np.int32)
    bad_out = ok & ~_finite_rows(act)
    status[bad_out] = STATUS_NONFINITE_OUTPUT
    act[status != STATUS_OK] = np.asarray(program.contract.failsafe, F32)
    return status, act


class ReferencePolicy:
    """Callable numpy policy of an ONNX file: obs (D,) or (N, D) -> act (M,) or (N, M)
    (D and M from its contract: 18 and 4 for our own "base" layout)."""

    def __init__(self, onnx_path, contract=None):
        self.program = load_program(onnx_path, contract)

    def run(self, obs) -> tuple[np.ndarray, np.ndarray]:
        """(status, act) with the shapes of obs: status () or (N,), act (M,) or (N, M)."""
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
        n_in = self.program.size(self.program.input)
        return self.run(np.asarray(obs, dtype=F32).reshape(-1, n_in))[1]
