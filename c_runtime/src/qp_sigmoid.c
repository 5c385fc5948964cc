/* qp_sigmoid.c - elementwise logistic sigmoid (ONNX Sigmoid).
 *
 * Uses e = e^-|x| so nothing overflows: 1 / (1 + e) for x >= 0, e / (1 + e) below, then
 * corrects to first order for the rounding error of 1 + e (keeps the error under 2 ULP). */
#include "qp_numerics.h"
#include "qp_kernels.h"
#include "qp_math.h"

static float qp_sigmoidf(float x)
{
    const float e = QP_EXPF(-qp_absf(x));
    const float d = 1.0f + e;
    const float d_err = e - (d - 1.0f);
    const float q = qp_select(x >= 0.0f, 1.0f, e) / d;
    return q - q * (d_err / d);
}

void qp_sigmoid(const float *x, float *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = qp_sigmoidf(x[i]);
    }
}
