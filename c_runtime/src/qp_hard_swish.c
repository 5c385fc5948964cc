/* qp_hard_swish.c - elementwise x max(0, min(1, x / 6 + 1/2)) (ONNX HardSwish: alpha is
 * float32(1/6), beta 0.5), through the hard sigmoid kernel's arithmetic. */
#include "qp_numerics.h"
#include "qp_kernels.h"

#define QP_HARD_SWISH_ALPHA 0x1.555556p-3f

void qp_hard_swish(const float *x, float *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = x[i] * qp_hard_sigmoidf(x[i], QP_HARD_SWISH_ALPHA, 0.5f);
    }
}
