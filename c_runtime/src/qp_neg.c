/* qp_neg.c - elementwise -x (ONNX Neg): flips the sign bit, so -(+0) is -0. */
#include "qp_numerics.h"
#include "qp_kernels.h"

void qp_neg(const float *x, float *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = -x[i];
    }
}
