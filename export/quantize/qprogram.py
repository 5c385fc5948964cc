"""Post-training quantisation of a lowered float program into integer core steps.

Weights: int8, symmetric, one scale per output neuron. Activations: int8 or int16
(`mode`), symmetric, one scale per tensor, from the calibration range (the observation
gets one scale per channel, folded into the first layer's weights: w[j][k] * s_k is
quantised per neuron, so each input channel uses its full integer range). Sums: int32,
requantised by a Q31 multiplier and shift. Activations: tables generated from the float
reference kernels over every representable input (int8) or 513 nodes (int16).

Accumulator bound (why no int32 sum overflows): for neuron j the C computes
    acc = bias[j] + w[j][0] x[0] + ... + w[j][k] x[k],   k = 0 .. n_in - 1,
with |x[k]| <= QMAX (the saturating quantiser and requantiser guarantee it) and |w| <= 127,
so every partial sum satisfies |acc| <= |bias[j]| + sum_k |w[j][k]| * QMAX = bound[j].
`accumulator_bound` computes bound[j] exactly (Python integers) and the export is refused
unless bound[j] <= INT32_MAX for every neuron (tests/test_quantize.py checks both sides).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from quadpilot.export.onnx_graph import Program, Step
from quadpilot.export.quantize import scales as S
from quadpilot.export.quantize.partition import Parts, QuantizeError, partition
from quadpilot.export.reference import run_step

F32 = np.float32
INT32_MAX = 2**31 - 1
MODES = tuple(S.ACT_QMAX)
SATURATING = ("tanh", "sigmoid")


@dataclass(frozen=True)
class QProgram:
    mode: str                       # "int8" | "int16x8"
    program: Program                # the float program it came from (metadata, shapes)
    parts: Parts                    # head / core / tail (core holds the float steps)
    core: list[Step]                # the core steps with integer parameters
    in_inv_scale: np.ndarray        # float32 [n]: q = x * inv_scale at the input boundary
    out_scale: dict[str, np.float32]  # output tensor -> float32 dequantisation scale
    scales: dict[str, np.ndarray]   # core tensor -> float64 scale (per channel for the input)

    @property
    def qmax(self) -> int:
        return S.ACT_QMAX[self.mode]

    @property
    def act_dtype(self):
        return np.int8 if self.mode == "int8" else np.int16

    def out_offsets(self) -> dict[str, int]:
        """Offset of each output tensor in quadpilot_policy_q's out[]."""
        offsets, at = {}, 0
        for t in self.parts.outputs:
            offsets[t] = at
            at += self.program.size(t)
        return offsets

    @property
    def out_dim(self) -> int:
        return sum(self.program.size(t) for t in self.parts.outputs)


def record(program: Program, obs: np.ndarray) -> dict[str, np.ndarray]:
    """Every tensor of the float reference on obs (finite rows only)."""
    obs = np.asarray(obs, F32)
    buffers = {program.input: obs[np.all(np.isfinite(obs), axis=1)]}
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for step in program.steps:
            buffers[step.output] = run_step(step, buffers)
    return buffers


def accumulator_bound(w_q: np.ndarray, bias_q: np.ndarray, in_qmax: int) -> list[int]:
    """max |partial sum| of each neuron, exactly (see the module docstring)."""
    return [abs(int(b)) + sum(abs(int(w)) for w in row) * in_qmax
            for row, b in zip(w_q, bias_q)]


def _consumers(steps: list[Step], tensor: str) -> list[Step]:
    return [s for s in steps if any(o.tensor == tensor for o in s.inputs)]


def _dense(step: Step, s_in, s_out: float, qmax: int) -> Step:
    w_eff = step.params["w_t"].T.astype(np.float64) * np.broadcast_to(s_in, (step.params["w_t"].shape[0],))
    s_w = S.weight_scales(w_eff)
    w_q = np.clip(S.round_half_away(w_eff / s_w[:, None]), -S.W_MAX, S.W_MAX).astype(np.int8)
    bias = step.params["bias"]
    bias_q = S.round_half_away(np.zeros(len(s_w)) if bias is None else bias / s_w)
    bound = accumulator_bound(w_q, bias_q, qmax)
    if max(bound) > INT32_MAX:
        j = int(np.argmax(bound))
        raise QuantizeError(f"node {step.node!r}: neuron {j} could reach {bound[j]} > INT32_MAX "
                            f"(|bias| + sum |w| x {qmax}); use --quantize int8 or smaller biases")
    mults = [S.multiplier(float(s) / s_out, step.node) for s in s_w]
    params = {"w_q": w_q, "bias_q": bias_q.astype(np.int32),
              "mult": np.array([m for m, _ in mults], np.int32),
              "shift": np.array([s for _, s in mults], np.uint8),
              "w_scale": s_w, "bound": np.array(bound, np.int64)}
    return replace(step, params=params)


def lut_grid(mode: str) -> np.ndarray:
    """The integer inputs at which a table is tabulated (qp_qlut_s8 / qp_qlut_s16)."""
    if mode == "int8":
        return np.arange(-128, 128, dtype=np.int64)
    return np.arange(513, dtype=np.int64) * 128 - 32768


def _lut(step: Step, s_in: float, mode: str) -> tuple[Step, float]:
    qmax = S.ACT_QMAX[mode]
    x = (lut_grid(mode) * s_in).astype(F32)
    with np.errstate(over="ignore"):
        y = run_step(step, {step.inputs[0].tensor: x}).astype(np.float64)
    s_out = float(S.amax(y)) / qmax
    table = np.clip(S.round_half_away(y / s_out), -qmax, qmax)
    dtype = np.int8 if mode == "int8" else np.int16
    return replace(step, kind="unary", params={"table": table.astype(dtype)}), s_out


def quantize_program(program: Program, calibration: np.ndarray, mode: str) -> QProgram:
    if mode not in MODES:
        raise QuantizeError(f"unknown quantisation {mode!r}; choose from {', '.join(MODES)}")
    parts = partition(program)
    qmax = S.ACT_QMAX[mode]
    rec = record(program, calibration)
    if len(rec[program.input]) == 0:
        raise QuantizeError("the calibration set has no finite observation")
    x_in = rec[parts.head_output]
    per_channel = all(s.kind == "dense" for s in _consumers(parts.core, parts.head_output))
    a_in = S.amax(x_in, axis=0) if per_channel else np.full(x_in.shape[1], S.amax(x_in))
    inv = (qmax / a_in).astype(F32)
    scales: dict[str, np.ndarray] = {parts.head_output: 1.0 / inv.astype(np.float64)}
    core = []
    for step in parts.core:
        s_in = scales[step.inputs[0].tensor]
        if step.kind == "dense":
            a = float(S.amax(rec[step.output]))
            users = _consumers(parts.core + parts.tail, step.output)
            if users and all(u in parts.core and u.op in SATURATING for u in users):
                a = min(a, min(S.saturation_input(u.op, qmax) for u in users))
            core.append(_dense(step, s_in, a / qmax, qmax))
            scales[step.output] = np.float64(a / qmax)
        else:
            lut, s_out = _lut(step, float(np.max(s_in)), mode)
            core.append(lut)
            scales[step.output] = np.float64(s_out)
    out_scale = {t: F32(scales[t]) for t in parts.outputs}
    return QProgram(mode, program, parts, core, inv, out_scale, scales)
