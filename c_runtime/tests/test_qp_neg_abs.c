/* test_qp_neg_abs.c - sign flips and clears, zeros included. */
#include "qp_kernels.h"
#include "qp_test.h"

int main(void)
{
    float x[3] = {0.0f, -0.0f, -2.5f}, y[3];
    qp_neg(x, y, 3);
    QP_CHECK(qp_test_bits(y[0]) == 0x80000000u && qp_test_bits(y[1]) == 0u && y[2] == 2.5f);
    qp_abs(x, y, 3);
    QP_CHECK(qp_test_bits(y[0]) == 0u && qp_test_bits(y[1]) == 0u && y[2] == 2.5f);
    QP_TEST_END("test_qp_neg_abs");
}
