/* qp_elu.c - elementwise x > 0 ? x : alpha (e^x - 1) (ONNX Elu), e^x - 1 by qp_expm1f. */
#include "qp_numerics.h"
#include "qp_kernels.h"
#include "qp_math.h"

void qp_elu(const float *x, float *y, size_t n, float alpha)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = qp_select(x[i] > 0.0f, x[i], alpha * qp_expm1f(x[i]));
    }
}
