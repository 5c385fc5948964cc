/* qp_qmath.h - the one rounding of the integer path: divide by 2^shift, half away from zero.
 *
 * Why half away from zero: it is symmetric (round(-v) == -round(v)), so a tanh layer fed a
 * mirrored input gives the mirrored output and no bias builds up for the zero-mean signals
 * of a hovering vehicle; and it works on the magnitude, so no right shift of a negative
 * number (implementation-defined in C99) is ever needed. Round half to even is as unbiased
 * but needs a tie test on the discarded bits; the two differ only on exact ties. */
#ifndef QP_QMATH_H
#define QP_QMATH_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#if defined(__ARM_FEATURE_SAT) && __ARM_FEATURE_SAT
#include <arm_acle.h>
#endif

/* -Os keeps a function called from two kernels out of line; the hot ones must not be. */
#if defined(__GNUC__)
#define QP_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define QP_ALWAYS_INLINE inline
#endif

/* round_half_away(p / 2^shift), 1 <= shift <= 62, |p| < 2^62: the magnitude plus half an
 * output unit stays below 2^63, so the unsigned sum cannot wrap. */
static inline int64_t qp_round_shift(int64_t p, unsigned shift)
{
    const uint64_t mag = p < 0 ? (uint64_t)0 - (uint64_t)p : (uint64_t)p;
    const int64_t r = (int64_t)((mag + ((uint64_t)1 << (shift - 1u))) >> shift);
    return p < 0 ? -r : r;
}

/* qp_requant (qp_qkernels.h), the specification: saturated round_half_away(acc * mult /
 * 2^shift). |acc| <= 2^31 and 0 <= mult < 2^31, so |acc * mult| < 2^62: in range of
 * qp_round_shift, and the int64 product cannot overflow. */
static inline int32_t qp_requant_ref(int32_t acc, int32_t mult, unsigned shift, int32_t qmax)
{
    const int64_t r = qp_round_shift((int64_t)acc * mult, shift);
    return r > qmax ? qmax : (r < -qmax ? -qmax : (int32_t)r);
}

/* qp_requant_ref's result, faster, inlined into the dense kernels (a call per neuron costs a
 * sixth of an int8 inference on the Cortex-M4). It rounds the magnitude: with p = |acc| mult
 * (< 2^61), floor((p + 2^(shift-1)) / 2^shift). For shift = 32 + t, t >= 1 (every layer of
 * our policies), that is (hi + 2^(t-1)) >> t with hi the high word of p, without a variable
 * 64-bit shift: adding 2^(t-1) 2^32 before a floor division by 2^32 adds 2^(t-1) after it,
 * and nested floor divisions compose; hi < 2^30 and 2^(t-1) <= 2^29, so nothing wraps.
 * tests/test_qp_requant.c compares the two on edge and random values at every shift. */
static QP_ALWAYS_INLINE int32_t qp_requant_fast(int32_t acc, int32_t mult, unsigned shift,
                                                int32_t qmax)
{
    const uint32_t mag = acc < 0 ? 0u - (uint32_t)acc : (uint32_t)acc;
    const uint64_t p = (uint64_t)mag * (uint32_t)mult;
    uint32_t r;
    if (shift > 32u) {
        const unsigned t = shift - 32u;
        r = ((uint32_t)(p >> 32) + (1u << (t - 1u))) >> t;
    } else {
        const uint64_t q = (p + ((uint64_t)1 << (shift - 1u))) >> shift;
        r = q > (uint64_t)qmax ? (uint32_t)qmax : (uint32_t)q;
    }
    r = r > (uint32_t)qmax ? (uint32_t)qmax : r;
    return acc < 0 ? -(int32_t)r : (int32_t)r;
}

/* The Cortex-M3 packed dense kernels' requantisation and activation table (qp_qkernels.h,
 * "Packed layouts"; the DSP kernels' is in qp_qpack_dsp.h), as the table index r + 128 with
 * r = round_half_away(acc mult / 2^(32 + t)) unsaturated, 1 <= t <= 23: one 32x32 + 64 multiply-accumulate (SMLAL) and one shift. For
 * acc < 0, -floor((|p| + 2^(s-1)) / 2^s) = floor((p + 2^(s-1) - 1) / 2^s) (s = 32 + t), so
 * r + 128 = floor((p + 2^(s-1) - [acc < 0] + 2^(s+7)) / 2^s): the high word of that 64-bit
 * sum (|p| < 2^62, so it cannot overflow) shifted right by t. That word is converted to
 * int32_t and shifted arithmetically: implementation-defined in C99, modular and arithmetic
 * in GCC and Clang as documented; the packed kernels exist only where those compilers build
 * them (ACLE, GNU inline assembly). tests/test_qp_qdense_packed.c checks it against
 * qp_round_shift at every t. */
static QP_ALWAYS_INLINE int32_t qp_requant_index(int32_t acc, int32_t mult, unsigned t)
{
    const uint32_t neg = 0u - ((uint32_t)acc >> 31);          /* all ones when acc < 0 */
    const uint64_t c = ((uint64_t)((1u << (t - 1u)) + (128u << t) + neg) << 32) | neg;
    const uint64_t p = c + (uint64_t)((int64_t)acc * mult);
    return (int32_t)(uint32_t)(p >> 32) >> t;
}

/* table[clamp(index, 0, 255)] (USAT where the target has it): qp_qlut_s8 of the saturated
 * output, since the generator passes only tables whose entries for -128 and -127 are equal. */
static QP_ALWAYS_INLINE int8_t qp_qout_s8(int32_t index, const int8_t *table)
{
#if defined(__ARM_FEATURE_SAT) && __ARM_FEATURE_SAT
    return table[__usat(index, 8)];
#else
    return table[index < 0 ? 0 : (index > 255 ? 255 : index)];
#endif
}

/* floor(log2 m), m > 0: one CLZ instruction where the compiler offers it, else a binary
 * search (the same number). */
static QP_ALWAYS_INLINE int32_t qp_log2_floor(uint32_t m)
{
#if defined(__GNUC__)
    return 31 - __builtin_clz(m);
#else
    int32_t top = 0;
    if (m >= 0x10000u) { m >>= 16; top += 16; }
    if (m >= 0x100u) { m >>= 8; top += 8; }
    if (m >= 0x10u) { m >>= 4; top += 4; }
    if (m >= 0x4u) { m >>= 2; top += 2; }
    return m >= 0x2u ? top + 1 : top;
#endif
}

/* The float m * 2^-exp for m >= 0, built from its bits (the output boundaries): exact when
 * m < 2^24, otherwise rounded to 24 significant bits half away from zero (the path's one
 * rounding). The generator keeps the result normal: 1 <= floor(log2 m) - exp + 127 <= 254.
 * The significand keeps its leading bit (2^23) and is added to the exponent field less one,
 * so a significand rounded up to 2^24 carries into the exponent, as it must. */
static QP_ALWAYS_INLINE uint32_t qp_ufixed_bits(uint32_t m, int32_t exp)
{
    int32_t top;
    if (m == 0u) {
        return 0u;
    }
    top = qp_log2_floor(m);
    if (top > 23) { /* m <= 2^31 and k <= 8: the sum cannot wrap */
        const unsigned k = (unsigned)(top - 23);
        m = (m + (1u << (k - 1u))) >> k;
    } else {
        m <<= (unsigned)(23 - top);
    }
    return ((uint32_t)(top - exp + 126) << 23) + m;
}

static QP_ALWAYS_INLINE float qp_bits_float(uint32_t bits)
{
    float y;
    memcpy(&y, &bits, sizeof y);
    return y;
}

/* The float v * 2^-exp (qp_ufixed_bits of |v| with v's sign). */
static QP_ALWAYS_INLINE float qp_fixed_to_float(int32_t v, int32_t exp)
{
    const uint32_t m = v < 0 ? 0u - (uint32_t)v : (uint32_t)v;
    const uint32_t bits = qp_ufixed_bits(m, exp);
    return qp_bits_float(m != 0u && v < 0 ? bits + 0x80000000u : bits);
}

#endif /* QP_QMATH_H */
