/* qp_qdense.c - int8-weight dense layers with int32 sums, for int8 and int16 activations.
 * Every partial sum, in any order, is bounded by |bias| + sum |w| * QMAX, which the
 * generator checks is at most INT32_MAX for each neuron: no signed overflow, and the order
 * of the additions cannot change the result (integer addition is associative). So targets
 * with the Armv7E-M DSP extension (Cortex-M4) may take 4 products per step with SMLAD, and
 * the others 4 per unrolled step, with the same bits as the plain loop. */
#include <string.h>

#include "qp_qkernels.h"
#include "qp_qmath.h"

#if defined(__ARM_FEATURE_SIMD32) && __ARM_FEATURE_SIMD32
#include <arm_acle.h>
#define QP_QDENSE_SIMD 1

/* Bytes 1 and 3 of v, sign-extended to a halfword pair (SXTB16 with its own rotation). */
static inline uint32_t qp_sxtb16_odd(uint32_t v)
{
    uint32_t r;
    __asm("sxtb16 %0, %1, ror #8" : "=r"(r) : "r"(v));
    return r;
}

/* acc + w[0..3] . x[0..3]: bytes 0 and 2, then 1 and 3, as halfword pairs into two SMLADs.
 * Unaligned word loads are allowed on Armv7-M (memcpy compiles to ldr). */
static inline int32_t qp_dot4_simd(int32_t acc, const int8_t *w, const int8_t *x)
{
    uint32_t w4, x4;
    memcpy(&w4, w, sizeof w4);
    memcpy(&x4, x, sizeof x4);
    acc = (int32_t)__smlad(__sxtb16(w4), __sxtb16(x4), (uint32_t)acc);
    return (int32_t)__smlad(qp_sxtb16_odd(w4), qp_sxtb16_odd(x4), (uint32_t)acc);
}
#endif

/* sum_k w[k] x[k] over k < n, 16 (SIMD) or 4 at a time where possible, then one by one. */
static int32_t qp_dot_s8(int32_t acc, const int8_t *w, const int8_t *x, size_t n)
{
    size_t k = 0;
#if defined(QP_QDENSE_SIMD)
    for (; k + 16 <= n; k += 16) { /* unrolled: the loop's own cost is a fifth otherwise */
        acc = qp_dot4_simd(qp_dot4_simd(acc, w + k, x + k), w + k + 4, x + k + 4);
        acc = qp_dot4_simd(qp_dot4_simd(acc, w + k + 8, x + k + 8), w + k + 12, x + k + 12);
    }
#else
    for (; k + 4 <= n; k += 4) {
        acc += (int32_t)w[k] * x[k] + (int32_t)w[k + 1] * x[k + 1]
             + (int32_t)w[k + 2] * x[k + 2] + (int32_t)w[k + 3] * x[k + 3];
    }
#endif
    for (; k < n; ++k) {
        acc += (int32_t)w[k] * x[k];
    }
    return acc;
}

static int32_t qp_dot_s16(int32_t acc, const int8_t *w, const int16_t *x, size_t n)
{
    size_t k = 0;
    for (; k + 4 <= n; k += 4) {
        acc += (int32_t)w[k] * x[k] + (int32_t)w[k + 1] * x[k + 1]
             + (int32_t)w[k + 2] * x[k + 2] + (int32_t)w[k + 3] * x[k + 3];
    }
    for (; k < n; ++k) {
        acc += (int32_t)w[k] * x[k];
    }
    return acc;
}

void qp_qdense_s8(const int8_t *x, size_t n_in, const int8_t *w, const int32_t *bias,
                  const int32_t *mult, unsigned shift, size_t n_out, int8_t *y)
{
    size_t j;
    for (j = 0; j < n_out; ++j) {
        const int32_t acc = qp_dot_s8(bias[j], w + j * n_in, x, n_in);
        y[j] = (int8_t)qp_requant_inline(acc, mult[j], shift, QP_Q8_MAX);
    }
}

void qp_qdense_s16(const int16_t *x, size_t n_in, const int8_t *w, const int32_t *bias,
                   const int32_t *mult, unsigned shift, size_t n_out, int16_t *y)
{
    size_t j;
    for (j = 0; j < n_out; ++j) {
        const int32_t acc = qp_dot_s16(bias[j], w + j * n_in, x, n_in);
        y[j] = (int16_t)qp_requant_inline(acc, mult[j], shift, QP_Q16_MAX);
    }
}
