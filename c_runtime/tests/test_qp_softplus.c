/* test_qp_softplus.c - accuracy (<= 2 ULP), large x exact, threshold semantics. */
#include "qp_kernels.h"
#include "qp_test.h"

static double softplus(double x)
{
    return x > 0.0 ? x + log1p(exp(-x)) : log1p(exp(x));
}

static void softplus_plain(const float *x, float *y, size_t n)
{
    qp_softplus(x, y, n, QP_SOFTPLUS_NO_THRESHOLD);
}

int main(void)
{
    float x[4] = {0.0f, 30.0f, 15.0f, -200.0f}, y[4];
    QP_CHECK(qp_test_sweep(softplus_plain, softplus, -104.0, 40.0) <= 2.0);
    QP_CHECK(qp_test_sweep(softplus_plain, softplus, -3.0, 3.0) <= 2.0);
    qp_softplus(x, y, 4, QP_SOFTPLUS_NO_THRESHOLD);
    QP_CHECK(qp_test_ulp(y[0], log(2.0)) <= 1.0);
    QP_CHECK(y[1] == 30.0f && y[3] == 0.0f);
    qp_softplus(x, y, 4, 10.0f);
    QP_CHECK(y[2] == 15.0f); /* above the threshold: x itself */
    QP_TEST_END("test_qp_softplus");
}
