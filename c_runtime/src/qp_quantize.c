/* qp_quantize.c - the input boundary of a quantised policy, in integers only: each float's
 * IEEE-754 bit pattern is decoded to a fixed-point integer, which is offset, scaled by a Q31
 * multiplier and rounded like every other step of the integer path (qp_qmath.h). No float
 * arithmetic, so an FPU-less target needs no soft-float library. */
#include "qp_numerics.h"

#include <string.h>

#include "qp_qkernels.h"
#include "qp_qmath.h"

#define QP_FIX_MAX 0x40000000u /* 2^30: |decoded value| is saturated here */

/* min(v, 2^bits - 1) for v < 2^31: USAT where the target has it. */
#if defined(__ARM_FEATURE_SAT) && __ARM_FEATURE_SAT
#include <arm_acle.h>
#define QP_CLAMP_BITS(v, bits) ((uint32_t)__usat((int32_t)(v), bits))
#else
#define QP_CLAMP_BITS(v, bits) ((v) > (1u << (bits)) - 1u ? (1u << (bits)) - 1u : (v))
#endif

/* round_half_away(|x| 2^frac) saturated to 2^30, for the float x with bits u and exponent
 * field e (infinities saturate; NaN, which the caller reports, decodes like an infinity).
 * |x| = m 2^(e - 150) with the implicit bit in m (e >= 1), or m 2^-149. Rounding by k >= 1
 * bits is floor((floor(m / 2^(k-1)) + 1) / 2) (nested floor divisions compose); for k >= 25
 * that is 0 as m < 2^24, so k - 1 may be capped at 31. */
static QP_ALWAYS_INLINE uint32_t qp_decode_mag(uint32_t u, uint32_t e, int32_t frac)
{
    const uint32_t m = (u & 0x7fffffu) | (e != 0u ? 0x800000u : 0u);
    const int32_t sh = (int32_t)(e != 0u ? e : 1u) - 150 + frac;
    uint32_t k1;
    if (sh >= 0) {           /* m << 7 >= 2^30 for every normal m; m << 6 < 2^30 */
        return sh > 6 ? QP_FIX_MAX : m << sh;
    }
    k1 = (unsigned)(-1 - sh);
    k1 = k1 > 31u ? 31u : k1;
    return ((m >> k1) + 1u) >> 1;
}

/* clamp(round_half_away((decode(x, frac) - offset) * mult / 2^shift), -qmax, qmax) on the
 * magnitude, qmax = 2^bits - 1, for the float with bits u and exponent field e: the
 * generator keeps |offset| <= 2^29, so |d| < 2^31, mult < 2^32 and 33 <= shift <= 63. With
 * t = shift - 32, floor((|d| mult + 2^(shift-1)) / 2^shift) equals (hi + 2^(t-1)) >> t for
 * hi, the high word of the 64-bit product (a multiple of 2^32 added before a floor division
 * by 2^32 comes out whole); hi < 2^31, so the sum cannot wrap and the result is < 2^31. */
static QP_ALWAYS_INLINE int32_t qp_quantize_one(uint32_t u, uint32_t e, const qp_qin *p,
                                                int32_t frac, unsigned t, int bits)
{
    const uint32_t dec = qp_decode_mag(u, e, frac);
    const int32_t d = ((u >> 31) != 0u ? -(int32_t)dec : (int32_t)dec) - p->offset;
    const uint32_t neg = d < 0 ? 0xffffffffu : 0u;
    const uint32_t mag = ((uint32_t)d ^ neg) - neg;
    uint32_t r = ((uint32_t)(((uint64_t)mag * p->mult) >> 32) + (1u << (t - 1u))) >> t;
    /* literal widths: USAT takes only an immediate, and at -O0 bits is not folded */
    r = bits == 7 ? QP_CLAMP_BITS(r, 7) : QP_CLAMP_BITS(r, 15);
    return (int32_t)((r ^ neg) - neg); /* r < 2^bits: the negation fits */
}

/* The exponent field of x[i], and into *bad: bit 8 set when it is all ones (inf, NaN). */
static QP_ALWAYS_INLINE uint32_t qp_bits_exp(const float *x, uint32_t *u, uint32_t *bad)
{
    uint32_t e;
    memcpy(u, x, sizeof *u);
    e = (*u >> 23) & 0xffu;
    *bad |= e + 1u;
    return e;
}

/* Both entries' loop: q8 or q16 (the other NULL) gets the n results; bits is a constant in
 * each, so the inlined copy keeps one store. */
static QP_ALWAYS_INLINE int qp_quantize_n(const float *x, const qp_qin *p, const int8_t *frac,
                                          unsigned shift, size_t n, int bits, int8_t *q8,
                                          int16_t *q16)
{
    const float *const end = x + n;
    uint32_t bad = 0u, u, e;
    if (n == 0u) {
        return 1;
    }
    do { /* pointers and a test at the end: -Os kept n on the stack */
        int32_t r;
        e = qp_bits_exp(x, &u, &bad);
        r = qp_quantize_one(u, e, p++, *frac++, shift - 32u, bits);
        if (bits == 7) {
            *q8++ = (int8_t)r;
        } else {
            *q16++ = (int16_t)r;
        }
    } while (++x != end);
    return (bad & 0x100u) == 0u;
}

int qp_quantize_s8(const float *x, const qp_qin *p, const int8_t *frac, unsigned shift,
                   int8_t *q, size_t n)
{
    return qp_quantize_n(x, p, frac, shift, n, 7, q, NULL);
}

int qp_quantize_s16(const float *x, const qp_qin *p, const int8_t *frac, unsigned shift,
                    int16_t *q, size_t n)
{
    return qp_quantize_n(x, p, frac, shift, n, 15, NULL, q);
}
