/* qp_tanh.c - elementwise tanh (ONNX Tanh).
 *
 * Near 0 an odd polynomial x + x z P(z), z = x^2 (the exp formula would cancel there);
 * beyond QP_TANH_SMALL, 1 - 2 / (e^(2|x|) + 1). Vector targets compute both and select one
 * with no branch, so the loop vectorises; scalar targets (microcontrollers) branch and compute
 * only the one they need. Either way each result is the same operations on the same value. */
#include "qp_numerics.h"
#include "qp_kernels.h"
#include "qp_math.h"

#define QP_TANH_SMALL 0x1.4p-1f     /* 0.625 */
#define QP_TANH_SATURATE 0x1.3p+3f  /* 9.5: tanh rounds to 1 beyond */
#define QP_TANH_SMALL_BITS 0x3f200000u /* the bits of QP_TANH_SMALL */

static inline float qp_tanh_small(float a)
{
    const float z = a * a;
    float p;
    p = 0x1.2c1eb4p-9f;
    p = -0x1.11513cp-7f + z * p;
    p = 0x1.64a52cp-6f + z * p;
    p = -0x1.ba0878p-5f + z * p;
    p = 0x1.1110e8p-3f + z * p;
    p = -0x1.555556p-2f + z * p;
    return a + a * (z * p);
}

/* e^(2 al) with al <= 9.5 is in qp_expf_nonneg's range, where it equals qp_expf. */
static inline float qp_tanh_large(float al)
{
    return 1.0f - 2.0f / (qp_expf_nonneg(al + al) + 1.0f);
}

#if defined(__SSE2__) || defined(__ARM_NEON__) || defined(__aarch64__)
static float qp_tanhf(float x)
{
    const float a = qp_absf(x);
    const float al = qp_select(a > QP_TANH_SATURATE, QP_TANH_SATURATE, a);
    const float y = qp_select(a < QP_TANH_SMALL, qp_tanh_small(a), qp_tanh_large(al));
    return qp_u2f(qp_f2u(y) | (qp_f2u(x) & QP_SIGN_MASK));
}
#else
/* Scalar: a branch and a compare of a's bits (for a >= 0, and NaN, the same order as the float
 * compare), and a plain conditional for the clamp (not the bit-mask select: 4 instructions
 * instead of 11 on the Cortex-M4F). */
static float qp_tanhf(float x)
{
    const uint32_t abits = qp_f2u(x) & ~QP_SIGN_MASK;
    const float a = qp_u2f(abits);
    float y;
    if (abits < QP_TANH_SMALL_BITS) {
        y = qp_tanh_small(a);
    } else {
        y = qp_tanh_large(a > QP_TANH_SATURATE ? QP_TANH_SATURATE : a);
    }
    return qp_u2f(qp_f2u(y) | (qp_f2u(x) & QP_SIGN_MASK));
}
#endif

#if !defined(__SSE2__) && !defined(__ARM_NEON__) && !defined(__aarch64__) && \
    !defined(__OPTIMIZE_SIZE__)
/* Scalar speed builds: two values a pass where both take the same branch, so the compiler
 * can interleave the two dependent chains (no FPU result stall between them). */
static void qp_tanh_pair(float xa, float xb, float *ya, float *yb)
{
    const uint32_t abits = qp_f2u(xa) & ~QP_SIGN_MASK, bbits = qp_f2u(xb) & ~QP_SIGN_MASK;
    const float a = qp_u2f(abits), b = qp_u2f(bbits);
    float ta, tb;
    if (abits < QP_TANH_SMALL_BITS && bbits < QP_TANH_SMALL_BITS) {
        ta = qp_tanh_small(a);
        tb = qp_tanh_small(b);
    } else if (abits >= QP_TANH_SMALL_BITS && bbits >= QP_TANH_SMALL_BITS) {
        ta = qp_tanh_large(a > QP_TANH_SATURATE ? QP_TANH_SATURATE : a);
        tb = qp_tanh_large(b > QP_TANH_SATURATE ? QP_TANH_SATURATE : b);
    } else {
        *ya = qp_tanhf(xa);
        *yb = qp_tanhf(xb);
        return;
    }
    *ya = qp_u2f(qp_f2u(ta) | (qp_f2u(xa) & QP_SIGN_MASK));
    *yb = qp_u2f(qp_f2u(tb) | (qp_f2u(xb) & QP_SIGN_MASK));
}
#endif

void qp_tanh(const float *x, float *y, size_t n)
{
    size_t i = 0;
#if !defined(__SSE2__) && !defined(__ARM_NEON__) && !defined(__aarch64__) && \
    !defined(__OPTIMIZE_SIZE__)
    for (; i + 1 < n; i += 2) {
        qp_tanh_pair(x[i], x[i + 1], &y[i], &y[i + 1]);
    }
#endif
    for (; i < n; ++i) {
        y[i] = qp_tanhf(x[i]);
    }
}
