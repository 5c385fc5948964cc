/* qp_requant.c - int32 sum -> activation integer: Q31 multiplier, shift, saturation. */
#include "qp_qkernels.h"
#include "qp_qmath.h"

int32_t qp_requant(int32_t acc, int32_t mult, unsigned shift, int32_t qmax)
{
    /* |acc| < 2^31 and 0 <= mult < 2^31, so |acc * mult| < 2^62: in range of
     * qp_round_shift, and the int64 product cannot overflow. */
    const int64_t r = qp_round_shift((int64_t)acc * mult, shift);
    return r > qmax ? qmax : (r < -qmax ? -qmax : (int32_t)r);
}
