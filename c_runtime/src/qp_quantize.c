/* qp_quantize.c - the input boundary of a quantised policy, in integers only: each float's
 * IEEE-754 bit pattern is decoded to a fixed-point integer, which is offset, scaled by a Q31
 * multiplier and rounded like every other step of the integer path (qp_qmath.h). No float
 * arithmetic, so an FPU-less target needs no soft-float library. */
#include "qp_numerics.h"

#include <string.h>

#include "qp_qkernels.h"
#include "qp_qmath.h"

#define QP_FIX_MAX 0x40000000 /* 2^30: |decoded value| is saturated here */

/* round_half_away(x * 2^frac) saturated to [-2^30, 2^30], for the float x with bits u
 * (infinities saturate; NaN, which the policy's input check keeps out, decodes by its sign
 * like an infinity). x = m 2^(e - 150) with the implicit bit in m (e >= 1), or m 2^-149. */
static QP_ALWAYS_INLINE int32_t qp_decode_fixed(uint32_t u, int32_t frac)
{
    const int32_t e = (int32_t)((u >> 23) & 0xffu);
    const uint32_t m = (u & 0x7fffffu) | (e != 0 ? 0x800000u : 0u);
    const int32_t sh = (e != 0 ? e : 1) - 150 + frac;
    int32_t r;
    if (sh > 6) {            /* m << 7 >= 2^30 for every normal m */
        r = QP_FIX_MAX;
    } else if (sh >= 0) {    /* m << 6 < 2^30 */
        r = (int32_t)(m << sh);
    } else {                 /* k >= 25 rounds every m < 2^24 to 0; m + 2^24 < 2^25 */
        const unsigned k = sh < -25 ? 25u : (unsigned)-sh;
        r = (int32_t)((m + (1u << (k - 1u))) >> k);
    }
    return (u >> 31) != 0u ? -r : r;
}

/* clamp(round_half_away((decode(x, frac) - offset) * mult / 2^shift), -qmax, qmax) on the
 * magnitude: the generator keeps |offset| <= 2^29, so |d| < 2^31, mult < 2^32 and
 * 33 <= shift <= 63. With t = shift - 32, floor((|d| mult + 2^(shift-1)) / 2^shift) equals
 * (hi + 2^(t-1)) >> t for hi, the high word of the 64-bit product (a multiple of 2^32 added
 * before a floor division by 2^32 comes out whole), and hi + 2^(t-1) < 2^31 + 2^30. */
static QP_ALWAYS_INLINE int32_t qp_quantize_one(float x, const qp_qin *p, int32_t frac,
                                                unsigned t, int32_t qmax)
{
    uint32_t u, mag, r;
    int32_t d;
    memcpy(&u, &x, sizeof u);
    d = qp_decode_fixed(u, frac) - p->offset;
    mag = d < 0 ? 0u - (uint32_t)d : (uint32_t)d;
    r = ((uint32_t)(((uint64_t)mag * p->mult) >> 32) + (1u << (t - 1u))) >> t;
    r = r > (uint32_t)qmax ? (uint32_t)qmax : r;
    return d < 0 ? -(int32_t)r : (int32_t)r;
}

void qp_quantize_s8(const float *x, const qp_qin *p, const int8_t *frac, unsigned shift,
                    int8_t *q, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        q[i] = (int8_t)qp_quantize_one(x[i], &p[i], frac[i], shift - 32u, QP_Q8_MAX);
    }
}

void qp_quantize_s16(const float *x, const qp_qin *p, const int8_t *frac, unsigned shift,
                     int16_t *q, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        q[i] = (int16_t)qp_quantize_one(x[i], &p[i], frac[i], shift - 32u, QP_Q16_MAX);
    }
}
