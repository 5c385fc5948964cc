/* test_qp_requant.c - round half away from zero on exact ties (both signs), saturation, the
 * extreme sum and multiplier (no overflow: |acc * mult| < 2^62), shifts 1 and 62; the dense
 * kernels' inlined form (qp_requant_fast) against it. */
#include "../src/qp_qmath.h"
#include "qp_qkernels.h"
#include "qp_test.h"

/* The dense kernels' inlined requantisation equals the specification at every shift. */
static void check_inline_equals_ref(void)
{
    static const int32_t accs[] = {0, 1, -1, 2, -2, 3, -3, INT32_MAX, -INT32_MAX, INT32_MIN,
                                   65535, -65536, 1 << 30, -(1 << 30)};
    static const int32_t mults[] = {0, 1, 1 << 30, INT32_MAX, 0x5a827999, 12345};
    uint32_t seed = 12345u;
    unsigned shift;
    size_t i, j;
    int bad = 0;
    for (shift = 1; shift <= 62; ++shift) {
        for (i = 0; i < sizeof accs / sizeof accs[0]; ++i) {
            for (j = 0; j < sizeof mults / sizeof mults[0]; ++j) {
                bad |= qp_requant_fast(accs[i], mults[j], shift, 32767)
                       != qp_requant(accs[i], mults[j], shift, 32767);
            }
        }
        for (i = 0; i < 2000; ++i) { /* random sums and multipliers */
            int32_t acc, mult;
            seed = seed * 1664525u + 1013904223u;
            acc = (int32_t)(seed >> 1 >> (seed & 31u)) * ((seed & 64u) ? -1 : 1);
            seed = seed * 1664525u + 1013904223u;
            mult = (int32_t)(seed >> 1 >> (seed & 15u));
            bad |= qp_requant_fast(acc, mult, shift, 127) != qp_requant(acc, mult, shift, 127);
            bad |= qp_requant_fast(acc, mult, shift, 32767)
                   != qp_requant(acc, mult, shift, 32767);
        }
        if (shift >= 31 && shift <= 59) { /* a tie: 3 2^(shift - 31) 2^30 = 1.5 2^shift */
            const int32_t tie = 3 << (shift - 31u);
            bad |= qp_requant_fast(tie, 1 << 30, shift, 127) != 2;
            bad |= qp_requant_fast(-tie, 1 << 30, shift, 127) != -2;
        }
    }
    QP_CHECK(!bad);
}

int main(void)
{
    const int32_t half = INT32_C(1) << 30; /* mult / 2^31 = 1/2 */
    QP_CHECK(qp_requant(5, half, 31, 127) == 3);    /* 2.5 -> 3 */
    QP_CHECK(qp_requant(-5, half, 31, 127) == -3);  /* -2.5 -> -3 */
    QP_CHECK(qp_requant(3, half, 31, 127) == 2);    /* 1.5 -> 2 */
    QP_CHECK(qp_requant(-3, half, 31, 127) == -2);
    QP_CHECK(qp_requant(1, half, 31, 127) == 1);    /* 0.5 -> 1 */
    QP_CHECK(qp_requant(-1, half, 31, 127) == -1);
    QP_CHECK(qp_requant(7, half, 32, 127) == 2);    /* 1.75 -> 2 */
    QP_CHECK(qp_requant(-6, half, 32, 127) == -2);  /* -1.5 -> -2 */
    QP_CHECK(qp_requant(-5, half, 32, 127) == -1);  /* -1.25 -> -1 */
    QP_CHECK(qp_requant(0, INT32_MAX, 1, 127) == 0);
    QP_CHECK(qp_requant(1000, half, 31, 127) == 127);    /* saturation */
    QP_CHECK(qp_requant(-1000, half, 31, 127) == -127);
    QP_CHECK(qp_requant(INT32_MAX, INT32_MAX, 62, 32767) == 1); /* 1 - 2^-30 */
    QP_CHECK(qp_requant(-INT32_MAX, INT32_MAX, 62, 32767) == -1);
    QP_CHECK(qp_requant(INT32_MAX, INT32_MAX, 1, 32767) == 32767);
    QP_CHECK(qp_requant(-INT32_MAX, INT32_MAX, 1, 32767) == -32767);
    QP_CHECK(qp_requant(INT32_MIN, INT32_MAX, 40, 32767) == -32767);
    QP_CHECK(qp_requant(3, 1, 1, 127) == 2);        /* 1.5 at the smallest shift */
    QP_CHECK(qp_requant_fast(5, half, 33, 127) == 1);   /* 0.625 -> 1 */
    QP_CHECK(qp_requant_fast(-6, half, 33, 127) == -1); /* -0.75 -> -1 */
    QP_CHECK(qp_requant_fast(4, half, 33, 127) == 1);   /* ties away from zero */
    QP_CHECK(qp_requant_fast(-4, half, 33, 127) == -1);
    check_inline_equals_ref();
    QP_TEST_END("test_qp_requant");
}
