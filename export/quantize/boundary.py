"""The two boundaries of a quantised policy in integers: no float arithmetic on the target.

Input: the head (a chain of Add/Sub/Mul/Div by constants, then Clips the quantiser implies)
is one affine map per channel, so with the quantiser's scale q = clamp(round((obs - C) * G)),
G > 0. The C decodes obs from its IEEE-754 bits to d = round(obs * 2^frac), then
q = round((d - offset) * mult / 2^shift) with a 32-bit mult in [2^31, 2^32) per channel and
one shift in 33 .. 63 (so the rounding is a high word and a 32-bit shift). frac is set per
channel from the shift, and the shift is the largest for which every channel's |C| plus its
quantised range is at most 2^29 decoded units: a value past 2^30 saturates where the
quantiser does.

Output: the tail must be an affine map of one core tensor (a scale, an offset: a sigmoid
times 100) or the Beta mean gain * a / (a + b), a and b affine in two core tensors (softplus
+ 1 of each head). Its fixed-point value is written as float bits (qp_qaffine / qp_qratio).

All derivation is float64 at export time; rounding half away from zero as everywhere else.
The integer policy moves from the float one by these roundings: the decoded input has
2^(shift - 32) units per quantisation level or more (2^10 to 2^20 on our policies), the Beta
mean 16 bits; both far below one activation level.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadpilot.export.ops.binary import Binary
from quadpilot.export.ops.clip import Clip
from quadpilot.export.ops.step import Step
from quadpilot.export.quantize.partition import QuantizeError
from quadpilot.export.quantize.scales import round_half_away

DECODE_RANGE_BITS = 29     # |offset| + quantised range <= 2^29 decoded units
AFFINE_BITS = 30           # |q * mult + offset| <= 2^30 (+ rounding) < 2^31
RATIO_SUM_BITS = 30        # a + b < 2^31 (qp_qratio.c)
RATIO_DROP = 7             # a and a + b are divided by 2^7 before the 16-bit quotient
RATIO_BITS = 16
GAIN_BITS = 15             # gain < 2^15: r * gain < 2^31


@dataclass(frozen=True)
class InputQuantizer:
    """qp_quantize_*'s parameters: per channel (qp_qin and frac), and one shift."""
    offset: np.ndarray   # int64 [n], |offset| <= 2^29
    mult: np.ndarray     # int64 [n], 2^31 <= mult < 2^32
    frac: np.ndarray     # int64 [n], fits int8_t
    shift: int           # 33 .. 63


@dataclass(frozen=True)
class AffineOut:
    """qp_qaffine_*: y = (q * mult + offset) * 2^-exp, q from core tensor `tensor`."""
    tensor: str
    mult: int
    offset: int
    exp: int


@dataclass(frozen=True)
class RatioOut:
    """qp_qratio_*: y = r * gain * 2^-exp, r = 2^16 a / (a + b), a = qa * mult_a + offset_a."""
    tensor_a: str
    tensor_b: str
    mult_a: int
    offset_a: int
    mult_b: int
    offset_b: int
    gain: int
    exp: int


def _operands(step: Step, cur: str) -> tuple[np.ndarray | None, bool]:
    """(the constant operand, whether the tensor is the first operand) of a binary step."""
    x, c = step.inputs
    if x.tensor == cur and c.const is not None:
        return np.asarray(c.const, np.float64), True
    if c.tensor == cur and x.const is not None:
        return np.asarray(x.const, np.float64), False
    return None, True


def _refuse_head(step: Step) -> QuantizeError:
    return QuantizeError(f"node {step.node!r}: the integer input boundary takes an affine "
                         "observation normalisation (Add/Sub/Mul/Div by constants, then a "
                         f"Clip the quantiser implies), not this {step.op}")


def head_affine(head: list[Step], source: str, n: int, inv: np.ndarray, qmax: int
                ) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) float64 [n] with head(obs) = obs * A + B wherever the quantiser does not
    saturate; source is the program input, inv the quantiser's multipliers."""
    a, b, cur, clipped = np.ones(n), np.zeros(n), source, False
    for step in head:
        if isinstance(step, Clip):
            lo, hi = float(step.lo), float(step.hi)
            if not (np.all(lo * inv <= 0.5 - qmax) and np.all(hi * inv >= qmax - 0.5)):
                raise _refuse_head(step)
            clipped, cur = True, step.output
            continue
        c, first = _operands(step, cur)
        if clipped or c is None or step.op not in ("add", "sub", "mul", "div") or (
                step.op == "div" and not first):
            raise _refuse_head(step)
        c = np.broadcast_to(c, (n,))
        if step.op == "add":
            b = b + c
        elif step.op == "sub":
            a, b = (a, b - c) if first else (-a, c - b)
        elif step.op == "mul":
            a, b = a * c, b * c
        else:
            a, b = a / c, b / c
        cur = step.output
    return a, b


def input_quantizer(head: list[Step], source: str, inv: np.ndarray, qmax: int
                    ) -> InputQuantizer:
    """The integer quantiser of q = clamp(round(head(obs) * inv), -qmax, qmax)."""
    inv = np.asarray(inv, np.float64)
    a, b = head_affine(head, source, len(inv), inv, qmax)
    with np.errstate(divide="ignore", invalid="ignore"):
        gain, centre = a * inv, -b / a
    if not np.all(np.isfinite(gain) & np.isfinite(centre) & (gain > 0)):
        raise QuantizeError("the observation normalisation must scale every channel by a "
                            "positive finite factor")
    g_exp = [math.frexp(g)[1] for g in gain]         # g = m 2^e, 0.5 <= m < 1
    reach_exp = [math.frexp(abs(c) + (qmax + 1) / g)[1] for g, c in zip(gain, centre)]
    # frac = shift - 32 + e puts mult = g 2^(shift - frac) in [2^31, 2^32); the reach
    # (past it every input saturates) times 2^frac must stay <= 2^29.
    shift = min(2 * 32 - 1, min(DECODE_RANGE_BITS + 32 - r - e for r, e in zip(reach_exp, g_exp)))
    offset, mult, frac = [], [], []
    for g, c, e in zip(gain, centre, g_exp):
        f = shift - 32 + e
        m = min(math.floor(g * 2.0 ** (shift - f) + 0.5), 2**32 - 1)   # 2^32 is one off
        offset.append(int(round_half_away(c * 2.0**f)))
        mult.append(m)
        frac.append(f)
    if shift < 33 or not all(-128 <= f <= 127 for f in frac):
        raise QuantizeError("an observation channel's normalisation is out of the integer "
                            "quantiser's range (an offset too far from zero for its scale)")
    return InputQuantizer(np.array(offset, np.int64), np.array(mult, np.int64),
                          np.array(frac, np.int64), int(shift))


# Output boundary: each tail tensor as a symbolic value over core tensors.
@dataclass(frozen=True)
class _Aff:          # q[tensor] * a + b
    tensor: str
    a: float
    b: float


@dataclass(frozen=True)
class _Sum:          # x + y
    x: _Aff
    y: _Aff


@dataclass(frozen=True)
class _Ratio:        # k * num / (num + other)
    num: _Aff
    other: _Aff
    k: float


def _refuse_tail(step: Step) -> QuantizeError:
    return QuantizeError(f"node {step.node!r}: the integer output boundary takes an affine "
                         "map of the network's output or the Beta mean k a / (a + b), not "
                         f"this {step.op}")


def _scalar(step: Step, j: int) -> float | None:
    c = step.inputs[j].const
    return None if c is None or np.size(c) != 1 else float(np.asarray(c).reshape(-1)[0])


def _tail_step(step: Step, values: dict):
    if not isinstance(step, Binary):
        raise _refuse_tail(step)
    x, y = (values.get(o.tensor) for o in step.inputs)
    cx, cy = _scalar(step, 0), _scalar(step, 1)
    op = step.op
    if isinstance(x, _Aff) and cy is not None and op in ("add", "sub", "mul", "div"):
        return {"add": _Aff(x.tensor, x.a, x.b + cy), "sub": _Aff(x.tensor, x.a, x.b - cy),
                "mul": _Aff(x.tensor, x.a * cy, x.b * cy),
                "div": _Aff(x.tensor, x.a / cy, x.b / cy)}[op]
    if isinstance(y, _Aff) and cx is not None and op in ("add", "sub", "mul"):
        return {"add": _Aff(y.tensor, y.a, y.b + cx), "sub": _Aff(y.tensor, -y.a, cx - y.b),
                "mul": _Aff(y.tensor, y.a * cx, y.b * cx)}[op]
    if op == "add" and isinstance(x, _Aff) and isinstance(y, _Aff):
        return _Sum(x, y)
    if op == "div" and isinstance(x, _Aff) and isinstance(y, _Sum) and x in (y.x, y.y):
        return _Ratio(x, y.y if x == y.x else y.x, 1.0)
    if isinstance(x, _Ratio) and cy is not None and op in ("mul", "div"):
        return _Ratio(x.num, x.other, x.k * cy if op == "mul" else x.k / cy)
    if isinstance(y, _Ratio) and cx is not None and op == "mul":
        return _Ratio(y.num, y.other, y.k * cx)
    raise _refuse_tail(step)


def _exp_for(bound: float, bits: int) -> int:
    """The exponent e with bound * 2^e <= 2^bits."""
    return bits - math.frexp(bound)[1] if bound > 0 else 0


def _affine_out(v: _Aff, q_range: tuple[int, int]) -> AffineOut:
    exp = _exp_for(max(abs(q) for q in q_range) * abs(v.a) + abs(v.b), AFFINE_BITS)
    if not -96 <= exp <= 126:          # qp_fixed_to_float's results stay normal floats
        raise QuantizeError(f"the output scale {v.a:.3g} is out of the integer range")
    return AffineOut(v.tensor, int(round_half_away(v.a * 2.0**exp)),
                     int(round_half_away(v.b * 2.0**exp)), exp)


def _ratio_out(v: _Ratio, ranges: dict) -> RatioOut:
    def extremes(aff, exp):
        m, o = int(round_half_away(aff.a * 2.0**exp)), int(round_half_away(aff.b * 2.0**exp))
        vals = [q * m + o for q in ranges[aff.tensor]]
        return m, o, min(vals), max(vals)
    top = sum(max(abs(q * f.a + f.b) for q in ranges[f.tensor]) for f in (v.num, v.other))
    exp = _exp_for(top, RATIO_SUM_BITS)
    ma, oa, lo_a, hi_a = extremes(v.num, exp)
    mb, ob, lo_b, hi_b = extremes(v.other, exp)
    gain_exp = _exp_for(abs(v.k), GAIN_BITS)
    gain = int(round_half_away(v.k * 2.0**gain_exp))
    if gain >= 2**GAIN_BITS:           # rounded up to 2^15
        gain_exp -= 1
        gain = int(round_half_away(v.k * 2.0**gain_exp))
    out_exp = RATIO_BITS + gain_exp
    q_top = max(abs(q) for f in (v.num, v.other) for q in ranges[f.tensor])
    if not (lo_a >= 0 and lo_b >= 0 and lo_a + lo_b >= 2**RATIO_DROP
            and hi_a + hi_b < 2**31 and q_top * max(abs(ma), abs(mb)) < 2**31   # int32 in C
            and 0 < gain < 2**GAIN_BITS and -96 <= out_exp <= 126):
        raise QuantizeError("the Beta mean's terms must be positive over the whole integer "
                            f"range (a in [{lo_a}, {hi_a}], b in [{lo_b}, {hi_b}] at 2^-{exp})"
                            f" and its gain {v.k:.3g} positive")
    return RatioOut(v.num.tensor, v.other.tensor, ma, oa, mb, ob, gain, out_exp)


def output_map(tail: list[Step], output: str, scales: dict, ranges: dict
               ) -> AffineOut | RatioOut:
    """The integer output boundary of the tail. scales: core output -> float64 scale;
    ranges: core output -> (lowest, highest) integer it can hold."""
    values: dict = {t: _Aff(t, float(s), 0.0) for t, s in scales.items()}
    for step in tail:
        values[step.output] = _tail_step(step, values)
    v = values.get(output)
    if isinstance(v, _Aff):
        return _affine_out(v, ranges[v.tensor])
    if isinstance(v, _Ratio):
        return _ratio_out(v, ranges)
    raise QuantizeError("the network's output is not an affine map or a Beta mean of the "
                        "integer core's outputs")
