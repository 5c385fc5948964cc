/* test_qp_sqrt.c - equal to the (correctly rounded) libm sqrtf on a broad bit-pattern scan. */
#include "qp_kernels.h"
#include "qp_test.h"

#define SCAN_STEP 997u /* odd step: visits every exponent and many mantissas */

int main(void)
{
    uint32_t u;
    long mismatches = 0;
    for (u = 0; u < 0x7f800000u; u += SCAN_STEP) {
        float x;
        memcpy(&x, &u, sizeof x);
        mismatches += qp_test_bits(qp_sqrtf(x)) != qp_test_bits(sqrtf(x));
    }
    QP_CHECK(mismatches == 0);
    QP_CHECK(qp_test_bits(qp_sqrtf(-0.0f)) == 0x80000000u);
    QP_CHECK(qp_sqrtf(FLT_MAX) == sqrtf(FLT_MAX) && qp_sqrtf(1e-45f) == sqrtf(1e-45f));
    QP_CHECK(qp_sqrtf(4.0f) == 2.0f);
    QP_TEST_END("test_qp_sqrt");
}
