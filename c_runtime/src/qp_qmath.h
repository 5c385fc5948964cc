/* qp_qmath.h - the one rounding of the integer path: divide by 2^shift, half away from zero.
 *
 * Why half away from zero: it is symmetric (round(-v) == -round(v)), so a tanh layer fed a
 * mirrored input gives the mirrored output and no bias builds up for the zero-mean signals
 * of a hovering vehicle; and it works on the magnitude, so no right shift of a negative
 * number (implementation-defined in C99) is ever needed. Round half to even is as unbiased
 * but needs a tie test on the discarded bits; the two differ only on exact ties. */
#ifndef QP_QMATH_H
#define QP_QMATH_H

#include <stdint.h>

/* round_half_away(p / 2^shift), 1 <= shift <= 62, |p| < 2^62: the magnitude plus half an
 * output unit stays below 2^63, so the unsigned sum cannot wrap. */
static inline int64_t qp_round_shift(int64_t p, unsigned shift)
{
    const uint64_t mag = p < 0 ? (uint64_t)0 - (uint64_t)p : (uint64_t)p;
    const int64_t r = (int64_t)((mag + ((uint64_t)1 << (shift - 1u))) >> shift);
    return p < 0 ? -r : r;
}

/* qp_requant (qp_qkernels.h), inlined into the dense kernels: one call per neuron costs a
 * sixth of an int8 inference on the Cortex-M4. */
static inline int32_t qp_requant_inline(int32_t acc, int32_t mult, unsigned shift, int32_t qmax)
{
    /* |acc| < 2^31 and 0 <= mult < 2^31, so |acc * mult| < 2^62: in range of
     * qp_round_shift, and the int64 product cannot overflow. */
    const int64_t r = qp_round_shift((int64_t)acc * mult, shift);
    return r > qmax ? qmax : (r < -qmax ? -qmax : (int32_t)r);
}

#endif /* QP_QMATH_H */
