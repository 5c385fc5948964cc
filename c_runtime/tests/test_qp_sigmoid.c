/* test_qp_sigmoid.c - accuracy (<= 2 ULP) including tiny results, exact centre, no overflow. */
#include "qp_kernels.h"
#include "qp_test.h"

static double sigmoid(double x)
{
    return 1.0 / (1.0 + exp(-x));
}

int main(void)
{
    float x[4] = {0.0f, -0.0f, 1000.0f, -1000.0f}, y[4];
    QP_CHECK(qp_test_sweep(qp_sigmoid, sigmoid, -104.0, 30.0) <= 2.0);
    qp_sigmoid(x, y, 4);
    QP_CHECK(y[0] == 0.5f && y[1] == 0.5f);
    QP_CHECK(y[2] == 1.0f && y[3] == 0.0f);
    QP_TEST_END("test_qp_sigmoid");
}
