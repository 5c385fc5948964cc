/* test_qp_binary.c - the four ops, operand order, scalar broadcast on either side. */
#include "qp_kernels.h"
#include "qp_test.h"

int main(void)
{
    const float a[3] = {1.0f, 2.0f, 3.0f}, b[3] = {4.0f, 8.0f, 16.0f}, s = 2.0f;
    float y[3];
    qp_binary(QP_ADD, a, 1, b, 1, y, 3);
    QP_CHECK(y[0] == 5.0f && y[2] == 19.0f);
    qp_binary(QP_SUB, a, 1, b, 1, y, 3);
    QP_CHECK(y[1] == -6.0f);
    qp_binary(QP_MUL, a, 1, &s, 0, y, 3);
    QP_CHECK(y[2] == 6.0f);
    qp_binary(QP_DIV, &s, 0, b, 1, y, 3);
    QP_CHECK(y[0] == 0.5f && y[2] == 0.125f);
    qp_binary(QP_DIV, b, 1, &s, 0, y, 3);
    QP_CHECK(y[2] == 8.0f);
    QP_TEST_END("test_qp_binary");
}
