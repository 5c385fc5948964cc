/* qp_qlut.c - activation functions as tables over the quantised input domain. */
#include "qp_numerics.h"
#include "qp_qkernels.h"
#include "qp_qmath.h"

void qp_qlut_s8(const int8_t *x, int8_t *y, size_t n, const int8_t table[QP_QLUT8_SIZE])
{
    const int8_t *const centre = table + 128, *const end = x + n; /* centre[x] */
    while (x != end) {
        *y++ = centre[*x++];
    }
}

void qp_qlut_s16(const int16_t *x, int16_t *y, size_t n, const int16_t table[QP_QLUT16_SIZE])
{
    size_t i;
    for (i = 0; i < n; ++i) {
        const uint32_t u = (uint32_t)((int32_t)x[i] + 32768); /* 0 .. 65535 */
        const int32_t lo = table[u >> 7u], hi = table[(u >> 7u) + 1u];
        /* |hi - lo| <= 65534 and the fraction is < 128: the product is below 2^23; the
         * interpolated value lies between lo and hi, so it fits int16_t. */
        const int64_t step = qp_round_shift((int64_t)(hi - lo) * (int32_t)(u & 127u), 7u);
        y[i] = (int16_t)(lo + (int32_t)step);
    }
}
