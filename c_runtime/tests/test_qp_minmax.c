/* test_qp_minmax.c - elementwise and broadcast Min/Max. */
#include "qp_kernels.h"
#include "qp_test.h"

int main(void)
{
    const float a[3] = {1.0f, -2.0f, 3.0f}, b[3] = {0.5f, 4.0f, 3.0f}, c = 2.0f;
    float y[3];
    qp_min(a, 1, b, 1, y, 3);
    QP_CHECK(y[0] == 0.5f && y[1] == -2.0f && y[2] == 3.0f);
    qp_max(a, 1, &c, 0, y, 3);
    QP_CHECK(y[0] == 2.0f && y[1] == 2.0f && y[2] == 3.0f);
    QP_TEST_END("test_qp_minmax");
}
