/* test_qp_hard_sigmoid.c - <= 2 ULP even next to the knee at -beta/alpha (where a plain
 * alpha * x + beta loses every digit), saturation at 0 and 1. */
#include "qp_kernels.h"
#include "qp_test.h"

static void hsig(const float *x, float *y, size_t n)
{
    qp_hard_sigmoid(x, y, n, 0.2f, 0.5f);
}

static double hsig_truth(double x)
{
    const double v = (double)0.2f * x + 0.5;
    return v < 0.0 ? 0.0 : (v > 1.0 ? 1.0 : v);
}

int main(void)
{
    float x[3] = {-1e30f, 1e30f, 0.0f}, y[3];
    QP_CHECK(qp_test_sweep(hsig, hsig_truth, -4.0, 4.0) <= 2.0);
    QP_CHECK(qp_test_sweep(hsig, hsig_truth, -2.5001, -2.4999) <= 2.0);
    hsig(x, y, 3);
    QP_CHECK(y[0] == 0.0f && y[1] == 1.0f && y[2] == 0.5f);
    QP_TEST_END("test_qp_hard_sigmoid");
}
