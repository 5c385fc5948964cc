/* qp_qdense_s16s8.c - the first layer of an int8 policy: int16 inputs (the quantised
 * observation), int8 weights, int32 sums, int8 outputs. An int16 observation resolves a
 * range as wide as the contract's bounds (int8 levels of the position error sphere
 * are 25 mm); the layers after it stay int8.
 * The generator proves |bias| + sum |w| * QP_Q16_MAX <= INT32_MAX for every neuron, so no
 * partial sum overflows in any order. On targets with the Armv7E-M DSP extension (Cortex-M4)
 * 4 products go per two SMLADs: SXTB16 unpacks a weight word into the halfword pairs w[k],
 * w[k+2] and w[k+1], w[k+3], and the two input words x[k], x[k+1] and x[k+2], x[k+3] are
 * repacked to match (PKHBT, PKHTB) on the way: no buffer, one pass. The rest go one by
 * one. Same bits as the plain loop (make cross). */
#include "qp_numerics.h"

#include <string.h>

#include "qp_qkernels.h"
#include "qp_qmath.h"

#if defined(__ARM_FEATURE_SIMD32) && __ARM_FEATURE_SIMD32
#include <arm_acle.h>
#define QP_S16S8_SIMD 1

/* acc + sum_k w[k] x[k] over k < n4 (a multiple of 4). */
static int32_t qp_dot4_s16s8(int32_t acc, const int8_t *w, const int16_t *x, size_t n4)
{
    size_t k;
    for (k = 0; k < n4; k += 4) {
        uint32_t w4, odd, lo, hi, even_x, odd_x;  /* lo = x[k] | x[k+1] << 16, hi likewise */
        memcpy(&w4, w + k, sizeof w4);
        memcpy(&lo, x + k, sizeof lo);
        memcpy(&hi, x + k + 2, sizeof hi);
        __asm("sxtb16 %0, %1, ror #8" : "=r"(odd) : "r"(w4));
        __asm("pkhbt %0, %1, %2, lsl #16" : "=r"(even_x) : "r"(lo), "r"(hi));  /* x[k], x[k+2] */
        __asm("pkhtb %0, %1, %2, asr #16" : "=r"(odd_x) : "r"(hi), "r"(lo));   /* x[k+1], x[k+3] */
        acc = (int32_t)__smlad(__sxtb16(w4), even_x, (uint32_t)acc);
        acc = (int32_t)__smlad(odd, odd_x, (uint32_t)acc);
    }
    return acc;
}
#endif

void qp_qdense_s16_s8(const int16_t *x, size_t n_in, const int8_t *w, const int32_t *bias,
                      const int32_t *mult, unsigned shift, size_t n_out, int8_t *y)
{
    size_t j, k, n4 = 0;
#if defined(QP_S16S8_SIMD)
    n4 = n_in / 4 * 4;
#endif
    for (j = 0; j < n_out; ++j, w += n_in) {
        int32_t acc = bias[j];
#if defined(QP_S16S8_SIMD)
        acc = qp_dot4_s16s8(acc, w, x, n4);
#endif
        for (k = n4; k < n_in; ++k) {
            acc += (int32_t)w[k] * x[k];
        }
        y[j] = (int8_t)qp_requant_fast(acc, mult[j], shift, QP_Q8_MAX);
    }
}
