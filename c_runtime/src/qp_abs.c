/* qp_abs.c - elementwise |x| (ONNX Abs): clears the sign bit, so |-0| is +0. */
#include "qp_numerics.h"
#include "qp_kernels.h"
#include "qp_math.h"

void qp_abs(const float *x, float *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = qp_absf(x[i]);
    }
}
