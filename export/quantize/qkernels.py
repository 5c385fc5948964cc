"""Integer kernels of quantised policies, mirrored operation for operation in numpy.

Each function is the executable specification of a kernel in c_runtime/src/qp_q*.c
(qp_qkernels.h). Integer sums are exact in int64 here and cannot overflow int32 in C (the
bound is proved per neuron by qprogram.accumulator_bound), so their order does not matter:
integer addition is associative. The two float boundary kernels perform the same single
float32 multiply as the C, followed by exact steps only.
"""

from __future__ import annotations

import numpy as np

F32 = np.float32
I64 = np.int64
Q8_MAX, Q16_MAX = 127, 32767
LUT8_SIZE, LUT16_SIZE = 256, 513
LUT16_STEP = 128           # input units between two int16 table nodes


def round_shift(p, shift) -> np.ndarray:
    """round_half_away(p / 2^shift) for int64 p, |p| < 2^62, 1 <= shift <= 62 (qp_qmath.h)."""
    p = np.asarray(p, dtype=I64)
    shift = np.asarray(shift, dtype=I64)
    r = (np.abs(p) + np.left_shift(I64(1), shift - 1)) >> shift
    return np.where(p < 0, -r, r)


def requant(acc, mult, shift, qmax: int) -> np.ndarray:
    """qp_requant: saturated round_half_away(acc * mult / 2^shift)."""
    r = round_shift(np.asarray(acc, I64) * np.asarray(mult, I64), shift)
    return np.clip(r, -qmax, qmax)


def qdense(x, w_q, bias_q, mult, shift, qmax: int) -> np.ndarray:
    """qp_qdense_s8/s16 over a batch: x int (N, n_in), w_q int8 (n_out, n_in) -> (N, n_out);
    one multiplier per neuron, one shift per layer."""
    acc = np.asarray(bias_q, I64)[None, :] + np.asarray(x, I64) @ np.asarray(w_q, I64).T
    return requant(acc, np.asarray(mult, I64)[None, :], shift, qmax)


def qlut8(x, table) -> np.ndarray:
    """qp_qlut_s8: table[x + 128]."""
    return np.asarray(table)[np.asarray(x, I64) + 128]


def qlut16(x, table) -> np.ndarray:
    """qp_qlut_s16: linear between the nodes of a 513-entry table, rounded half away."""
    u = np.asarray(x, I64) + 32768
    t = np.asarray(table, I64)
    lo, hi = t[u >> 7], t[(u >> 7) + 1]
    return lo + round_shift((hi - lo) * (u & 127), 7)


def quantize(x, inv_scale, qmax: int) -> np.ndarray:
    """qp_quantize_s8/s16: round_half_away(clamp(x * inv_scale, -qmax, qmax)) (NaN -> -qmax)."""
    q = F32(qmax)
    with np.errstate(over="ignore", invalid="ignore"):
        v = np.asarray(x, F32) * np.asarray(inv_scale, F32)
    v = np.where(~(v >= -q), -q, v)
    v = np.where(v > q, q, v).astype(F32)
    a = np.abs(v)
    t = a.astype(np.int32)
    t = t + ((a - t.astype(F32)) >= F32(0.5)).astype(np.int32)
    return np.where(v < 0, -t, t).astype(I64)


def dequantize(q, scale) -> np.ndarray:
    """qp_dequantize_s8/s16: (float)q * scale in float32."""
    return np.asarray(q).astype(F32) * F32(scale)
