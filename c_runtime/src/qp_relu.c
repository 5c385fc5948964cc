/* qp_relu.c - elementwise max(x, 0) (ONNX Relu); -0 and 0 both give +0. */
#include "qp_numerics.h"
#include "qp_kernels.h"

void qp_relu(const float *x, float *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = x[i] > 0.0f ? x[i] : 0.0f;
    }
}
