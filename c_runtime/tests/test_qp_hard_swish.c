/* test_qp_hard_swish.c - <= 2 ULP against x max(0, min(1, float32(1/6) x + 0.5)). */
#include "qp_kernels.h"
#include "qp_test.h"

static double hswish_truth(double x)
{
    const double v = (double)0x1.555556p-3f * x + 0.5;
    return x * (v < 0.0 ? 0.0 : (v > 1.0 ? 1.0 : v));
}

int main(void)
{
    float x[3] = {-4.0f, 4.0f, 0.0f}, y[3];
    QP_CHECK(qp_test_sweep(qp_hard_swish, hswish_truth, -5.0, 5.0) <= 2.0);
    QP_CHECK(qp_test_sweep(qp_hard_swish, hswish_truth, -3.0001, -2.9999) <= 2.0);
    qp_hard_swish(x, y, 3);
    QP_CHECK(y[0] == 0.0f && y[1] == 4.0f && y[2] == 0.0f);
    QP_TEST_END("test_qp_hard_swish");
}
