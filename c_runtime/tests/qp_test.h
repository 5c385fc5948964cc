/* qp_test.h - a minimal test harness for the c_runtime unit tests (host only; tests may use
 * libm as the accuracy oracle, the kernels never do). */
#ifndef QP_TEST_H
#define QP_TEST_H

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#ifdef __cplusplus
extern "C" {
#endif

static int qp_test_failures = 0;

#define QP_CHECK(cond)                                                                    \
    do {                                                                                  \
        if (!(cond)) {                                                                    \
            printf("%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond);               \
            ++qp_test_failures;                                                           \
        }                                                                                 \
    } while (0)

#define QP_TEST_END(name)                                                                 \
    do {                                                                                  \
        printf("%s: %s\n", (name), qp_test_failures == 0 ? "ok" : "FAILED");              \
        return qp_test_failures == 0 ? 0 : 1;                                             \
    } while (0)

static inline uint32_t qp_test_bits(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

/* Error of y against the exact value t, in units of the float32 spacing at t. */
static inline double qp_test_ulp(float y, double t)
{
    const float tf = (float)t;
    double spacing = (double)nextafterf(fabsf(tf), FLT_MAX) - (double)fabsf(tf);
    if (spacing < 0x1p-149) {
        spacing = 0x1p-149;
    }
    return fabs((double)y - t) / spacing;
}

/* Largest ULP error of a vector kernel over n evenly spaced points of [lo, hi]. */
#define QP_SWEEP_POINTS 200001
static inline double qp_test_sweep(void (*kernel)(const float *, float *, size_t),
                            double (*truth)(double), double lo, double hi)
{
    static float x[QP_SWEEP_POINTS], y[QP_SWEEP_POINTS];
    double worst = 0.0;
    int i;
    for (i = 0; i < QP_SWEEP_POINTS; ++i) {
        x[i] = (float)(lo + (hi - lo) * i / (QP_SWEEP_POINTS - 1));
    }
    kernel(x, y, QP_SWEEP_POINTS);
    for (i = 0; i < QP_SWEEP_POINTS; ++i) {
        const double e = qp_test_ulp(y[i], truth((double)x[i]));
        worst = e > worst ? e : worst;
    }
    return worst;
}

#ifdef __cplusplus
}
#endif

#endif /* QP_TEST_H */
