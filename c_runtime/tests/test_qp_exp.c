/* test_qp_exp.c - accuracy (<= 2 ULP, subnormal results too), exact e^0, underflow, overflow. */
#include "qp_kernels.h"
#include "qp_test.h"

int main(void)
{
    float x[5] = {0.0f, -200.0f, 100.0f, -0.0f, 1.0f}, y[5];
    QP_CHECK(qp_test_sweep(qp_exp, exp, -104.0, 88.7) <= 2.0);
    QP_CHECK(qp_test_sweep(qp_exp, exp, -1.0, 1.0) <= 2.0);
    QP_CHECK(qp_test_sweep(qp_exp, exp, -103.9, -87.0) <= 2.0); /* subnormal results */
    qp_exp(x, y, 5);
    QP_CHECK(y[0] == 1.0f && y[3] == 1.0f);
    QP_CHECK(y[1] == 0.0f);
    QP_CHECK(y[2] > FLT_MAX);
    QP_CHECK(qp_test_ulp(y[4], exp(1.0)) <= 1.0);
    QP_TEST_END("test_qp_exp");
}
