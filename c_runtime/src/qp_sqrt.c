/* qp_sqrt.c - correctly rounded float32 square root without libm.
 *
 * __builtin_sqrtf keeps a libm fallback call for errno unless built with -fno-math-errno,
 * and the runtime must build with a plain `cc -std=c99`. IEEE-754 requires sqrt to be
 * correctly rounded, so this digit-by-digit integer root gives the same bits as a hardware
 * sqrt instruction and as numpy's float32 np.sqrt. */
#include "qp_numerics.h"

#include <stdint.h>

#include "qp_kernels.h"
#include "qp_math.h"

#define QP_MANT_MASK 0x7fffffu
#define QP_HIDDEN_BIT 0x800000u
#define QP_EXP_FIELD_MASK 0xffu
#define QP_MANT_EXP_BIAS 150 /* exponent bias 127 plus 23 fraction bits */
#define QP_ROOT_SHIFT 27     /* m << 27 has a 26-bit root: 24 bits, round bit, sticky bit */

/* floor(sqrt(n)) by the restoring bit-by-bit method; *rem gets n - root^2. */
static uint64_t qp_isqrt(uint64_t n, uint64_t *rem)
{
    uint64_t root = 0;
    uint64_t bit = (uint64_t)1 << 62;
    while (bit > n) {
        bit >>= 2;
    }
    while (bit != 0) {
        if (n >= root + bit) {
            n -= root + bit;
            root = (root >> 1) + bit;
        } else {
            root >>= 1;
        }
        bit >>= 2;
    }
    *rem = n;
    return root;
}

float qp_sqrtf(float x)
{
    const uint32_t b = qp_f2u(x);
    uint32_t m = b & QP_MANT_MASK;
    int32_t e = (int32_t)((b >> QP_FLOAT_MANT_BITS) & QP_EXP_FIELD_MASK);
    uint64_t root, rem, q;
    int32_t exp2;
    if ((b & ~QP_SIGN_MASK) == 0u) {
        return x; /* sqrt(+-0) = +-0 */
    }
    if (e == 0) { /* subnormal: normalise the significand */
        e = 1;
        while ((m & QP_HIDDEN_BIT) == 0u) {
            m <<= 1;
            --e;
        }
    } else {
        m |= QP_HIDDEN_BIT;
    }
    e -= QP_MANT_EXP_BIAS; /* x = m * 2^e */
    if (e % 2 == 0) {      /* make e odd so that e - QP_ROOT_SHIFT is even */
        m <<= 1;
        --e;
    }
    root = qp_isqrt((uint64_t)m << QP_ROOT_SHIFT, &rem); /* in [2^25, 2^26) */
    q = root >> 2;
    if (((root >> 1) & 1u) != 0u && ((root & 1u) != 0u || rem != 0u || (q & 1u) != 0u)) {
        ++q; /* round to nearest, ties to even */
    }
    exp2 = (e - QP_ROOT_SHIFT) / 2 + 2 + QP_FLOAT_MANT_BITS + QP_FLOAT_EXP_BIAS;
    if (q == (uint64_t)QP_HIDDEN_BIT << 1) {
        q >>= 1;
        ++exp2;
    }
    return qp_u2f(((uint32_t)exp2 << QP_FLOAT_MANT_BITS) | ((uint32_t)q & QP_MANT_MASK));
}
