/* qp_requant.c - int32 sum -> activation integer: Q31 multiplier, shift, saturation (the
 * body is qp_qmath.h's, which the dense kernels inline). */
#include "qp_qkernels.h"
#include "qp_qmath.h"

int32_t qp_requant(int32_t acc, int32_t mult, unsigned shift, int32_t qmax)
{
    return qp_requant_inline(acc, mult, shift, qmax);
}
