/* qp_clip.c - elementwise clamp to [lo, hi] (ONNX Clip). */
#include "qp_numerics.h"
#include "qp_kernels.h"

void qp_clip(const float *x, float *y, size_t n, float lo, float hi)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        const float v = x[i];
        y[i] = v < lo ? lo : (v > hi ? hi : v);
    }
}
