/* qp_hard_sigmoid.c - elementwise max(0, min(1, alpha x + beta)) (ONNX HardSigmoid), the
 * affine part rounded once (qp_mul_add) so results near 0 keep their relative accuracy. */
#include "qp_numerics.h"
#include "qp_kernels.h"
#include "qp_math.h"

float qp_hard_sigmoidf(float x, float alpha, float beta)
{
    const float v = qp_mul_add(alpha, x, beta);
    return v < 0.0f ? 0.0f : (v > 1.0f ? 1.0f : v);
}

void qp_hard_sigmoid(const float *x, float *y, size_t n, float alpha, float beta)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = qp_hard_sigmoidf(x[i], alpha, beta);
    }
}
