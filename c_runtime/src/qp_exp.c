/* qp_exp.c - elementwise e^x (ONNX Exp), and the shared scalar e^x of -Os builds. */
#include "qp_numerics.h"
#include "qp_kernels.h"
#include "qp_math.h"

float qp_expf_shared(float x)
{
    return qp_expf(x);
}

void qp_exp(const float *x, float *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = QP_EXPF(x[i]);
    }
}
