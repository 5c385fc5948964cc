/* qp_qaffine.c - output boundary: an affine map of the last integer tensor (a scale, an
 * offset, a constant gain of the float graph, all folded at export), in fixed point, then
 * written as float bits (qp_qmath.h's qp_fixed_to_float): no float arithmetic. */
#include "qp_numerics.h"
#include "qp_qkernels.h"
#include "qp_qmath.h"

void qp_qaffine_s8(const int8_t *q, const qp_qaffine *p, float *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {  /* |q * mult + offset| < 2^31: bounded by the generator */
        y[i] = qp_fixed_to_float((int32_t)q[i] * p->mult + p->offset, p->exp);
    }
}

void qp_qaffine_s16(const int16_t *q, const qp_qaffine *p, float *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = qp_fixed_to_float((int32_t)q[i] * p->mult + p->offset, p->exp);
    }
}
