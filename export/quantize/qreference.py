"""The numpy integer reference of a quantised policy: the oracle for the generated C's bits.

It performs the operations of quadpilot_policy() in policy.c, all on integers: qp_quantize
(the observation's bits to in[]), the integer core (c_runtime/mirror/qkernels.py), then
qp_qaffine or qp_qratio (out[] to the action's bits); a row with a non-finite observation
gets the failsafe, as in export/reference.py.
"""

from __future__ import annotations

import numpy as np

from quadpilot.export.mirror import qkernels as QK
from quadpilot.export.quantize.boundary import AffineOut
from quadpilot.export.quantize.qprogram import QProgram
from quadpilot.export.reference import (STATUS_NONFINITE_INPUT, STATUS_NONFINITE_OUTPUT,
                                        STATUS_OK, _finite_rows)

F32 = np.float32


def run_core(qprog: QProgram, q_in: np.ndarray) -> dict[str, np.ndarray]:
    """Integer tensors of the core for quantised inputs q_in int (N, n_in)."""
    bufs = {qprog.parts.head_output: np.asarray(q_in, np.int64)}
    for step in qprog.core:
        bufs[step.output] = step.reference(bufs[step.source], qprog.mode)
    return bufs


def policy_q(qprog: QProgram, q_in: np.ndarray) -> np.ndarray:
    """quadpilot_policy_q: out int (N, out_dim), the output tensors concatenated."""
    bufs = run_core(qprog, q_in)
    return np.concatenate([bufs[t] for t in qprog.parts.outputs], axis=1)


def quantize_input(qprog: QProgram, obs: np.ndarray) -> np.ndarray:
    """qp_quantize: int (N, n_in) for finite obs (N, obs_dim)."""
    p = qprog.qin
    return QK.quantize(obs, p.offset, p.mult, p.frac, p.shift, qprog.in_qmax)


def output_boundary(qprog: QProgram, q_out: np.ndarray) -> np.ndarray:
    """qp_qaffine / qp_qratio: float32 (N, act_dim) from quadpilot_policy_q's out[]."""
    offsets, p = qprog.out_offsets(), qprog.qout

    def q(t):
        return q_out[:, offsets[t]:offsets[t] + qprog.program.size(t)]
    if isinstance(p, AffineOut):
        return QK.qaffine(q(p.tensor), p.mult, p.offset, p.exp)
    return QK.qratio(q(p.tensor_a), q(p.tensor_b), p.mult_a, p.offset_a, p.mult_b, p.offset_b,
                     p.gain, p.exp)


def execute(qprog: QProgram, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(status int32[N], act float32[N, act_dim]) exactly as quadpilot_policy() computes
    them; failsafe and act_dim from the program's contract, as in export/reference.py."""
    obs = np.ascontiguousarray(obs, dtype=F32)
    ok = _finite_rows(obs)
    q_out = policy_q(qprog, quantize_input(qprog, np.where(ok[:, None], obs, F32(0.0))))
    act = output_boundary(qprog, q_out).astype(F32, copy=True)
    status = np.where(ok, STATUS_OK, STATUS_NONFINITE_INPUT).astype(np.int32)
    status[ok & ~_finite_rows(act)] = STATUS_NONFINITE_OUTPUT
    act[status != STATUS_OK] = np.asarray(qprog.program.contract.failsafe, F32)
    return status, act


class QReferencePolicy:
    """Callable integer reference: obs (D,) or (N, D) -> act, like ReferencePolicy."""

    def __init__(self, qprog: QProgram):
        self.qprog = qprog
        self.program = qprog.program     # as ReferencePolicy: the float program's shapes

    def run(self, obs) -> tuple[np.ndarray, np.ndarray]:
        obs = np.asarray(obs, dtype=F32)
        single = obs.ndim == 1
        status, act = execute(self.qprog, obs.reshape(-1, self.qprog.program.size(
            self.qprog.program.input)))
        return (status[0], act[0]) if single else (status, act)

    def __call__(self, obs) -> np.ndarray:
        return self.run(obs)[1]

    # The flight engine's BatchController, like ReferencePolicy.
    def reset(self, n: int = 1) -> None:
        """Stateless."""

    def batch(self, obs) -> np.ndarray:
        return self.run(np.asarray(obs, dtype=F32).reshape(-1, self.qprog.program.size(
            self.qprog.program.input)))[1]
