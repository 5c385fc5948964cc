/* test_qp_requant.c - round half away from zero on exact ties (both signs), saturation, the
 * extreme sum and multiplier (no overflow: |acc * mult| < 2^62), shifts 1 and 62. */
#include "qp_qkernels.h"
#include "qp_test.h"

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
    QP_TEST_END("test_qp_requant");
}
