/* qp_minmax.c - elementwise Min and Max of two operands with scalar broadcasting (a step of
 * 0), kept apart from qp_binary so policies without them do not link them. On equal values
 * (+0 and -0) the first operand is returned. */
#include "qp_numerics.h"
#include "qp_kernels.h"

void qp_min(const float *a, size_t a_step, const float *b, size_t b_step, float *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        const float u = a[i * a_step], v = b[i * b_step];
        y[i] = v < u ? v : u;
    }
}

void qp_max(const float *a, size_t a_step, const float *b, size_t b_step, float *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        const float u = a[i * a_step], v = b[i * b_step];
        y[i] = v > u ? v : u;
    }
}
