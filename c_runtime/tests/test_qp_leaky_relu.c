/* test_qp_leaky_relu.c - alpha x below 0, x above, -0 kept, in place. */
#include "qp_kernels.h"
#include "qp_test.h"

int main(void)
{
    float x[4] = {-2.0f, -0.0f, 3.0f, -1e-45f};
    qp_leaky_relu(x, x, 4, 0.25f);
    QP_CHECK(x[0] == -0.5f && qp_test_bits(x[1]) == 0x80000000u && x[2] == 3.0f);
    QP_CHECK(x[3] == -0.0f);
    QP_TEST_END("test_qp_leaky_relu");
}
