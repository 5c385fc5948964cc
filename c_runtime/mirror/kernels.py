"""float32 kernels of the C runtime, mirrored operation for operation in numpy.

Each function here is the executable specification of a file in c_runtime/src/: the same
IEEE-754 single-precision operations in the same order, so the C output and this output are
equal bit for bit. No BLAS and no numpy transcendental functions are used: sums are
accumulated in a fixed order (vectorised only across batch rows and neurons), and exp, log1p,
tanh, sigmoid and softplus are computed with the polynomial algorithms below.

The coefficients are minimax-style least-squares fits (float64, weighted by 1/|f|) rounded to
float32; the accuracy against float64 truth is measured by tests/test_export_kernels.py and
documented in c_runtime/README.md.
"""

from __future__ import annotations

import numpy as np

F32 = np.float32


def _h(text: str) -> np.float32:
    """A float32 constant from a hexadecimal literal (the same literal the C source uses)."""
    value = float.fromhex(text)
    assert float(F32(value)) == value, text
    return F32(value)


# exp: x = k ln2 + r, |r| <= ln2/2, e^r = 1 + r + r^2 P(r), result scaled by 2^k in two steps.
EXP_MIN = _h("-0x1.ap+6")          # -104: below this e^x rounds to 0 in float32
EXP_MAX = _h("0x1.64p+6")          # 89: above this e^x overflows to +inf
LOG2E = _h("0x1.715476p+0")
ROUND_SHIFT = _h("0x1.8p+23")      # adding 1.5 * 2^23 rounds to the nearest integer
LN2_HI = _h("0x1.62e4p-1")         # 15 significant bits: k * LN2_HI is exact for |k| <= 255
LN2_LO = _h("0x1.7f7d1cp-20")
EXP_P = tuple(_h(c) for c in ("0x1p-1", "0x1.5554dep-3", "0x1.5555eap-5",
                              "0x1.120b2ap-7", "0x1.6c37f2p-10"))
EXP_BIAS_OFFSET = 300              # makes the exponent non-negative before halving it

# tanh: |x| < TANH_SMALL: x + x z P(z), z = x^2; else 1 - 2 / (e^(2|x|) + 1).
TANH_SMALL = _h("0x1.4p-1")        # 0.625
TANH_SATURATE = _h("0x1.3p+3")     # 9.5: tanh rounds to 1 beyond
TANH_P = tuple(_h(c) for c in ("-0x1.555556p-2", "0x1.1110e8p-3", "-0x1.ba0878p-5",
                               "0x1.64a52cp-6", "-0x1.11513cp-7", "0x1.2c1eb4p-9"))

# log1p(u), u in [0, 1]: y = 1 + u = 2^k m, m in [sqrt(1/2), sqrt(2)], f = m - 1,
# s = f / (2 + f), log(1 + f) = f - (f^2/2 - s (f^2/2 + R(s^2))), plus the rounding error of
# 1 + u as a first-order correction (u - (y - 1)) / y.
SQRT2 = _h("0x1.6a09e6p+0")
LOG_P = tuple(_h(c) for c in ("0x1.555556p-1", "0x1.9999ecp-2", "0x1.245c38p-2",
                              "0x1.ddd0bcp-3"))

ONE, TWO, HALF, ZERO = F32(1.0), F32(2.0), F32(0.5), F32(0.0)
SIGN_MASK = np.uint32(0x80000000)


def _f32(x) -> np.ndarray:
    return np.asarray(x, dtype=F32)


def _horner(z: np.ndarray, coeffs) -> np.ndarray:
    """c0 + z (c1 + z (c2 + ...)), innermost first, as the C does."""
    acc = np.full_like(z, coeffs[-1])
    for c in reversed(coeffs[:-1]):
        acc = c + z * acc
    return acc


def _abs(x: np.ndarray) -> np.ndarray:
    return (x.view(np.uint32) & ~SIGN_MASK).view(F32)


def expf(x) -> np.ndarray:
    """e^x for finite float32 x (0 below EXP_MIN, +inf above EXP_MAX); c_runtime qp_math.h."""
    x = _f32(x)
    x = np.where(x < EXP_MIN, EXP_MIN, x)
    x = np.where(x > EXP_MAX, EXP_MAX, x)
    kf = (x * LOG2E + ROUND_SHIFT) - ROUND_SHIFT
    r = (x - kf * LN2_HI) - kf * LN2_LO
    p = ONE + (r + (r * r) * _horner(r, EXP_P))
    k = kf.astype(np.int32)
    k1 = ((k + EXP_BIAS_OFFSET) >> 1) - EXP_BIAS_OFFSET // 2
    k2 = k - k1
    s1 = ((k1 + 127).astype(np.uint32) << 23).view(F32)
    s2 = ((k2 + 127).astype(np.uint32) << 23).view(F32)
    with np.errstate(over="ignore"):  # e^x beyond EXP_MAX is +inf by design
        return (p * s1) * s2


def expf_nonneg(x) -> np.ndarray:
    """e^x for x in [0, 174] with one 2^k factor (qp_expf_nonneg; same bits as expf there)."""
    x = _f32(x)
    kf = (x * LOG2E + ROUND_SHIFT) - ROUND_SHIFT
    r = (x - kf * LN2_HI) - kf * LN2_LO
    p = ONE + (r + (r * r) * _horner(r, EXP_P))
    return p * ((kf.astype(np.int32) + 127).astype(np.uint32) << 23).view(F32)


def log1pf(u) -> np.ndarray:
    """log(1 + u) for float32 u in [0, 1]; c_runtime qp_math.h."""
    u = _f32(u)
    y = ONE + u
    corr = (u - (y - ONE)) / y
    big = y > SQRT2
    m = np.where(big, y * HALF, y)
    k = np.where(big, ONE, ZERO)
    f = m - ONE
    s = f / (TWO + f)
    z = s * s
    r = z * _horner(z, LOG_P)
    hfsq = HALF * (f * f)
    lg = f - (hfsq - s * (hfsq + r))
    return k * LN2_HI + (lg + (k * LN2_LO + corr))


def tanhf(x) -> np.ndarray:
    """Odd polynomial near 0 (no cancellation), exp-based beyond; sign copied from x."""
    x = _f32(x)
    a = _abs(x)
    z = a * a
    small = a + a * (z * _horner(z, TANH_P))
    al = np.where(a > TANH_SATURATE, TANH_SATURATE, a)
    large = ONE - TWO / (expf_nonneg(al + al) + ONE)
    y = np.where(a < TANH_SMALL, small, large)
    return (y.view(np.uint32) | (x.view(np.uint32) & SIGN_MASK)).view(F32)


def sigmoidf(x) -> np.ndarray:
    """1 / (1 + e^-x), computed as e^-|x| based so that neither branch overflows."""
    x = _f32(x)
    e = expf(-_abs(x))
    d = ONE + e
    d_err = e - (d - ONE)                 # exact rounding error of 1 + e (e <= 1)
    q = np.where(x >= ZERO, ONE, e) / d
    return q - q * (d_err / d)            # first-order correction for that error


def softplusf(x, threshold: np.float32 | None = None) -> np.ndarray:
    """log(1 + e^x) = max(x, 0) + log1p(e^-|x|); with a threshold T, x > T gives x (torch)."""
    x = _f32(x)
    y = np.where(x > ZERO, x, ZERO) + log1pf(expf(-_abs(x)))
    if threshold is not None:
        y = np.where(x > F32(threshold), x, y)
    return y


def relu(x) -> np.ndarray:
    x = _f32(x)
    return np.where(x > ZERO, x, ZERO)


def clip(x, lo: np.float32, hi: np.float32) -> np.ndarray:
    x = _f32(x)
    return np.where(x < lo, lo, np.where(x > hi, hi, x))


DENSE_SMALL_BATCH = 32
"""Up to this many rows, dense() sums all products with one np.add.accumulate (fast for
single calls); above, it loops over k on whole (N, M) arrays. Both add the same products
in the same order, so they give the same bits."""


def dense(x, w_t: np.ndarray, bias: np.ndarray | None = None) -> np.ndarray:
    """y[j] = (sum over k in order of x[k] w_t[k][j]) + bias[j]; x (N, K), w_t (K, M).

    The running sum starts at 0 (so a first product of -0 becomes +0, as in the C) and adds
    the products one k at a time (np.add.accumulate is sequential by definition)."""
    x = _f32(x)
    w_t = _f32(w_t)
    if x.shape[0] <= DENSE_SMALL_BATCH:
        prod = x[:, :, None] * w_t[None, :, :]
        prod[:, 0] = ZERO + prod[:, 0]
        acc = np.add.accumulate(prod, axis=1)[:, -1]
    else:
        acc = np.zeros((x.shape[0], w_t.shape[1]), dtype=F32)
        for k in range(w_t.shape[0]):
            acc = acc + x[:, k:k + 1] * w_t[k]
    if bias is not None:
        acc = acc + _f32(bias)
    return acc


# -- elementwise kernels of foreign actors (one C file each in c_runtime/src) ----------------

EXPM1_LOW = _h("-0x1p+5")          # -32: e^x - 1 rounds to -1 below
EXPM1_HIGH = _h("0x1.6p+6")        # 88: keeps 2^k finite (only x <= 0 is used by Elu/Selu)
SPLIT = _h("0x1.002p+12")          # 2^12 + 1: Veltkamp split of a float32 into 12 + 12 bits
MUL_ADD_LIMIT = _h("0x1p+100")     # |x| is clamped here so that x * SPLIT cannot overflow


def expm1f(x) -> np.ndarray:
    """e^x - 1 without cancellation: x = k ln2 + r, 2^k (r + r^2 P(r)) + (2^k - 1), where
    r + r^2 P(r) is e^r - 1 with exp's polynomial; x clamped to [-32, 88] (qp_math.h)."""
    x = _f32(x)
    x = np.where(x < EXPM1_LOW, EXPM1_LOW, np.where(x > EXPM1_HIGH, EXPM1_HIGH, x))
    kf = (x * LOG2E + ROUND_SHIFT) - ROUND_SHIFT
    r = (x - kf * LN2_HI) - kf * LN2_LO
    p = r + (r * r) * _horner(r, EXP_P)
    s = ((kf.astype(np.int32) + 127).astype(np.uint32) << 23).view(F32)
    return s * p + (s - ONE)


def _split(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c = SPLIT * a
    hi = c - (c - a)
    return hi, a - hi


def mul_add(a, x, b) -> np.ndarray:
    """a x + b rounded almost once (no FMA): Dekker's exact product a x = p + e, Knuth's
    exact sum p + b = s + t, then s + (t + e). Avoids the cancellation of a x + b near the
    zero of hard sigmoid; |x| is clamped to 2^100 (qp_math.h qp_mul_add)."""
    a, b = _f32(a), _f32(b)
    x = _f32(x)
    x = np.where(x > MUL_ADD_LIMIT, MUL_ADD_LIMIT, np.where(x < -MUL_ADD_LIMIT, -MUL_ADD_LIMIT, x))
    p = a * x
    ah, al = _split(a)
    xh, xl = _split(x)
    e = (((ah * xh - p) + ah * xl) + al * xh) + al * xl
    s = p + b
    bb = s - p
    t = (p - (s - bb)) + (b - bb)
    return s + (t + e)


def leaky_relu(x, alpha) -> np.ndarray:
    x = _f32(x)
    return np.where(x < ZERO, F32(alpha) * x, x)


def elu(x, alpha) -> np.ndarray:
    x = _f32(x)
    return np.where(x > ZERO, x, F32(alpha) * expm1f(x))


def selu(x, alpha, gamma) -> np.ndarray:
    """gamma x for x > 0, else (gamma alpha) (e^x - 1) with gamma alpha rounded to float32."""
    x = _f32(x)
    ga = F32(gamma) * F32(alpha)
    return np.where(x > ZERO, F32(gamma) * x, ga * expm1f(x))


def hard_sigmoid(x, alpha, beta) -> np.ndarray:
    v = mul_add(F32(alpha), x, F32(beta))
    return np.where(v < ZERO, ZERO, np.where(v > ONE, ONE, v))


HARD_SWISH_ALPHA = _h("0x1.555556p-3")  # float32(1/6), ONNX HardSwish


def hard_swish(x) -> np.ndarray:
    x = _f32(x)
    return x * hard_sigmoid(x, HARD_SWISH_ALPHA, HALF)


def neg(x) -> np.ndarray:
    x = _f32(x)
    return (x.view(np.uint32) ^ SIGN_MASK).view(F32)


def abs_(x) -> np.ndarray:
    return _abs(_f32(x))


def minimum(a, b) -> np.ndarray:
    a, b = np.broadcast_arrays(_f32(a), _f32(b))
    return np.where(b < a, b, a)


def maximum(a, b) -> np.ndarray:
    a, b = np.broadcast_arrays(_f32(a), _f32(b))
    return np.where(b > a, b, a)


def strided_copy(x, start: int, stride: int, count: int) -> np.ndarray:
    """y[:, i] = x[:, start + i stride] (qp_copy): static Slice, Split and Concat."""
    x = _f32(x)
    return np.ascontiguousarray(x[:, start + stride * np.arange(count)])


# -- layer normalisation ----------------------------------------------------------------------

def _two_sum(a, b):
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


def _two_prod(a, b):
    p = a * b
    ah, al = _split(a)
    bh, bl = _split(b)
    return p, (((ah * bh - p) + ah * bl) + al * bh) + al * bl


def _div_pair(hi, lo, nf):
    """(hi + lo) / nf as a pair (qp_layer_norm.c qp_div_pair)."""
    q = (hi + lo) / nf
    p, pe = _two_prod(q, np.full_like(q, nf))
    return q, (((hi - p) - pe) + lo) / nf


def _centred(x, m_hi, m_lo):
    """x - (m_hi + m_lo) as a pair (qp_centred)."""
    d0, e = _two_sum(x, -m_hi)
    return _two_sum(d0, e - m_lo)


def layer_norm(x, gamma, beta, eps) -> np.ndarray:
    """Each row of x (R, n), in qp_layer_norm.c's order: mean as a compensated sum divided
    into a float pair, d = x - mean as a pair, variance + eps as a pair from exact squares,
    sqrt as a pair (qp_sqrtf + one Newton correction), y = gamma d / s + beta from the
    quotient, its exact remainder and a two-sum with beta."""
    x = _f32(x)
    rows, n = x.shape
    nf = F32(n)
    s, c = np.zeros(rows, F32), np.zeros(rows, F32)
    for i in range(n):
        s, e = _two_sum(s, x[:, i])
        c = c + e
    m_hi, m_lo = _div_pair(s, c, nf)
    d, d_lo = _centred(x, m_hi[:, None], m_lo[:, None])
    q, qc = np.zeros(rows, F32), np.zeros(rows, F32)
    for i in range(n):
        sq, sq_err = _two_prod(d[:, i], d[:, i])
        q, e = _two_sum(q, sq)
        qc = qc + (e + (sq_err + (d[:, i] * d_lo[:, i] + d[:, i] * d_lo[:, i])))
    v_hi, v_lo = _div_pair(q, qc, nf)
    w, e = _two_sum(v_hi, np.full_like(v_hi, F32(eps)))
    w_lo = e + v_lo
    sd = sqrtf(w)
    ss, ss_e = _two_prod(sd, sd)
    sd_lo = ((((w - ss) - ss_e) + w_lo) / (sd + sd))[:, None]
    sd = sd[:, None]
    g = np.broadcast_to(_f32(gamma), d.shape)
    p, pe = _two_prod(g, d)
    quot = p / sd
    qs, qs_e = _two_prod(quot, np.broadcast_to(sd, quot.shape))
    rem = ((((p - qs) - qs_e) + (pe + g * d_lo)) - quot * sd_lo) / sd
    b = np.broadcast_to(ZERO if beta is None else _f32(beta), d.shape)
    z, t = _two_sum(quot, b)
    return z + (t + rem)


def sqrtf(x) -> np.ndarray:
    """Correctly rounded float32 square root (numpy's is IEEE; qp_sqrtf matches it)."""
    return np.sqrt(_f32(x))


BINARY = {"add": np.add, "sub": np.subtract, "mul": np.multiply, "div": np.divide,
          "min": minimum, "max": maximum}


def unary(op: str, x, params: dict) -> np.ndarray:
    """The unary kernel `op` (a value of onnx_graph.UNARY_OPS) with its float32 parameters."""
    x = _f32(x)
    if op == "softplus":
        return softplusf(x, params.get("threshold"))
    simple = {"tanh": tanhf, "relu": relu, "sigmoid": sigmoidf, "exp": expf, "neg": neg,
              "abs": abs_, "hard_swish": hard_swish}
    if op in simple:
        return simple[op](x)
    if op == "leaky_relu":
        return leaky_relu(x, params["alpha"])
    if op == "elu":
        return elu(x, params["alpha"])
    if op == "selu":
        return selu(x, params["alpha"], params["gamma"])
    return hard_sigmoid(x, params["alpha"], params["beta"])
