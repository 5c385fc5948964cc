/* qp_leaky_relu.c - elementwise x < 0 ? alpha x : x (ONNX LeakyRelu); -0 stays -0. */
#include "qp_numerics.h"
#include "qp_kernels.h"

void qp_leaky_relu(const float *x, float *y, size_t n, float alpha)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = x[i] < 0.0f ? alpha * x[i] : x[i];
    }
}
