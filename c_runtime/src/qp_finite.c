/* qp_finite.c - the policy's input guard: a value is finite unless its exponent field is all
 * ones (inf or NaN). Bit test instead of isfinite() so no libm and no -ffast-math surprises. */
#include "qp_numerics.h"
#include "qp_kernels.h"
#include "qp_math.h"

#define QP_EXP_FIELD 0x7f800000u

int qp_all_finite(const float *x, size_t n)
{
    size_t i;
    int finite = 1;
    for (i = 0; i < n; ++i) {
        finite &= (qp_f2u(x[i]) & QP_EXP_FIELD) != QP_EXP_FIELD;
    }
    return finite;
}
