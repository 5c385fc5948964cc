/* qp_softplus.c - elementwise softplus log(1 + e^x) (ONNX Softplus; with a threshold, the
 * Where(Greater(x, t), x, Softplus(x)) idiom that torch's exporter writes).
 *
 * max(x, 0) + log1p(e^-|x|): the exponential never overflows and large x come out exact. */
#include "qp_numerics.h"
#include "qp_kernels.h"
#include "qp_math.h"

static float qp_softplusf(float x, float threshold)
{
    const float y = qp_select(x > 0.0f, x, 0.0f) + qp_log1pf(QP_EXPF(-qp_absf(x)));
    return qp_select(x > threshold, x, y);
}

void qp_softplus(const float *x, float *y, size_t n, float threshold)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = qp_softplusf(x[i], threshold);
    }
}
