/* test_qp_relu.c - max(x, 0), negative zero to +0, in place. */
#include "qp_kernels.h"
#include "qp_test.h"

int main(void)
{
    float x[5] = {-1.0f, -0.0f, 0.0f, 2.5f, 1e-45f};
    qp_relu(x, x, 5);
    QP_CHECK(x[0] == 0.0f && qp_test_bits(x[1]) == 0u && x[2] == 0.0f);
    QP_CHECK(x[3] == 2.5f && x[4] == 1e-45f);
    QP_TEST_END("test_qp_relu");
}
