/* qp_exp.c - elementwise e^x (ONNX Exp). */
#include "qp_kernels.h"
#include "qp_math.h"

void qp_exp(const float *x, float *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = qp_expf(x[i]);
    }
}
