/* qp_copy.c - y[i] = x[i * stride] (static Slice, Split and Concat of the feature axis). */
#include "qp_numerics.h"
#include "qp_kernels.h"

void qp_copy(const float *x, ptrdiff_t stride, float *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = x[(ptrdiff_t)i * stride];
    }
}
