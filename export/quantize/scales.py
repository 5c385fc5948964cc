"""Scales of a quantised policy: calibration ranges, per-neuron weight scales, and the
fixed-point multiplier and shift that replace each float scale ratio.

All derivation is float64 at export time; what C and numpy execute is integers (and the two
float32 boundary constants), stored in the generated files.
"""

from __future__ import annotations

import math

import numpy as np

from quadpilot.export.quantize.partition import QuantizeError

W_MAX = 127                 # int8 weights in [-127, 127]: symmetric, |w| never 128
MAX_SHIFT = 62              # qp_round_shift's range
ACT_QMAX = {"int8": 127, "int16x8": 32767}


def round_half_away(v) -> np.ndarray:
    """The rounding of the integer path (qp_qmath.h), on float64 values at export time."""
    v = np.asarray(v, dtype=np.float64)
    return np.sign(v) * np.floor(np.abs(v) + 0.5)


def amax(values: np.ndarray, axis=None) -> np.ndarray:
    """Largest magnitude (a zero range becomes 1: any scale represents an all-zero tensor)."""
    a = np.max(np.abs(np.asarray(values, np.float64)), axis=axis)
    return np.where(a > 0, a, 1.0)


def saturation_input(op: str, out_qmax: int) -> float | None:
    """The input beyond which tanh/sigmoid round to their limit at out_qmax levels: a wider
    pre-activation range only spends levels on inputs that all give the same output."""
    if op == "tanh":
        return math.atanh(1.0 - 0.5 / out_qmax)
    if op == "sigmoid":
        return math.log(2.0 * out_qmax)
    return None


def multiplier(ratio: float, node: str) -> tuple[int, int]:
    """(mult, shift) with mult / 2^shift == ratio to 31 significant bits, mult < 2^31."""
    if not ratio > 0 or not math.isfinite(ratio):
        raise QuantizeError(f"node {node!r}: scale ratio {ratio!r} is not a positive number")
    m, e = math.frexp(ratio)             # ratio = m 2^e, 0.5 <= m < 1
    mult = int(round(m * 2**31))
    if mult == 2**31:
        mult, e = 2**30, e + 1
    shift = 31 - e
    if shift > MAX_SHIFT:                # so small that every output rounds to 0
        return 0, 1
    if shift < 1:
        raise QuantizeError(f"node {node!r}: scale ratio {ratio:.3g} is too large for a "
                            f"Q31 multiplier")
    return mult, shift


def weight_scales(w_eff: np.ndarray) -> np.ndarray:
    """One symmetric scale per output neuron (row of w_eff [n_out][n_in])."""
    return amax(w_eff, axis=1) / W_MAX
