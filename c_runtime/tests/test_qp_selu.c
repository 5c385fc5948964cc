/* test_qp_selu.c - accuracy (<= 2 ULP) with ONNX's default alpha and gamma. */
#include "qp_kernels.h"
#include "qp_test.h"

#define ALPHA 1.67326319217681884765625f
#define GAMMA 1.05070102214813232421875f

static void selu1(const float *x, float *y, size_t n)
{
    qp_selu(x, y, n, ALPHA, GAMMA);
}

static double selu_truth(double x)
{
    return (double)GAMMA * (x > 0.0 ? x : (double)ALPHA * expm1(x));
}

int main(void)
{
    float x[2] = {-1000.0f, 1.0f}, y[2];
    QP_CHECK(qp_test_sweep(selu1, selu_truth, -40.0, 10.0) <= 2.0);
    qp_selu(x, y, 2, ALPHA, GAMMA);
    QP_CHECK(y[0] == -(GAMMA * ALPHA) && y[1] == GAMMA);
    QP_TEST_END("test_qp_selu");
}
