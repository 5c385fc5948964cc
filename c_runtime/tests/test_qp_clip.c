/* test_qp_clip.c - bounds, values inside unchanged (bits), unbounded side with FLT_MAX. */
#include "qp_kernels.h"
#include "qp_test.h"

int main(void)
{
    float x[5] = {-11.0f, 11.0f, -0.0f, 3.25f, 1e30f}, y[5];
    qp_clip(x, y, 5, -10.0f, 10.0f);
    QP_CHECK(y[0] == -10.0f && y[1] == 10.0f && y[3] == 3.25f && y[4] == 10.0f);
    QP_CHECK(qp_test_bits(y[2]) == 0x80000000u);
    qp_clip(x, y, 5, 0.0f, FLT_MAX);
    QP_CHECK(y[0] == 0.0f && y[4] == 1e30f);
    QP_TEST_END("test_qp_clip");
}
