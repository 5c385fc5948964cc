/* qp_qratio.c - output boundary of the Beta actor: y = gain * a / (a + b) with a and b
 * affine in two integer tensors (softplus + 1 of the two heads, the mean, x 100 of the
 * float graph), in 32-bit unsigned fixed point, then written as float bits: no float
 * arithmetic, two 32-bit integer divisions per output (hardware on M3, M4 and RV32IMC). */
#include "qp_numerics.h"
#include "qp_qkernels.h"
#include "qp_qmath.h"

/* The generator proves a >= 0, b >= 0 and 2^7 <= a + b < 2^31 over the whole integer range
 * of qa and qb. With a' = a >> 7 <= d' = (a + b) >> 7 < 2^24, the ratio is taken to 16 bits
 * in two 8-bit long-division steps (each numerator < 2^32): r = floor(a' 2^16 / d'), plus one
 * if the remainder is at least half of d' (half up: it is positive). r <= 2^16 and
 * gain < 2^15, so v = r * gain < 2^31. */
static QP_ALWAYS_INLINE float qp_qratio_one(int32_t qa, int32_t qb, const qp_qratio *p)
{
    const uint32_t a = (uint32_t)(qa * p->mult_a + p->offset_a);
    const uint32_t d = (a + (uint32_t)(qb * p->mult_b + p->offset_b)) >> 7;
    const uint32_t n1 = (a >> 7) << 8, r1 = n1 % d, n2 = r1 << 8, r2 = n2 % d;
    const uint32_t r = (n1 / d << 8) + n2 / d + (2u * r2 >= d ? 1u : 0u);
    return qp_bits_float(qp_ufixed_bits(r * p->gain, p->exp)); /* >= 0: no sign */
}

void qp_qratio_s8(const int8_t *qa, const int8_t *qb, const qp_qratio *p, float *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = qp_qratio_one(qa[i], qb[i], p);
    }
}

void qp_qratio_s16(const int16_t *qa, const int16_t *qb, const qp_qratio *p, float *y,
                   size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = qp_qratio_one(qa[i], qb[i], p);
    }
}
