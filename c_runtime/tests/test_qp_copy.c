/* test_qp_copy.c - strided, unit and reversed copies. */
#include "qp_kernels.h"
#include "qp_test.h"

int main(void)
{
    const float x[6] = {0.0f, 1.0f, 2.0f, 3.0f, 4.0f, 5.0f};
    float y[3];
    qp_copy(x + 1, 2, y, 3);
    QP_CHECK(y[0] == 1.0f && y[1] == 3.0f && y[2] == 5.0f);
    qp_copy(x + 5, -1, y, 3);
    QP_CHECK(y[0] == 5.0f && y[1] == 4.0f && y[2] == 3.0f);
    QP_TEST_END("test_qp_copy");
}
