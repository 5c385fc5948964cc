/* qp_selu.c - elementwise gamma x for x > 0, else (gamma alpha) (e^x - 1) (ONNX Selu);
 * gamma alpha is one float32 product, as in c_runtime/mirror/kernels.py. */
#include "qp_numerics.h"
#include "qp_kernels.h"
#include "qp_math.h"

void qp_selu(const float *x, float *y, size_t n, float alpha, float gamma)
{
    const float ga = gamma * alpha;
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = qp_select(x[i] > 0.0f, gamma * x[i], ga * qp_expm1f(x[i]));
    }
}
