"""Packed weight layouts of the int8 dense kernels for Cortex-M (qp_qkernels.h, "Packed
layouts"): the weights re-ordered at export so the target's fastest exact multiply-accumulate
needs no re-ordering at run time. policy.c holds each packed layer's row-major array and its
packed arrays, each under the preprocessor test of the target that reads it (QP_QPACK), so a
build links exactly one copy.

* DSP (Armv7E-M/Armv8-M DSP extension, SMLAD): halfwords v = 256 w[hi][k] + w[lo][k] for the
  neuron pairs (4g, 4g+1), (4g+2, 4g+3); needs |w| <= 127 and 256 (|bias| + sum |w[hi]| QMAX)
  <= INT32_MAX for every high neuron. Its kernels requantise with SMMLA, rounding half up,
  which equals the specification's half away from zero wherever no tie is reachable
  (ties_unreachable, checked in packings for both DSP kernels).
* V7M (Armv7-M without DSP, SMLAL): one word per group of four and input k, bytes w0 + 128,
  w3, w2 + 128, w1; masked (and rotated by 16) it is 2^24 w1 + w0 + 128 (2^24 w3 + w2 + 128),
  so one SMLAL adds two neurons' products; needs (sum |w[lo]| + 128 n_in) QMAX < 2^23 for
  the low neurons 4g and 4g+2.
Both need n_out % 4 == 0, n_in % 4 == 0, n_in <= MAX_IN (the kernels' input buffer) and
33 <= shift <= MAX_SHIFT (t = shift - 32: qp_requant_index takes t <= 23, the DSP kernels'
rounding constant 257 2^(t-1) stays below 2^23 for t <= 15; 47 dates from when the DSP high
neurons were requantised at shift + 8, and is kept). The int16-input kernels (the first
layer of an int8 policy) need n_out % 4 == 0 and the same shifts; the usual bound suffices
there (DSP: int16 weight pairs). The kernels apply the activation table that follows the
layer (its entries 0 and 1 equal).
"""

from __future__ import annotations

from enum import Enum

import numpy as np

INT32_MAX = 2**31 - 1
MAX_IN = 64                     # QP_QPACK_MAX_IN
LOW_LIMIT = 2**23               # the V7M layout's low field
INT8_QMAX = 127
MAX_SHIFT = 47                  # t <= 15 (see above)
WORDS_PER_LINE = 8


class Layout(Enum):
    """A packed layout and the QP_QPACK value of the targets that read it."""
    DSP = 3                     # 1 was the DSP layout before the SMMLA requantisation and the
                                # int16 pairs: a policy.c written for it runs row-major here
    V7M = 2

    @property
    def guard(self) -> str:
        return f"QP_QPACK == {self.value}"


def _shape_fits(w_q: np.ndarray, shift: int) -> bool:
    n_out, n_in = w_q.shape
    return n_out % 4 == 0 and n_in % 4 == 0 and n_in <= MAX_IN and 33 <= shift <= MAX_SHIFT


def ties_unreachable(mult: np.ndarray, bound: np.ndarray, shift: int) -> bool:
    """No neuron's acc mult / 2^shift can be a half-integer: that needs acc divisible by
    2^(shift - 1 - v), v the trailing zero bits of mult, so |acc| >= that power of two
    exceeds the neuron's bound on |acc| (a zero multiplier has no ties)."""
    for m, b in zip(mult.tolist(), bound.tolist()):
        if m != 0 and 2 ** (shift - 1 - ((m & -m).bit_length() - 1)) <= b:
            return False
    return True


def layouts(w_q: np.ndarray, bias_q: np.ndarray, shift: int, in_qmax: int) -> list[Layout]:
    """The layouts an int8-input layer can be packed into with exact results (before the
    DSP layout's tie condition, which packings checks)."""
    if not _shape_fits(w_q, shift) or int(np.abs(w_q.astype(np.int64)).max()) > 127:
        return []
    w = np.abs(w_q.astype(np.int64))
    bound = np.abs(bias_q.astype(np.int64)) + w.sum(axis=1) * in_qmax
    found = []
    if int(256 * bound[1::2].max()) <= INT32_MAX:
        found.append(Layout.DSP)
    low = (w.sum(axis=1) + 128 * w_q.shape[1]) * in_qmax
    if int(np.concatenate([low[0::4], low[2::4]]).max()) < LOW_LIMIT:
        found.append(Layout.V7M)
    return found


def pack(layout: Layout, w_q: np.ndarray) -> np.ndarray:
    """uint32 words of w_q (int8 [n_out][n_in]) in that layout, in the order the kernel reads."""
    w = w_q.astype(np.int64)
    n_out, n_in = w.shape
    if layout is Layout.DSP:
        v = (256 * w[1::2] + w[0::2]) & 0xFFFF                  # [pair][k]
        q = v.reshape(n_out // 2, n_in // 4, 4)
        words = np.stack([q[:, :, 0] | q[:, :, 2] << 16, q[:, :, 1] | q[:, :, 3] << 16], -1)
        return words.reshape(n_out // 4, 2, n_in // 4, 2).transpose(0, 2, 1, 3).reshape(-1) \
            .astype(np.uint32)
    g = w.reshape(n_out // 4, 4, n_in)
    b0, b3, b2, b1 = g[:, 0] + 128, g[:, 1] & 0xFF, g[:, 2] + 128, g[:, 3] & 0xFF
    return (b0 | b1 << 8 | b2 << 16 | b3 << 24).reshape(-1).astype(np.uint32)


def layouts_s16(w_q: np.ndarray, shift: int) -> list[Layout]:
    """The layouts of an int16-input layer (qp_qdense_s16_s8_pk; the usual bound suffices)."""
    fits = w_q.shape[0] % 4 == 0 and 33 <= shift <= MAX_SHIFT
    return [Layout.DSP, Layout.V7M] if fits else []


def pack_s16(layout: Layout, w_q: np.ndarray) -> np.ndarray:
    """uint32 words of an int16-input layer for qp_qdense_s16_s8_pk. DSP: int16 pairs, per
    group of four and input pair k, k + 1 one word per neuron, w[k] in the low half, w[k+1]
    in the high; then, for an odd last input, two words per group, w0 | w1 << 16 and w2 |
    w3 << 16 (twice the weight bytes, for one SMLAD per two products). V7M: per group and
    input one word, bytes w0[k], w1[k], w2[k], w3[k]."""
    b = w_q.astype(np.int64)
    n_out, n_in = b.shape
    if layout is Layout.V7M:
        g = (b & 0xFF).reshape(n_out // 4, 4, n_in)                      # [g][m][k]
        return (g[:, 0] | g[:, 1] << 8 | g[:, 2] << 16 | g[:, 3] << 24).reshape(-1) \
            .astype(np.uint32)
    h = (b & 0xFFFF).reshape(n_out // 4, 4, n_in)                        # [g][m][k]
    n2 = n_in // 2 * 2
    pairs = h[:, :, :n2].reshape(n_out // 4, 4, n2 // 2, 2)            # [g][m][pair][k]
    parts = [(pairs[..., 0] | pairs[..., 1] << 16).transpose(0, 2, 1).reshape(n_out // 4, -1)]
    if n_in & 1:
        last = h[:, :, n_in - 1]
        parts.append(np.stack([last[:, 0] | last[:, 1] << 16, last[:, 2] | last[:, 3] << 16],
                              1))
    return np.concatenate(parts, 1).reshape(-1).astype(np.uint32)


def packings(kernel: str, w_q: np.ndarray, bias_q: np.ndarray, shift: int, mult: np.ndarray,
             bound: np.ndarray) -> list[tuple[Layout, np.ndarray]]:
    """(layout, words) for every packed form of a layer that the row-major kernel named
    kernel would compute (qp_qdense_s8 with int8 inputs, qp_qdense_s16_s8); else []. bound:
    each neuron's bound on |acc| (bias and partial sums)."""
    if kernel == "qp_qdense_s8":
        found, packer = layouts(w_q, bias_q, shift, INT8_QMAX), pack
    elif kernel == "qp_qdense_s16_s8":
        found, packer = layouts_s16(w_q, shift), pack_s16
    else:
        return []
    if not ties_unreachable(mult, bound, shift):
        found = [k for k in found if k is not Layout.DSP]
    return [(k, packer(k, w_q)) for k in found]


def word_array(name: str, words: np.ndarray, comment: str) -> list[str]:
    """A uint32 array as hexadecimal literals (exact on every target)."""
    flat = [f"0x{int(v):08x}u" for v in words]
    rows = [" ".join(f"{t}," for t in flat[i:i + WORDS_PER_LINE])
            for i in range(0, len(flat), WORDS_PER_LINE)]
    return [f"/* {comment} */", f"static const uint32_t {name}[{len(flat)}] = {{",
            *("    " + r for r in rows), "};"]


def mirror_dsp(x: np.ndarray, words: np.ndarray, n_out: int) -> np.ndarray:
    """The DSP kernel's sums (without bias) from the packed words, in wrapping 32-bit
    arithmetic as SMLAD does: int64 [N][n_out]. For tests of the layout."""
    n_in = x.shape[1]
    q = words.astype(np.int64).reshape(n_out // 4, n_in // 4, 2, 2)   # [g][quad][pair][word]
    half = np.stack([q & 0xFFFF, q >> 16], -1)                         # [g][quad][pair][word][h]
    raw = np.where(half >= 0x8000, half - 0x10000, half)
    low = ((half & 0xFF) ^ 0x80) - 0x80
    xs = x.astype(np.int64).reshape(-1, n_in // 4, 4)
    xw = np.stack([xs[:, :, [0, 2]], xs[:, :, [1, 3]]], 2)             # [N][quad][word][h]
    lo = np.einsum("gqpwh,nqwh->ngp", low, xw)
    rw = np.einsum("gqpwh,nqwh->ngp", raw, xw)
    hi = (((rw - lo) + 2**31) % 2**32 - 2**31) // 256
    return np.stack([lo, hi], -1).reshape(-1, n_out)
