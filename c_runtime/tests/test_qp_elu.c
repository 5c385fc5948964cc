/* test_qp_elu.c - accuracy (<= 2 ULP against libm's expm1) and the saturation at -alpha. */
#include "qp_kernels.h"
#include "qp_test.h"

static void elu1(const float *x, float *y, size_t n)
{
    qp_elu(x, y, n, 1.0f);
}

static double elu_truth(double x)
{
    return x > 0.0 ? x : expm1(x);
}

int main(void)
{
    float x[3] = {-1000.0f, 2.5f, -0.0f}, y[3];
    QP_CHECK(qp_test_sweep(elu1, elu_truth, -40.0, 10.0) <= 2.0);
    QP_CHECK(qp_test_sweep(elu1, elu_truth, -1e-3, 1e-3) <= 2.0);
    qp_elu(x, y, 3, 0.5f);
    QP_CHECK(y[0] == -0.5f && y[1] == 2.5f && y[2] == 0.0f);
    QP_TEST_END("test_qp_elu");
}
