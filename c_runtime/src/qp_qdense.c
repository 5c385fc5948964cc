/* qp_qdense.c - int8-weight dense layers with int32 sums, for int8 and int16 activations.
 * Every partial sum, in any order, is bounded by |bias| + sum |w| * QMAX, which the
 * generator checks is at most INT32_MAX for each neuron: no signed overflow, and the order
 * of the additions cannot change the result (integer addition is associative). So targets
 * with the Armv7E-M DSP extension (Cortex-M4) may take 4 products per SMLAD pair on inputs
 * spread to halfwords once per layer (the first multiple of 16 of a layer of at most 64
 * inputs; the rest, and wider layers, one by one: flash is what an MCU lacks), and the others
 * 4 per unrolled step, with the same bits as the plain loop (make cross checks every build
 * against the numpy kernels). */
#include "qp_numerics.h"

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

/* A layer's input is read once per neuron: for n_in <= QP_SPREAD_MAX it is sign-extended to
 * halfword pairs once per layer (xs[2i], xs[2i + 1]: bytes 0 and 2, 1 and 3 of x[4i..4i+3];
 * 128 B of stack), so each 4 products cost one weight word, two SXTB16, two SMLADs and the
 * two spread words: 7 instructions, not 8. */
#define QP_SPREAD_MAX 64

static void qp_spread_s8(const int8_t *x, size_t n4, uint32_t *xs)
{
    size_t i;
    for (i = 0; i < n4; ++i) {
        uint32_t x4;
        memcpy(&x4, x + 4 * i, sizeof x4);
        xs[2 * i] = __sxtb16(x4);
        xs[2 * i + 1] = qp_sxtb16_odd(x4);
    }
}

static inline int32_t qp_dot4_spread(int32_t acc, const int8_t *w, const uint32_t *xs)
{
    uint32_t w4;
    memcpy(&w4, w, sizeof w4);
    acc = (int32_t)__smlad(__sxtb16(w4), xs[0], (uint32_t)acc);
    return (int32_t)__smlad(qp_sxtb16_odd(w4), xs[1], (uint32_t)acc);
}

/* acc + sum_k w[k] x[k] over k < n16 (a multiple of 16), x spread by qp_spread_s8. */
static int32_t qp_dot_spread(int32_t acc, const int8_t *w, const uint32_t *xs, size_t n16)
{
    const int8_t *const end = w + n16;
    for (; w != end; w += 16, xs += 8) {
        acc = qp_dot4_spread(qp_dot4_spread(acc, w, xs), w + 4, xs + 2);
        acc = qp_dot4_spread(qp_dot4_spread(acc, w + 8, xs + 4), w + 12, xs + 6);
    }
    return acc;
}
#endif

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
    size_t j, k;
#if defined(QP_QDENSE_SIMD) /* the first n16 inputs spread, the rest one by one */
    uint32_t xs[QP_SPREAD_MAX / 2];
    const size_t n16 = n_in <= QP_SPREAD_MAX ? n_in / 16 * 16 : 0;
    qp_spread_s8(x, n16 / 4, xs);
#endif
    for (j = 0; j < n_out; ++j, w += n_in) {
        int32_t acc = bias[j];
#if defined(QP_QDENSE_SIMD)
        acc = qp_dot_spread(acc, w, xs, n16);
        k = n16;
#else
        for (k = 0; k + 4 <= n_in; k += 4) {
            acc += (int32_t)w[k] * x[k] + (int32_t)w[k + 1] * x[k + 1]
                 + (int32_t)w[k + 2] * x[k + 2] + (int32_t)w[k + 3] * x[k + 3];
        }
#endif
        for (; k < n_in; ++k) {
            acc += (int32_t)w[k] * x[k];
        }
        y[j] = (int8_t)qp_requant_fast(acc, mult[j], shift, QP_Q8_MAX);
    }
}

void qp_qdense_s16(const int16_t *x, size_t n_in, const int8_t *w, const int32_t *bias,
                   const int32_t *mult, unsigned shift, size_t n_out, int16_t *y)
{
    size_t j;
    for (j = 0; j < n_out; ++j, w += n_in) {
        const int32_t acc = qp_dot_s16(bias[j], w, x, n_in);
        y[j] = (int16_t)qp_requant_fast(acc, mult[j], shift, QP_Q16_MAX);
    }
}
