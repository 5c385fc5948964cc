/* qp_requant.c - int32 sum -> activation integer: Q31 multiplier, shift, saturation (the
 * specification in qp_qmath.h; the dense kernels inline
 * its faster equal, qp_requant_fast). */
#include "qp_numerics.h"
#include "qp_qkernels.h"
#include "qp_qmath.h"

int32_t qp_requant(int32_t acc, int32_t mult, unsigned shift, int32_t qmax)
{
    return qp_requant_ref(acc, mult, shift, qmax);
}
